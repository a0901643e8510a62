//! Rust errors to Python exceptions: the classes live in `frametree/_errors.py` (typed and
//! documented there); this builds them with the Rust error's `Display` as the message and its
//! data as attributes. One function per Rust error type.

use std::time::Duration;

use frametree::ipc::{ClientError, PublisherError};
use frametree::{Extrapolation, InsertError, LookupError};
use pyo3::BoundObject;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyModule};

/// `frametree._errors`, imported once.
fn module(py: Python<'_>) -> PyResult<&Bound<'_, PyModule>> {
    static MODULE: PyOnceLock<Py<PyModule>> = PyOnceLock::new();
    MODULE.get_or_try_init(py, || py.import("frametree._errors").map(Bound::unbind)).map(|m| m.bind(py))
}

/// An instance of `frametree._errors.<class>(message, **data)` as a `PyErr`.
fn build(py: Python<'_>, class: &str, message: String, data: &[(&str, Bound<'_, PyAny>)]) -> PyErr {
    let made = (|| -> PyResult<PyErr> {
        let kwargs = PyDict::new(py);
        for (name, value) in data {
            kwargs.set_item(*name, value)?;
        }
        let exc = module(py)?.getattr(class)?.call((message,), Some(&kwargs))?;
        Ok(PyErr::from_value(exc))
    })();
    made.unwrap_or_else(|e| e)
}

fn obj<'py, T: IntoPyObject<'py>>(py: Python<'py>, v: T) -> Bound<'py, PyAny> {
    match v.into_pyobject(py) {
        Ok(o) => o.into_bound().into_any(),
        Err(_) => py.None().into_bound(py),
    }
}

/// The exception of a lookup error.
pub fn lookup(py: Python<'_>, e: &LookupError) -> PyErr {
    let message = e.to_string();
    match e {
        LookupError::InvalidFrame { frame, reason } => build(
            py,
            "InvalidFrameError",
            message,
            &[("frame", obj(py, frame)), ("reason", obj(py, reason.to_string()))],
        ),
        LookupError::UnknownFrame { frame } => {
            build(py, "UnknownFrameError", message, &[("frame", obj(py, frame))])
        }
        LookupError::NotConnected { target, source, target_root, source_root } => build(
            py,
            "NotConnectedError",
            message,
            &[
                ("target", obj(py, target)),
                ("source", obj(py, source)),
                ("target_root", obj(py, target_root)),
                ("source_root", obj(py, source_root)),
            ],
        ),
        LookupError::Extrapolation { child, parent, kind, requested, oldest, newest } => {
            let kind = match kind {
                Extrapolation::Past => "past",
                Extrapolation::Future => "future",
                Extrapolation::SingleSample => "single_sample",
            };
            build(
                py,
                "ExtrapolationError",
                message,
                &[
                    ("child", obj(py, child)),
                    ("parent", obj(py, parent)),
                    ("kind", obj(py, kind)),
                    ("requested_ns", obj(py, requested.as_nanos())),
                    ("oldest_ns", obj(py, oldest.as_nanos())),
                    ("newest_ns", obj(py, newest.as_nanos())),
                ],
            )
        }
        LookupError::Loop { frame, at } => {
            build(py, "LoopError", message, &[("frame", obj(py, frame)), ("at_ns", obj(py, at.as_nanos()))])
        }
    }
}

/// The exception of a refused insert; `index` is the position in a publisher's batch.
pub fn insert(py: Python<'_>, e: &InsertError, index: Option<usize>) -> PyErr {
    let message = match index {
        Some(i) => format!("transform {i} of the batch: {e}"),
        None => e.to_string(),
    };
    let mut data = vec![("index", obj(py, index))];
    let kind = match e {
        InsertError::InvalidFrame { frame, reason } => {
            data.extend([("frame", obj(py, frame)), ("reason", obj(py, reason.to_string()))]);
            "invalid_frame"
        }
        InsertError::SelfTransform { frame } => {
            data.push(("frame", obj(py, frame)));
            "self_transform"
        }
        InsertError::NonFinite { parent, child } => {
            data.extend([("parent", obj(py, parent)), ("child", obj(py, child))]);
            "non_finite"
        }
        InsertError::TooOld { parent, child, stamp, oldest_allowed } => {
            data.extend([
                ("parent", obj(py, parent)),
                ("child", obj(py, child)),
                ("stamp_ns", obj(py, stamp.as_nanos())),
                ("oldest_allowed_ns", obj(py, oldest_allowed.as_nanos())),
            ]);
            "too_old"
        }
        InsertError::Loop { parent, child } => {
            data.extend([("parent", obj(py, parent)), ("child", obj(py, child))]);
            "loop"
        }
        InsertError::TooManyFrames { frame, limit } => {
            data.extend([("frame", obj(py, frame)), ("limit", obj(py, *limit))]);
            "too_many_frames"
        }
    };
    data.push(("kind", obj(py, kind)));
    build(py, "InsertError", message, &data)
}

fn secs(d: &Duration) -> f64 {
    d.as_secs_f64()
}

/// The exception of a client call.
pub fn client(py: Python<'_>, e: &ClientError) -> PyErr {
    let message = e.to_string();
    match e {
        ClientError::Lookup(e) => lookup(py, e),
        ClientError::Insert(e) => insert(py, e, None),
        ClientError::DaemonUnavailable { root } => {
            build(py, "DaemonUnavailableError", message, &[("root", obj(py, root))])
        }
        ClientError::Timeout { root, after } => build(
            py,
            "DaemonTimeoutError",
            message,
            &[("root", obj(py, root)), ("after", obj(py, secs(after)))],
        ),
        ClientError::Protocol { root, detail } => {
            build(py, "ProtocolError", message, &[("root", obj(py, root)), ("detail", obj(py, detail))])
        }
        ClientError::Refused(refusal) => {
            build(py, "RefusedError", message, &[("reason", obj(py, refusal.to_string()))])
        }
        ClientError::NotPersisted { root, child } => {
            build(py, "NotPersistedError", message, &[("root", obj(py, root)), ("child", obj(py, child))])
        }
        ClientError::Forbidden { root, detail } => {
            build(py, "ForbiddenError", message, &[("root", obj(py, root)), ("detail", obj(py, detail))])
        }
        ClientError::Exhausted { root, what } => {
            build(py, "ExhaustedError", message, &[("root", obj(py, root)), ("what", obj(py, *what))])
        }
        ClientError::NotAvailable { target_frame, source_frame, after, last } => {
            let last = client(py, last).into_value(py).into_bound(py).into_any();
            build(
                py,
                "NotAvailableError",
                message,
                &[
                    ("target", obj(py, target_frame)),
                    ("source", obj(py, source_frame)),
                    ("after", obj(py, secs(after))),
                    ("last", last),
                ],
            )
        }
    }
}

/// The exception of a publisher call.
pub fn publisher(py: Python<'_>, e: &PublisherError) -> PyErr {
    let message = e.to_string();
    match e {
        PublisherError::Invalid { index, error } => insert(py, error, Some(*index)),
        PublisherError::DaemonUnavailable { root, lost } => {
            build(py, "DaemonUnavailableError", message, &[("root", obj(py, root)), ("lost", obj(py, *lost))])
        }
        PublisherError::Unconfirmed { root, pending } => build(
            py,
            "DaemonTimeoutError",
            message,
            &[("root", obj(py, root)), ("pending", obj(py, *pending))],
        ),
        PublisherError::Backpressure { root, after } => build(
            py,
            "BackpressureError",
            message,
            &[("root", obj(py, root)), ("after", obj(py, secs(after)))],
        ),
        PublisherError::Forbidden { root, detail } => {
            build(py, "ForbiddenError", message, &[("root", obj(py, root)), ("detail", obj(py, detail))])
        }
        PublisherError::Transport { root, detail } => {
            build(py, "ProtocolError", message, &[("root", obj(py, root)), ("detail", obj(py, detail))])
        }
    }
}
