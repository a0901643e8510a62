//! [`RingView`]: a link's dynamic samples as one read attempt sees them (the ring, where its
//! oldest sample is, how many there are), and what the ring says at a stamp outside its
//! history ([`Sampled`], [`Missing`]).
//!
//! The samples are sorted by stamp, oldest at `head`, in a ring whose capacity is a power of
//! two: sample `i` is at `(head + i) & (capacity - 1)`.

use std::sync::atomic::Ordering;

use super::cells::LinkCells;
use super::slot::{RawSample, Slot, parent_of, raw, stamp_of};
use crate::error::Extrapolation;
use crate::se2::Se2;
use crate::time::Stamp;

/// What a link says about one stamp: its parent and `parent_from_child` there (`None` at a
/// root), or why it has no data there.
pub type Sampled = Result<Option<(u32, Se2)>, Missing>;

/// Why a link has no data at a stamp.
#[derive(Clone, Copy)]
pub struct Missing {
    pub(crate) kind: Extrapolation,
    pub(crate) oldest: Stamp,
    pub(crate) newest: Stamp,
    /// The parent of the newest sample.
    pub(crate) parent: u32,
}

/// The dynamic ring as one read attempt sees it.
pub struct RingView<'a> {
    pub(super) slots: &'a [Slot],
    pub(super) head: usize,
    pub(super) len: usize,
    /// The stamps at both ends (from the cells), valid while `len > 0`.
    pub(super) oldest: Stamp,
    pub(super) newest: Stamp,
    /// The cells' `per_ns`, valid while `len >= 2`.
    pub(super) per_ns: f64,
}

impl<'a> RingView<'a> {
    /// The ring of `cells` over `slots` (the ring as stored now), its length clamped so that
    /// even a racing read stays in bounds (the seqlock then discards it).
    #[inline(always)]
    pub(super) fn of(cells: &LinkCells, slots: &'a [Slot]) -> RingView<'a> {
        let len = (cells.len.load(Ordering::Relaxed) as usize).min(slots.len());
        RingView {
            slots,
            head: cells.head.load(Ordering::Relaxed) as usize,
            len,
            oldest: Stamp::from_nanos(cells.oldest.load(Ordering::Relaxed)),
            newest: Stamp::from_nanos(cells.newest.load(Ordering::Relaxed)),
            per_ns: f64::from_bits(cells.per_ns.load(Ordering::Relaxed)),
        }
    }

    /// An empty ring over `slots` (what a static link's ring holds).
    #[inline]
    pub(super) fn empty(slots: &'a [Slot]) -> RingView<'a> {
        RingView { slots, head: 0, len: 0, oldest: Stamp::ZERO, newest: Stamp::ZERO, per_ns: 0.0 }
    }

    /// The slot of sample `i` (`i < len`, so the ring is not empty).
    #[inline(always)]
    pub(super) fn slot(&self, i: usize) -> &'a Slot {
        // Wrapping: a reader of another process's file may find any head there.
        &self.slots[self.head.wrapping_add(i) & (self.slots.len() - 1)]
    }

    #[inline(always)]
    pub(super) fn stamp(&self, i: usize) -> Stamp {
        stamp_of(self.slot(i))
    }

    #[inline]
    pub(super) fn raw(&self, i: usize) -> RawSample {
        raw(self.slot(i))
    }

    /// What the ring holds at a `t` outside `oldest..newest` (or with fewer than two
    /// samples): nothing (a root), the newest sample at its own stamp, or no data.
    #[inline(always)]
    pub(super) fn edge(&self, t: Stamp) -> Sampled {
        if self.len == 0 {
            return Ok(None);
        }
        if t == self.newest {
            let newest = self.raw(self.len - 1);
            return Ok(Some((newest.parent, newest.value())));
        }
        let kind = if self.len == 1 {
            Extrapolation::SingleSample
        } else if t > self.newest {
            Extrapolation::Future
        } else {
            Extrapolation::Past
        };
        let parent = parent_of(self.slot(self.len - 1));
        Err(Missing { kind, oldest: self.oldest, newest: self.newest, parent })
    }

    /// The index of the first sample at or after `t` (writer: where a new sample goes).
    #[inline]
    pub(super) fn first_at_or_after(&self, t: Stamp) -> usize {
        if self.len == 0 || self.newest < t {
            // The common case: a sample newer than all.
            return self.len;
        }
        let (mut lo, mut hi) = (0, self.len);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self.stamp(mid) < t { lo = mid + 1 } else { hi = mid }
        }
        lo
    }
}

/// What [`Store::read`](super::Store::read) runs on a consistent state of a link: a closure,
/// or (where it must be inlined into the read's retry loop, which LLVM does not always do for
/// a closure) a type whose `read` is `#[inline(always)]`.
pub trait LinkRead {
    /// What the read gives.
    type Out;
    /// Reads `cells` and `ring` (one attempt; discarded if a write was in between).
    fn read(&self, cells: &LinkCells, ring: &RingView<'_>) -> Self::Out;
}

impl<F: Fn(&LinkCells, &RingView<'_>) -> T, T> LinkRead for F {
    type Out = T;
    #[inline(always)]
    fn read(&self, cells: &LinkCells, ring: &RingView<'_>) -> T {
        self(cells, ring)
    }
}
