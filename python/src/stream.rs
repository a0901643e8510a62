//! `PoseStream` for Python: the pose of one frame in another, pushed by the daemon whenever a
//! link on the path changes. It holds iceoryx2 ports, so it belongs to the thread that opened
//! it (other threads get a `RuntimeError`); waits release the GIL and look at signals every 50 ms, so Ctrl-C ends them.

use std::time::{Duration, Instant};

use frametree::StampedTransform;
use frametree::ipc::{self, ClientError};
use pyo3::prelude::*;

use crate::args;
use crate::errors;
use crate::geometry::PyStampedTransform;
use crate::same_thread::{Owned, SameThread};

/// How long one GIL-free slice of a wait lasts before signals are looked at.
const SLICE: Duration = Duration::from_millis(50);

/// The poses of ``source`` in ``target``, from ``Client.stream``. ``latest()`` reads the newest
/// without a round trip; ``wait_next(timeout)`` and iteration (``for t in stream``) wait for the
/// next one. A reader that falls behind skips poses (``skipped`` counts them): it only ever
/// wants the newest. Belongs to the thread that opened it.
#[pyclass(name = "PoseStream", module = "frametree")]
pub struct PyPoseStream(Owned<ipc::PoseStream>);

impl PyPoseStream {
    pub fn new(stream: ipc::PoseStream) -> PyPoseStream {
        PyPoseStream(Owned::new(stream, "PoseStream"))
    }

    /// Waits in slices until a pose comes or `deadline` (never, for `None`) passes.
    fn wait(
        &mut self,
        py: Python<'_>,
        deadline: Option<Instant>,
        timeout: Duration,
    ) -> PyResult<PyStampedTransform> {
        loop {
            let slice = match deadline {
                Some(d) => d.saturating_duration_since(Instant::now()).min(SLICE),
                None => SLICE,
            };
            // SAFETY: used only inside `detach`'s closure, which runs on this thread.
            let stream = unsafe { SameThread::new(self.0.get_mut()?) };
            let outcome: Result<StampedTransform, ClientError> = py.detach(move || {
                let stream = stream.into_inner();
                stream.wait_next(slice)
            });
            match outcome {
                Ok(t) => return Ok(PyStampedTransform(t)),
                Err(ClientError::Timeout { root, .. }) => {
                    py.check_signals()?;
                    if deadline.is_some_and(|d| Instant::now() >= d) {
                        return Err(errors::client(py, &ClientError::Timeout { root, after: timeout }));
                    }
                }
                Err(e) => return Err(errors::client(py, &e)),
            }
        }
    }
}

#[pymethods]
impl PyPoseStream {
    /// The target frame.
    #[getter]
    fn target(&self) -> PyResult<&str> {
        Ok(self.0.get()?.target())
    }

    /// The source frame.
    #[getter]
    fn source(&self) -> PyResult<&str> {
        Ok(self.0.get()?.source())
    }

    /// Poses skipped because newer ones came before they were read.
    #[getter]
    fn skipped(&self) -> PyResult<u64> {
        Ok(self.0.get()?.skipped())
    }

    /// Poses read so far.
    #[getter]
    fn received(&self) -> PyResult<u64> {
        Ok(self.0.get()?.received())
    }

    /// The daemon's sequence number of the latest pose read.
    #[getter]
    fn sequence(&self) -> PyResult<u64> {
        Ok(self.0.get()?.sequence())
    }

    /// The newest pose, without a round trip: ``None`` until the daemon published one. When the
    /// newest news is that the pose cannot be computed, that ``LookupError``.
    fn latest(&mut self, py: Python<'_>) -> PyResult<Option<PyStampedTransform>> {
        self.0.get_mut()?.latest().map(|t| t.map(PyStampedTransform)).map_err(|e| errors::client(py, &e))
    }

    /// Waits at most ``timeout`` seconds for a pose newer than any read so far. Raises
    /// ``DaemonTimeoutError`` (a ``TimeoutError``) when none came.
    #[pyo3(signature = (timeout = 1.0))]
    fn wait_next(&mut self, py: Python<'_>, timeout: f64) -> PyResult<PyStampedTransform> {
        let timeout = args::timeout(timeout)?;
        self.wait(py, Some(Instant::now() + timeout), timeout)
    }

    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    /// The next pose, however long it takes (iteration never ends by itself; Ctrl-C or
    /// ``break`` ends it).
    fn __next__(&mut self, py: Python<'_>) -> PyResult<PyStampedTransform> {
        self.wait(py, None, Duration::MAX)
    }

    fn __repr__(&self) -> String {
        match self.0.get() {
            Ok(s) => format!("PoseStream(target={:?}, source={:?})", s.target(), s.source()),
            Err(_) => "PoseStream(of another thread)".to_owned(),
        }
    }
}
