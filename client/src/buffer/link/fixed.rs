//! [`FixedLink`]: a link laid out in a mapped region (the shared-memory mirror): its cells, and
//! a place for a ring of at most the count bound's capacity. The ring grows inside that place
//! as the heap's does (so a link touches only the memory its samples need), relaid out from
//! the oldest sample at its start, under the link's seqlock.
//!
//! Two kinds of holder use it:
//! - the writer (the daemon, [`FixedLink::owned`]): another process of the same user can write
//!   the region's file, so the writer never reads back from the region what its writes must
//!   trust. It keeps the link's cells in its own memory (the sequence, kind, ring capacity,
//!   head, length, counters, parent tracking, the static sample), reads and writes those, and
//!   copies them into the region's cells inside each write (a write makes both sequences odd,
//!   copies, then makes both even). From the region it reads only the ring's samples, whose
//!   stamps and parent ids may then be anything: every index is masked into the ring, and the
//!   buffer checks every parent id against its own frame table.
//! - a reader of another process ([`FixedLink::new`]), whose writer may die in the middle of a
//!   write: it passes a `stalled` flag, and gives up on a write that does not end within
//!   [`STALL_SPINS`](super::stall::STALL_SPINS) reads, setting the flag (the value read then
//!   is not to be trusted, and the mirror reader checks whether the daemon lives).

use std::sync::atomic::{AtomicBool, Ordering, fence};

use super::cells::LinkCells;
use super::slot::{Slot, copy_slot};
use super::stall::{self, STALL_SPINS};
use super::store::Store;
use crate::buffer::write::WriteToken;

/// A link laid out in a mapped region.
#[derive(Clone, Copy)]
pub struct FixedLink<'a> {
    /// What reads and writes use: the writer's own cells, or the region's for a reader.
    cells: &'a LinkCells,
    /// The writer's only: the region's cells, which each write publishes the own cells to.
    shared: Option<&'a LinkCells>,
    /// The link's whole place (a power-of-two length); the ring is its first `capacity` slots.
    place: &'a [Slot],
    stalled: Option<&'a AtomicBool>,
}

impl<'a> FixedLink<'a> {
    /// A reader's link over the region's `cells` and `place` (whose length must be a power of
    /// two). A reader of another process's link passes `stalled`: it is set when a read gave
    /// up on a write that never ended.
    pub(crate) fn new(
        cells: &'a LinkCells,
        place: &'a [Slot],
        stalled: Option<&'a AtomicBool>,
    ) -> FixedLink<'a> {
        debug_assert!(place.len().is_power_of_two());
        FixedLink { cells, shared: None, place, stalled }
    }

    /// The writer's link: its own cells `private`, published to the region's `shared` at each
    /// write, and the ring's `place` in the region (a power-of-two length).
    pub(crate) fn owned(private: &'a LinkCells, shared: &'a LinkCells, place: &'a [Slot]) -> FixedLink<'a> {
        debug_assert!(place.len().is_power_of_two());
        FixedLink { cells: private, shared: Some(shared), place, stalled: None }
    }
}

impl Store for FixedLink<'_> {
    #[inline(always)]
    fn cells(&self) -> &LinkCells {
        self.cells
    }

    #[inline(always)]
    fn slots(&self) -> &[Slot] {
        // Within its place, whatever the cell says (a reader's racing load, or another
        // process's file).
        let capacity = self.cells.capacity.load(Ordering::Relaxed) as usize;
        &self.place[..capacity.min(self.place.len())]
    }

    fn max_capacity(&self) -> usize {
        self.place.len()
    }

    fn install_ring(&self, _w: &WriteToken<'_>, ring: Box<[Slot]>, live: usize) {
        for (from, to) in ring[..live].iter().zip(self.place) {
            copy_slot(from, to);
        }
        self.cells.capacity.store(ring.len().min(self.place.len()) as u64, Ordering::Release);
    }

    #[inline(always)]
    fn begin_write(&self, _w: &WriteToken<'_>) -> u64 {
        let seq = self.cells.begin_write();
        if let Some(shared) = self.shared {
            // The own sequence, whatever the file held: a scribbled one is mended here.
            shared.seq.store(seq.wrapping_add(1), Ordering::Relaxed);
            fence(Ordering::Release);
        }
        seq
    }

    #[inline(always)]
    fn end_write(&self, _w: &WriteToken<'_>, seq: u64) {
        if let Some(shared) = self.shared {
            self.cells.copy_into(shared);
            shared.end_write(seq);
        }
        self.cells.end_write(seq);
    }

    fn gives_up(&self, spins: u32) -> bool {
        stall::pause(spins);
        // The writer's own link: its cells are its own memory, written by a thread of its
        // process, so it waits for the write to end as the heap's readers do.
        if self.shared.is_some() {
            return false;
        }
        let Some(stalled) = self.stalled else { return spins >= STALL_SPINS };
        if spins >= STALL_SPINS {
            stalled.store(true, Ordering::Relaxed);
            return true;
        }
        false
    }
}
