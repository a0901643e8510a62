//! `MessageFilter` for Python: the Rust crate's `MessageFilter` over a Python `Buffer` or
//! `Client` ([`Source`]), holding Python objects as messages.
//!
//! The filter sits behind a mutex and is only locked for a poll or an add, never while a wait
//! blocks: `wait` and the asyncio iteration (in `frametree/__init__.py`, on top of
//! `_wait_change`) wait on the source's change signal with the GIL released and the filter
//! unlocked, so other threads may add messages meanwhile. A `Client` source wakes on the
//! daemon's change announcements; a `Buffer` has none, so waits on it look again every
//! 0.5–10 ms.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use frametree::ipc::ClientError;
use frametree::{At, ChangeSignal, LookupError, MessageFilter, Ready, StampedTransform, TransformSource};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::args;
use crate::buffer::PyBuffer;
use crate::client::{PyClient, Settings, with_client};
use crate::geometry::PyStampedTransform;

/// The longest a single `_wait_change` blocks, so that a cancelled asyncio task's executor
/// thread comes back soon.
const WAIT_SLICE: Duration = Duration::from_millis(250);

/// What a Python filter looks up in: a `Buffer` (the Rust buffer itself) or a `Client` (this
/// thread's Rust client of its settings).
pub enum Source {
    Buffer(Py<PyBuffer>),
    Client(Arc<Settings>),
}

impl Source {
    fn on<R>(
        &self,
        buffer: impl FnOnce(&frametree::Buffer) -> Result<R, LookupError>,
        client: impl FnOnce(&frametree::ipc::Client) -> Result<R, ClientError>,
    ) -> Result<R, ClientError> {
        match self {
            Source::Buffer(b) => buffer(&b.get().0).map_err(ClientError::Lookup),
            Source::Client(settings) => with_client(settings, client),
        }
    }
}

impl TransformSource for Source {
    type Error = ClientError;

    fn lookup(&self, target: &str, source: &str, at: At) -> Result<StampedTransform, ClientError> {
        self.on(|b| b.lookup(target, source, at), |c| c.lookup(target, source, at))
    }

    fn lookup_between(
        &self,
        target: &str,
        target_at: At,
        source: &str,
        source_at: At,
        fixed: &str,
    ) -> Result<StampedTransform, ClientError> {
        self.on(
            |b| b.lookup_between(target, target_at, source, source_at, fixed),
            |c| c.lookup_between(target, target_at, source, source_at, fixed),
        )
    }

    fn can_lookup(&self, target: &str, source: &str, at: At) -> Result<bool, ClientError> {
        self.on(|b| b.can_lookup(target, source, at), |c| c.can_lookup(target, source, at))
    }

    fn latest_common_time(&self, target: &str, source: &str) -> Result<frametree::Stamp, ClientError> {
        self.on(|b| b.latest_common_time(target, source), |c| c.latest_common_time(target, source))
    }

    fn chain(&self, target: &str, source: &str, at: At) -> Result<Vec<String>, ClientError> {
        self.on(|b| b.chain(target, source, at), |c| c.chain(target, source, at))
    }

    fn frames(&self) -> Result<Vec<String>, ClientError> {
        self.on(|b| b.frames(), |c| c.frames())
    }

    fn lookup_error(error: &ClientError) -> Option<&LookupError> {
        <frametree::ipc::Client as TransformSource>::lookup_error(error)
    }

    fn changes(&self) -> Option<ChangeSignal> {
        match self {
            Source::Buffer(_) => None,
            Source::Client(settings) => with_client(settings, |c| Ok(c.changes())).ok().flatten(),
        }
    }
}

type Filter = MessageFilter<Py<PyAny>, Source>;

/// Holds messages until their transform can be looked up (``tf2_ros.MessageFilter``).
///
/// ``add(frame_id, stamp_ns, message)``; ``poll()`` returns ``(message, StampedTransform)``
/// pairs of the messages ready now (``target <- frame_id`` at their stamp), in the order
/// added; ``failures()`` the ``(message, reason)`` pairs given up since the last call, with
/// ``reason`` one of ``"queue_full"``, ``"out_the_back"``, ``"no_transform"``,
/// ``"empty_frame_id"``, ``"invalid_frame_id"``. ``async for message, transform in filter``
/// for asyncio.
#[pyclass(subclass, frozen, name = "MessageFilter", module = "frametree")]
pub struct PyMessageFilter {
    filter: Mutex<Filter>,
    /// Ready messages taken from the filter but not yet handed out (by `_take_one`).
    pending: Mutex<VecDeque<Ready<Py<PyAny>>>>,
    signal: Option<ChangeSignal>,
}

impl PyMessageFilter {
    fn filter(&self) -> MutexGuard<'_, Filter> {
        self.filter.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn pending(&self) -> MutexGuard<'_, VecDeque<Ready<Py<PyAny>>>> {
        self.pending.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Everything ready now: what `_take_one` had taken first, then the filter's.
    fn take_ready(&self, py: Python<'_>) -> Vec<Ready<Py<PyAny>>> {
        let mut ready: Vec<_> = self.pending().drain(..).collect();
        ready.extend(py.detach(|| self.filter().poll()));
        ready
    }
}

fn pair(py: Python<'_>, ready: Ready<Py<PyAny>>) -> PyResult<Py<PyAny>> {
    let transform = PyStampedTransform(ready.transforms.into_iter().next().expect("one target"));
    Ok((ready.message, transform).into_pyobject(py)?.into_any().unbind())
}

#[pymethods]
impl PyMessageFilter {
    /// ``source``: a ``Buffer`` or a ``Client``; ``queue_size``: the most messages that may wait
    /// (0: no limit); ``timeout_s``: give a waiting message up as ``no_transform`` after this
    /// long (``None``: never); ``tolerance_ns``: wait until the data reaches the stamp plus this.
    #[new]
    #[pyo3(signature = (source, target, queue_size = 0, timeout_s = None, tolerance_ns = 0))]
    fn new(
        source: &Bound<'_, PyAny>,
        target: &str,
        queue_size: usize,
        timeout_s: Option<f64>,
        tolerance_ns: u64,
    ) -> PyResult<Self> {
        let source = if let Ok(b) = source.cast::<PyBuffer>() {
            Source::Buffer(b.clone().unbind())
        } else if let Ok(c) = source.cast::<PyClient>() {
            Source::Client(Arc::clone(c.get().settings()))
        } else {
            return Err(PyTypeError::new_err("the source must be a frametree.Buffer or a frametree.Client"));
        };
        frametree::frame::validate(target).map_err(|reason| {
            PyValueError::new_err(format!("target {target:?} is not a valid frame id: {reason}"))
        })?;
        let mut builder = MessageFilter::builder(source, target)
            .queue_size(queue_size)
            .tolerance(Duration::from_nanos(tolerance_ns));
        if let Some(t) = timeout_s {
            builder = builder.timeout(args::timeout(t)?);
        }
        let filter: Filter = builder.build();
        let signal = filter.change_signal().cloned();
        Ok(PyMessageFilter { filter: Mutex::new(filter), pending: Mutex::new(VecDeque::new()), signal })
    }

    /// Adds ``message`` of ``frame_id`` at ``stamp_ns``.
    fn add(
        &self,
        py: Python<'_>,
        frame_id: &str,
        stamp_ns: &Bound<'_, PyAny>,
        message: Py<PyAny>,
    ) -> PyResult<()> {
        let stamp = args::stamp(stamp_ns, "stamp_ns")?;
        py.detach(|| self.filter().add(frame_id, stamp, message));
        Ok(())
    }

    /// The ``(message, StampedTransform)`` pairs ready now, in the order added.
    fn poll(&self, py: Python<'_>) -> PyResult<Vec<Py<PyAny>>> {
        self.take_ready(py).into_iter().map(|r| pair(py, r)).collect()
    }

    /// Like ``poll``, but when nothing is ready waits (GIL released) until something is or a
    /// message is given up, for at most ``timeout`` seconds.
    #[pyo3(signature = (timeout = 1.0))]
    fn wait(&self, py: Python<'_>, timeout: f64) -> PyResult<Vec<Py<PyAny>>> {
        let deadline = Instant::now() + args::timeout(timeout)?;
        let failed = self.filter().counters().failed();
        let mut pause = Duration::from_micros(500);
        loop {
            let seen = self.signal.as_ref().map(ChangeSignal::generation);
            let ready = self.take_ready(py);
            let now = Instant::now();
            if !ready.is_empty() || self.filter().counters().failed() != failed || now >= deadline {
                return ready.into_iter().map(|r| pair(py, r)).collect();
            }
            let until = self.filter().next_deadline().map_or(deadline, |d| d.min(deadline));
            let left = until.saturating_duration_since(now).min(Duration::from_millis(50));
            match (&self.signal, seen) {
                (Some(signal), Some(seen)) => {
                    py.detach(|| signal.wait(seen, left));
                }
                _ => {
                    py.detach(|| std::thread::sleep(pause.min(left)));
                    pause = (pause * 2).min(Duration::from_millis(10));
                }
            }
            py.check_signals()?;
        }
    }

    /// The ``(message, reason)`` pairs given up since the last call.
    fn failures(&self, py: Python<'_>) -> Vec<(Py<PyAny>, &'static str)> {
        let failures = py.detach(|| self.filter().failures());
        failures.into_iter().map(|f| (f.message, f.reason.as_str())).collect()
    }

    /// What it did so far: ``added``, ``passed`` and one count per failure reason.
    fn counters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.filter().counters();
        let d = PyDict::new(py);
        for (k, v) in [
            ("added", c.added),
            ("passed", c.passed),
            ("queue_full", c.queue_full),
            ("out_the_back", c.out_the_back),
            ("no_transform", c.no_transform),
            ("empty_frame_id", c.empty_frame_id),
            ("invalid_frame_id", c.invalid_frame_id),
            ("failures_not_kept", c.failures_not_kept),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// How many messages wait.
    #[getter]
    fn waiting(&self) -> usize {
        self.filter().waiting()
    }

    /// One ready ``(message, StampedTransform)``, or ``None``: for the asyncio iteration.
    fn _take_one(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        let mut pending = self.pending();
        if pending.is_empty() {
            pending.extend(py.detach(|| self.filter().poll()));
        }
        pending.pop_front().map(|r| pair(py, r)).transpose()
    }

    /// The change signal's generation now (``None``: the source has none, look again on a timer).
    fn _generation(&self) -> Option<u64> {
        self.signal.as_ref().map(ChangeSignal::generation)
    }

    /// Seconds until a waiting message's time is up (at most 0.25).
    fn _next_wait_s(&self) -> f64 {
        let next = self.filter().next_deadline();
        next.map_or(WAIT_SLICE, |d| d.saturating_duration_since(Instant::now()).min(WAIT_SLICE)).as_secs_f64()
    }

    /// Blocks (GIL released) until the signal passes ``seen`` or ``timeout`` seconds pass.
    fn _wait_change(&self, py: Python<'_>, seen: u64, timeout: f64) -> PyResult<u64> {
        let timeout = args::timeout(timeout)?.min(WAIT_SLICE);
        match &self.signal {
            Some(signal) => Ok(py.detach(|| signal.wait(seen, timeout))),
            None => Ok(seen),
        }
    }

    fn __repr__(&self) -> String {
        let f = self.filter();
        format!("MessageFilter(target={:?}, waiting={})", &*f.targets()[0], f.waiting())
    }
}
