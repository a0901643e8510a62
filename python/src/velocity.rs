//! Velocity lookups for Python: `Buffer.lookup_velocity` and `Client.lookup_velocity` both
//! call [`lookup`] here, the Rust crate's one velocity lookup over `TransformSource`, and
//! get a `Velocity` back (`.vx .vy .omega .stamp_ns`).

use frametree::{At, StampedVelocity, TransformSource, VelocityError, VelocityQuery};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::args;

/// The velocity of ``tracking`` seen from ``observation``, with its components in
/// ``reference``'s axes: ``vx``, ``vy`` (m/s), ``omega`` (rad/s), over the window
/// ``[start_ns, end_ns]`` centred on ``stamp_ns``.
#[pyclass(frozen, name = "Velocity", module = "frametree")]
#[derive(Clone)]
pub struct PyVelocity(pub StampedVelocity);

#[pymethods]
impl PyVelocity {
    /// Along the reference frame's x axis, m/s.
    #[getter]
    fn vx(&self) -> f64 {
        self.0.velocity.vx
    }

    /// Along the reference frame's y axis, m/s.
    #[getter]
    fn vy(&self) -> f64 {
        self.0.velocity.vy
    }

    /// Turn rate, rad/s, counter-clockwise positive.
    #[getter]
    fn omega(&self) -> f64 {
        self.0.velocity.omega
    }

    /// The window's centre, int ns.
    #[getter]
    fn stamp_ns(&self) -> i64 {
        self.0.stamp.as_nanos()
    }

    /// The window's start, int ns.
    #[getter]
    fn start_ns(&self) -> i64 {
        self.0.start.as_nanos()
    }

    /// The window's end, int ns.
    #[getter]
    fn end_ns(&self) -> i64 {
        self.0.end.as_nanos()
    }

    /// The frame whose motion is measured.
    #[getter]
    fn tracking(&self) -> &str {
        &self.0.tracking
    }

    /// The frame it is seen from.
    #[getter]
    fn observation(&self) -> &str {
        &self.0.observation
    }

    /// The frame whose axes the components are in.
    #[getter]
    fn reference(&self) -> &str {
        &self.0.reference
    }

    fn __repr__(&self) -> String {
        let v = &self.0.velocity;
        format!(
            "Velocity(vx={}, vy={}, omega={}, stamp_ns={}, tracking={:?}, observation={:?}, reference={:?})",
            v.vx,
            v.vy,
            v.omega,
            self.0.stamp.as_nanos(),
            &*self.0.tracking,
            &*self.0.observation,
            &*self.0.reference
        )
    }
}

/// The window when `interval_ns` is not given: 100 ms.
pub const DEFAULT_INTERVAL_NS: u64 = 100_000_000;

/// The arguments of `lookup_velocity`, as both classes take them.
pub struct Args<'a, 'py> {
    pub tracking: &'a str,
    pub observation: &'a str,
    pub at: Option<&'a Bound<'py, PyAny>>,
    pub interval_ns: Option<&'a Bound<'py, PyAny>>,
    pub reference: Option<&'a str>,
    pub point: Option<(f64, f64)>,
    pub point_frame: Option<&'a str>,
}

/// The velocity lookup on `source`; `error` maps the source's own errors to exceptions.
pub fn lookup<S: TransformSource>(
    py: Python<'_>,
    source: &S,
    a: &Args<'_, '_>,
    error: impl Fn(Python<'_>, &S::Error) -> PyErr,
) -> PyResult<PyVelocity> {
    let at: At = args::at(a.at)?;
    let ns = match a.interval_ns {
        Some(v) => args::stamp(v, "interval_ns")?.as_nanos(),
        None => DEFAULT_INTERVAL_NS as i64,
    };
    let interval = u64::try_from(ns)
        .ok()
        .filter(|n| *n > 0)
        .map(std::time::Duration::from_nanos)
        .ok_or_else(|| PyValueError::new_err(format!("interval_ns must be positive, not {ns}")))?;
    let mut query = VelocityQuery::new(a.tracking, a.observation, at, interval);
    if let Some(reference) = a.reference {
        query = query.reference(reference);
    }
    if let Some((x, y)) = a.point {
        query = query.point(x, y, a.point_frame.unwrap_or(a.tracking));
    }
    match source.lookup_velocity_with(&query) {
        Ok(v) => Ok(PyVelocity(v)),
        Err(VelocityError::Lookup(e)) => Err(error(py, &e)),
        Err(e @ VelocityError::BadInterval { .. }) => Err(PyValueError::new_err(e.to_string())),
        Err(e @ VelocityError::ShortData { oldest, newest, .. }) => {
            short_data(py, e.to_string(), a, at, oldest.as_nanos(), newest.as_nanos())
        }
    }
}

/// `ExtrapolationError(kind="short_data")`: the data spans less than the interval.
fn short_data(
    py: Python<'_>,
    message: String,
    a: &Args<'_, '_>,
    at: At,
    oldest_ns: i64,
    newest_ns: i64,
) -> PyResult<PyVelocity> {
    let kwargs = PyDict::new(py);
    kwargs.set_item("kind", "short_data")?;
    kwargs.set_item("child", a.tracking)?;
    kwargs.set_item("parent", a.observation)?;
    let requested = match at {
        At::Stamp(s) => Some(s.as_nanos()),
        At::Latest => None,
    };
    kwargs.set_item("requested_ns", requested)?;
    kwargs.set_item("oldest_ns", oldest_ns)?;
    kwargs.set_item("newest_ns", newest_ns)?;
    let class = py.import("frametree._errors")?.getattr("ExtrapolationError")?;
    Err(PyErr::from_value(class.call((message,), Some(&kwargs))?))
}
