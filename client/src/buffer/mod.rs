//! [`Buffer`]: the in-process frame tree. Transforms go in with [`Buffer::insert`] and
//! [`Buffer::insert_static`]; [`Buffer::lookup`] answers "the pose of `source` in `target` at
//! a time" by composing and inverting the links along the path between them.
//!
//! No transport here: the daemon wraps a `Buffer` and adds shared memory around it.
//!
//! # Concurrency
//! Every method takes `&self`, and the buffer is `Send + Sync`: share it in an `Arc`. Readers
//! take no lock: each link is a seqlock (see `cache.rs`) and the frame table is published
//! through `crossbeam-epoch`, so readers never block each other nor a writer, and never see a
//! torn sample. Writers are serialised by one lock that readers never touch.

mod cache;
mod graph;

use std::sync::Mutex;
use std::sync::atomic::Ordering;
use std::time::Duration;

use crossbeam_epoch::{self as epoch, Atomic, Guard, Owned};

use self::cache::{Missing, Newest, WriteToken};
use self::graph::{AtStamp, End, Frames, MissingAt, NewestStamps, Table, Visits, WalkError, Walked, walk};
use crate::error::{Extrapolation, InsertError, LookupError};
use crate::frame::{self, FrameId, FrameName};
use crate::se2::Se2;
use crate::stamped::StampedTransform;
use crate::time::{At, Stamp};

/// How often a lookup at [`At::Latest`] resolves the latest common time again when a writer
/// pruned it between resolving and reading.
const LATEST_RETRIES: u32 = 8;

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
/// use frametree::{At, Buffer, Se2, Stamp, StampedTransform};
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
pub struct Buffer {
    config: BufferConfig,
    table: Atomic<Table>,
    writer: Mutex<()>,
}

impl Default for Buffer {
    fn default() -> Buffer {
        Buffer::new()
    }
}

impl Drop for Buffer {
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

impl std::fmt::Debug for Buffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let guard = epoch::pin();
        f.debug_struct("Buffer")
            .field("config", &self.config)
            .field("frames", &self.view(&guard).snapshot().len())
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
        Buffer { config, table: Atomic::new(Table::default()), writer: Mutex::new(()) }
    }

    /// The limits this buffer was made with.
    pub fn config(&self) -> BufferConfig {
        self.config
    }

    fn view<'g>(&'g self, guard: &'g Guard) -> Frames<'g> {
        Frames::load(&self.table, guard)
    }

    /// Stores a dynamic sample of `parent_from_child`.
    ///
    /// A sample with the stamp of one already held replaces it in place. Samples older than the
    /// newest minus the cache duration are pruned. A refused insert changes nothing.
    ///
    /// # Errors
    /// [`InsertError`]: an invalid id, child == parent, a non-finite number, a stamp older than
    /// the cache keeps, or a parent that would close a loop.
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

        let _lock = self.writer.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let w = WriteToken::new_under_lock();
        let guard = w.guard();
        let frames = self.view(guard);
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
                if becomes_newest && reparents && graph::reaches(&frames, parent, child, guard) {
                    return Err(InsertError::Loop {
                        parent: t.parent.to_string(),
                        child: t.child.to_string(),
                    });
                }
            }
        }

        // Every check passed: intern the new names, then write.
        let parent = self.intern(&w, &t.parent, parent);
        let child = self.intern(&w, &t.child, child);
        let link = self.view(guard).link(child);
        match kind {
            LinkKind::Static => link.set_static(&w, parent.0, t.stamp, &t.transform),
            LinkKind::Dynamic => {
                let (window, max) = (self.config.cache_duration, self.config.max_samples_per_link);
                link.insert_dynamic(&w, (t.stamp, parent.0, &t.transform), window, max);
            }
        }
        Ok(())
    }

    /// The id of `name`, adding it to the table (and publishing a new table) if it is new.
    fn intern(&self, w: &WriteToken, name: &str, known: Option<FrameId>) -> FrameId {
        if let Some(id) = known {
            return id;
        }
        let (next, id) = graph::load(&self.table, w.guard()).with_frame(name);
        let old = self.table.swap(Owned::new(next), Ordering::AcqRel, w.guard());
        cache::retire(old);
        id
    }

    /// Drops every dynamic sample; static links stay. Frames stay known, so a lookup through a
    /// cleared link reports the frames as not connected rather than unknown.
    pub fn clear(&self) {
        let _lock = self.writer.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let w = WriteToken::new_under_lock();
        for (_, _, link) in self.view(w.guard()).snapshot().iter() {
            link.clear_dynamic(&w);
        }
    }

    /// The frames in the tree now (those with a link, or the parent of one), sorted.
    pub fn frames(&self) -> Vec<String> {
        let guard = epoch::pin();
        let frames = self.view(&guard);
        let mut in_tree = std::collections::BTreeSet::new();
        for (id, _, link) in frames.snapshot().iter() {
            if let Some(parent) = link.newest(&guard).parent() {
                in_tree.insert(id.0);
                in_tree.insert(parent);
            }
        }
        let mut names: Vec<String> = in_tree.into_iter().map(|id| frames.name(id).to_string()).collect();
        names.sort();
        names
    }

    /// Every link with data, sorted by child frame.
    pub fn links(&self) -> Vec<LinkInfo> {
        let guard = epoch::pin();
        let frames = self.view(&guard);
        let mut links: Vec<LinkInfo> = frames
            .snapshot()
            .iter()
            .filter_map(|(_, child, link)| {
                let summary = link.summary(&guard);
                let (kind, parent, newest) = match summary.newest {
                    Newest::Root => return None,
                    Newest::Static { parent } => (LinkKind::Static, parent, summary.static_stamp),
                    Newest::Dynamic { parent, stamp } => (LinkKind::Dynamic, parent, stamp),
                };
                Some(LinkInfo {
                    child: child.clone(),
                    parent: frames.name(parent).clone(),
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

    /// The pose of `source` in `target` at `at`: `target_from_source`, as tf2's
    /// `lookupTransform(target, source, time)`.
    ///
    /// The result has `parent == target`, `child == source` and the stamp actually used
    /// ([`At::Latest`] resolved to the latest common time of the path).
    ///
    /// # Errors
    /// [`LookupError`]: an invalid or unknown frame, frames in different trees, a link on the
    /// path without data at the time (never extrapolated), or a loop in old history.
    pub fn lookup(&self, target: &str, source: &str, at: At) -> Result<StampedTransform, LookupError> {
        let guard = epoch::pin();
        let (frames, target_id, source_id) = self.resolve(target, source, &guard)?;
        let mut attempts = 0;
        loop {
            let stamp = self.resolve_at(&frames, target_id, source_id, at, &guard)?;
            match self.transform_at(&frames, target_id, source_id, stamp, &guard) {
                Ok(transform) => {
                    // The interned names: a fixed-size copy, no zeroing.
                    let name = |id: FrameId, given: &str| match id.index() < frames.snapshot().len() {
                        true => frames.name(id.0).clone(),
                        false => FrameName::new(given),
                    };
                    let (parent, child) = (name(target_id, target), name(source_id, source));
                    return Ok(StampedTransform { parent, child, stamp, transform });
                }
                // The latest common time was pruned between the two walks by a writer racing
                // ahead: resolve it again.
                Err(LookupError::Extrapolation { kind: Extrapolation::Past, .. })
                    if at == At::Latest && attempts < LATEST_RETRIES =>
                {
                    attempts += 1;
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// tf2's time-travel lookup: the pose at `source_at` of `source`, in `target` as it was at
    /// `target_at`, assuming `fixed` does not move between the two times:
    /// `target_from_fixed(target_at) * fixed_from_source(source_at)`. The result carries the
    /// target's time.
    ///
    /// ```
    /// use frametree::{At, Buffer, Se2, Stamp, StampedTransform};
    /// let buffer = Buffer::new();
    /// let s = Stamp::from_secs_f64;
    /// for (t, x) in [(1.0, 0.0), (2.0, 1.0)] {
    ///     buffer.insert(StampedTransform::new("odom", "base", s(t), Se2::new(x, 0.0, 0.0)))?;
    /// }
    /// // Where was the robot at t = 1, seen from where it is at t = 2? One metre behind.
    /// let r = buffer.lookup_between("base", At::Stamp(s(2.0)), "base", At::Stamp(s(1.0)), "odom")?;
    /// assert!(r.transform.approx_eq(&Se2::new(-1.0, 0.0, 0.0), 1e-12));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// As [`Buffer::lookup`], for either of the two lookups.
    pub fn lookup_between(
        &self,
        target: &str,
        target_at: At,
        source: &str,
        source_at: At,
        fixed: &str,
    ) -> Result<StampedTransform, LookupError> {
        let fixed_from_source = self.lookup(fixed, source, source_at)?;
        let target_from_fixed = self.lookup(target, fixed, target_at)?;
        Ok(StampedTransform {
            parent: target_from_fixed.parent,
            child: fixed_from_source.child,
            stamp: target_from_fixed.stamp,
            transform: target_from_fixed.transform * fixed_from_source.transform,
        })
    }

    /// Whether [`Buffer::lookup`] would succeed now.
    pub fn can_lookup(&self, target: &str, source: &str, at: At) -> bool {
        self.lookup(target, source, at).is_ok()
    }

    /// The latest common time of the path between the two frames: the minimum over its dynamic
    /// links of each one's newest stamp ([`Stamp::ZERO`] for a path of static links only).
    ///
    /// # Errors
    /// An invalid or unknown frame, or frames not connected.
    pub fn latest_common_time(&self, target: &str, source: &str) -> Result<Stamp, LookupError> {
        let guard = epoch::pin();
        let (frames, target_id, source_id) = self.resolve(target, source, &guard)?;
        self.resolve_at(&frames, target_id, source_id, At::Latest, &guard)
    }

    /// The frames the lookup from `source` to `target` at `at` passes through, from `source`
    /// up to the common ancestor and down to `target`, both included.
    ///
    /// ```
    /// use frametree::{At, Buffer, Se2, Stamp, StampedTransform};
    /// let buffer = Buffer::new();
    /// for (parent, child) in [("map", "odom"), ("odom", "base"), ("map", "dock")] {
    ///     buffer.insert_static(StampedTransform::new(parent, child, Stamp::ZERO, Se2::identity()))?;
    /// }
    /// assert_eq!(buffer.chain("dock", "base", At::Latest)?, ["base", "odom", "map", "dock"]);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// As [`Buffer::lookup`].
    pub fn chain(&self, target: &str, source: &str, at: At) -> Result<Vec<String>, LookupError> {
        let guard = epoch::pin();
        let (frames, target_id, source_id) = self.resolve(target, source, &guard)?;
        let stamp = self.resolve_at(&frames, target_id, source_id, at, &guard)?;
        if target_id == source_id {
            return Ok(vec![target.to_owned()]);
        }
        let mut visits = Visits {
            inner: AtStamp { stamp, guard: &guard },
            source: vec![source_id],
            target: vec![target_id],
        };
        let walked = walk(&frames, &mut visits, target_id, source_id)
            .map_err(|e| self.walk_error(&frames, e, target_id, source_id, stamp, &guard))?;
        let name = |id: &FrameId| frames.name(id.0).to_string();
        let up = visits.source[..=walked.source_steps].iter().map(name);
        let down_len =
            visits.target.iter().position(|f| *f == walked.ancestor).unwrap_or(visits.target.len());
        let down = visits.target[..down_len].iter().rev().map(name);
        Ok(up.chain(down).collect())
    }

    /// Validates and interns the two frames of a query.
    fn resolve<'g>(
        &'g self,
        target: &str,
        source: &str,
        guard: &'g Guard,
    ) -> Result<(Frames<'g>, FrameId, FrameId), LookupError> {
        for frame in [target, source] {
            frame::validate(frame)
                .map_err(|reason| LookupError::InvalidFrame { frame: frame.to_owned(), reason })?;
        }
        let frames = self.view(guard);
        let id = |frame: &str| {
            frames.id(frame).ok_or_else(|| LookupError::UnknownFrame { frame: frame.to_owned() })
        };
        if target == source {
            // Identity, even for a frame never seen: give it no id but the other's.
            let id = frames.id(target).unwrap_or(FrameId(u32::MAX));
            return Ok((frames, id, id));
        }
        let ids = (id(target)?, id(source)?);
        Ok((frames, ids.0, ids.1))
    }

    /// The stamp a query at `at` uses.
    fn resolve_at(
        &self,
        frames: &Frames<'_>,
        target: FrameId,
        source: FrameId,
        at: At,
        guard: &Guard,
    ) -> Result<Stamp, LookupError> {
        match at {
            At::Stamp(stamp) => Ok(stamp),
            At::Latest if target == source => Ok(match table_link(frames, source).map(|l| l.newest(guard)) {
                Some(Newest::Dynamic { stamp, .. }) => stamp,
                _ => Stamp::ZERO,
            }),
            At::Latest => {
                let walked = self.walk_newest(frames, target, source, guard)?;
                let lct = walked.source_acc.min(walked.target_acc);
                Ok(if lct == Stamp::MAX { Stamp::ZERO } else { lct })
            }
        }
    }

    /// The walk over the newest parents.
    fn walk_newest(
        &self,
        frames: &Frames<'_>,
        target: FrameId,
        source: FrameId,
        guard: &Guard,
    ) -> Result<Walked<Stamp>, LookupError> {
        walk(frames, &mut NewestStamps { guard }, target, source).map_err(|e| match e {
            WalkError::NotConnected { source_root, target_root } => {
                self.not_connected(frames, target, source, target_root, source_root)
            }
            WalkError::Loop { frame } => {
                LookupError::Loop { frame: frames.name(frame.0).to_string(), at: Stamp::MAX }
            }
            WalkError::Step(never) => match never {},
        })
    }

    /// `target_from_source` at `stamp`.
    #[inline]
    fn transform_at(
        &self,
        frames: &Frames<'_>,
        target: FrameId,
        source: FrameId,
        stamp: Stamp,
        guard: &Guard,
    ) -> Result<Se2, LookupError> {
        let walked = walk(frames, &mut AtStamp { stamp, guard }, target, source)
            .map_err(|e| self.walk_error(frames, e, target, source, stamp, guard))?;
        Ok(match walked.end {
            End::Identity => Se2::identity(),
            End::TargetIsAncestor => walked.source_acc,
            End::SourceIsAncestor => walked.target_acc.inverse(),
            End::Full => walked.target_acc.inv_mul(&walked.source_acc),
        })
    }

    /// Turns a failed walk at `stamp` into the error the user sees. A link without data is
    /// reported only if the frames are connected now: disconnected trees are `NotConnected`
    /// whatever the stamps.
    #[cold]
    fn walk_error(
        &self,
        frames: &Frames<'_>,
        error: WalkError<MissingAt>,
        target: FrameId,
        source: FrameId,
        stamp: Stamp,
        guard: &Guard,
    ) -> LookupError {
        match error {
            WalkError::NotConnected { source_root, target_root } => {
                match self.walk_newest(frames, target, source, guard) {
                    // Connected now, but not at `stamp` (a re-parent in between).
                    Ok(_) => self.not_connected(frames, target, source, target_root, source_root),
                    Err(e) => e,
                }
            }
            WalkError::Loop { frame } => {
                LookupError::Loop { frame: frames.name(frame.0).to_string(), at: stamp }
            }
            WalkError::Step(MissingAt { child, missing: Missing { kind, oldest, newest, parent } }) => {
                match self.walk_newest(frames, target, source, guard) {
                    Err(e) => e,
                    Ok(_) => LookupError::Extrapolation {
                        child: frames.name(child.0).to_string(),
                        parent: frames.name(parent).to_string(),
                        kind,
                        requested: stamp,
                        oldest,
                        newest,
                    },
                }
            }
        }
    }

    fn not_connected(
        &self,
        frames: &Frames<'_>,
        target: FrameId,
        source: FrameId,
        target_root: FrameId,
        source_root: FrameId,
    ) -> LookupError {
        LookupError::NotConnected {
            target: frames.name(target.0).to_string(),
            source: frames.name(source.0).to_string(),
            target_root: frames.name(target_root.0).to_string(),
            source_root: frames.name(source_root.0).to_string(),
        }
    }

    // --- issue 9 stopgap: replaced by the mirror branch's versions at merge ---

    /// Empties the link of `child`, static or dynamic, so the child becomes a root; whether
    /// it held something.
    pub fn remove_link(&self, child: &str) -> bool {
        let _lock = self.writer.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let w = WriteToken::new_under_lock();
        let frames = self.view(w.guard());
        let Some(id) = frames.id(child) else { return false };
        let link = frames.link(id);
        let summary = link.summary(w.guard());
        match link.newest_for_writer(&w) {
            Newest::Root => false,
            Newest::Dynamic { .. } => {
                link.clear_dynamic(&w);
                true
            }
            Newest::Static { parent } => {
                // Back to dynamic through one sample of the same value, then emptied.
                let (window, max) = (self.config.cache_duration, self.config.max_samples_per_link);
                link.insert_dynamic(&w, (summary.static_stamp, parent, &summary.value), window, max);
                link.clear_dynamic(&w);
                true
            }
        }
    }

    /// Drops the dynamic samples of `child`'s link (a static value stays); whether it held
    /// samples.
    pub fn clear_link(&self, child: &str) -> bool {
        let _lock = self.writer.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let w = WriteToken::new_under_lock();
        let frames = self.view(w.guard());
        let Some(id) = frames.id(child) else { return false };
        let link = frames.link(id);
        let held = matches!(link.newest_for_writer(&w), Newest::Dynamic { .. });
        link.clear_dynamic(&w);
        held
    }

    /// Empties every link, statics included.
    pub fn remove_all(&self) {
        let children: Vec<FrameName> = self.links().into_iter().map(|l| l.child).collect();
        for child in children {
            self.remove_link(&child);
        }
    }
}

fn table_link<'g>(frames: &Frames<'g>, id: FrameId) -> Option<&'g cache::Link> {
    (id.index() < frames.snapshot().len()).then(|| frames.link(id))
}
