//! [`Writer`]: the lock that serialises a buffer's writers (readers never touch it), and
//! [`WriteToken`], the proof that one holds it.
//!
//! A token holds the lock's guard, so it cannot outlive the lock, and a pinned epoch guard
//! of its own: whatever a writer loads (the frame table, a ring) stays valid while it uses it,
//! and what it unlinks (an outgrown table or ring) it retires through that same guard, to be
//! freed once no reader can still hold it.

use std::sync::{Mutex, MutexGuard};

use crossbeam_epoch::Guard;

/// The writer lock of one buffer.
#[derive(Default)]
pub(crate) struct Writer(Mutex<()>);

/// Proof that the caller holds a buffer's writer lock: only one writer mutates its links.
pub struct WriteToken<'l> {
    _lock: MutexGuard<'l, ()>,
    guard: Guard,
}

impl Writer {
    /// Takes the lock and pins the thread. A poisoned lock is taken all the same: no code
    /// between a link's two sequence stores can panic, so a writer that panicked left no link
    /// half written.
    #[inline]
    pub(crate) fn lock(&self) -> WriteToken<'_> {
        let lock = self.0.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        WriteToken { _lock: lock, guard: crossbeam_epoch::pin() }
    }
}

impl WriteToken<'_> {
    /// The writer's epoch guard.
    #[inline]
    pub(crate) fn guard(&self) -> &Guard {
        &self.guard
    }
}
