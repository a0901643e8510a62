//! The frame graph: the table of interned frames and their links, and the one walk that every
//! query is built on (tf2's `walkToTopParent` with an accumulator).
//!
//! The walk climbs from the source towards its root, remembering each frame with what has been
//! accumulated so far, then climbs from the target until it meets a remembered frame: the
//! common ancestor. Links above the ancestor are never needed, so a link up there without data
//! does not fail the lookup. What is accumulated is up to the [`Accumulator`]: transforms at a
//! stamp (lookup), the newest stamps (latest common time), or visited frames (the chain).

use std::cell::Cell;
use std::ptr::NonNull;
use std::sync::atomic::{AtomicU32, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use crossbeam_epoch::{Atomic, Guard};
use rustc_hash::FxHasher;
use smallvec::SmallVec;

use super::link::{Missing, Newest, Store};
use super::storage::Storage;
use crate::frame::{FrameId, FrameName, same_name};
use crate::se2::Se2;
use crate::time::Stamp;

/// The interned frames and what each holds of its link (`E`: the storage's
/// [`Entry`](Storage::Entry)): append-only, so adding a frame costs O(1) (amortised).
///
/// A table has room for `entries.len()` frames. The writer (one at a time, under the buffer's
/// lock) fills entry `len`, indexes it, then publishes `len + 1` (`Release`); readers see only
/// entries below the `len` they loaded (`Acquire`) and find names through the index, whose
/// slots are set after their entry. When full, a table twice as large is built sharing the
/// entries (`Arc`), published in its place, and the old one freed once no reader holds it:
/// the copying is amortised to O(1) per frame.
pub(crate) struct Table<E> {
    entries: Box<[OnceLock<Arc<Entry<E>>>]>,
    /// Open addressing: `id + 1` of a frame, or 0 for an empty slot; twice as many slots as
    /// entries, so probes stay short.
    index: Box<[AtomicU32]>,
    len: AtomicUsize,
}

/// One frame: its name and its link (or what the storage keeps of it).
pub(crate) struct Entry<E> {
    name: FrameName,
    link: E,
}

/// Where the link of a frame is, kept by a remembered path ([`Graph::hint`]): for a buffer, its
/// frame's entry, so that following the path skips the frame table; empty for a graph with no
/// faster way than its lookup by id.
#[derive(Clone, Copy)]
pub(crate) struct Hint(Option<NonNull<()>>);

// SAFETY: a hint is an address only; it is dereferenced by `Graph::hinted_link`, whose caller
// promises that the graph it came from is the one reading it (and so still alive).
unsafe impl Send for Hint {}
// SAFETY: as for `Send`: nothing is reachable through a shared hint without that promise.
unsafe impl Sync for Hint {}

impl<E: Default> Default for Table<E> {
    fn default() -> Table<E> {
        Table::with_capacity(16)
    }
}

#[inline]
pub(crate) fn hash(name: &str) -> usize {
    use std::hash::{BuildHasher, BuildHasherDefault};
    BuildHasherDefault::<FxHasher>::default().hash_one(name) as usize
}

impl<E: Default> Table<E> {
    fn with_capacity(cap: usize) -> Table<E> {
        Table {
            entries: (0..cap).map(|_| OnceLock::new()).collect(),
            index: (0..cap * 2).map(|_| AtomicU32::new(0)).collect(),
            len: AtomicUsize::new(0),
        }
    }

    #[inline]
    pub(crate) fn id(&self, name: &str) -> Option<FrameId> {
        let mask = self.index.len() - 1;
        let mut slot = hash(name) & mask;
        loop {
            match self.index[slot].load(Ordering::Acquire) {
                0 => return None,
                v => {
                    let entry = self.entries[(v - 1) as usize].get()?;
                    if same_name(entry.name.as_str(), name) {
                        return Some(FrameId(v - 1));
                    }
                }
            }
            slot = (slot + 1) & mask;
        }
    }

    #[inline]
    pub(crate) fn len(&self) -> usize {
        self.len.load(Ordering::Acquire)
    }

    #[inline]
    fn entry(&self, id: u32) -> Option<&Entry<E>> {
        self.entries.get(id as usize).and_then(|e| e.get()).map(|e| &**e)
    }

    /// Every frame: its id, name and entry.
    pub(crate) fn iter(&self) -> impl Iterator<Item = (FrameId, &FrameName, &E)> {
        (0..self.len() as u32).filter_map(|i| self.entry(i).map(|e| (FrameId(i), &e.name, &e.link)))
    }

    /// Adds `name` (which must not be in it yet; writer only): its id, and the larger table
    /// to publish in this one's place when this one was full.
    pub(crate) fn add(&self, name: &str) -> (Option<Table<E>>, FrameId) {
        let len = self.len.load(Ordering::Relaxed);
        let entry = Arc::new(Entry { name: FrameName::new(name), link: E::default() });
        if len < self.entries.len() {
            self.place(len, entry);
            self.len.store(len + 1, Ordering::Release);
            return (None, FrameId(len as u32));
        }
        let grown = Table::with_capacity(self.entries.len() * 2);
        for i in 0..len {
            let e = self.entries[i].get().expect("entries below len are filled");
            grown.place(i, Arc::clone(e));
        }
        grown.place(len, entry);
        grown.len.store(len + 1, Ordering::Relaxed);
        (Some(grown), FrameId(len as u32))
    }

    /// Fills entry `id` and indexes it (writer only; `id` is not published yet).
    fn place(&self, id: usize, entry: Arc<Entry<E>>) {
        let mask = self.index.len() - 1;
        let mut slot = hash(&entry.name) & mask;
        let _ = self.entries[id].set(entry);
        while self.index[slot].load(Ordering::Relaxed) != 0 {
            slot = (slot + 1) & mask;
        }
        self.index[slot].store(id as u32 + 1, Ordering::Release);
    }
}

/// The frame table as one reader sees it: the table it loaded, moved on to the current one when
/// a link names a frame it does not hold. Tables only grow (ids never change), and a writer
/// publishes a new frame (in place, or in a larger table) before any link names it, so the
/// current table always covers every id a reader can have read from a link.
pub(crate) struct Frames<'g, S: Storage> {
    /// The buffer's id ([`Graph::owner`]).
    owner: u64,
    current: &'g Atomic<Table<S::Entry>>,
    storage: &'g S,
    guard: &'g Guard,
    table: Cell<&'g Table<S::Entry>>,
}

impl<'g, S: Storage> Frames<'g, S> {
    /// The frames of buffer `owner` (its id) as published now.
    #[inline]
    pub(crate) fn load(
        owner: u64,
        current: &'g Atomic<Table<S::Entry>>,
        storage: &'g S,
        guard: &'g Guard,
    ) -> Frames<'g, S> {
        Frames { owner, current, storage, guard, table: Cell::new(load(current, guard)) }
    }

    /// The table this view started from: what `id` and `iter` see.
    #[inline]
    pub(crate) fn snapshot(&self) -> &'g Table<S::Entry> {
        self.table.get()
    }

    #[inline]
    pub(crate) fn id(&self, name: &str) -> Option<FrameId> {
        self.table.get().id(name)
    }

    /// The entry of `id`: in the table this view holds, or else in the one published now.
    #[inline]
    fn entry(&self, id: u32) -> Option<&'g Entry<S::Entry>> {
        let table = self.table.get();
        if let Some(entry) = table.entry(id) {
            return Some(entry);
        }
        let fresh = load(self.current, self.guard);
        self.table.set(fresh);
        fresh.entry(id)
    }

    /// The link of `id` whose entry is `entry`.
    #[inline]
    pub(crate) fn link_of(&self, id: FrameId, entry: &'g S::Entry) -> S::Link<'g> {
        self.storage.link(id, entry, self.guard)
    }

    /// The link whose child is `id`, an id of this tree's own frame table (never one read from
    /// a link: [`Graph::link`] takes those).
    #[inline]
    pub(crate) fn link(&self, id: FrameId) -> S::Link<'g> {
        let entry = self.entry(id.0).expect("ids of the frame table are in it");
        self.link_of(id, &entry.link)
    }

    /// The name of `id`, or `None` for an id this tree does not know (a parent id read from a
    /// mirror's ring, which another process may have scribbled on).
    #[inline]
    pub(crate) fn name_ref(&self, id: u32) -> Option<&'g FrameName> {
        self.entry(id).map(|e| &e.name)
    }
}

/// What the one walk reads: the interned frames and each frame's link. A buffer's frames and a
/// mirror reader's view of the mapped region are two of these; every query is written once
/// over it.
pub(crate) trait Graph {
    /// A link as this graph stores it.
    type Link<'a>: Store
    where
        Self: 'a;

    /// Which graph this is, for the path cache: an id no other graph the same cache serves
    /// has (a buffer's id, unique in the process; a mirror reader's cache serves it alone).
    fn owner(&self) -> u64;

    /// Frames known to this view (every id below it has a name and a link).
    fn frame_count(&self) -> usize;
    /// The id of `name`, if known.
    fn id(&self, name: &str) -> Option<FrameId>;
    /// The name of frame `id`.
    fn name(&self, id: u32) -> FrameName;
    /// The link whose child is `id`, or `None` for an id this graph does not know.
    fn link(&self, id: FrameId) -> Option<Self::Link<'_>>;

    /// What a remembered path keeps to find the link of `id` (a frame this graph knows) again
    /// without a lookup by id.
    fn hint(&self, _id: FrameId) -> Hint {
        Hint(None)
    }

    /// The link whose child is `id`, through `hint`: [`Graph::link`] when the hint is empty.
    ///
    /// # Safety
    /// `hint` is what [`Graph::hint`] gave for `id` in a view of this same graph (one with
    /// the same [`Graph::owner`]).
    #[inline(always)]
    unsafe fn hinted_link(&self, id: FrameId, _hint: Hint) -> Option<Self::Link<'_>> {
        self.link(id)
    }

    /// The most steps a walk can take without repeating a frame.
    fn max_steps(&self) -> usize {
        self.frame_count() + 1
    }

    /// Whether no link's history names two parents now, so that the tree has one shape at
    /// every stamp (what lets a remembered path stand in for the walk: see `paths.rs`).
    fn uniform_history(&self) -> bool {
        false
    }
}

impl<'g, S: Storage> Graph for Frames<'g, S> {
    type Link<'a>
        = S::Link<'g>
    where
        Self: 'a;

    #[inline]
    fn owner(&self) -> u64 {
        self.owner
    }

    fn frame_count(&self) -> usize {
        self.table.get().len()
    }

    #[inline]
    fn id(&self, name: &str) -> Option<FrameId> {
        Frames::id(self, name)
    }

    fn name(&self, id: u32) -> FrameName {
        self.name_ref(id).cloned().unwrap_or_else(unknown_frame)
    }

    #[inline]
    fn link(&self, id: FrameId) -> Option<S::Link<'g>> {
        // Ids from links are always covered; an identity query may carry no id at all.
        self.entry(id.0).map(|e| self.link_of(id, &e.link))
    }

    fn hint(&self, id: FrameId) -> Hint {
        Hint(self.entry(id.0).map(|e| NonNull::from(e).cast()))
    }

    #[inline(always)]
    unsafe fn hinted_link(&self, id: FrameId, hint: Hint) -> Option<S::Link<'g>> {
        let Some(entry) = hint.0 else { return Graph::link(self, id) };
        // SAFETY: `hint` is `self.hint(id)` of a view of this buffer (the caller's promise: the
        // same owner, and an owner is one buffer's id, never reused), so it points at the
        // `Entry<S::Entry>` of `id` in its frame table. An entry lives as long as its buffer,
        // which outlives this view: tables only grow, each sharing (`Arc`) every entry of the
        // one it replaces, so the table published now holds it.
        let entry: &'g Entry<S::Entry> = unsafe { entry.cast().as_ref() };
        Some(self.link_of(id, &entry.link))
    }

    #[inline]
    fn uniform_history(&self) -> bool {
        self.storage.mixed_links().load(Ordering::Acquire) == 0
    }
}

/// The name given to a parent id the frame table does not hold (only a scribbled mirror ring
/// can hold one).
pub(crate) fn unknown_frame() -> FrameName {
    FrameName::new("?")
}

/// The published table.
pub(crate) fn load<'g, E>(current: &Atomic<Table<E>>, guard: &'g Guard) -> &'g Table<E> {
    // SAFETY: the table is never null, and a replaced table is freed through `defer_destroy`,
    // so it outlives every guard that could have loaded it.
    unsafe { current.load(Ordering::Acquire, guard).deref() }
}

/// How the path between target and source is shaped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum End {
    /// Target and source are the same frame.
    Identity,
    /// The target is an ancestor of the source: only the source side was walked.
    TargetIsAncestor,
    /// The source is an ancestor of the target: only the target side was walked.
    SourceIsAncestor,
    /// Both sides were walked up to a common ancestor below both.
    Full,
}

/// Which side of the path a step is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Side {
    Source,
    Target,
}

/// What one walk accumulates along each side of the path.
pub(crate) trait Accumulator {
    /// The value accumulated from a side's start frame up to the current frame.
    type Acc: Copy;
    /// Why a step failed.
    type Error;

    /// The value at a side's start frame.
    fn start(&self) -> Self::Acc;

    /// Steps up from `frame` through its link: its parent and the value accumulated up to the
    /// parent, or `None` when `frame` is a root.
    fn step<L: Store>(
        &mut self,
        side: Side,
        frame: FrameId,
        link: &L,
        acc: Self::Acc,
    ) -> Result<Option<(FrameId, Self::Acc)>, Self::Error>;
}

/// One step of a side: through the frame's link, or none at a frame the graph does not know
/// (a root).
#[inline(always)]
fn step<G: Graph, A: Accumulator>(
    frames: &G,
    acc: &mut A,
    side: Side,
    frame: FrameId,
    value: A::Acc,
) -> Result<Option<(FrameId, A::Acc)>, A::Error> {
    match frames.link(frame) {
        Some(link) => acc.step(side, frame, &link, value),
        None => Ok(None),
    }
}

/// A finished walk: its shape, the common ancestor, and what each side accumulated from its
/// start frame up to the ancestor.
pub(crate) struct Walked<A> {
    pub(crate) end: End,
    pub(crate) ancestor: FrameId,
    pub(crate) source_acc: A,
    pub(crate) target_acc: A,
    /// How many links the source side crossed to reach the ancestor.
    pub(crate) source_steps: usize,
}

/// Why a walk did not meet.
pub(crate) enum WalkError<E> {
    /// The two sides reached different roots.
    NotConnected { source_root: FrameId, target_root: FrameId },
    /// A step failed on a link the path needs (or might need: the source side stopped there).
    Step(E),
    /// More steps than there are frames: the parents form a loop.
    Loop { frame: FrameId },
}

/// The one walk from `source` and `target` to their common ancestor.
#[inline]
pub(crate) fn walk<G: Graph, A: Accumulator>(
    frames: &G,
    acc: &mut A,
    target: FrameId,
    source: FrameId,
) -> Result<Walked<A::Acc>, WalkError<A::Error>> {
    let start = acc.start();
    if target == source {
        return Ok(Walked {
            end: End::Identity,
            ancestor: source,
            source_acc: start,
            target_acc: start,
            source_steps: 0,
        });
    }

    // Source side: up to the root, or to the first link without data (kept as `stuck`: it
    // matters only if the target side does not meet the source side below it).
    let mut chain: SmallVec<[(FrameId, A::Acc); 32]> = SmallVec::new();
    let mut stuck = None;
    let (mut frame, mut value) = (source, start);
    loop {
        chain.push((frame, value));
        if frame == target {
            let source_steps = chain.len() - 1;
            return Ok(Walked {
                end: End::TargetIsAncestor,
                ancestor: target,
                source_acc: value,
                target_acc: start,
                source_steps,
            });
        }
        if chain.len() > frames.max_steps() {
            return Err(WalkError::Loop { frame });
        }
        match step(frames, acc, Side::Source, frame, value) {
            Ok(Some((parent, up))) => (frame, value) = (parent, up),
            Ok(None) => break,
            Err(e) => {
                stuck = Some(e);
                break;
            }
        }
    }
    let source_root = frame;

    // Target side: up until a frame of the source chain.
    let (mut frame, mut value) = (target, start);
    let mut steps = 0;
    while steps <= frames.max_steps() {
        steps += 1;
        if let Some(i) = chain.iter().position(|(f, _)| *f == frame) {
            let end = if i == 0 { End::SourceIsAncestor } else { End::Full };
            return Ok(Walked {
                end,
                ancestor: frame,
                source_acc: chain[i].1,
                target_acc: value,
                source_steps: i,
            });
        }
        match step(frames, acc, Side::Target, frame, value) {
            Ok(Some((parent, up))) => (frame, value) = (parent, up),
            Ok(None) => {
                return Err(match stuck {
                    Some(e) => WalkError::Step(e),
                    None => WalkError::NotConnected { source_root, target_root: frame },
                });
            }
            Err(e) => return Err(WalkError::Step(e)),
        }
    }
    Err(WalkError::Loop { frame })
}

/// Composes transforms at one stamp: the lookup.
pub(crate) struct AtStamp {
    pub(crate) stamp: Stamp,
}

/// A link without data at the stamp: its child, and what it holds.
pub(crate) struct MissingAt {
    pub(crate) child: FrameId,
    pub(crate) missing: Missing,
}

impl Accumulator for AtStamp {
    /// `frame_from_start` where `frame` is the current frame of the side.
    type Acc = Se2;
    type Error = MissingAt;

    #[inline]
    fn start(&self) -> Se2 {
        Se2::identity()
    }

    #[inline(always)]
    fn step<L: Store>(
        &mut self,
        _: Side,
        frame: FrameId,
        link: &L,
        acc: Se2,
    ) -> Result<Option<(FrameId, Se2)>, MissingAt> {
        match link.sample_at(self.stamp) {
            Ok(Some((parent, parent_from_frame))) => Ok(Some((FrameId(parent), parent_from_frame * acc))),
            Ok(None) => Ok(None),
            Err(missing) => Err(MissingAt { child: frame, missing }),
        }
    }
}

/// Follows the newest parents and keeps the minimum newest stamp of the dynamic links: the
/// latest common time, and the shape of the tree now.
pub(crate) struct NewestStamps;

impl Accumulator for NewestStamps {
    /// The minimum newest stamp so far (`Stamp::MAX` while only static links were crossed).
    type Acc = Stamp;
    type Error = std::convert::Infallible;

    #[inline]
    fn start(&self) -> Stamp {
        Stamp::MAX
    }

    fn step<L: Store>(
        &mut self,
        _: Side,
        _: FrameId,
        link: &L,
        acc: Stamp,
    ) -> Result<Option<(FrameId, Stamp)>, Self::Error> {
        Ok(match link.newest() {
            Newest::Root => None,
            Newest::Static { parent } => Some((FrameId(parent), acc)),
            Newest::Dynamic { parent, stamp } => Some((FrameId(parent), acc.min(stamp))),
        })
    }
}

/// Wraps another accumulator and records the frames each side visits: the frame chain.
pub(crate) struct Visits<A> {
    pub(crate) inner: A,
    pub(crate) source: Vec<FrameId>,
    pub(crate) target: Vec<FrameId>,
}

impl<A: Accumulator> Accumulator for Visits<A> {
    type Acc = A::Acc;
    type Error = A::Error;

    #[inline]
    fn start(&self) -> A::Acc {
        self.inner.start()
    }

    fn step<L: Store>(
        &mut self,
        side: Side,
        frame: FrameId,
        link: &L,
        acc: A::Acc,
    ) -> Result<Option<(FrameId, A::Acc)>, A::Error> {
        let up = self.inner.step(side, frame, link, acc)?;
        if let Some((parent, _)) = up {
            match side {
                Side::Source => self.source.push(parent),
                Side::Target => self.target.push(parent),
            }
        }
        Ok(up)
    }
}

/// Whether `from` reaches `to` by following the newest parents (the loop check of inserts).
pub(crate) fn reaches<G: Graph>(frames: &G, from: FrameId, to: FrameId) -> bool {
    let mut frame = from;
    for _ in 0..=frames.max_steps() {
        if frame == to {
            return true;
        }
        match frames.link(frame).and_then(|l| l.newest().parent()) {
            Some(parent) => frame = FrameId(parent),
            None => return false,
        }
    }
    true
}
