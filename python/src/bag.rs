//! `load_bag` for Python: a ROS 2 bag (MCAP) read into a `Buffer` that keeps all of it, with
//! the library's reader (`frametree::bag`); problems in the file become warnings naming the
//! file and offset, the rest is loaded.

use std::path::PathBuf;

use frametree::bag::{self, ReadError, ReadOptions};
use frametree::planar::Planar;
use pyo3::exceptions::{PyOSError, PyRuntimeWarning, PyValueError};
use pyo3::prelude::*;

use crate::buffer::PyBuffer;

/// Reads the ``tf2_msgs/msg/TFMessage`` topics of an MCAP file (default ``/tf`` and
/// ``/tf_static``) into a new ``Buffer`` whose cache spans the whole bag, so lookups at any
/// stamp of the recording answer. Tilted transforms are skipped unless ``project``; each
/// problem of the file (a broken message or chunk, a truncated end) is a ``RuntimeWarning``
/// naming the file and offset, and the rest is loaded. The GIL is released while reading.
///
/// Raises ``OSError`` when the file cannot be read, ``ValueError`` when it is not MCAP.
#[pyfunction]
#[pyo3(signature = (path, *, topics = None, project = false))]
pub fn load_bag(
    py: Python<'_>,
    path: PathBuf,
    topics: Option<Vec<String>>,
    project: bool,
) -> PyResult<PyBuffer> {
    let mut options =
        ReadOptions { planar: Planar { project, ..Planar::default() }, ..ReadOptions::default() };
    if let Some(topics) = topics {
        options.topics = topics;
    }
    let (buffer, loaded) = py.detach(|| bag::load(&path, &options)).map_err(|e| match e {
        ReadError::Io { .. } => PyOSError::new_err(e.to_string()),
        other => PyValueError::new_err(other.to_string()),
    })?;
    for problem in &loaded.errors {
        PyErr::warn(
            py,
            &py.get_type::<PyRuntimeWarning>(),
            &std::ffi::CString::new(problem.to_string())?,
            1,
        )?;
    }
    Ok(PyBuffer(buffer))
}
