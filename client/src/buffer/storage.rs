//! [`Storage`]: where a [`Buffer`](super::Buffer)'s links live. [`Heap`] is a process's own
//! tree: each link in the frame table's entry, its ring on the heap. The daemon's storage is
//! its mirror ([`MirrorWriter`](crate::mirror::MirrorWriter)): every link laid out in the
//! mapped region that clients read, so that the daemon's buffer *is* the mirror and each
//! change is written once.
//!
//! The frame table (names and the index that finds them) is the buffer's own in both cases,
//! and each frame's entry holds what the storage keeps of its link in the process's own
//! memory ([`Storage::Entry`]: the whole link for the heap; the link's cells for the mirror,
//! whose file other processes of the user can write, so that nothing the writer trusts is
//! read back from it). A storage also learns each new frame's name ([`Storage::name_frame`]:
//! the mirror writes it into the region for its readers), keeps the count of mixed histories
//! readers check, and hears of every change.

use std::sync::atomic::AtomicU64;

use crossbeam_epoch::Guard;

use super::link::{Link, Store};
use crate::frame::FrameId;

mod sealed {
    /// Only this crate's storages exist.
    pub trait Sealed {}
}
pub(crate) use sealed::Sealed;

/// Where a buffer's links live: [`Heap`] (in-process), or the daemon's mirror. Implemented by
/// this crate only; its methods are the buffer's business.
pub trait Storage: Sealed + Send + Sync + 'static {
    /// What a frame's entry in the frame table holds of its link.
    #[doc(hidden)]
    type Entry: Default + Send + Sync;
    /// A link as this storage keeps it.
    #[doc(hidden)]
    type Link<'g>: Store
    where
        Self: 'g;

    /// The link of frame `id` (known to the table), whose entry is `entry`, read under `guard`.
    #[doc(hidden)]
    fn link<'g>(&'g self, id: FrameId, entry: &'g Self::Entry, guard: &'g Guard) -> Self::Link<'g>;
    /// The most frames it holds (`None`: unbounded).
    #[doc(hidden)]
    fn max_frames(&self) -> Option<usize>;
    /// The most samples one link holds, when the storage bounds it.
    #[doc(hidden)]
    fn max_samples(&self) -> Option<usize>;
    /// Frame `id` is added as `name` (ids come in order, each once, before any link names it).
    #[doc(hidden)]
    fn name_frame(&self, id: FrameId, name: &str);
    /// How many links' histories may name two parents (changed by the writer only).
    #[doc(hidden)]
    fn mixed_links(&self) -> &AtomicU64;
    /// Called after each change.
    #[doc(hidden)]
    fn changed(&self);
}

/// The storage of a process's own tree: links on the heap, growing as they fill.
#[derive(Debug, Default)]
pub struct Heap {
    mixed: AtomicU64,
}

impl Sealed for Heap {}

impl Storage for Heap {
    type Entry = Link;
    type Link<'g> = super::link::HeapLink<'g>;

    #[inline(always)]
    fn link<'g>(&'g self, _: FrameId, entry: &'g Link, guard: &'g Guard) -> Self::Link<'g> {
        entry.at(guard)
    }

    fn max_frames(&self) -> Option<usize> {
        None
    }

    fn max_samples(&self) -> Option<usize> {
        None
    }

    fn name_frame(&self, _: FrameId, _: &str) {}

    #[inline(always)]
    fn mixed_links(&self) -> &AtomicU64 {
        &self.mixed
    }

    #[inline(always)]
    fn changed(&self) {}
}
