//! `Buffer` for Python: the in-process frame tree, the Rust `Buffer` itself (lock-free reads,
//! usable from any thread). Lookups keep the GIL: they never wait and take well under a
//! microsecond, less than releasing and taking the GIL back would cost; `lookup_many` releases
//! it for the whole batch.

use std::time::Duration;

use frametree::{At, Buffer, BufferConfig, TransformSource};
use numpy::PyArray2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args;
use crate::batch;
use crate::errors;
use crate::geometry::{PySe2, PyStampedTransform};

/// The in-process frame tree: time-stamped SE(2) links between named frames.
///
/// ``lookup(target, source)`` returns ``target_from_source`` (the pose of ``source`` in
/// ``target``), composing and inverting the links on the path, interpolating between stamps
/// and never extrapolating. Stamps are int nanoseconds; ``at=None`` means the latest time the
/// whole path has data for (tf2's "time 0").
///
/// Safe to share between threads: readers never block each other or a writer.
#[pyclass(frozen, name = "Buffer", module = "frametree")]
pub struct PyBuffer(pub Buffer);

#[pymethods]
impl PyBuffer {
    /// ``cache_duration_ns``: how much history each link keeps (default 10 s, as tf2);
    /// ``max_samples_per_link``: the most samples one link holds (default 16,384).
    #[new]
    #[pyo3(signature = (cache_duration_ns = None, max_samples_per_link = None))]
    fn new(
        cache_duration_ns: Option<&Bound<'_, PyAny>>,
        max_samples_per_link: Option<usize>,
    ) -> PyResult<Self> {
        let mut config = BufferConfig::default();
        if let Some(ns) = cache_duration_ns {
            let ns = args::stamp(ns, "cache_duration_ns")?.as_nanos();
            let ns = u64::try_from(ns)
                .map_err(|_| PyValueError::new_err("cache_duration_ns must not be negative"))?;
            config.cache_duration = Duration::from_nanos(ns);
        }
        if let Some(n) = max_samples_per_link {
            if n == 0 {
                return Err(PyValueError::new_err("max_samples_per_link must be at least 1"));
            }
            config.max_samples_per_link = n;
        }
        Ok(PyBuffer(Buffer::with_config(config)))
    }

    /// The cache duration, int nanoseconds.
    #[getter]
    fn cache_duration_ns(&self) -> u64 {
        u64::try_from(self.0.config().cache_duration.as_nanos()).unwrap_or(u64::MAX)
    }

    /// Stores ``parent_from_child = transform`` at ``stamp_ns`` (a dynamic link's sample).
    /// Raises ``InsertError`` (nothing stored) for invalid ids, a self link, NaN/inf, a stamp
    /// older than the cache keeps, or a loop.
    fn insert(
        &self,
        py: Python<'_>,
        parent: &str,
        child: &str,
        stamp_ns: &Bound<'_, PyAny>,
        transform: PySe2,
    ) -> PyResult<()> {
        let t = PyStampedTransform::sample(parent, child, stamp_ns, transform)?;
        self.0.insert(t).map_err(|e| errors::insert(py, &e, None))
    }

    /// Stores a static link: one value valid at every stamp.
    fn insert_static(&self, py: Python<'_>, parent: &str, child: &str, transform: PySe2) -> PyResult<()> {
        let t = PyStampedTransform::fixed(parent, child, transform);
        self.0.insert_static(t).map_err(|e| errors::insert(py, &e, None))
    }

    /// The pose of ``source`` in ``target`` at ``at`` (int ns, or ``None`` for the latest).
    /// Raises a ``frametree.LookupError`` subclass when it cannot be computed.
    #[pyo3(signature = (target, source, at = None))]
    fn lookup(
        &self,
        py: Python<'_>,
        target: &str,
        source: &str,
        at: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyStampedTransform> {
        let at = args::at(at)?;
        self.0.lookup(target, source, at).map(PyStampedTransform).map_err(|e| errors::lookup(py, &e))
    }

    /// tf2's time travel: the pose of ``source`` at ``source_at`` in ``target`` at
    /// ``target_at``, through ``fixed``, a frame that does not move between the two times.
    fn lookup_between(
        &self,
        py: Python<'_>,
        target: &str,
        target_at: Option<&Bound<'_, PyAny>>,
        source: &str,
        source_at: Option<&Bound<'_, PyAny>>,
        fixed: &str,
    ) -> PyResult<PyStampedTransform> {
        let (target_at, source_at) = (args::at(target_at)?, args::at(source_at)?);
        self.0
            .lookup_between(target, target_at, source, source_at, fixed)
            .map(PyStampedTransform)
            .map_err(|e| errors::lookup(py, &e))
    }

    /// The velocity of ``tracking`` seen from ``observation`` (tf2's ``lookupVelocity``): the
    /// finite difference over ``interval_ns`` around ``at``, in ``reference``'s axes (default:
    /// ``observation``), of the point ``point`` of ``point_frame`` (default: ``tracking``'s
    /// origin). Raises ``ExtrapolationError`` past the data (``kind="short_data"`` when the
    /// data spans less than the interval).
    #[pyo3(signature = (tracking, observation, at = None, interval_ns = None, reference = None, point = None, point_frame = None))]
    #[allow(clippy::too_many_arguments)]
    fn lookup_velocity(
        &self,
        py: Python<'_>,
        tracking: &str,
        observation: &str,
        at: Option<&Bound<'_, PyAny>>,
        interval_ns: Option<&Bound<'_, PyAny>>,
        reference: Option<&str>,
        point: Option<(f64, f64)>,
        point_frame: Option<&str>,
    ) -> PyResult<crate::velocity::PyVelocity> {
        let a =
            crate::velocity::Args { tracking, observation, at, interval_ns, reference, point, point_frame };
        crate::velocity::lookup(py, &self.0, &a, errors::lookup)
    }

    /// Whether ``lookup`` would succeed now (never raises for a failed lookup).
    #[pyo3(signature = (target, source, at = None))]
    fn can_lookup(
        &self,
        py: Python<'_>,
        target: &str,
        source: &str,
        at: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<bool> {
        self.0.can_lookup(target, source, args::at(at)?).map_err(|e| errors::lookup(py, &e))
    }

    /// The frames the lookup passes through, from ``source`` up to the common ancestor and
    /// down to ``target``, both included.
    #[pyo3(signature = (target, source, at = None))]
    fn chain(
        &self,
        py: Python<'_>,
        target: &str,
        source: &str,
        at: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Vec<String>> {
        let at = args::at(at)?;
        self.0.chain(target, source, at).map_err(|e| errors::lookup(py, &e))
    }

    /// The latest stamp at which every dynamic link of the path has data (0 for a path of
    /// static links only), int ns.
    fn latest_common_time(&self, py: Python<'_>, target: &str, source: &str) -> PyResult<i64> {
        self.0.latest_common_time(target, source).map(|s| s.as_nanos()).map_err(|e| errors::lookup(py, &e))
    }

    /// Every frame named by a link, sorted.
    fn frames(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        self.0.frames().map_err(|e| errors::lookup(py, &e))
    }

    /// Drops every dynamic sample, as tf2's ``clear``: static links stay, and frames stay known
    /// (a lookup through a cleared link raises ``NotConnectedError``).
    fn clear(&self) {
        self.0.clear()
    }

    /// One lookup per stamp (a 1-D integer array of ns): an N×3 float array of
    /// (x, y, theta). ``on_error="raise"`` raises the first failure; ``"nan"`` fills its row
    /// with NaN. Releases the GIL for the batch.
    #[pyo3(signature = (target, source, stamps, on_error = "raise"))]
    fn lookup_many<'py>(
        &self,
        py: Python<'py>,
        target: &str,
        source: &str,
        stamps: &Bound<'py, PyAny>,
        on_error: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        batch::run(py, stamps, on_error, |at: At| self.0.lookup(target, source, at), errors::lookup)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!("Buffer(frames={})", self.frames(py)?.len()))
    }
}
