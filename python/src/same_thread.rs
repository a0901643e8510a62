//! Values bound to one thread (iceoryx2 ports), inside Python objects that any thread can
//! reach: [`Owned`] refuses other threads with a clear `RuntimeError` (rather than pyo3's
//! panic for `unsendable` classes), and [`SameThread`] lets such a value into
//! `Python::detach`, which runs its closure on the calling thread while the GIL is released.

use std::mem::ManuallyDrop;
use std::thread::ThreadId;

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

/// A `!Send` value that only the thread that made it may use.
pub struct Owned<T> {
    owner: ThreadId,
    /// The Python class name, for the error.
    what: &'static str,
    value: ManuallyDrop<T>,
}

// SAFETY: the value is only reached through `get`/`get_mut`, which refuse every thread but the
// owner, and it is dropped only on the owner thread (elsewhere it is leaked), so it never
// crosses a thread.
unsafe impl<T> Send for Owned<T> {}
// SAFETY: as above: a shared reference gives access to the value only on the owner thread.
unsafe impl<T> Sync for Owned<T> {}

impl<T> Owned<T> {
    pub fn new(value: T, what: &'static str) -> Owned<T> {
        Owned { owner: std::thread::current().id(), what, value: ManuallyDrop::new(value) }
    }

    fn check(&self) -> PyResult<()> {
        if std::thread::current().id() == self.owner {
            Ok(())
        } else {
            Err(PyRuntimeError::new_err(format!(
                "a frametree.{} belongs to the thread that made it (its shared-memory ports are \
                 bound to that thread): make one in each thread that needs one",
                self.what
            )))
        }
    }

    /// The value, on the owner thread.
    pub fn get(&self) -> PyResult<&T> {
        self.check()?;
        Ok(&self.value)
    }

    /// The value, on the owner thread.
    pub fn get_mut(&mut self) -> PyResult<&mut T> {
        self.check()?;
        Ok(&mut self.value)
    }
}

impl<T> Drop for Owned<T> {
    fn drop(&mut self) {
        if std::thread::current().id() == self.owner {
            // SAFETY: dropped once, here, and never used again.
            unsafe { ManuallyDrop::drop(&mut self.value) }
        }
        // Elsewhere the value is leaked: its ports must not be touched from this thread.
    }
}

/// A value that is only ever used on the thread that owns it.
///
/// `Python::detach` asks for a `Send` closure because, in general, another thread might run
/// Python code meanwhile; the closure itself runs synchronously on the current thread. The
/// values wrapped here come from [`Owned::get_mut`], so they are on their owner thread.
pub struct SameThread<T>(T);

// SAFETY: a `SameThread` is made only by the unsafe `SameThread::new`, whose caller promises
// that the value is only accessed on the thread that made it (inside a closure that
// `Python::detach` runs synchronously on that thread).
unsafe impl<T> Send for SameThread<T> {}

impl<T> SameThread<T> {
    /// Wraps `value`, to be used on this thread only.
    ///
    /// # Safety
    /// The wrapper (and so the value) must not be used on another thread: only moved into a
    /// closure that runs synchronously on this one (`Python::detach`'s), and unwrapped there.
    pub unsafe fn new(value: T) -> SameThread<T> {
        SameThread(value)
    }

    /// The value. Call it inside the closure, so that the closure captures the whole wrapper
    /// (edition 2021+ closures would otherwise capture the field, which is not `Send`).
    pub fn into_inner(self) -> T {
        self.0
    }
}
