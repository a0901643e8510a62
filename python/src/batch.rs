//! `lookup_many`: one lookup per stamp of a numpy array, into an N×3 array of (x, y, theta),
//! for trajectories and log processing. Shared by `Buffer` and `Client`: the caller gives the
//! one-stamp lookup.

use frametree::{At, Stamp, StampedTransform};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// What to do with a stamp whose lookup fails.
#[derive(Clone, Copy, PartialEq, Eq)]
enum OnError {
    /// Raise the first failure's exception.
    Raise,
    /// Fill its row with NaN and go on.
    Nan,
}

impl OnError {
    fn parse(s: &str) -> PyResult<OnError> {
        match s {
            "raise" => Ok(OnError::Raise),
            "nan" => Ok(OnError::Nan),
            other => Err(PyValueError::new_err(format!("on_error must be 'raise' or 'nan', not {other:?}"))),
        }
    }
}

/// The stamps as int64 nanoseconds, copied out of the array (so no Python code can change
/// them while the GIL is released). Integer arrays of other widths are converted; float
/// arrays are a `TypeError`, as a float stamp is.
fn stamps(value: &Bound<'_, PyAny>) -> PyResult<Vec<Stamp>> {
    let py = value.py();
    let array = match value.extract::<PyReadonlyArray1<'_, i64>>() {
        Ok(a) => a,
        Err(_) => {
            let any = py.import("numpy")?.call_method1("asarray", (value,))?;
            let kind: String = any.getattr("dtype")?.getattr("kind")?.extract()?;
            if kind != "i" && kind != "u" {
                return Err(PyTypeError::new_err(format!(
                    "stamps must be integer nanoseconds, not an array of dtype {}: \
                     convert seconds with (seconds * 1e9).round().astype(numpy.int64)",
                    any.getattr("dtype")?.str()?
                )));
            }
            let ndim: usize = any.getattr("ndim")?.extract()?;
            if ndim != 1 {
                return Err(PyValueError::new_err(format!("stamps must be a 1-D array, not {ndim}-D")));
            }
            let kwargs = pyo3::types::PyDict::new(py);
            kwargs.set_item("casting", "safe")?;
            any.call_method("astype", ("int64",), Some(&kwargs))?.extract::<PyReadonlyArray1<'_, i64>>()?
        }
    };
    debug_assert_eq!(array.ndim(), 1);
    Ok(array.as_array().iter().map(|&ns| Stamp::from_nanos(ns)).collect())
}

/// `lookup_many(stamps, on_error)` of the Python API: parses both, runs `lookup` for every
/// stamp (with the GIL released) and returns the N×3 array.
pub fn run<'py, E: Send>(
    py: Python<'py>,
    stamps: &Bound<'py, PyAny>,
    on_error: &str,
    lookup: impl Fn(At) -> Result<StampedTransform, E> + Send + Sync,
    to_py: impl Fn(Python<'_>, &E) -> PyErr,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let on_error = OnError::parse(on_error)?;
    let stamps = self::stamps(stamps)?;
    let computed = py.detach(|| {
        let mut out = Vec::with_capacity(stamps.len() * 3);
        for &stamp in &stamps {
            match lookup(At::Stamp(stamp)) {
                Ok(t) => out.extend([t.transform.x(), t.transform.y(), t.transform.theta()]),
                Err(e) if on_error == OnError::Raise => return Err(e),
                Err(_) => out.extend([f64::NAN; 3]),
            }
        }
        Ok(out)
    });
    let out = computed.map_err(|e| to_py(py, &e))?;
    let array = Array2::from_shape_vec((stamps.len(), 3), out).expect("three values per stamp");
    Ok(array.into_pyarray(py))
}
