//! Python arguments to frametree values. Stamps are int nanoseconds everywhere: a float (or a
//! bool) where a stamp is expected is a `TypeError`, so `1` and `1.0` can never mean 1 ns and
//! 1 s. Timeouts are durations, given in seconds as Python's own APIs take them.

use std::time::Duration;

use frametree::{At, Stamp};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyFloat, PyInt};

/// A stamp from an int (or anything with `__index__`, such as `numpy.int64`).
pub fn stamp(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Stamp> {
    if value.is_exact_instance_of::<PyInt>() {
        return Ok(Stamp::from_nanos(value.extract()?));
    }
    if value.is_instance_of::<PyFloat>() || value.is_instance_of::<PyBool>() {
        return Err(PyTypeError::new_err(format!(
            "{what} must be an int of nanoseconds, not {}: use frametree.secs({}) for seconds",
            value.get_type().name()?,
            value.repr()?
        )));
    }
    match value.extract::<i64>() {
        Ok(ns) => Ok(Stamp::from_nanos(ns)),
        Err(e) if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(value.py()) => Err(e),
        Err(_) => Err(PyTypeError::new_err(format!(
            "{what} must be an int of nanoseconds, not {}",
            value.get_type().name()?
        ))),
    }
}

/// `None` is the latest common time of the path (tf2's "time 0"); an int is that stamp.
pub fn at(value: Option<&Bound<'_, PyAny>>) -> PyResult<At> {
    match value {
        None => Ok(At::Latest),
        Some(v) if v.is_none() => Ok(At::Latest),
        Some(v) => stamp(v, "at").map(At::Stamp),
    }
}

/// A timeout in seconds (int or float), finite and not negative.
pub fn timeout(seconds: f64) -> PyResult<Duration> {
    Duration::try_from_secs_f64(seconds)
        .map_err(|_| PyValueError::new_err(format!("a timeout must be finite seconds >= 0, not {seconds}")))
}

/// Seconds to int nanoseconds, rounded to the nearest: `secs(1.5) == 1_500_000_000`.
///
/// Raises ``ValueError`` for NaN, infinities and values beyond the int64 range.
#[pyfunction]
pub fn secs(seconds: f64) -> PyResult<i64> {
    Stamp::try_from_secs_f64(seconds)
        .map(Stamp::as_nanos)
        .ok_or_else(|| PyValueError::new_err(format!("{seconds} s is not a representable stamp")))
}

/// The system clock now, in int nanoseconds since the Unix epoch (the stamp publishers use by
/// default).
#[pyfunction]
pub fn now_ns() -> i64 {
    Stamp::now().as_nanos()
}
