//! [`Link`]: one link of a buffer whose storage is the heap, and its reclamation. Its ring is
//! replaced when it grows (doubling, up to the count bound); the outgrown one is retired
//! through `crossbeam-epoch` and freed once no reader can still hold it. A ring only grows: a
//! cleared link keeps its ring for the samples to come. So a reader loads the ring's capacity
//! and then its pointer, and the ring it gets holds at least that many slots.

use std::sync::atomic::{AtomicPtr, Ordering};

use crossbeam_epoch::Guard;

use super::cells::LinkCells;
use super::slot::Slot;
use super::store::Store;
use crate::buffer::write::WriteToken;

/// One link of the in-process buffer: its cells, and a ring on the heap that grows.
pub struct Link {
    cells: LinkCells,
    /// The ring's first slot (dangling before the first sample, while the cells' capacity is
    /// 0). The writer stores the pointer, then the capacity; a reader loads the capacity,
    /// then the pointer.
    ring: AtomicPtr<Slot>,
}

impl Default for Link {
    fn default() -> Link {
        Link { cells: LinkCells::default(), ring: AtomicPtr::new(std::ptr::NonNull::dangling().as_ptr()) }
    }
}

/// Frees the ring that starts at `first` and holds `capacity` slots (a `Box<[Slot]>` leaked by
/// [`HeapLink::install_ring`]).
///
/// # Safety
/// No one may use the ring any more, nor free it again.
unsafe fn free_ring(first: *mut Slot, capacity: usize) {
    if capacity > 0 {
        // SAFETY: the caller's promise; `first` and `capacity` are the leaked box's.
        drop(unsafe { Box::from_raw(std::ptr::slice_from_raw_parts_mut(first, capacity)) });
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        let capacity = *self.cells.capacity.get_mut() as usize;
        // SAFETY: `&mut self` means no reader or writer holds the link any more.
        unsafe { free_ring(*self.ring.get_mut(), capacity) }
    }
}

impl Link {
    /// The link as a [`Store`], its ring read under `guard`.
    #[inline(always)]
    pub(crate) fn at<'g>(&'g self, guard: &'g Guard) -> HeapLink<'g> {
        HeapLink { link: self, _guard: guard }
    }
}

/// A heap link with the guard its ring is read under.
pub struct HeapLink<'g> {
    link: &'g Link,
    /// Held, so that a ring loaded through this link is not freed meanwhile.
    _guard: &'g Guard,
}

impl Store for HeapLink<'_> {
    #[inline(always)]
    fn cells(&self) -> &LinkCells {
        &self.link.cells
    }

    #[inline(always)]
    fn slots(&self) -> &[Slot] {
        let capacity = self.link.cells.capacity.load(Ordering::Acquire) as usize;
        let first = self.link.ring.load(Ordering::Acquire);
        // SAFETY: the ring at `first` holds at least `capacity` slots (a ring is published
        // before its capacity, and rings only grow), and an outgrown ring is freed through the
        // epoch, so not while the guard this link holds lives. With no ring yet, `first` is
        // dangling and `capacity` 0.
        unsafe { std::slice::from_raw_parts(first, capacity) }
    }

    fn max_capacity(&self) -> usize {
        usize::MAX
    }

    fn install_ring(&self, w: &WriteToken<'_>, ring: Box<[Slot]>, _live: usize) {
        let (link, cells) = (self.link, &self.link.cells);
        let (old, old_capacity) =
            (link.ring.load(Ordering::Relaxed), cells.capacity.load(Ordering::Relaxed) as usize);
        let capacity = ring.len();
        link.ring.store(Box::into_raw(ring).cast::<Slot>(), Ordering::Release);
        cells.capacity.store(capacity as u64, Ordering::Release);
        if old_capacity > 0 {
            let guard = w.guard();
            // SAFETY: the old ring is unlinked; readers that loaded it hold a guard, and the
            // epoch frees it only once all of those are gone (on whichever thread: its slots
            // are atomics).
            unsafe { guard.defer_unchecked(move || free_ring(old, old_capacity)) };
            guard.flush();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::ring::RingView;
    use super::*;
    use crate::buffer::write::Writer;
    use crate::se2::Se2;
    use crate::time::Stamp;
    use std::time::Duration;

    #[test]
    fn a_growing_ring_keeps_every_sample_and_the_rate_of_an_even_history() {
        let (link, writer) = (Link::default(), Writer::default());
        let w = writer.lock();
        let store = link.at(w.guard());
        for k in 0..100 {
            let sample = (Stamp::from_nanos(1_000 + 10_000 * k), 1, &Se2::new(k as f64, 0.0, 0.0));
            store.insert_dynamic(&w, sample, Duration::from_secs(1), 1_000);
            let ring: RingView<'_> = store.ring();
            assert_eq!(ring.len, k as usize + 1);
            assert_eq!(ring.slots.len(), (k as usize + 1).next_power_of_two().max(4));
            // Samples 10 µs apart: one per 10,000 ns once there are two.
            let expected = if k == 0 { 0.0 } else { 1.0 / 10_000.0 };
            assert_eq!(ring.per_ns, expected, "k = {k}");
        }
        let ring = store.ring();
        assert!((0..100).all(|i| ring.raw(i).value().x() == i as f64));
    }
}
