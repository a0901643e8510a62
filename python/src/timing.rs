//! Timing loops in Rust for the benchmark script (`python/bench/bench_lookup.py`), so that
//! Python's lookup is compared with the Rust lookup of the same tree, in the same process and
//! the same run. Not part of the public API (the names start with an underscore).

use std::hint::black_box;
use std::time::Instant;

use frametree::{At, Stamp, TransformSource};
use pyo3::prelude::*;

use crate::args;
use crate::buffer::PyBuffer;
use crate::client::PyClient;

/// Mean nanoseconds of one Rust `Buffer::lookup(target, source, at)` over `n` calls, `at`
/// cycling through `stamps` (as the Python loop it is compared with does).
#[pyfunction]
#[pyo3(name = "_rust_buffer_lookup_ns", signature = (buffer, target, source, stamps, n))]
pub fn rust_buffer_lookup_ns(
    py: Python<'_>,
    buffer: PyRef<'_, PyBuffer>,
    target: &str,
    source: &str,
    stamps: Vec<i64>,
    n: u32,
) -> PyResult<f64> {
    if stamps.is_empty() {
        return Err(pyo3::exceptions::PyValueError::new_err("no stamps"));
    }
    let ats: Vec<At> = stamps.into_iter().map(|ns| At::Stamp(Stamp::from_nanos(ns))).collect();
    let buffer = &buffer.0;
    let elapsed = py.detach(|| {
        let start = Instant::now();
        for at in ats.iter().cycle().take(n as usize) {
            let _ = black_box(buffer.lookup(black_box(target), black_box(source), *at));
        }
        start.elapsed()
    });
    Ok(elapsed.as_nanos() as f64 / f64::from(n.max(1)))
}

/// Mean nanoseconds of one Rust `ipc::Client::lookup` (this thread's client of `client`).
#[pyfunction]
#[pyo3(name = "_rust_client_lookup_ns", signature = (client, target, source, at, n))]
pub fn rust_client_lookup_ns(
    py: Python<'_>,
    client: PyRef<'_, PyClient>,
    target: &str,
    source: &str,
    at: Option<&Bound<'_, PyAny>>,
    n: u32,
) -> PyResult<f64> {
    let at: At = args::at(at)?;
    client.timed(py, |c| {
        let start = Instant::now();
        for _ in 0..n {
            let _ = black_box(c.lookup(black_box(target), black_box(source), black_box(at)));
        }
        Ok(start.elapsed().as_nanos() as f64 / f64::from(n.max(1)))
    })
}
