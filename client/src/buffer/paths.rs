//! The path cache behind [`lookup`](super::query::lookup): a node looks up the same pairs every
//! cycle, so the frames a pair's path crosses are remembered and followed again, without the
//! walk's search for the common ancestor, its frame-name lookups or its name checks.
//!
//! A remembered path is only a guess; every use proves it:
//! - it is followed only while no link's history names two parents
//!   ([`Graph::uniform_history`]): the tree then has the same shape at every stamp, and since
//!   inserts refuse loops in the newest shape, there is none at any stamp, so a path that
//!   still holds is the one the walk would find;
//! - each step checks that the link still leads to the next remembered frame; any other
//!   outcome (another parent, no data, an extrapolation) drops the guess, and the plain walk
//!   answers, errors included.
//!
//! Each step keeps the graph's hint to its link ([`Graph::hint`]: for a buffer, where the
//! frame's entry is), so that following it skips the frame table (BENCHMARKS.md, "One tree in
//! one place"). A hint is only valid in the graph it came from, which is why a path is
//! followed only there (the owner checks of [`Paths::get`] and [`walk_path`]).
//!
//! So a cached answer is the walk's answer bit for bit: the same links, read by the same
//! accumulator steps in the same order.

use std::cell::Cell;

use smallvec::SmallVec;

use super::graph::{Accumulator, End, Graph, Hint, NewestStamps, Side, Visits, Walked, hash, walk};
use crate::frame::{FrameId, FrameName, same_name};

/// How many pairs one cache remembers (a power of two; direct-mapped by the pair's hash).
const SLOTS: usize = 64;

/// The frames of one pair's path, as the walk found them.
pub(crate) struct Path {
    /// Which graph the path was found in (a buffer's id; a mirror reader's cache has one).
    owner: u64,
    pub(crate) target: FrameName,
    pub(crate) source: FrameName,
    end: End,
    pub(crate) ancestor: FrameId,
    /// The links the source side crosses, from the source up: each child frame with the
    /// parent its link must lead to (the last one's is the ancestor).
    pub(crate) source_side: SmallVec<[Step; 8]>,
    /// The same on the target side.
    target_side: SmallVec<[Step; 8]>,
    /// Followed since another pair last wanted its slot: such a path is spared once (a pair
    /// asked all the time keeps its slot; two pairs sharing one slot do not evict each other
    /// on every lookup, each paying a walk to remember its path).
    used: Cell<bool>,
}

impl Path {
    /// Whether this is the path of `(target, source)` in `owner`'s graph. Inlined: out of line
    /// it is a call on every lookup.
    #[inline(always)]
    fn is(&self, owner: u64, target: &str, source: &str) -> bool {
        self.owner == owner
            && same_name(self.target.as_str(), target)
            && same_name(self.source.as_str(), source)
    }
}

/// One link of a remembered path: its child frame, the graph's hint to its link, and the
/// parent it leads to.
#[derive(Clone, Copy)]
pub(crate) struct Step {
    frame: FrameId,
    link: Hint,
    parent: FrameId,
}

/// The steps through the first `n` frames of a side's visits (each frame's parent being the
/// next one visited, the last one's the ancestor).
fn steps<G: Graph>(frames: &G, visits: &[FrameId], n: usize, ancestor: FrameId) -> SmallVec<[Step; 8]> {
    (0..n)
        .map(|i| Step {
            frame: visits[i],
            link: frames.hint(visits[i]),
            parent: visits.get(i + 1).copied().unwrap_or(ancestor),
        })
        .collect()
}

/// Remembered paths, one per slot, each for the graph its `owner` names: a path is followed
/// only in the graph it was found in (what makes its hints safe to follow).
pub(crate) struct Paths {
    slots: [Option<Path>; SLOTS],
    /// The slot of the path followed last, tried before hashing the names: a node that looks
    /// up one pair in its loop skips the hash.
    last: Cell<usize>,
}

impl Default for Paths {
    fn default() -> Paths {
        Paths::new()
    }
}

pub(crate) fn slot_of(owner: u64, target: &str, source: &str) -> usize {
    let h = hash(target).rotate_left(17) ^ hash(source) ^ owner as usize;
    h.wrapping_mul(0x9e37_79b9_7f4a_7c15_u64 as usize) >> (usize::BITS - SLOTS.trailing_zeros())
}

impl Paths {
    /// An empty cache.
    pub(crate) const fn new() -> Paths {
        Paths { slots: [const { None }; SLOTS], last: Cell::new(0) }
    }

    /// The path remembered for `(target, source)` in `owner`'s graph.
    #[inline]
    pub(crate) fn get(&self, owner: u64, target: &str, source: &str) -> Option<&Path> {
        let last = self.last.get() % SLOTS;
        let path = match &self.slots[last] {
            Some(path) if path.is(owner, target, source) => path,
            _ => {
                let slot = slot_of(owner, target, source);
                let path = self.slots[slot].as_ref()?;
                if !path.is(owner, target, source) {
                    return None;
                }
                self.last.set(slot);
                path
            }
        };
        path.used.set(true);
        Some(path)
    }

    /// Finds and remembers the path between two distinct known frames, as the walk over the
    /// newest parents finds it (the shape at every stamp while the history is uniform; nothing
    /// is remembered while it is not).
    pub(crate) fn record<G: Graph>(&mut self, frames: &G, (target, source): (FrameId, FrameId)) {
        if target == source || !frames.uniform_history() {
            return;
        }
        let owner = frames.owner();
        let (target_name, source_name) = (frames.name(target.0), frames.name(source.0));
        let slot = slot_of(owner, target_name.as_str(), source_name.as_str());
        if let Some(other) = &self.slots[slot]
            && other.used.replace(false)
        {
            return;
        }
        let mut visits = Visits { inner: NewestStamps, source: vec![source], target: vec![target] };
        let Ok(walked) = walk(frames, &mut visits, target, source) else { return };
        let down = visits.target.iter().position(|f| *f == walked.ancestor).unwrap_or(visits.target.len());
        self.slots[slot] = Some(Path {
            owner,
            target: target_name,
            source: source_name,
            end: walked.end,
            ancestor: walked.ancestor,
            source_side: steps(frames, &visits.source, walked.source_steps, walked.ancestor),
            target_side: steps(frames, &visits.target, down, walked.ancestor),
            used: Cell::new(true),
        });
    }
}

/// The walk along a remembered path: what the one walk would give, or `None` when a step does
/// not lead where the path says (the caller then walks), or when `path` was found in another
/// graph.
#[inline]
pub(crate) fn walk_path<G: Graph, A: Accumulator>(
    frames: &G,
    acc: &mut A,
    path: &Path,
) -> Option<Walked<A::Acc>> {
    // Its hints are valid in the graph it was found in only.
    if path.owner != frames.owner() {
        return None;
    }
    let mut side = |side: Side, steps: &[Step]| match steps.is_empty() {
        true => Some(acc.start()),
        false => follow(frames, acc, side, steps),
    };
    let source_acc = side(Side::Source, &path.source_side)?;
    let target_acc = side(Side::Target, &path.target_side)?;
    Some(Walked {
        end: path.end,
        ancestor: path.ancestor,
        source_acc,
        target_acc,
        source_steps: path.source_side.len(),
    })
}

/// One side of a remembered path: the accumulator's steps through its links, each of which
/// must lead to the parent remembered.
#[inline(never)]
fn follow<G: Graph, A: Accumulator>(frames: &G, acc: &mut A, side: Side, steps: &[Step]) -> Option<A::Acc> {
    let mut value = acc.start();
    for &Step { frame, link, parent: next } in steps {
        // SAFETY: `link` is the hint `frames.hint(frame)` gave when the path was recorded, in
        // the graph of the path's owner, which is this one (`walk_path` checked).
        let link = unsafe { frames.hinted_link(frame, link) }?;
        match acc.step(side, frame, &link, value) {
            Ok(Some((parent, up))) if parent == next => value = up,
            _ => return None,
        }
    }
    Some(value)
}
