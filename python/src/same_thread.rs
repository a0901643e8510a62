//! [`SameThread`]: lets a `!Send` value (an iceoryx2 port) into `Python::detach`, which runs
//! its closure on the calling thread while the GIL is released.

/// A value that is only ever used on the thread that owns it.
///
/// `Python::detach` asks for a `Send` closure because, in general, another thread might run
/// Python code meanwhile; the closure itself runs synchronously on the current thread. The
/// types wrapped here are fields of `#[pyclass(unsendable)]` objects, which pyo3 only lets the
/// creating thread touch, so the value never crosses a thread.
pub struct SameThread<T>(pub T);

// SAFETY: see the type's docs: the value is only ever accessed on its owner thread, inside a
// closure that `Python::detach` runs synchronously on that thread.
unsafe impl<T> Send for SameThread<T> {}

impl<T> SameThread<T> {
    /// The value. Call it inside the closure, so that the closure captures the whole wrapper
    /// (edition 2021+ closures would otherwise capture the field, which is not `Send`).
    pub fn into_inner(self) -> T {
        self.0
    }
}
