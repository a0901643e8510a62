//! [`FixedLink`]: a link laid out in a mapped region (the shared-memory mirror): its cells, and
//! a place for a ring of at most the count bound's capacity. The ring grows inside that place
//! as the heap's does (so a link touches only the memory its samples need), relaid out from
//! the oldest sample at its start, under the link's seqlock.
//!
//! Read by another process, whose writer may die in the middle of a write: such a reader
//! passes a `stalled` flag, and gives up on a write that does not end within
//! [`STALL_SPINS`](super::stall::STALL_SPINS) reads, setting the flag (the value read then is
//! not to be trusted, and the mirror reader checks whether the daemon lives).

use std::sync::atomic::{AtomicBool, Ordering};

use super::cells::LinkCells;
use super::slot::{Slot, copy_slot};
use super::stall::{self, STALL_SPINS};
use super::store::Store;
use crate::buffer::write::WriteToken;

/// A link laid out in a mapped region.
#[derive(Clone, Copy)]
pub struct FixedLink<'a> {
    cells: &'a LinkCells,
    /// The link's whole place (a power-of-two length); the ring is its first `capacity` slots.
    place: &'a [Slot],
    stalled: Option<&'a AtomicBool>,
}

impl<'a> FixedLink<'a> {
    /// A link over `cells` and `place` (whose length must be a power of two). A reader of
    /// another process's link passes `stalled`: it is set when a read gave up on a write that
    /// never ended.
    pub(crate) fn new(
        cells: &'a LinkCells,
        place: &'a [Slot],
        stalled: Option<&'a AtomicBool>,
    ) -> FixedLink<'a> {
        debug_assert!(place.len().is_power_of_two());
        FixedLink { cells, place, stalled }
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

    fn gives_up(&self, spins: u32) -> bool {
        stall::pause(spins);
        // The writer's own link: no write of its own is in progress while it reads, so an odd
        // sequence there is another process's scribble; it stops waiting as a reader does.
        let Some(stalled) = self.stalled else { return spins >= STALL_SPINS };
        if spins >= STALL_SPINS {
            stalled.store(true, Ordering::Relaxed);
            return true;
        }
        false
    }
}
