//! `Publisher` for Python: pushes updates to the daemon without waiting for an answer. It
//! holds iceoryx2 ports, so it belongs to the thread that made it (other threads get a
//! `RuntimeError`); sends release the GIL, since one may wait for room in the daemon's queue.

use frametree::ipc;
use pyo3::prelude::*;

use crate::args;
use crate::errors;
use crate::geometry::{PySe2, PyStampedTransform};
use crate::same_thread::{Owned, SameThread};

/// Pushes transforms to the daemon of ``service`` (``None``: ``FRAMETREE_SERVICE`` or
/// ``"frametree"``); a send waits at most ``timeout`` seconds for room in the daemon's queue,
/// then raises ``BackpressureError`` (not delivered). Nothing is lost silently: a send that
/// returns was delivered to the daemon's queue; ``flush()`` returns once the daemon applied it.
///
/// Belongs to the thread that made it.
#[pyclass(name = "Publisher", module = "frametree")]
pub struct PyPublisher(Owned<ipc::Publisher>);

impl PyPublisher {
    fn run<R: Send>(
        &mut self,
        py: Python<'_>,
        f: impl FnOnce(&mut ipc::Publisher) -> Result<R, ipc::PublisherError> + Send,
    ) -> PyResult<R> {
        // SAFETY: used only inside `detach`'s closure, which runs on this thread.
        let publisher = unsafe { SameThread::new(self.0.get_mut()?) };
        py.detach(move || {
            let publisher = publisher.into_inner();
            f(publisher)
        })
        .map_err(|e| errors::publisher(py, &e))
    }
}

#[pymethods]
impl PyPublisher {
    #[new]
    #[pyo3(signature = (service = None, timeout = 0.5))]
    fn new(py: Python<'_>, service: Option<String>, timeout: f64) -> PyResult<Self> {
        let mut builder = ipc::PublisherBuilder::new().timeout(args::timeout(timeout)?);
        if let Some(root) = &service {
            builder = builder.service(root);
        }
        let publisher = builder.build().map_err(|e| errors::publisher(py, &e))?;
        Ok(PyPublisher(Owned::new(publisher, "Publisher")))
    }

    /// This publisher's id, as the daemon's statistics show it.
    #[getter]
    fn id(&self) -> PyResult<u64> {
        Ok(self.0.get()?.id())
    }

    /// Batches sent so far.
    #[getter]
    fn batches_sent(&self) -> PyResult<u64> {
        Ok(self.0.get()?.batches_sent())
    }

    /// Sends ``parent_from_child = transform`` at ``stamp_ns`` (a dynamic sample). Raises
    /// ``InsertError`` before sending when the daemon would refuse it.
    fn send(
        &mut self,
        py: Python<'_>,
        parent: &str,
        child: &str,
        stamp_ns: &Bound<'_, PyAny>,
        transform: PySe2,
    ) -> PyResult<()> {
        let t = PyStampedTransform::sample(parent, child, stamp_ns, transform)?;
        self.run(py, |p| p.send(&t))
    }

    /// Sends dynamic samples (``StampedTransform`` objects) as one batch: all or nothing.
    fn send_batch(&mut self, py: Python<'_>, batch: Vec<PyRef<'_, PyStampedTransform>>) -> PyResult<()> {
        let batch: Vec<_> = batch.iter().map(|t| t.0.clone()).collect();
        self.run(py, |p| p.send_batch(&batch))
    }

    /// Sends a static link. The daemon stores it without answering; use
    /// ``Client.insert_static`` to know when one is stored.
    fn send_static(&mut self, py: Python<'_>, parent: &str, child: &str, transform: PySe2) -> PyResult<()> {
        let t = PyStampedTransform::fixed(parent, child, transform);
        self.run(py, |p| p.send_static_batch(std::slice::from_ref(&t)))
    }

    /// Returns once the daemon has applied every batch sent so far.
    fn flush(&mut self, py: Python<'_>) -> PyResult<()> {
        self.run(py, |p| p.flush())
    }

    fn __repr__(&self) -> String {
        match self.0.get() {
            Ok(p) => format!("Publisher(id={})", p.id()),
            Err(_) => "Publisher(of another thread)".to_owned(),
        }
    }
}
