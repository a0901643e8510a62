//! The mirror's layout: one file, mapped whole, written by the daemon and read by clients.
//!
//! ```text
//! 0                 Header (atomics; 4 KiB reserved)
//! names_offset      max_frames × NameCell (64 bytes: length, then up to 63 bytes of UTF-8)
//! cells_offset      max_frames × LinkCells, 192-byte stride (the cells of a path's links
//!                   sit on few pages: a lookup after a pause takes few TLB misses)
//! rings_offset      max_frames × ring (ring_capacity × Slot), 64-byte aligned stride
//! ```
//! Capacities are fixed when the daemon creates it; the frame count grows (a name is written,
//! then the count is published with `Release`). Everything here is pure arithmetic over a
//! pointer and a length, so it is unit-tested without shared memory.

use std::mem::size_of;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering, fence};

use crate::buffer::{FixedLink, LinkCells, Slot};
use crate::frame::{FrameName, MAX_FRAME_LEN};

/// The first bytes of a mirror.
pub const MAGIC: u64 = u64::from_le_bytes(*b"FTMIRROR");

/// The layout this build writes and reads; another version is refused with a clear error.
pub const LAYOUT_VERSION: u64 = 4;

// State 0: being set up (never seen by readers: the file is renamed into place once ready).
/// A live daemon writes it.
pub const STATE_SERVING: u64 = 1;
/// Its daemon stopped; a new daemon, if any, has made a new one.
pub const STATE_STOPPED: u64 = 2;

const HEADER_BYTES: usize = 4096;
const NAME_BYTES: usize = MAX_FRAME_LEN + 1;
pub(crate) const CELLS_STRIDE: usize = 192;
const RING_ALIGN: usize = 64;

const _: () = assert!(size_of::<LinkCells>() <= CELLS_STRIDE);

/// The fixed header.
#[repr(C)]
pub(crate) struct Header {
    pub(crate) magic: AtomicU64,
    pub(crate) version: AtomicU64,
    pub(crate) max_frames: AtomicU64,
    pub(crate) ring_capacity: AtomicU64,
    /// Which daemon made it (random): tells a restarted daemon's mirror from the old one.
    pub(crate) generation: AtomicU64,
    pub(crate) pid: AtomicU64,
    pub(crate) total_len: AtomicU64,
    pub(crate) state: AtomicU64,
    /// Frames named so far.
    pub(crate) frames: AtomicU64,
    /// Changes applied so far (every accepted insert, clear, removal).
    pub(crate) changes: AtomicU64,
    /// `CLOCK_MONOTONIC` (ns) of the daemon's last heartbeat, written every
    /// [`HEARTBEAT_PERIOD_NS`]: a reader that finds it fresh needs no syscall to know the
    /// daemon lives.
    pub(crate) heartbeat_ns: AtomicU64,
    /// How many links' histories may name two parents (the daemon's buffer's count): while
    /// none does, readers may follow remembered paths.
    pub(crate) mixed_links: AtomicU64,
}

/// How often the daemon's mirror writes its heartbeat.
pub(crate) const HEARTBEAT_PERIOD_NS: u64 = 100_000_000;

const _: () = assert!(size_of::<Header>() <= HEADER_BYTES);

/// Where everything is, for given capacities.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Layout {
    pub(crate) max_frames: usize,
    pub(crate) ring_capacity: usize,
    pub(crate) names_offset: usize,
    pub(crate) cells_offset: usize,
    pub(crate) rings_offset: usize,
    pub(crate) ring_stride: usize,
    pub(crate) total_len: usize,
}

impl Layout {
    /// The layout for `max_frames` frames of `ring_capacity` samples (a power of two); `None`
    /// when it would not fit in memory at all.
    pub(crate) fn new(max_frames: usize, ring_capacity: usize) -> Option<Layout> {
        if max_frames == 0 || max_frames > u32::MAX as usize / 2 || !ring_capacity.is_power_of_two() {
            return None;
        }
        let names_offset = HEADER_BYTES;
        let cells_offset = round_up(names_offset.checked_add(max_frames.checked_mul(NAME_BYTES)?)?, 4096);
        let rings_offset = round_up(cells_offset.checked_add(max_frames.checked_mul(CELLS_STRIDE)?)?, 4096);
        let ring_stride = round_up(ring_capacity.checked_mul(size_of::<Slot>())?, RING_ALIGN);
        let total_len = rings_offset.checked_add(max_frames.checked_mul(ring_stride)?)?;
        (total_len <= isize::MAX as usize / 2).then_some(Layout {
            max_frames,
            ring_capacity,
            names_offset,
            cells_offset,
            rings_offset,
            ring_stride,
            total_len,
        })
    }
}

/// A header cell, as an `Acquire` load would give it: a Relaxed load then `fence(Acquire)`,
/// the only atomic loads std allows on the read-only (`PROT_READ`) mapping of readers.
#[inline]
pub(crate) fn load(cell: &AtomicU64) -> u64 {
    let v = cell.load(Ordering::Relaxed);
    fence(Ordering::Acquire);
    v
}

fn round_up(n: usize, to: usize) -> usize {
    n.div_ceil(to) * to
}

/// A mapped mirror: a pointer to `layout.total_len` bytes that stay mapped while it lives.
pub(crate) struct Region {
    ptr: *mut u8,
    layout: Layout,
    mapped: usize,
}

// SAFETY: everything shared through the region is read and written with atomics (cells,
// slots, header) or written once before a `Release` publication (names).
unsafe impl Send for Region {}
unsafe impl Sync for Region {}

impl Region {
    /// A region over `ptr`.
    ///
    /// # Safety
    /// `ptr` must point to a mapping of at least `layout.total_len` bytes, aligned to a page,
    /// that stays mapped until this region is dropped (which unmaps it).
    pub(crate) unsafe fn new(ptr: *mut u8, layout: Layout) -> Region {
        Region { ptr, layout, mapped: layout.total_len }
    }

    pub(crate) fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Takes the checked layout of a mapping of `mapped` bytes (at least its total length),
    /// still unmapping all `mapped` bytes on drop.
    pub(crate) fn set_layout_keeping_len(&mut self, layout: Layout, mapped: usize) {
        debug_assert!(layout.total_len <= mapped);
        self.layout = layout;
        self.mapped = mapped;
    }

    pub(crate) fn header(&self) -> &Header {
        // SAFETY: the mapping is page-aligned and longer than the header.
        unsafe { &*(self.ptr as *const Header) }
    }

    /// The link of frame `id` as a reader sees it (its cells in the region), or `None` for an
    /// id not below `max_frames`.
    #[inline(always)]
    pub(crate) fn link<'a>(&'a self, id: usize, stalled: Option<&'a AtomicBool>) -> Option<FixedLink<'a>> {
        self.parts(id).map(|(cells, slots)| FixedLink::new(cells, slots, stalled))
    }

    /// The link of frame `id` as the writer keeps it: its cells in the writer's memory
    /// (`private`), published to the region's at each write; `None` for an id not below
    /// `max_frames`.
    #[inline(always)]
    pub(crate) fn owned_link<'a>(&'a self, id: usize, private: &'a LinkCells) -> Option<FixedLink<'a>> {
        self.parts(id).map(|(cells, slots)| FixedLink::owned(private, cells, slots))
    }

    /// The cells and the ring's place of frame `id` in the region.
    #[inline(always)]
    fn parts(&self, id: usize) -> Option<(&LinkCells, &[Slot])> {
        if id >= self.layout.max_frames {
            return None;
        }
        let cells = self.layout.cells_offset + id * CELLS_STRIDE;
        let ring = self.layout.rings_offset + id * self.layout.ring_stride;
        // SAFETY: in bounds (id < max_frames, and the layout fits the mapping), 64-byte
        // aligned, and made only of atomics.
        unsafe {
            let cells = &*(self.ptr.add(cells) as *const LinkCells);
            let slots =
                std::slice::from_raw_parts(self.ptr.add(ring) as *const Slot, self.layout.ring_capacity);
            Some((cells, slots))
        }
    }

    /// Writes the name of frame `id` (writer only, before publishing a count above `id`).
    pub(crate) fn write_name(&self, id: usize, name: &str) {
        assert!(id < self.layout.max_frames && name.len() <= MAX_FRAME_LEN);
        let mut cell = [0u8; NAME_BYTES];
        cell[0] = name.len() as u8;
        cell[1..=name.len()].copy_from_slice(name.as_bytes());
        // SAFETY: in bounds; no reader reads cell `id` before the count above it is published.
        unsafe {
            std::ptr::copy_nonoverlapping(
                cell.as_ptr(),
                self.ptr.add(self.layout.names_offset + id * NAME_BYTES),
                NAME_BYTES,
            )
        };
    }

    /// The name of frame `id`, which the caller saw published (a count above `id`, `Acquire`).
    pub(crate) fn name(&self, id: usize) -> FrameName {
        let mut cell = [0u8; NAME_BYTES];
        if id < self.layout.max_frames {
            // SAFETY: in bounds; written before its publication, never again.
            unsafe {
                std::ptr::copy_nonoverlapping(
                    self.ptr.add(self.layout.names_offset + id * NAME_BYTES),
                    cell.as_mut_ptr(),
                    NAME_BYTES,
                )
            };
        }
        let len = (cell[0] as usize).min(MAX_FRAME_LEN);
        FrameName::new(std::str::from_utf8(&cell[1..=len]).unwrap_or("?"))
    }

    /// Frames published now.
    #[inline]
    pub(crate) fn frames(&self) -> usize {
        (load(&self.header().frames) as usize).min(self.layout.max_frames)
    }
}

impl Drop for Region {
    fn drop(&mut self) {
        // SAFETY: mapped by the creator of this region with this length, unmapped only here.
        unsafe { libc::munmap(self.ptr.cast(), self.mapped) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_are_aligned_and_bounded() {
        let l = Layout::new(256, 4096).unwrap();
        assert_eq!(l.names_offset, 4096);
        assert_eq!((l.cells_offset % 4096, l.rings_offset % 4096), (0, 0));
        assert!(l.cells_offset >= l.names_offset + 256 * 64);
        assert!(l.rings_offset >= l.cells_offset + 256 * CELLS_STRIDE);
        assert_eq!(l.ring_stride, 4096 * size_of::<Slot>());
        assert_eq!(l.total_len, l.rings_offset + 256 * l.ring_stride);
        assert!(Layout::new(0, 4).is_none());
        assert!(Layout::new(4, 3).is_none());
        assert!(Layout::new(usize::MAX / 8, 1 << 20).is_none());
    }

    #[test]
    fn names_round_trip_through_a_region() {
        let layout = Layout::new(4, 4).unwrap();
        let mut memory = vec![0u64; layout.total_len.div_ceil(8)];
        let ptr = memory.as_mut_ptr() as *mut u8;
        // A region over heap memory: never dropped (it would unmap), so forgotten below.
        let region = unsafe { Region::new(ptr, layout) };
        region.write_name(3, "base_link");
        assert_eq!(region.name(3), "base_link");
        assert_eq!(region.name(0), "");
        std::mem::forget(region);
    }
}
