//! One link's history: the samples of `parent_from_child` for one child frame.
//!
//! A link is either **static** (one value, valid at every stamp) or **dynamic** (a sorted ring
//! of stamped samples, bounded by age and by count). The kind is a tag inside the same record
//! rather than two types behind a pointer, so that switching kinds ("the latest call decides")
//! is one write that readers see whole.
//!
//! # Concurrency: a seqlock per link
//! Readers never write shared memory: a reader loads the link's sequence number, copies what it
//! needs with relaxed atomic loads, and checks that the number did not move; if a writer was in
//! between, it simply reads again. So readers never block each other or the writer, and never
//! see a torn sample. Writers are serialised by the buffer's writer lock (a [`WriteToken`]
//! proves it is held). Every field is an atomic, so a racing read is a stale value, never
//! undefined behaviour; anything computed from it (indices) is clamped before use.
//!
//! # Storage: one reader and one writer for two homes
//! The cells of a link ([`LinkCells`]: sequence, kind, head, length, counters, the static
//! sample) and its ring of [`Slot`]s are reached through [`Store`], and every read and write
//! (the seqlock, the search, interpolation, pruning) is written once over it. Two stores exist:
//! [`HeapLink`], the in-process buffer's, whose ring is replaced when it grows (doubling, up to
//! the count bound; the outgrown one is freed through `crossbeam-epoch` once no reader can still
//! hold it), and [`FixedLink`], a link laid out inline in a mapped region (the shared-memory
//! mirror) with a ring as large as the count bound, which never moves. A heap ring only grows:
//! a cleared link keeps its ring for the samples to come. That is what lets a reader load the
//! ring's pointer and capacity as two words (see [`Link`]): one indirection fewer per link than
//! a pointer to a header holding both. The daemon applies each accepted change to both stores
//! with the same code, so the two hold the same samples bit for bit.

use crossbeam_epoch::Guard;
use std::sync::atomic::{
    AtomicBool, AtomicI64, AtomicPtr, AtomicU32, AtomicU64, AtomicUsize, Ordering, fence,
};
use std::time::Duration;

use crate::error::Extrapolation;
use crate::se2::Se2;
use crate::time::Stamp;

/// Proof that the caller holds the buffer's writer lock: only one writer mutates links.
pub(crate) struct WriteToken(());

impl WriteToken {
    /// Only the buffer makes one, while it holds its writer lock.
    pub(crate) fn new_under_lock() -> WriteToken {
        WriteToken(())
    }

    /// The guard writers load shared pointers with: none. Only writers ever retire a table or
    /// a ring, and they hold the lock this token proves, so nothing a writer loads can be
    /// freed while it uses it; the pin is saved on every insert. Retiring pins (through
    /// `reader::with`).
    pub(crate) fn guard(&self) -> &'static Guard {
        // SAFETY: see above: under the writer lock no loaded pointer can be retired by anyone.
        unsafe { crossbeam_epoch::unprotected() }
    }
}

/// The capacity a ring starts with when its first sample arrives.
const INITIAL_CAPACITY: usize = 4;

const KIND_DYNAMIC: u64 = 0;
const KIND_STATIC: u64 = 1;

/// A transform stored as five `f64` bit patterns: x, y, cos θ, sin θ, θ.
#[derive(Default)]
#[repr(C)]
pub(crate) struct AtomicSe2([AtomicU64; 5]);

impl AtomicSe2 {
    #[inline]
    fn load(&self) -> [u64; 5] {
        let [a, b, c, d, e] = &self.0;
        [
            a.load(Ordering::Relaxed),
            b.load(Ordering::Relaxed),
            c.load(Ordering::Relaxed),
            d.load(Ordering::Relaxed),
            e.load(Ordering::Relaxed),
        ]
    }

    fn store(&self, bits: [u64; 5]) {
        for (cell, v) in self.0.iter().zip(bits) {
            cell.store(v, Ordering::Relaxed);
        }
    }
}

fn to_bits(t: &Se2) -> [u64; 5] {
    [t.x().to_bits(), t.y().to_bits(), t.cos().to_bits(), t.sin().to_bits(), t.theta().to_bits()]
}

#[inline]
fn from_bits(b: [u64; 5]) -> Se2 {
    let [x, y, c, s, theta] = b.map(f64::from_bits);
    // The parts agreed when stored; keep them bit for bit.
    Se2::from_parts_unchecked(x, y, c, s, theta)
}

/// One stored sample: 56 bytes, the same in memory and in the mirror's region.
#[derive(Default)]
#[repr(C)]
pub(crate) struct Slot {
    stamp: AtomicI64,
    parent: AtomicU32,
    value: AtomicSe2,
}

fn new_ring(cap: usize) -> Box<[Slot]> {
    (0..cap).map(|_| Slot::default()).collect()
}

/// A raw sample copied out of a link: stamp, parent id, value bits.
#[derive(Clone, Copy)]
pub(crate) struct RawSample {
    pub(crate) stamp: Stamp,
    pub(crate) parent: u32,
    bits: [u64; 5],
}

impl RawSample {
    pub(crate) fn value(&self) -> Se2 {
        from_bits(self.bits)
    }
}

/// What a link says about one stamp: its parent and `parent_from_child` there (`None` at a
/// root), or why it has no data there.
pub(crate) type Sampled = Result<Option<(u32, Se2)>, Missing>;

/// Why a link has no data at a stamp.
#[derive(Clone, Copy)]
pub(crate) struct Missing {
    pub(crate) kind: Extrapolation,
    pub(crate) oldest: Stamp,
    pub(crate) newest: Stamp,
    /// The parent of the newest sample.
    pub(crate) parent: u32,
}

/// The newest state of a link: what the tree looks like now.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Newest {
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
pub(crate) struct Summary {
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

/// The fixed part of one link: the sequence number, the kind, where the ring's samples are,
/// the counters and the static sample. Laid out the same on the heap and in the mirror.
#[derive(Default)]
#[repr(C)]
pub(crate) struct LinkCells {
    /// Even: stable; odd: a writer is in the middle of a change.
    seq: AtomicU64,
    kind: AtomicU64,
    head: AtomicU64,
    len: AtomicU64,
    inserts: AtomicU64,
    pruned: AtomicU64,
    /// The newest stamp at which the ring's parent may change (the newer sample of two
    /// neighbours with different parents), biased so that zeroed memory means none
    /// ([`biased`]): while the oldest sample held is older than it, the history may name two
    /// parents (see [`Store::is_mixed_for_writer`]). Only the writer reads it.
    mixed_until: AtomicU64,
    /// The stamps of the oldest and the newest sample held (valid while `len > 0`): a lookup
    /// finds where its stamp falls from these cells alone, without touching the ring's two
    /// ends (two pages fewer per link after a pause).
    oldest: AtomicI64,
    newest: AtomicI64,
    /// `(len - 1) / (newest - oldest)` as `f64` bits (valid while `len >= 2`): samples per
    /// nanosecond, if they were evenly spaced. A lookup's index guess multiplies by it, so the
    /// division is the writer's, once per insert, and not on each read's critical path.
    per_ns: AtomicU64,
    static_sample: Slot,
}

/// Where a link's cells and ring live. Every read and write of a link is a provided method,
/// written once over this.
pub(crate) trait Store {
    /// The link's fixed cells.
    fn cells(&self) -> &LinkCells;
    /// The ring as stored now (a power-of-two length, or empty).
    fn slots(&self) -> &[Slot];
    /// The most samples this storage can hold (a fixed ring cannot grow).
    fn max_capacity(&self) -> usize;
    /// Replaces the ring with a larger one (writer only, inside a write). A fixed ring keeps
    /// its storage and ignores this (its capacity covers the count bound, so it never grows).
    fn grow_ring(&self, ring: Box<[Slot]>);
    /// Whether a reader that found a write in progress `spins` times in a row gives up (and
    /// takes a possibly torn value, flagged): only where the writer is another process that
    /// may have died in the middle of a write.
    fn gives_up(&self, spins: u32) -> bool {
        let _ = spins;
        false
    }

    /// Runs `read` until it saw a state no writer touched meanwhile.
    #[inline(always)]
    fn read<R: Read>(&self, read: R) -> R::Out {
        let cells = self.cells();
        let mut spins = 0;
        loop {
            let before = cells.seq.load(Ordering::Acquire);
            let writing = before & 1 == 1;
            if writing {
                spins += 1;
                if !self.gives_up(spins) {
                    std::hint::spin_loop();
                    continue;
                }
            }
            let result = read.read(cells, &self.view());
            fence(Ordering::Acquire);
            if writing || cells.seq.load(Ordering::Relaxed) == before {
                return result;
            }
        }
    }

    /// The ring, head and length as currently stored; clamped so that even a racing read stays
    /// in bounds (the seqlock then discards it).
    #[inline(always)]
    fn view(&self) -> View<'_> {
        let slots = self.slots();
        let cells = self.cells();
        let len = (cells.len.load(Ordering::Relaxed) as usize).min(slots.len());
        View {
            slots,
            head: cells.head.load(Ordering::Relaxed) as usize,
            len,
            oldest: Stamp::from_nanos(cells.oldest.load(Ordering::Relaxed)),
            newest: Stamp::from_nanos(cells.newest.load(Ordering::Relaxed)),
            per_ns: f64::from_bits(cells.per_ns.load(Ordering::Relaxed)),
        }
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
        self.read(|cells: &LinkCells, view: &View<'_>| cells.newest_in(view))
    }

    /// A consistent summary for statistics.
    fn summary(&self) -> Summary {
        self.read(|cells: &LinkCells, view: &View<'_>| {
            let is_static = cells.is_static();
            Summary {
                newest: cells.newest_in(view),
                samples: if is_static { 1 } else { view.len },
                oldest: (!is_static && view.len > 0).then(|| view.stamp(0)),
                static_stamp: cells.static_raw().stamp,
                value: if is_static {
                    cells.static_raw().value()
                } else if view.len > 0 {
                    view.raw(view.len - 1).value()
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
    fn newest_for_writer(&self, _w: &WriteToken) -> Newest {
        self.cells().newest_in(&self.view())
    }

    /// Makes the link static with `parent_from_child = value` (the stamp is kept for stats).
    fn set_static(&self, _w: &WriteToken, parent: u32, stamp: Stamp, value: &Se2) {
        let cells = self.cells();
        let seq = cells.begin_write();
        cells.kind.store(KIND_STATIC, Ordering::Relaxed);
        write_slot(&cells.static_sample, stamp, parent, value);
        cells.head.store(0, Ordering::Relaxed);
        cells.len.store(0, Ordering::Relaxed);
        cells.mixed_until.store(0, Ordering::Relaxed);
        bump(&cells.inserts, 1);
        cells.end_write(seq);
    }

    /// Drops the dynamic history (a static value stays); whether there was any.
    fn clear_dynamic(&self, _w: &WriteToken) -> bool {
        let cells = self.cells();
        if cells.is_static() || cells.len.load(Ordering::Relaxed) == 0 {
            return false;
        }
        let seq = cells.begin_write();
        cells.head.store(0, Ordering::Relaxed);
        cells.len.store(0, Ordering::Relaxed);
        cells.mixed_until.store(0, Ordering::Relaxed);
        cells.end_write(seq);
        true
    }

    /// Empties the link, static or dynamic, so that its child becomes a root; whether it held
    /// anything.
    fn remove(&self, _w: &WriteToken) -> bool {
        let cells = self.cells();
        let held = cells.is_static() || cells.len.load(Ordering::Relaxed) > 0;
        if !held {
            return false;
        }
        let seq = cells.begin_write();
        cells.kind.store(KIND_DYNAMIC, Ordering::Relaxed);
        cells.head.store(0, Ordering::Relaxed);
        cells.len.store(0, Ordering::Relaxed);
        cells.mixed_until.store(0, Ordering::Relaxed);
        cells.end_write(seq);
        true
    }

    /// Whether the history may name more than one parent (conservative: it may say so of a
    /// history that no longer does, never the reverse). While no link's does, the tree has the
    /// same shape at every stamp, so a path found once holds at every stamp until a link on it
    /// changes parent (which each step of a cached walk checks).
    fn is_mixed_for_writer(&self, _w: &WriteToken) -> bool {
        let cells = self.cells();
        let view = self.view();
        !cells.is_static()
            && view.len > 1
            && biased(view.stamp(0)) < cells.mixed_until.load(Ordering::Relaxed)
    }

    /// Stores a dynamic sample (the caller checked it is not too old), then prunes samples
    /// older than newest − `window` and beyond `max_samples`.
    #[inline]
    fn insert_dynamic(
        &self,
        _w: &WriteToken,
        sample: (Stamp, u32, &Se2),
        window: Duration,
        max_samples: usize,
    ) {
        let cells = self.cells();
        let (stamp, parent, value) = sample;
        let was_static = cells.is_static();
        let view = if was_static {
            View {
                slots: self.slots(),
                head: 0,
                len: 0,
                oldest: Stamp::ZERO,
                newest: Stamp::ZERO,
                per_ns: 0.0,
            }
        } else {
            self.view()
        };
        let pos = view.first_at_or_after(stamp);
        if pos < view.len && view.stamp(pos) == stamp {
            let seq = cells.begin_write();
            let older = (pos > 0).then(|| view.raw(pos - 1));
            let newer = (pos + 1 < view.len).then(|| view.raw(pos + 1));
            mark_parent_changes(cells, (stamp, parent), older, newer);
            write_slot(view.slot(pos), stamp, parent, value);
            bump(&cells.inserts, 1);
            cells.end_write(seq);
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
        let grown = (needed > view.slots.len()).then(|| {
            let ring = new_ring(needed.next_power_of_two().max(INITIAL_CAPACITY));
            for i in evict..view.len {
                copy_slot(view.slot(i), &ring[i - evict]);
            }
            ring
        });

        let seq = cells.begin_write();
        if was_static {
            cells.kind.store(KIND_DYNAMIC, Ordering::Relaxed);
            cells.mixed_until.store(0, Ordering::Relaxed);
        }
        let (head, len) = match grown {
            Some(ring) => {
                self.grow_ring(ring);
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
        let newest = stamp_of(at(len - 1));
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
        cells.end_write(seq);
    }
}

impl LinkCells {
    fn is_static(&self) -> bool {
        self.kind.load(Ordering::Relaxed) == KIND_STATIC
    }

    fn static_raw(&self) -> RawSample {
        raw(&self.static_sample)
    }

    fn newest_in(&self, view: &View<'_>) -> Newest {
        if self.is_static() {
            return Newest::Static { parent: self.static_sample.parent.load(Ordering::Relaxed) };
        }
        if view.len == 0 {
            return Newest::Root;
        }
        let newest = view.raw(view.len - 1);
        Newest::Dynamic { parent: newest.parent, stamp: newest.stamp }
    }

    fn begin_write(&self) -> u64 {
        let seq = self.seq.load(Ordering::Relaxed);
        self.seq.store(seq.wrapping_add(1), Ordering::Relaxed);
        fence(Ordering::Release);
        seq
    }

    fn end_write(&self, seq: u64) {
        self.seq.store(seq.wrapping_add(2), Ordering::Release);
    }
}

/// One link of the in-process buffer: its cells, and a ring on the heap that grows.
pub(crate) struct Link {
    cells: LinkCells,
    /// The ring's first slot and its capacity (a power of two; 0, with a dangling pointer,
    /// before the first sample). The writer stores the pointer, then the capacity; a reader
    /// loads the capacity, then the pointer, so the ring it gets holds at least that many
    /// slots: rings only grow, and an outgrown one is freed only once no reader can hold it.
    ring: AtomicPtr<Slot>,
    capacity: AtomicUsize,
}

impl Default for Link {
    fn default() -> Link {
        Link {
            cells: LinkCells::default(),
            ring: AtomicPtr::new(std::ptr::NonNull::dangling().as_ptr()),
            capacity: AtomicUsize::new(0),
        }
    }
}

/// Frees the ring that starts at `first` and holds `capacity` slots (a `Box<[Slot]>` leaked by
/// [`HeapLink::grow_ring`]).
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
        // SAFETY: `&mut self` means no reader or writer holds the link any more.
        unsafe { free_ring(*self.ring.get_mut(), *self.capacity.get_mut()) }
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
pub(crate) struct HeapLink<'g> {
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
        let capacity = self.link.capacity.load(Ordering::Acquire);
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

    fn grow_ring(&self, ring: Box<[Slot]>) {
        let link = self.link;
        let (old, old_capacity) = (link.ring.load(Ordering::Relaxed), link.capacity.load(Ordering::Relaxed));
        let capacity = ring.len();
        link.ring.store(Box::into_raw(ring).cast::<Slot>(), Ordering::Release);
        link.capacity.store(capacity, Ordering::Release);
        if old_capacity > 0 {
            super::reader::with(|guard, _| {
                // SAFETY: the old ring is unlinked; readers that loaded it hold a guard, and the
                // epoch frees it only once all of those are gone (on whichever thread: its
                // slots are atomics).
                unsafe { guard.defer_unchecked(move || free_ring(old, old_capacity)) };
                guard.flush();
            });
        }
    }
}

/// A link laid out in a mapped region: its cells and a ring of fixed, power-of-two capacity.
#[derive(Clone, Copy)]
pub(crate) struct FixedLink<'a> {
    cells: &'a LinkCells,
    slots: &'a [Slot],
    stalled: Option<&'a AtomicBool>,
}

/// Reads of a write in progress after which a reader of another process's link stops
/// waiting (yielding between them): far longer than any write, unless the writer died.
const STALL_SPINS: u32 = 100_000;

impl<'a> FixedLink<'a> {
    /// A link over `cells` and `slots` (whose length must be a power of two). A reader passes
    /// `stalled`: it is set when a read gave up on a write that never ended (the value read
    /// then is not to be trusted).
    pub(crate) fn new(
        cells: &'a LinkCells,
        slots: &'a [Slot],
        stalled: Option<&'a AtomicBool>,
    ) -> FixedLink<'a> {
        debug_assert!(slots.len().is_power_of_two());
        FixedLink { cells, slots, stalled }
    }
}

impl Store for FixedLink<'_> {
    #[inline(always)]
    fn cells(&self) -> &LinkCells {
        self.cells
    }

    #[inline(always)]
    fn slots(&self) -> &[Slot] {
        self.slots
    }

    fn max_capacity(&self) -> usize {
        self.slots.len()
    }

    fn grow_ring(&self, _: Box<[Slot]>) {}

    fn gives_up(&self, spins: u32) -> bool {
        let Some(stalled) = self.stalled else { return false };
        if spins.is_multiple_of(64) {
            // The writer may have been preempted in the middle of a write: let it run.
            std::thread::yield_now();
        }
        if spins >= STALL_SPINS {
            stalled.store(true, Ordering::Relaxed);
            return true;
        }
        false
    }
}

/// A consistent view of the dynamic ring, valid for one read attempt.
pub(crate) struct View<'a> {
    slots: &'a [Slot],
    head: usize,
    len: usize,
    /// The stamps at both ends (from the cells), valid while `len > 0`.
    oldest: Stamp,
    newest: Stamp,
    /// The cells' `per_ns`, valid while `len >= 2`.
    per_ns: f64,
}

impl View<'_> {
    fn slot(&self, i: usize) -> &Slot {
        &self.slots[(self.head + i) & (self.slots.len() - 1)]
    }

    fn stamp(&self, i: usize) -> Stamp {
        stamp_of(self.slot(i))
    }

    fn raw(&self, i: usize) -> RawSample {
        raw(self.slot(i))
    }

    /// What the dynamic ring holds at a `t` outside `oldest..newest` (or with fewer than two
    /// samples): nothing (a root), the newest sample at its own stamp, or no data.
    #[inline(always)]
    fn edge(&self, t: Stamp) -> Sampled {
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
        let parent = self.slot(self.len - 1).parent.load(Ordering::Relaxed);
        Err(Missing { kind, oldest: self.oldest, newest: self.newest, parent })
    }

    /// Where `t` would fall if the stamps were evenly spaced, from `into = t - oldest` (with
    /// `oldest <= t < newest`, and at least two samples): an index in `0..=len - 2`, the sample
    /// at or before `t`. Publishers mostly send at a steady rate, so this is mostly right;
    /// [`View::search_near`] finishes it when it is not.
    #[inline(always)]
    fn guess(&self, into: i64) -> usize {
        let len = self.len;
        // `into` is `t - oldest`, wrapping: the window keeps a link's span within an i64, so
        // only a read racing a write can overflow it (or find a `per_ns` of another state), and
        // then the guess is merely wrong (clamped, and searched from; the seqlock discards the
        // read). (Through i64: a usize converts to f64 in several instructions, an i64 in one.)
        let guess = into as f64 * self.per_ns;
        // Clamped to 0..=len - 2 as a float (a NaN, which only a racing read can make, goes to
        // 0), so that the conversion needs no checks of its own.
        let guess = if guess > 0.0 { guess } else { 0.0 };
        let last = (len as i64 - 2) as f64;
        let guess = if guess < last { guess } else { last };
        // SAFETY: `guess` is a number in 0..=len - 2 (not NaN), so it fits in an i64.
        unsafe { guess.to_int_unchecked::<i64>() as usize }
    }

    /// The index of the first sample newer than `t` (in `1..len`, clamped there should a
    /// racing write break the premise), when the `guess`ed sample (stamped `at`) and the next
    /// do not hold `t` between them: a binary search over the few samples beyond the guess, or
    /// over all of one side when the stamps are far from even.
    #[inline(always)]
    fn search_near(&self, guess: usize, at: Stamp, t: Stamp) -> usize {
        let len = self.len;
        let (mut lo, mut hi) = if at <= t { (guess + 1, len) } else { (0, guess) };
        // Nearly even: the answer is a few samples away.
        let (a, b) =
            if at <= t { (guess + 1, (guess + 4).min(len - 1)) } else { (guess.saturating_sub(3), guess) };
        if self.stamp(a) <= t && t < self.stamp(b) {
            (lo, hi) = (a + 1, b);
        }
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self.stamp(mid) <= t { lo = mid + 1 } else { hi = mid }
        }
        lo.clamp(1, len - 1)
    }

    /// The index of the first sample at or after `t`.
    fn first_at_or_after(&self, t: Stamp) -> usize {
        if self.len == 0 || self.stamp(self.len - 1) < t {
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

/// What [`Store::read`] runs on a consistent state of a link: a closure, or (where it must be
/// inlined: LLVM does not always inline a closure into its caller's loop, measured on the
/// lookup's) a type whose `read` is `#[inline(always)]`.
pub(crate) trait Read {
    type Out;
    fn read(&self, cells: &LinkCells, view: &View<'_>) -> Self::Out;
}

impl<F: Fn(&LinkCells, &View<'_>) -> T, T> Read for F {
    type Out = T;
    #[inline(always)]
    fn read(&self, cells: &LinkCells, view: &View<'_>) -> T {
        self(cells, view)
    }
}

/// The read of [`Store::sample_at`]: what the link holds at a stamp.
struct SampleAt(Stamp);

impl Read for SampleAt {
    type Out = Sampled;
    #[inline(always)]
    fn read(&self, cells: &LinkCells, view: &View<'_>) -> Sampled {
        let t = self.0;
        if cells.is_static() {
            let s = cells.static_raw();
            return Ok(Some((s.parent, s.value())));
        }
        // `t` inside the history, before its newest sample: the sample at `t`, or the two
        // around it. (`oldest <= t < newest` as one unsigned comparison of the wrapping
        // differences, exact since `oldest <= newest`; a racing read that breaks that is
        // discarded.)
        let into = t.as_nanos().wrapping_sub(view.oldest.as_nanos());
        let span = view.newest.as_nanos().wrapping_sub(view.oldest.as_nanos());
        if view.len >= 2 && (into as u64) < (span as u64) {
            let guess = view.guess(into);
            let (mut older, mut newer) = (view.slot(guess), view.slot(guess + 1));
            let (mut o, mut n) = (stamp_of(older), stamp_of(newer));
            // Evenly spaced stamps: the guess is right, and its two samples are the ones
            // around `t`.
            if !(o <= t && t < n) {
                let after = view.search_near(guess, o, t);
                (older, newer) = (view.slot(after - 1), view.slot(after));
                (o, n) = (stamp_of(older), stamp_of(newer));
            }
            return Ok(Some(at_or_between((older, o), (newer, n), t)));
        }
        view.edge(t)
    }
}

/// The link's value at `t` between `older` and the sample in `newer` (`older <= t < newer`),
/// with its parent: the older sample when the parent changes in between, else the
/// interpolation of the two. Of the newer sample only its stamp, parent, translation and angle
/// are read (its cosine and sine are not needed).
#[inline(always)]
fn between(older: RawSample, (newer, n): (&Slot, Stamp), t: Stamp) -> (u32, Se2) {
    let newer_parent = newer.parent.load(Ordering::Relaxed);
    if older.parent != newer_parent {
        return (older.parent, older.value());
    }
    let n = n.as_nanos();
    let [x, y, _, _, theta] = &newer.value.0;
    let newer_value = [x, y, theta].map(|v| f64::from_bits(v.load(Ordering::Relaxed)));
    // A racing write can make the span anything; the seqlock discards the result then.
    // older <= t < newer: while the span fits an i64, so does the time into it, and the
    // wrapping differences are the exact ones. The window (at most i64::MAX ns) keeps every
    // span of a link within an i64, so the i128 branch serves only a read racing a write
    // (discarded by the seqlock) and stays exact should that ever change.
    let (o, t) = (older.stamp.as_nanos(), t.as_nanos());
    let span = n.wrapping_sub(o);
    let ratio = if span > 0 {
        t.wrapping_sub(o) as f64 / span as f64
    } else {
        (i128::from(t) - i128::from(o)) as f64 / (i128::from(n) - i128::from(o)) as f64
    };
    (older.parent, older.value().interpolate_to(newer_value, ratio))
}

/// What a link holds at `t` from the two samples around it (`older <= t < newer`, their
/// stamps already read): the older one when it is at `t`, else [`between`] the two.
#[inline(always)]
fn at_or_between((older, o): (&Slot, Stamp), newer: (&Slot, Stamp), t: Stamp) -> (u32, Se2) {
    let older =
        RawSample { stamp: o, parent: older.parent.load(Ordering::Relaxed), bits: older.value.load() };
    if o == t {
        return (older.parent, older.value());
    }
    between(older, newer, t)
}

fn stamp_of(slot: &Slot) -> Stamp {
    Stamp::from_nanos(slot.stamp.load(Ordering::Relaxed))
}

fn raw(slot: &Slot) -> RawSample {
    RawSample { stamp: stamp_of(slot), parent: slot.parent.load(Ordering::Relaxed), bits: slot.value.load() }
}

fn write_slot(slot: &Slot, stamp: Stamp, parent: u32, value: &Se2) {
    slot.stamp.store(stamp.as_nanos(), Ordering::Relaxed);
    slot.parent.store(parent, Ordering::Relaxed);
    slot.value.store(to_bits(value));
}

fn copy_slot(from: &Slot, to: &Slot) {
    to.stamp.store(from.stamp.load(Ordering::Relaxed), Ordering::Relaxed);
    to.parent.store(from.parent.load(Ordering::Relaxed), Ordering::Relaxed);
    to.value.store(from.value.load());
}

/// Records where a sample `(stamp, parent)` placed between `older` and `newer` makes the
/// parent change (writer only).
fn mark_parent_changes(
    cells: &LinkCells,
    (stamp, parent): (Stamp, u32),
    older: Option<RawSample>,
    newer: Option<RawSample>,
) {
    let mut until = cells.mixed_until.load(Ordering::Relaxed);
    if older.is_some_and(|o| o.parent != parent) {
        until = until.max(biased(stamp));
    }
    if let Some(n) = newer.filter(|n| n.parent != parent) {
        until = until.max(biased(n.stamp));
    }
    cells.mixed_until.store(until, Ordering::Relaxed);
}

/// `(len - 1) / span`: samples per nanosecond of a ring of `len` samples over `span` ns if they
/// were evenly spaced (0 when there is no span to guess within).
fn per_ns(len: usize, span: i64) -> f64 {
    match len >= 2 && span > 0 {
        true => (len - 1) as f64 / span as f64,
        false => 0.0,
    }
}

/// A stamp as an unsigned number of the same order, [`Stamp::MIN`] being 0.
fn biased(stamp: Stamp) -> u64 {
    (stamp.as_nanos() as u64) ^ (1 << 63)
}

/// `counter += n` for a counter only the writer changes (no read-modify-write needed).
fn bump(counter: &AtomicU64, n: u64) {
    counter.store(counter.load(Ordering::Relaxed) + n, Ordering::Relaxed);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// In an evenly spaced history the index guess is the sample before `t`, with no search,
    /// everywhere between two samples (at a sample's own stamp it may be the one before,
    /// which the caller's check sends to the search); `per_ns` follows every insert.
    #[test]
    fn the_index_guess_of_evenly_spaced_samples_is_the_sample_before_t() {
        let (link, guard, w) = (Link::default(), crossbeam_epoch::pin(), WriteToken::new_under_lock());
        let store = link.at(&guard);
        let insert = |k: i64| {
            let sample = (Stamp::from_nanos(1_000 + 10_000 * k), 1, &Se2::identity());
            store.insert_dynamic(&w, sample, Duration::from_secs(1), 1_000);
        };
        insert(0);
        assert_eq!(store.view().per_ns, 0.0, "one sample: nothing to guess within");
        for k in 1..100 {
            insert(k);
            assert_eq!(store.view().per_ns, k as f64 / (10_000 * k) as f64);
        }
        let view = store.view();
        assert_eq!(view.len, 100);
        for k in 0..99 {
            for off in [1, 2, 5_000, 9_998, 9_999] {
                assert_eq!(view.guess(10_000 * k + off), k as usize, "k = {k}, off = {off}");
            }
            assert!((k.max(1) - 1..=k).contains(&(view.guess(10_000 * k) as i64)), "k = {k}");
        }
    }
}
