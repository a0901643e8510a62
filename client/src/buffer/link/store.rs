//! [`Store`]: where a link's cells and ring live, and every read and write of a link written
//! once over it (the seqlock's reader side, the reads of the walk and of statistics, and the
//! writer's changes). The two stores are the heap's (`heap.rs`) and the mapped region's
//! (`fixed.rs`).
//!
//! # Readers
//! A reader loads the sequence number, copies what it needs with relaxed loads, and checks
//! that the number did not move; if a writer was in between it reads again. A reader that
//! finds a write in progress spins, then yields to let the writer run ([`stall`](super::stall)).
//! Only the loads of the mapped region (readable only, `PROT_READ`) are Relaxed loads
//! followed by `fence(Acquire)`: std promises atomic loads of read-only memory for relaxed
//! loads of up to 8 bytes only, and every load here is one.

use std::sync::atomic::{Ordering, fence};
use std::time::Duration;

use super::cells::{KIND_DYNAMIC, KIND_STATIC, LinkCells, bump};
use super::guess::per_ns;
use super::interpolate::SampleAt;
use super::parents::{is_mixed, mark_parent_changes};
use super::ring::{LinkRead, RingView, Sampled};
use super::slot::{Slot, copy_slot, new_ring, parent_of, raw, stamp_of, write_slot};
use super::stall;
use crate::buffer::write::WriteToken;
use crate::se2::Se2;
use crate::time::Stamp;

/// The capacity a ring starts with when its first sample arrives.
const INITIAL_CAPACITY: usize = 4;

/// The newest state of a link: what the tree looks like now.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Newest {
    /// No data: a root.
    Root,
    /// Static, with this parent.
    Static { parent: u32 },
    /// Dynamic, with the parent and stamp of its newest sample.
    Dynamic { parent: u32, stamp: Stamp },
}

impl Newest {
    pub(crate) fn parent(self) -> Option<u32> {
        match self {
            Newest::Root => None,
            Newest::Static { parent } | Newest::Dynamic { parent, .. } => Some(parent),
        }
    }
}

/// A consistent summary of a link, for statistics and introspection.
#[derive(Clone, Copy, Debug)]
pub struct Summary {
    pub(crate) newest: Newest,
    pub(crate) samples: usize,
    pub(crate) oldest: Option<Stamp>,
    /// The stamp a static link was inserted with.
    pub(crate) static_stamp: Stamp,
    /// The static value, or the newest sample's.
    pub(crate) value: Se2,
    pub(crate) inserts: u64,
    pub(crate) pruned: u64,
}

#[inline]
fn newest_in(cells: &LinkCells, ring: &RingView<'_>) -> Newest {
    if cells.is_static() {
        return Newest::Static { parent: cells.static_sample.parent.load(Ordering::Relaxed) };
    }
    if ring.len == 0 {
        return Newest::Root;
    }
    Newest::Dynamic { parent: parent_of(ring.slot(ring.len - 1)), stamp: ring.newest }
}

/// Where a link's cells and ring live. Every read and write of a link is a provided method,
/// written once over this.
pub trait Store {
    /// The link's fixed cells.
    fn cells(&self) -> &LinkCells;
    /// The ring as stored now (a power-of-two length, or empty).
    fn slots(&self) -> &[Slot];
    /// The most samples this storage can hold (a ring in a mapped region cannot outgrow its
    /// place).
    fn max_capacity(&self) -> usize;
    /// Makes `ring` the link's ring (writer only, inside a write; its first `live` slots hold
    /// the samples, from the oldest).
    fn install_ring(&self, w: &WriteToken<'_>, ring: Box<[Slot]>, live: usize);
    /// Starts a change (writer only): makes the link's sequence odd; what
    /// [`Store::end_write`] takes.
    #[inline(always)]
    fn begin_write(&self, _w: &WriteToken<'_>) -> u64 {
        self.cells().begin_write()
    }
    /// Ends the change [`Store::begin_write`] started, publishing it.
    #[inline(always)]
    fn end_write(&self, _w: &WriteToken<'_>, seq: u64) {
        self.cells().end_write(seq)
    }
    /// Whether a reader that found a write in progress `spins` times in a row gives up (and
    /// takes a possibly torn value, flagged); before that it waits ([`stall::pause`]).
    #[inline]
    fn gives_up(&self, spins: u32) -> bool {
        stall::pause(spins);
        false
    }

    /// Runs `read` until it saw a state no writer touched meanwhile.
    #[inline(always)]
    fn read<R: LinkRead>(&self, read: R) -> R::Out {
        let cells = self.cells();
        let mut spins = 0;
        loop {
            let before = cells.seq.load(Ordering::Relaxed);
            fence(Ordering::Acquire);
            let writing = before & 1 == 1;
            if writing {
                spins += 1;
                if !self.gives_up(spins) {
                    continue;
                }
            }
            let result = read.read(cells, &self.ring());
            fence(Ordering::Acquire);
            if writing || cells.seq.load(Ordering::Relaxed) == before {
                return result;
            }
        }
    }

    /// The ring as currently stored.
    #[inline(always)]
    fn ring(&self) -> RingView<'_> {
        RingView::of(self.cells(), self.slots())
    }

    /// What the link holds at `t`: the sample there, the older sample across a change of
    /// parent, or the interpolation of the two around it.
    #[inline(always)]
    fn sample_at(&self, t: Stamp) -> Sampled {
        self.read(SampleAt(t))
    }

    /// The newest state of the link.
    #[inline]
    fn newest(&self) -> Newest {
        self.read(newest_in)
    }

    /// A consistent summary for statistics.
    fn summary(&self) -> Summary {
        self.read(|cells: &LinkCells, ring: &RingView<'_>| {
            let is_static = cells.is_static();
            Summary {
                newest: newest_in(cells, ring),
                samples: if is_static { 1 } else { ring.len },
                oldest: (!is_static && ring.len > 0).then_some(ring.oldest),
                static_stamp: cells.static_raw().stamp,
                value: if is_static {
                    cells.static_raw().value()
                } else if ring.len > 0 {
                    ring.raw(ring.len - 1).value()
                } else {
                    Se2::identity()
                },
                inserts: cells.inserts.load(Ordering::Relaxed),
                pruned: cells.pruned.load(Ordering::Relaxed),
            }
        })
    }

    // ---- writer side: every method takes a `WriteToken`, so only one runs at a time ----

    /// The newest state, read by the writer (no other writer can change it meanwhile).
    fn newest_for_writer(&self, _w: &WriteToken<'_>) -> Newest {
        newest_in(self.cells(), &self.ring())
    }

    /// Whether the history may name more than one parent (see `parents.rs`).
    fn is_mixed_for_writer(&self, _w: &WriteToken<'_>) -> bool {
        is_mixed(self.cells(), &self.ring())
    }

    /// Makes the link static with `parent_from_child = value` (the stamp is kept for stats).
    fn set_static(&self, w: &WriteToken<'_>, parent: u32, stamp: Stamp, value: &Se2) {
        let cells = self.cells();
        let seq = self.begin_write(w);
        cells.kind.store(KIND_STATIC, Ordering::Relaxed);
        write_slot(&cells.static_sample, stamp, parent, value);
        cells.empty_ring();
        bump(&cells.inserts, 1);
        self.end_write(w, seq);
    }

    /// Drops the dynamic history (a static value stays); whether there was any. The ring's
    /// memory stays for the samples to come.
    fn clear_dynamic(&self, w: &WriteToken<'_>) -> bool {
        let cells = self.cells();
        if cells.is_static() || cells.len.load(Ordering::Relaxed) == 0 {
            return false;
        }
        let seq = self.begin_write(w);
        cells.empty_ring();
        self.end_write(w, seq);
        true
    }

    /// Empties the link, static or dynamic, so that its child becomes a root; whether it held
    /// anything.
    fn remove(&self, w: &WriteToken<'_>) -> bool {
        let cells = self.cells();
        let held = cells.is_static() || cells.len.load(Ordering::Relaxed) > 0;
        if !held {
            return false;
        }
        let seq = self.begin_write(w);
        cells.kind.store(KIND_DYNAMIC, Ordering::Relaxed);
        cells.empty_ring();
        self.end_write(w, seq);
        true
    }

    /// Stores a dynamic sample (the caller checked it is not too old), then prunes samples
    /// older than newest − `window` and beyond `max_samples`.
    #[inline]
    fn insert_dynamic(
        &self,
        w: &WriteToken<'_>,
        sample: (Stamp, u32, &Se2),
        window: Duration,
        max_samples: usize,
    ) {
        let cells = self.cells();
        let (stamp, parent, value) = sample;
        let was_static = cells.is_static();
        let view = if was_static { RingView::empty(self.slots()) } else { self.ring() };
        let pos = view.first_at_or_after(stamp);
        if pos < view.len && view.stamp(pos) == stamp {
            let seq = self.begin_write(w);
            let older = (pos > 0).then(|| view.raw(pos - 1));
            let newer = (pos + 1 < view.len).then(|| view.raw(pos + 1));
            mark_parent_changes(cells, (stamp, parent), older, newer);
            write_slot(view.slot(pos), stamp, parent, value);
            bump(&cells.inserts, 1);
            self.end_write(w, seq);
            return;
        }

        let max_samples = max_samples.max(1).min(self.max_capacity());
        // At the count bound the oldest sample makes room (unless the new one is older still).
        let evict = usize::from(view.len >= max_samples);
        if evict == 1 && pos == 0 {
            bump(&cells.pruned, 1);
            return;
        }
        let needed = view.len - evict + 1;
        // A larger ring, made before the write so that readers wait through no allocation.
        let grown = (needed > view.slots.len()).then(|| {
            let capacity = needed.next_power_of_two().max(INITIAL_CAPACITY).min(self.max_capacity());
            let ring = new_ring(capacity);
            for i in evict..view.len {
                copy_slot(view.slot(i), &ring[i - evict]);
            }
            ring
        });

        let seq = self.begin_write(w);
        if was_static {
            cells.kind.store(KIND_DYNAMIC, Ordering::Relaxed);
            cells.mixed_until.store(0, Ordering::Relaxed);
        }
        let (head, len) = match grown {
            Some(ring) => {
                self.install_ring(w, ring, view.len - evict);
                (0, view.len - evict)
            }
            None => (view.head + evict, view.len - evict),
        };
        let slots = self.slots();
        let mask = slots.len() - 1;
        let at = |i: usize| &slots[(head + i) & mask];
        let pos = pos - evict;
        let older = (pos > 0).then(|| raw(at(pos - 1)));
        let newer = (pos < len).then(|| raw(at(pos)));
        mark_parent_changes(cells, (stamp, parent), older, newer);
        for i in (pos..len).rev() {
            copy_slot(at(i), at(i + 1));
        }
        write_slot(at(pos), stamp, parent, value);
        let len = len + 1;
        // Prune by age: keep the samples at or after newest − window.
        // The newest stamp from the writer's own knowledge, not read back from the ring (which
        // another process may have scribbled on, for the mirror): the new sample's, or the one
        // before.
        let newest = if pos + 1 == len { stamp } else { view.newest };
        let limit = newest.saturating_sub(window);
        let mut first = 0;
        while len - first > 1 && stamp_of(at(first)) < limit {
            first += 1;
        }
        let (head, len) = (head + first, len - first);
        let dropped = (evict + first) as u64;
        cells.head.store((head & mask) as u64, Ordering::Relaxed);
        cells.len.store(len as u64, Ordering::Relaxed);
        let oldest = at(first).stamp.load(Ordering::Relaxed);
        cells.oldest.store(oldest, Ordering::Relaxed);
        cells.newest.store(newest.as_nanos(), Ordering::Relaxed);
        cells.per_ns.store(per_ns(len, newest.as_nanos().wrapping_sub(oldest)).to_bits(), Ordering::Relaxed);
        bump(&cells.inserts, 1);
        bump(&cells.pruned, dropped);
        self.end_write(w, seq);
    }
}
