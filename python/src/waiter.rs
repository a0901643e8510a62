//! The waiter thread of a Python `Client`: runs `ipc::Client::wait_for` (a future) for blocking
//! and asyncio callers alike, many at once, on a current-thread tokio runtime that owns its own
//! Rust client.
//!
//! Why a thread: the Rust wait is a `!Send` future (the client's iceoryx2 ports are bound to a
//! thread), so it cannot run on the caller's thread without blocking it, nor on an executor
//! pool. One thread per client, started on the first wait, runs every wait of that client as
//! a local task; a blocking caller waits on a channel with the GIL released, an asyncio caller
//! gets an `asyncio.Future` that the thread completes through `loop.call_soon_threadsafe`, so
//! the event loop never blocks and the number of concurrent waits is not bounded by a pool.
//!
//! Timeouts hold: each wait is the Rust wait with its own deadline. The one case where that
//! wait can end late is a daemon that stops answering in the middle of a lookup (the lookup
//! then takes the client's call timeout); so the caller's side gives up by itself at the
//! timeout plus [`GIVE_UP_MARGIN`], for a blocking wait and an asyncio one alike, and the
//! waiter task is cancelled.

use std::sync::mpsc as std_mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use frametree::ipc::{self, ClientError};
use frametree::{At, StampedTransform};
use pyo3::prelude::*;
use tokio::sync::{Notify, mpsc};

use crate::client::Settings;
use crate::errors;
use crate::geometry::PyStampedTransform;

/// How often a blocking wait looks at Python's signals (Ctrl-C) while it waits.
const SIGNAL_CHECK_EVERY: Duration = Duration::from_millis(50);

/// How long past its timeout a caller waits for the waiter thread's answer before it gives up
/// on its own (the waiter is then stuck in a lookup of a daemon that stopped answering).
const GIVE_UP_MARGIN: Duration = Duration::from_millis(200);

type Outcome = Result<StampedTransform, ClientError>;

enum Reply {
    Blocking(std_mpsc::Sender<Outcome>),
    Async { event_loop: Py<PyAny>, future: Py<PyAny> },
}

struct Job {
    target: String,
    source: String,
    at: At,
    /// As the caller asked; the wait ends at `deadline`, counted from the call, not from when
    /// the waiter thread got to it.
    timeout: Duration,
    deadline: Instant,
    cancel: Arc<Notify>,
    reply: Reply,
}

impl Job {
    fn new(target: &str, source: &str, at: At, timeout: Duration, cancel: Arc<Notify>, reply: Reply) -> Job {
        let (target, source) = (target.to_owned(), source.to_owned());
        Job { target, source, at, timeout, deadline: Instant::now() + timeout, cancel, reply }
    }
}

/// The handle a `Client` keeps: the channel to its waiter thread, started on first use. The
/// thread ends once the client is gone and its last wait has ended.
pub struct Waiter {
    settings: Arc<Settings>,
    jobs: Mutex<Option<mpsc::UnboundedSender<Job>>>,
}

impl Waiter {
    pub fn new(settings: Arc<Settings>) -> Waiter {
        Waiter { settings, jobs: Mutex::new(None) }
    }

    fn submit(&self, job: Job) -> Result<(), String> {
        let mut jobs = self.jobs.lock().unwrap_or_else(|p| p.into_inner());
        let job = match jobs.as_ref() {
            Some(tx) => match tx.send(job) {
                Ok(()) => return Ok(()),
                // The thread died (it could not start its runtime): start another.
                Err(mpsc::error::SendError(job)) => job,
            },
            None => job,
        };
        let (tx, rx) = mpsc::unbounded_channel();
        let settings = Arc::clone(&self.settings);
        std::thread::Builder::new()
            .name("frametree-waiter".into())
            .spawn(move || run(&settings, rx))
            .map_err(|e| format!("cannot start the waiter thread: {e}"))?;
        tx.send(job).map_err(|_| "the waiter thread stopped at once".to_owned())?;
        *jobs = Some(tx);
        Ok(())
    }

    /// Waits on the caller's thread with the GIL released, looking at signals (Ctrl-C) before
    /// the first slice of 50 ms and after every slice. Python keeps a signal pending until it is
    /// checked, so one that arrives while the call runs (detached or not) is seen at the next
    /// check; nothing between two checks runs Python code that could take it (see
    /// [`drop_attached`]).
    pub fn wait_blocking(
        &self,
        py: Python<'_>,
        target: &str,
        source: &str,
        at: At,
        timeout: Duration,
    ) -> PyResult<PyStampedTransform> {
        let (tx, rx) = std_mpsc::channel();
        let cancel = Arc::new(Notify::new());
        let job = Job::new(target, source, at, timeout, Arc::clone(&cancel), Reply::Blocking(tx));
        self.submit(job).map_err(pyo3::exceptions::PyRuntimeError::new_err)?;
        let give_up = Instant::now() + timeout + GIVE_UP_MARGIN;
        let mut rx = rx;
        loop {
            if let Err(interrupted) = py.check_signals() {
                cancel.notify_one();
                return Err(interrupted);
            }
            let slice = give_up.saturating_duration_since(Instant::now()).min(SIGNAL_CHECK_EVERY);
            let (received, back) = py.detach(move || (rx.recv_timeout(slice), rx));
            rx = back;
            match received {
                Ok(outcome) => return outcome.map(PyStampedTransform).map_err(|e| errors::client(py, &e)),
                Err(std_mpsc::RecvTimeoutError::Timeout) if Instant::now() >= give_up => {
                    py.check_signals().inspect_err(|_| cancel.notify_one())?;
                    cancel.notify_one();
                    return Err(errors::client(py, &self.gave_up(target, source, timeout)));
                }
                Err(std_mpsc::RecvTimeoutError::Timeout) => {}
                Err(std_mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(pyo3::exceptions::PyRuntimeError::new_err("the waiter thread stopped"));
                }
            }
        }
    }

    /// An `asyncio.Future` of the running loop that the waiter thread completes.
    pub fn wait_async<'py>(
        &self,
        py: Python<'py>,
        target: &str,
        source: &str,
        at: At,
        timeout: Duration,
    ) -> PyResult<Bound<'py, PyAny>> {
        let event_loop = py.import("asyncio")?.call_method0("get_running_loop")?;
        let future = event_loop.call_method0("create_future")?;
        let cancel = Arc::new(Notify::new());
        // Done for any reason (answered, cancelled): end the wait if it still runs.
        let on_done = Arc::clone(&cancel);
        let callback = pyo3::types::PyCFunction::new_closure(py, None, None, move |_args, _kwargs| {
            on_done.notify_one();
        })?;
        future.call_method1("add_done_callback", (callback,))?;
        // The loop's own timer ends the wait in time even if the waiter thread is stuck.
        let gave_up = errors::client(py, &self.gave_up(target, source, timeout)).into_value(py);
        let resolve = py.import("frametree._native")?.getattr("_resolve_future")?;
        event_loop.call_method1(
            "call_later",
            ((timeout + GIVE_UP_MARGIN).as_secs_f64(), resolve, &future, false, gave_up),
        )?;
        let reply = Reply::Async { event_loop: event_loop.unbind(), future: future.clone().unbind() };
        self.submit(Job::new(target, source, at, timeout, cancel, reply))
            .map_err(pyo3::exceptions::PyRuntimeError::new_err)?;
        Ok(future)
    }
}

impl Waiter {
    /// What a caller reports when the waiter thread did not answer in time.
    fn gave_up(&self, target: &str, source: &str, timeout: Duration) -> ClientError {
        ClientError::NotAvailable {
            target_frame: target.to_owned(),
            source_frame: source.to_owned(),
            after: timeout,
            last: Box::new(ClientError::Timeout { root: self.settings.root.clone(), after: timeout }),
        }
    }
}

/// The waiter thread: every job is a local task; ends when the client's handle is dropped and
/// the last wait has ended.
fn run(settings: &Settings, mut jobs: mpsc::UnboundedReceiver<Job>) {
    let Ok(runtime) = tokio::runtime::Builder::new_current_thread().enable_time().build() else { return };
    let local = tokio::task::LocalSet::new();
    let client = ipc::ClientBuilder::new().service(&settings.root).timeout(settings.timeout).build();
    local.block_on(&runtime, async move {
        let client = std::rc::Rc::new(client);
        let mut running = tokio::task::JoinSet::new();
        while let Some(job) = jobs.recv().await {
            let client = std::rc::Rc::clone(&client);
            running.spawn_local(async move {
                let outcome = match client.as_ref() {
                    Ok(c) => {
                        let left = job.deadline.saturating_duration_since(Instant::now());
                        tokio::select! {
                            outcome = c.wait_for(&job.target, &job.source, job.at, left) => Some(outcome),
                            () = job.cancel.notified() => None,
                        }
                    }
                    Err(e) => Some(Err(e.clone())),
                };
                match outcome {
                    Some(mut outcome) => {
                        if let Err(ClientError::NotAvailable { after, .. }) = &mut outcome {
                            *after = job.timeout;
                        }
                        deliver(job.reply, outcome);
                    }
                    None => drop_attached(job.reply),
                }
            });
            while running.try_join_next().is_some() {}
        }
        while running.join_next().await.is_some() {}
    });
}

fn deliver(reply: Reply, outcome: Outcome) {
    match reply {
        // The caller may have gone (Ctrl-C): nothing to tell then.
        Reply::Blocking(tx) => drop(tx.send(outcome)),
        Reply::Async { event_loop, future } => {
            // `None` when the interpreter is shutting down: nobody awaits any more.
            // `move`: the loop and the future are released attached, in this thread (see
            // `drop_attached`).
            let _ = Python::try_attach(move |py| {
                let value = match outcome {
                    Ok(t) => Bound::new(py, PyStampedTransform(t)).map(Bound::into_any),
                    Err(e) => Ok(errors::client(py, &e).into_value(py).into_bound(py).into_any()),
                };
                let ok = matches!(&value, Ok(v) if v.is_instance_of::<PyStampedTransform>());
                let resolve = py.import("frametree._native").and_then(|m| m.getattr("_resolve_future"));
                if let (Ok(value), Ok(resolve)) = (value, resolve) {
                    // Fails only when the loop is closed: nobody awaits any more.
                    let _ = event_loop.call_method1(py, "call_soon_threadsafe", (resolve, future, ok, value));
                }
            });
        }
    }
}

/// Drops a reply nobody waits for any more with this thread attached, so that its Python
/// objects (an asyncio loop and future) are released here and now. Dropped detached, pyo3 would
/// defer their release to the next thread that attaches, which may be a blocking wait between
/// two signal checks: a finalizer run there could take a pending Ctrl-C and lose it.
fn drop_attached(reply: Reply) {
    match reply {
        Reply::Blocking(_) => {}
        // `None` when the interpreter is shutting down: nothing runs finalizers any more.
        Reply::Async { .. } => drop(Python::try_attach(move |_py| drop(reply))),
    }
}

/// Completes an asyncio future on its loop's thread, unless it is already done (cancelled).
#[pyfunction]
#[pyo3(name = "_resolve_future")]
pub fn resolve_future(future: &Bound<'_, PyAny>, ok: bool, value: &Bound<'_, PyAny>) -> PyResult<()> {
    if future.call_method0("done")?.extract::<bool>()? {
        return Ok(());
    }
    if ok {
        future.call_method1("set_result", (value,))?;
    } else {
        future.call_method1("set_exception", (value,))?;
    }
    Ok(())
}
