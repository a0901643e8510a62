//! [`LinkCells`]: the fixed part of one link (its sequence number, kind, where the ring's
//! samples are, counters, the static sample), laid out the same on the heap and in the
//! mirror's region, and the writer's half of the seqlock over it.
//!
//! Even sequence: stable; odd: a writer is in the middle of a change. A writer makes it odd,
//! changes cells and slots with relaxed stores, and makes it even again (`Release`); a reader
//! (`store.rs`) loads it before and after copying what it needs and keeps the copy only when
//! the two agree and are even.

use std::sync::atomic::{AtomicI64, AtomicU64, Ordering, fence};

use super::slot::{RawSample, Slot, copy_slot, raw};

pub(super) const KIND_DYNAMIC: u64 = 0;
pub(super) const KIND_STATIC: u64 = 1;

/// The fixed part of one link. Every field is an atomic, so a racing read is a stale value,
/// never undefined behaviour; anything computed from it (indices) is clamped before use.
#[derive(Default)]
#[repr(C)]
pub struct LinkCells {
    /// Even: stable; odd: a writer is in the middle of a change.
    pub(super) seq: AtomicU64,
    pub(super) kind: AtomicU64,
    /// The ring's capacity in slots (a power of two; 0 before the first sample): the writer
    /// stores it after the ring it describes, a reader loads it before the ring.
    pub(super) capacity: AtomicU64,
    pub(super) head: AtomicU64,
    pub(super) len: AtomicU64,
    pub(super) inserts: AtomicU64,
    pub(super) pruned: AtomicU64,
    /// The newest stamp at which the ring's parent may change (the newer sample of two
    /// neighbours with different parents), biased so that zeroed memory means none (see
    /// `parents.rs`). Only the writer reads it.
    pub(super) mixed_until: AtomicU64,
    /// The stamps of the oldest and the newest sample held (valid while `len > 0`): a lookup
    /// finds where its stamp falls from these cells alone, without touching the ring's ends.
    pub(super) oldest: AtomicI64,
    pub(super) newest: AtomicI64,
    /// `(len - 1) / (newest - oldest)` as `f64` bits (valid while `len >= 2`): samples per
    /// nanosecond, if they were evenly spaced; what the index guess multiplies by (`guess.rs`).
    pub(super) per_ns: AtomicU64,
    pub(super) static_sample: Slot,
}

impl LinkCells {
    #[inline]
    pub(super) fn is_static(&self) -> bool {
        self.kind.load(Ordering::Relaxed) == KIND_STATIC
    }

    #[inline]
    pub(super) fn static_raw(&self) -> RawSample {
        raw(&self.static_sample)
    }

    /// Makes the sequence odd (writer only): the writes that follow are not seen as stable.
    #[inline]
    pub(crate) fn begin_write(&self) -> u64 {
        let seq = self.seq.load(Ordering::Relaxed);
        self.seq.store(seq.wrapping_add(1), Ordering::Relaxed);
        fence(Ordering::Release);
        seq
    }

    /// Makes the sequence even again, publishing the writes since [`LinkCells::begin_write`].
    #[inline]
    pub(super) fn end_write(&self, seq: u64) {
        self.seq.store(seq.wrapping_add(2), Ordering::Release);
    }

    /// Copies every cell but the sequence into `to` (the writer's private cells into the
    /// region's, inside a write of both: see `fixed.rs`).
    #[inline]
    pub(super) fn copy_into(&self, to: &LinkCells) {
        for (from, into) in [
            (&self.kind, &to.kind),
            (&self.capacity, &to.capacity),
            (&self.head, &to.head),
            (&self.len, &to.len),
            (&self.inserts, &to.inserts),
            (&self.pruned, &to.pruned),
            (&self.mixed_until, &to.mixed_until),
            (&self.per_ns, &to.per_ns),
        ] {
            into.store(from.load(Ordering::Relaxed), Ordering::Relaxed);
        }
        to.oldest.store(self.oldest.load(Ordering::Relaxed), Ordering::Relaxed);
        to.newest.store(self.newest.load(Ordering::Relaxed), Ordering::Relaxed);
        copy_slot(&self.static_sample, &to.static_sample);
    }

    /// Empties the dynamic history (inside a write).
    #[inline]
    pub(super) fn empty_ring(&self) {
        self.head.store(0, Ordering::Relaxed);
        self.len.store(0, Ordering::Relaxed);
        self.mixed_until.store(0, Ordering::Relaxed);
    }
}

/// `counter += n` for a counter only the writer changes (no read-modify-write needed).
#[inline]
pub(super) fn bump(counter: &AtomicU64, n: u64) {
    counter.store(counter.load(Ordering::Relaxed).wrapping_add(n), Ordering::Relaxed);
}
