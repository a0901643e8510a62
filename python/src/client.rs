//! `Client` for Python: the daemon's frame tree, usable from any Python thread.
//!
//! A Rust `ipc::Client` holds iceoryx2 ports bound to one thread, so the Python object holds
//! only its settings and each thread that calls it gets its own Rust client (made on first use,
//! kept in a thread-local table). Calls then run directly on the caller's thread, with the GIL
//! released while they wait for the daemon: no hop through another thread on the read path.
//! Waits (`wait_for`, `wait_for_async`) run on one waiter thread per client ([`crate::waiter`]).

use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Weak};
use std::time::Duration;

use frametree::ipc::{self, ClientError};
use frametree::{At, StampedTransform, TransformSource};
use numpy::PyArray2;
use pyo3::prelude::*;

use crate::args;
use crate::batch;
use crate::errors;
use crate::geometry::{PySe2, PyStampedTransform};
use crate::stream::PyPoseStream;
use crate::waiter::Waiter;

/// What every thread's Rust client of one Python `Client` is made from.
pub struct Settings {
    /// Tells the thread-local tables apart.
    pub id: u64,
    pub root: String,
    pub timeout: Duration,
}

struct Entry {
    id: u64,
    settings: Weak<Settings>,
    client: ipc::Client,
}

thread_local! {
    /// This thread's Rust clients, one per live Python `Client` it has called.
    static CLIENTS: RefCell<Vec<Entry>> = const { RefCell::new(Vec::new()) };
}

/// Runs `f` with this thread's Rust client of `settings`, making it on first use. Entries of
/// Python clients that are gone are dropped then (a thread that exits drops all of its own).
pub fn with_client<R>(
    settings: &Arc<Settings>,
    f: impl FnOnce(&ipc::Client) -> Result<R, ClientError>,
) -> Result<R, ClientError> {
    CLIENTS.with(|clients| {
        let mut clients = clients.borrow_mut();
        let index = match clients.iter().position(|e| e.id == settings.id) {
            Some(i) => i,
            None => {
                clients.retain(|e| e.settings.strong_count() > 0);
                let client =
                    ipc::ClientBuilder::new().service(&settings.root).timeout(settings.timeout).build()?;
                clients.push(Entry { id: settings.id, settings: Arc::downgrade(settings), client });
                clients.len() - 1
            }
        };
        f(&clients[index].client)
    })
}

/// A connection to the frametree daemon of one service root (``service=None``: the
/// ``FRAMETREE_SERVICE`` environment variable, or ``"frametree"``).
///
/// The same lookups as ``Buffer``, with the same exceptions, plus ``DaemonError`` subclasses
/// for the transport; ``timeout`` (seconds) bounds each call. It connects on the first call and
/// reconnects by itself after a daemon restart. Usable from any thread; every call that may
/// wait for the daemon releases the GIL.
#[pyclass(frozen, name = "Client", module = "frametree")]
pub struct PyClient {
    settings: Arc<Settings>,
    waiter: Waiter,
}

impl Drop for PyClient {
    fn drop(&mut self) {
        // This thread's entry goes now; other threads drop theirs on their next call.
        let _ = CLIENTS.try_with(|c| {
            if let Ok(mut c) = c.try_borrow_mut() {
                c.retain(|e| e.id != self.settings.id);
            }
        });
    }
}

impl PyClient {
    /// Runs `f` with this thread's Rust client, for the timing loops.
    pub fn timed<R: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&ipc::Client) -> Result<R, ClientError> + Send,
    ) -> PyResult<R> {
        self.call(py, f)
    }

    /// The settings every thread's Rust client is made from (for a `MessageFilter`).
    pub(crate) fn settings(&self) -> &Arc<Settings> {
        &self.settings
    }

    fn call<R: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&ipc::Client) -> Result<R, ClientError> + Send,
    ) -> PyResult<R> {
        let settings = &self.settings;
        py.detach(|| with_client(settings, f)).map_err(|e| errors::client(py, &e))
    }
}

#[pymethods]
impl PyClient {
    #[new]
    #[pyo3(signature = (service = None, timeout = 1.0))]
    fn new(service: Option<String>, timeout: f64) -> PyResult<Self> {
        static NEXT_ID: AtomicU64 = AtomicU64::new(1);
        let root = service.unwrap_or_else(ipc::names::root_from_env);
        // Refuse a bad root now rather than on the first call.
        ipc::names::Names::new(&root).map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
        let settings = Arc::new(Settings {
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            root,
            timeout: args::timeout(timeout)?,
        });
        Ok(PyClient { waiter: Waiter::new(Arc::clone(&settings)), settings })
    }

    /// The service root.
    #[getter]
    fn service(&self) -> &str {
        &self.settings.root
    }

    /// The timeout of one call, seconds.
    #[getter]
    fn timeout(&self) -> f64 {
        self.settings.timeout.as_secs_f64()
    }

    /// Checks that a daemon serves the root and speaks this protocol version.
    fn hello(&self, py: Python<'_>) -> PyResult<()> {
        self.call(py, |c| c.hello())
    }

    /// The pose of ``source`` in ``target`` at ``at`` (int ns, or ``None`` for the latest),
    /// as ``Buffer.lookup`` answers it, from the daemon's tree.
    #[pyo3(signature = (target, source, at = None))]
    fn lookup(
        &self,
        py: Python<'_>,
        target: &str,
        source: &str,
        at: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyStampedTransform> {
        let at = args::at(at)?;
        self.call(py, |c| c.lookup(target, source, at)).map(PyStampedTransform)
    }

    /// As ``Buffer.lookup_between``.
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
        self.call(py, |c| c.lookup_between(target, target_at, source, source_at, fixed))
            .map(PyStampedTransform)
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
        with_client(&self.settings, |c| Ok(crate::velocity::lookup(py, c, &a, errors::client)))
            .unwrap_or_else(|e| Err(errors::client(py, &e)))
    }

    /// Whether ``lookup`` would succeed now: never raises for a failed lookup, only a
    /// ``DaemonError`` when the daemon cannot be asked.
    #[pyo3(signature = (target, source, at = None))]
    fn can_lookup(
        &self,
        py: Python<'_>,
        target: &str,
        source: &str,
        at: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<bool> {
        let at = args::at(at)?;
        self.call(py, |c| c.can_lookup(target, source, at))
    }

    /// As ``Buffer.chain``.
    #[pyo3(signature = (target, source, at = None))]
    fn chain(
        &self,
        py: Python<'_>,
        target: &str,
        source: &str,
        at: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Vec<String>> {
        let at = args::at(at)?;
        self.call(py, |c| c.chain(target, source, at))
    }

    /// As ``Buffer.latest_common_time``: the stamp a lookup at ``None`` resolves to.
    fn latest_common_time(&self, py: Python<'_>, target: &str, source: &str) -> PyResult<i64> {
        self.call(py, |c| c.latest_common_time(target, source)).map(|t| t.as_nanos())
    }

    /// As tf2's ``clear()``, in the daemon: drops every link, or with ``dynamic_only`` only the
    /// dynamic samples (statics stay). The number of links changed.
    #[pyo3(signature = (dynamic_only = false))]
    fn clear(&self, py: Python<'_>, dynamic_only: bool) -> PyResult<u64> {
        self.call(py, |c| c.clear(dynamic_only))
    }

    /// The frames in the daemon's tree, sorted.
    fn frames(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        self.call(py, |c| c.frames())
    }

    /// Stores a dynamic sample in the daemon and returns once it is stored (raises
    /// ``InsertError`` if refused). For a stream of updates use a ``Publisher``.
    fn insert(
        &self,
        py: Python<'_>,
        parent: &str,
        child: &str,
        stamp_ns: &Bound<'_, PyAny>,
        transform: PySe2,
    ) -> PyResult<()> {
        let t = PyStampedTransform::sample(parent, child, stamp_ns, transform)?;
        self.call(py, |c| c.insert(&t))
    }

    /// Stores a static link in the daemon (which saves it to its state file, if it has one)
    /// and returns once it is stored.
    fn insert_static(&self, py: Python<'_>, parent: &str, child: &str, transform: PySe2) -> PyResult<()> {
        let t = PyStampedTransform::fixed(parent, child, transform);
        self.call(py, |c| c.insert_static(&t))
    }

    /// As ``Buffer.lookup_many``, one daemon lookup per stamp.
    #[pyo3(signature = (target, source, stamps, on_error = "raise"))]
    fn lookup_many<'py>(
        &self,
        py: Python<'py>,
        target: &str,
        source: &str,
        stamps: &Bound<'py, PyAny>,
        on_error: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let settings = &self.settings;
        let lookup = |at: At| -> Result<StampedTransform, ClientError> {
            with_client(settings, |c| c.lookup(target, source, at))
        };
        batch::run(py, stamps, on_error, lookup, errors::client)
    }

    /// Blocks until ``target`` <- ``source`` can be looked up at ``at``, for at most
    /// ``timeout`` seconds, and returns it (tf2's ``waitForTransform``). The GIL is released
    /// while it waits and Ctrl-C interrupts it. Raises ``NotAvailableError`` (a
    /// ``TimeoutError``, with the last reason as ``.last``) when the time is up.
    #[pyo3(signature = (target, source, at = None, timeout = 1.0))]
    fn wait_for(
        &self,
        py: Python<'_>,
        target: &str,
        source: &str,
        at: Option<&Bound<'_, PyAny>>,
        timeout: f64,
    ) -> PyResult<PyStampedTransform> {
        let (at, timeout) = (args::at(at)?, args::timeout(timeout)?);
        self.waiter.wait_blocking(py, target, source, at, timeout)
    }

    /// ``wait_for`` as an asyncio awaitable: ``await client.wait_for_async(...)``. The wait
    /// runs on the client's waiter thread, so the event loop never blocks; cancelling the
    /// awaitable (e.g. by ``asyncio.wait_for``) ends the wait.
    #[pyo3(signature = (target, source, at = None, timeout = 1.0))]
    fn wait_for_async<'py>(
        &self,
        py: Python<'py>,
        target: &str,
        source: &str,
        at: Option<&Bound<'py, PyAny>>,
        timeout: f64,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (at, timeout) = (args::at(at)?, args::timeout(timeout)?);
        self.waiter.wait_async(py, target, source, at, timeout)
    }

    /// Opens the pose stream of ``source`` in ``target``: the daemon pushes the pose whenever a
    /// link on the path changes. The stream belongs to the calling thread.
    fn stream(&self, py: Python<'_>, target: &str, source: &str) -> PyResult<PyPoseStream> {
        // The stream keeps this thread's Rust client (not `Send`), so this call keeps the GIL.
        with_client(&self.settings, |c| c.stream(target, source))
            .map(PyPoseStream::new)
            .map_err(|e| errors::client(py, &e))
    }

    fn __repr__(&self) -> String {
        format!("Client(service={:?}, timeout={})", self.settings.root, self.settings.timeout.as_secs_f64())
    }
}
