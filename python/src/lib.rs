//! The native module `frametree._native` of the Python package `frametree`: thin pyo3
//! wrappers of the Rust crate `frametree` (no frame-tree logic lives here).
//!
//! - `args`: how Python values become stamps, times and timeouts (a float stamp is refused).
//! - `errors`: Rust errors to the exception classes of `frametree/_errors.py`.
//! - `geometry`: `Se2` and `StampedTransform`.
//! - `buffer`: the in-process `Buffer`, with `lookup_many` over numpy stamps.
//! - `client`: `Client`, usable from any Python thread (one Rust client per thread);
//!   `waiter`: the thread that runs its waits, blocking or asyncio.
//! - `publisher`, `stream`: `Publisher` and `PoseStream`, bound to the creating thread.
//! - `bag`: `load_bag`, a ROS 2 bag (MCAP) into a `Buffer`.
//! - `timing`: Rust-side timing loops for the benchmark script.
//! - `velocity`: `lookup_velocity` of `Buffer` and `Client`; `filter`: `MessageFilter`.

mod args;
mod bag;
mod batch;
mod buffer;
mod client;
mod errors;
mod filter;
mod geometry;
mod publisher;
mod same_thread;
mod stream;
mod timing;
mod velocity;
mod waiter;

use pyo3::prelude::*;

#[pymodule]
#[pyo3(name = "_native")]
fn frametree_native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<geometry::PySe2>()?;
    m.add_class::<geometry::PyStampedTransform>()?;
    m.add_class::<buffer::PyBuffer>()?;
    m.add_class::<client::PyClient>()?;
    m.add_class::<publisher::PyPublisher>()?;
    m.add_class::<stream::PyPoseStream>()?;
    m.add_function(wrap_pyfunction!(bag::load_bag, m)?)?;
    m.add_class::<velocity::PyVelocity>()?;
    m.add_class::<filter::PyMessageFilter>()?;
    m.add_function(wrap_pyfunction!(args::secs, m)?)?;
    m.add_function(wrap_pyfunction!(args::now_ns, m)?)?;
    m.add_function(wrap_pyfunction!(waiter::resolve_future, m)?)?;
    m.add_function(wrap_pyfunction!(timing::rust_buffer_lookup_ns, m)?)?;
    m.add_function(wrap_pyfunction!(timing::rust_client_lookup_ns, m)?)?;
    Ok(())
}
