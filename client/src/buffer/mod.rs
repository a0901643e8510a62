//! [`Buffer`]: the frame tree. Transforms go in with [`Buffer::insert`] and
//! [`Buffer::insert_static`]; its [`TransformSource::lookup`] answers "the pose of `source` in
//! `target` at a time" by composing and inverting the links along the path between them.
//!
//! No transport here. Where the links live is the buffer's [`Storage`]: [`Heap`] for a
//! process's own tree (`Buffer::new()`), or the daemon's shared-memory mirror
//! ([`MirrorWriter::into_buffer`](crate::mirror::MirrorWriter::into_buffer)), whose buffer
//! *is* the mirror: one write path, each change written once, where clients read it.
//!
//! # Layers (each file uses only those below it)
//! - `query.rs` (the queries) over `paths.rs` (remembered paths) over `graph.rs` (the frame
//!   table and the one walk, over a [`Storage`]);
//! - `link/` (one link's history: the seqlock, the ring, interpolation, the two stores);
//! - `write.rs` (the writer lock and its token), `storage.rs`; `reader.rs` (each thread's
//!   epoch handle and path cache).
//!
//! # Concurrency
//! Every method takes `&self`, and the buffer is `Send + Sync`: share it in an `Arc`. Readers
//! take no lock and never block each other: each link is a seqlock (see `link/`), and an
//! outgrown frame table or ring is freed through `crossbeam-epoch`, so readers never see a
//! torn sample nor freed memory. A reader that meets a write in progress on a link waits for
//! that one write (spinning, then yielding): it waits on a writer only while the writer is in
//! the middle of changing that link. Writers are serialised by one lock that readers never
//! touch.

mod graph;
mod link;
pub(crate) mod paths;
pub(crate) mod query;
mod reader;
mod storage;
mod write;

pub(crate) use self::graph::Graph;
pub(crate) use self::link::{FixedLink, LinkCells, RawSample, Slot, Store, TailMark, TailRead, TailState};
pub(crate) use self::storage::Sealed;
pub use self::storage::{Heap, Storage};
pub(crate) use self::write::WriteToken;

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use crossbeam_epoch::{self as epoch, Atomic, Guard, Owned};

use self::graph::{Frames, Table};
use self::link::Newest;
use self::write::Writer;
use crate::error::{InsertError, LookupError};
use crate::frame::{FrameId, FrameName};
use crate::se2::Se2;
use crate::source::TransformSource;
use crate::stamped::StampedTransform;
use crate::time::{At, Stamp};

/// How much history a [`Buffer`] keeps per link.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BufferConfig {
    /// Samples older than a link's newest minus this are pruned, and inserts older than that
    /// are refused as [`InsertError::TooOld`]. Default 10 s, as tf2.
    pub cache_duration: Duration,
    /// The most samples one dynamic link holds; beyond it the oldest make room. Default 16,384
    /// (10 s at 1.6 kHz), so that no publisher rate grows memory without bound.
    pub max_samples_per_link: usize,
}

impl Default for BufferConfig {
    fn default() -> BufferConfig {
        BufferConfig { cache_duration: Duration::from_secs(10), max_samples_per_link: 16_384 }
    }
}

/// Whether a link holds one value for all time or a history of stamped samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LinkKind {
    /// One value, valid at every stamp.
    Static,
    /// Stamped samples, interpolated between.
    Dynamic,
}

/// What a link holds, as [`Buffer::links`] reports it.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkInfo {
    /// The child frame.
    pub child: FrameName,
    /// The parent of its newest sample (or of its static value).
    pub parent: FrameName,
    /// Static or dynamic.
    pub kind: LinkKind,
    /// Samples held now (1 for a static link).
    pub samples: usize,
    /// The oldest stamp held (`None` for a static link).
    pub oldest: Option<Stamp>,
    /// The newest stamp held; for a static link, the stamp it was inserted with.
    pub newest: Stamp,
    /// The newest sample's `parent_from_child` (for a static link, its value).
    pub value: Se2,
    /// Inserts accepted since the link was created (replacements included).
    pub inserts: u64,
    /// Samples pruned by age or by the count bound.
    pub pruned: u64,
}

/// The time-stamped tree of SE(2) transforms.
///
/// ```
/// use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource};
/// let buffer = Buffer::new();
/// let s = Stamp::from_secs_f64;
/// buffer.insert_static(StampedTransform::new("base_link", "laser", s(0.0), Se2::new(0.2, 0.0, 0.0)))?;
/// buffer.insert(StampedTransform::new("odom", "base_link", s(1.0), Se2::new(0.0, 0.0, 0.0)))?;
/// buffer.insert(StampedTransform::new("odom", "base_link", s(2.0), Se2::new(1.0, 0.0, 0.0)))?;
///
/// // The pose of the laser in odom, half way between the two odometry samples.
/// let odom_from_laser = buffer.lookup("odom", "laser", At::Stamp(s(1.5)))?;
/// assert!(odom_from_laser.transform.approx_eq(&Se2::new(0.7, 0.0, 0.0), 1e-12));
/// // The latest time the whole path has data for.
/// assert_eq!(buffer.lookup("odom", "laser", At::Latest)?.stamp, s(2.0));
/// // Never extrapolated.
/// assert!(buffer.lookup("odom", "laser", At::Stamp(s(2.5))).is_err());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Buffer<S: Storage = Heap> {
    config: BufferConfig,
    table: Atomic<Table<S::Entry>>,
    writer: Writer,
    storage: S,
    /// Tells this buffer's remembered paths from another's in a thread's path cache.
    id: u64,
}

/// Ids for buffers, so that one thread's path cache serves several.
static NEXT_BUFFER_ID: AtomicU64 = AtomicU64::new(1);

impl Default for Buffer {
    fn default() -> Buffer {
        Buffer::new()
    }
}

impl<S: Storage> Drop for Buffer<S> {
    fn drop(&mut self) {
        // SAFETY: `&mut self`: no reader or writer holds the table any more.
        unsafe {
            let table = self.table.load(Ordering::Relaxed, epoch::unprotected());
            if !table.is_null() {
                drop(table.into_owned());
            }
        }
    }
}

impl<S: Storage> std::fmt::Debug for Buffer<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let frames = reader::with(|guard, _| self.view(guard).snapshot().len());
        f.debug_struct("Buffer")
            .field("config", &self.config)
            .field("frames", &frames)
            .field("max_frames", &self.storage.max_frames())
            .finish()
    }
}

impl Buffer {
    /// An empty buffer with a 10 s cache.
    pub fn new() -> Buffer {
        Buffer::with_config(BufferConfig::default())
    }

    /// An empty buffer keeping `cache_duration` of history per link.
    pub fn with_cache_duration(cache_duration: Duration) -> Buffer {
        Buffer::with_config(BufferConfig { cache_duration, ..BufferConfig::default() })
    }

    /// An empty buffer with the given limits.
    pub fn with_config(config: BufferConfig) -> Buffer {
        Buffer::with_storage(config, Heap::default())
    }
}

impl<S: Storage> Buffer<S> {
    /// An empty buffer whose links live in `storage`; a storage that bounds the samples per
    /// link sets the count bound.
    pub(crate) fn with_storage(config: BufferConfig, storage: S) -> Buffer<S> {
        let max_samples_per_link = storage.max_samples().unwrap_or(config.max_samples_per_link);
        Buffer {
            config: BufferConfig { max_samples_per_link, ..config },
            table: Atomic::new(Table::default()),
            writer: Writer::default(),
            storage,
            id: NEXT_BUFFER_ID.fetch_add(1, Ordering::Relaxed),
        }
    }

    /// Where the links live.
    pub fn storage(&self) -> &S {
        &self.storage
    }

    /// The limits this buffer was made with.
    pub fn config(&self) -> BufferConfig {
        self.config
    }

    /// The most frames this buffer takes (`None`: unbounded; a mirrored buffer is bounded by
    /// its mirror).
    pub fn max_frames(&self) -> Option<usize> {
        self.storage.max_frames()
    }

    fn view<'g>(&'g self, guard: &'g Guard) -> Frames<'g, S> {
        Frames::load(self.id, &self.table, &self.storage, guard)
    }

    /// Stores a dynamic sample of `parent_from_child`.
    ///
    /// A sample with the stamp of one already held replaces it in place. Samples older than the
    /// newest minus the cache duration are pruned. A refused insert changes nothing.
    ///
    /// # Errors
    /// [`InsertError`]: an invalid id, child == parent, a non-finite number, a stamp older than
    /// the cache keeps, a parent that would close a loop, or (mirrored) no room for a new frame.
    pub fn insert(&self, transform: StampedTransform) -> Result<(), InsertError> {
        self.store(&transform, LinkKind::Dynamic)
    }

    /// Stores a static link: `parent_from_child` at every stamp. It replaces whatever the link
    /// held (a later [`Buffer::insert`] makes it dynamic again) and survives [`Buffer::clear`].
    ///
    /// # Errors
    /// As [`Buffer::insert`], except that no stamp is too old.
    pub fn insert_static(&self, transform: StampedTransform) -> Result<(), InsertError> {
        self.store(&transform, LinkKind::Static)
    }

    fn store(&self, t: &StampedTransform, kind: LinkKind) -> Result<(), InsertError> {
        t.check()?;

        let w = self.writer.lock();
        let frames = self.view(w.guard());
        let (parent, child) = (frames.id(&t.parent), frames.id(&t.child));
        if let Some(child) = child {
            let newest = frames.link(child).newest_for_writer(&w);
            let becomes_newest = match newest {
                Newest::Dynamic { stamp, .. } if kind == LinkKind::Dynamic => {
                    let oldest_allowed = stamp.saturating_sub(self.config.cache_duration);
                    if t.stamp < oldest_allowed {
                        return Err(InsertError::TooOld {
                            parent: t.parent.to_string(),
                            child: t.child.to_string(),
                            stamp: t.stamp,
                            oldest_allowed,
                        });
                    }
                    t.stamp >= stamp
                }
                Newest::Root | Newest::Static { .. } | Newest::Dynamic { .. } => true,
            };
            if let Some(parent) = parent {
                let reparents = newest.parent() != Some(parent.0);
                if becomes_newest && reparents && graph::reaches(&frames, parent, child) {
                    return Err(InsertError::Loop {
                        parent: t.parent.to_string(),
                        child: t.child.to_string(),
                    });
                }
            }
        }
        if let Some(limit) = self.max_frames() {
            let new = usize::from(parent.is_none()) + usize::from(child.is_none());
            if frames.frame_count() + new > limit {
                let frame = if parent.is_none() { &t.parent } else { &t.child };
                return Err(InsertError::TooManyFrames { frame: frame.to_string(), limit });
            }
        }

        // Every check passed: intern the new names, then write.
        let parent = self.intern(&w, &t.parent, parent);
        let child = self.intern(&w, &t.child, child);
        let value = (t.stamp, parent.0, &t.transform);
        self.write(&w, child, |link: &S::Link<'_>| match kind {
            LinkKind::Static => link.set_static(&w, parent.0, t.stamp, &t.transform),
            LinkKind::Dynamic => {
                let (window, max) = (self.config.cache_duration, self.config.max_samples_per_link);
                link.insert_dynamic(&w, value, window, max);
            }
        });
        Ok(())
    }

    /// Applies `change` to the link of `child`; what it answered. Counts the link in or out
    /// of the mixed histories when the change makes it so.
    fn write<R>(&self, w: &WriteToken<'_>, child: FrameId, change: impl FnOnce(&S::Link<'_>) -> R) -> R {
        let link = self.view(w.guard()).link(child);
        let was_mixed = link.is_mixed_for_writer(w);
        let result = change(&link);
        let is_mixed = link.is_mixed_for_writer(w);
        if was_mixed != is_mixed {
            let mixed = self.storage.mixed_links();
            let count = mixed.load(Ordering::Relaxed);
            // Stored only when it changes: readers load it on every lookup.
            mixed.store(if is_mixed { count + 1 } else { count - 1 }, Ordering::Release);
        }
        self.storage.changed();
        result
    }

    /// The id of `name`, adding it to the table (in place, or in a larger table) if it is new.
    #[inline]
    fn intern(&self, w: &WriteToken<'_>, name: &str, known: Option<FrameId>) -> FrameId {
        match known {
            Some(id) => id,
            None => self.add_frame(w, name),
        }
    }

    /// Adds the new frame `name` to the table; its id.
    #[cold]
    #[inline(never)]
    fn add_frame(&self, w: &WriteToken<'_>, name: &str) -> FrameId {
        let guard = w.guard();
        let table = graph::load(&self.table, guard);
        // Named in the storage before any link there can name it.
        self.storage.name_frame(FrameId(table.len() as u32), name);
        let (grown, id) = table.add(name);
        if let Some(next) = grown {
            let old = self.table.swap(Owned::new(next), Ordering::AcqRel, guard);
            // SAFETY: `old` was just unlinked; readers that loaded it hold a guard, and the
            // epoch frees it only once all of those are gone.
            unsafe { guard.defer_destroy(old) };
            guard.flush();
        }
        id
    }

    /// Drops every dynamic sample; static links stay. Frames stay known, so a lookup through a
    /// cleared link reports the frames as not connected rather than unknown. Each link keeps the
    /// memory of its ring for the samples to come (rings only grow; they are freed with the
    /// buffer).
    pub fn clear(&self) {
        self.for_each_link(|w, link| link.clear_dynamic(w));
    }

    /// Empties every link, statics included; frames stay known (every frame becomes a root).
    pub fn remove_all(&self) {
        self.for_each_link(|w, link| link.remove(w));
    }

    fn for_each_link(&self, change: impl Fn(&WriteToken<'_>, &S::Link<'_>) -> bool) {
        let w = self.writer.lock();
        for i in 0..self.view(w.guard()).snapshot().len() {
            self.write(&w, FrameId(i as u32), |link| change(&w, link));
        }
    }

    /// Empties the link of `child`, static or dynamic, so that `child` becomes a root; whether
    /// it held anything. An unknown or invalid name holds nothing.
    pub fn remove_link(&self, child: &str) -> bool {
        self.change_link(child, |w, link| link.remove(w))
    }

    /// Drops the dynamic samples of the link of `child` (a static value stays); whether
    /// anything was dropped.
    pub fn clear_link(&self, child: &str) -> bool {
        self.change_link(child, |w, link| link.clear_dynamic(w))
    }

    fn change_link(&self, child: &str, change: impl Fn(&WriteToken<'_>, &S::Link<'_>) -> bool) -> bool {
        let w = self.writer.lock();
        match self.view(w.guard()).id(child) {
            Some(id) => self.write(&w, id, |link| change(&w, link)),
            None => false,
        }
    }

    /// Every link with data, sorted by child frame.
    pub fn links(&self) -> Vec<LinkInfo> {
        reader::with(|guard, _| self.links_under(guard))
    }

    fn links_under(&self, guard: &Guard) -> Vec<LinkInfo> {
        let frames = self.view(guard);
        let mut links: Vec<LinkInfo> = frames
            .snapshot()
            .iter()
            .filter_map(|(id, child, entry)| {
                let summary = frames.link_of(id, entry).summary();
                let (kind, parent, newest) = match summary.newest {
                    Newest::Root => return None,
                    Newest::Static { parent } => (LinkKind::Static, parent, summary.static_stamp),
                    Newest::Dynamic { parent, stamp } => (LinkKind::Dynamic, parent, stamp),
                };
                Some(LinkInfo {
                    child: child.clone(),
                    parent: frames.name_ref(parent).cloned().unwrap_or_else(graph::unknown_frame),
                    kind,
                    samples: summary.samples,
                    oldest: summary.oldest,
                    newest,
                    value: summary.value,
                    inserts: summary.inserts,
                    pruned: summary.pruned,
                })
            })
            .collect();
        links.sort_by(|a, b| a.child.cmp(&b.child));
        links
    }
}

/// The in-process tree's answers, read in the caller's thread. A buffer reads its own memory:
/// only a lookup's own [`LookupError`] fails a call, so [`TransformSource::can_lookup`] and
/// [`TransformSource::frames`] never fail.
impl<S: Storage> TransformSource for Buffer<S> {
    type Error = LookupError;

    fn lookup(&self, target: &str, source: &str, at: At) -> Result<StampedTransform, LookupError> {
        reader::with(|guard, paths| query::lookup(&self.view(guard), paths, target, source, at))
    }

    fn lookup_between(
        &self,
        target: &str,
        target_at: At,
        source: &str,
        source_at: At,
        fixed: &str,
    ) -> Result<StampedTransform, LookupError> {
        reader::with(|guard, paths| {
            query::lookup_between(&self.view(guard), paths, target, target_at, source, source_at, fixed)
        })
    }

    /// In one read that finds the pair's path once for both stamps.
    fn lookup_pair(&self, target: &str, source: &str, stamps: [Stamp; 2]) -> Result<[Se2; 2], LookupError> {
        reader::with(|guard, paths| query::lookup_pair(&self.view(guard), paths, target, source, stamps))
    }

    fn latest_common_time(&self, target: &str, source: &str) -> Result<Stamp, LookupError> {
        reader::with(|guard, _| query::latest_common_time(&self.view(guard), target, source))
    }

    fn chain(&self, target: &str, source: &str, at: At) -> Result<Vec<String>, LookupError> {
        reader::with(|guard, _| query::chain(&self.view(guard), target, source, at))
    }

    /// The frames in the tree now (those with a link, or the parent of one), sorted. Never
    /// fails.
    fn frames(&self) -> Result<Vec<String>, LookupError> {
        Ok(reader::with(|guard, _| query::frames(&self.view(guard))))
    }

    fn lookup_error(error: &LookupError) -> Option<&LookupError> {
        Some(error)
    }
}
