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
//! So a cached answer is the walk's answer bit for bit: the same links, read by the same
//! accumulator steps in the same order. A path is frame ids, meaningful only in the graph it
//! was found in: it is followed only there (the owner check of [`Paths::get`]).

use std::cell::Cell;

use smallvec::SmallVec;

use super::graph::{Accumulator, End, Graph, NewestStamps, Side, Visits, Walked, hash, walk};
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
    ancestor: FrameId,
    /// The links the source side crosses, from the source up: each child frame with the
    /// parent its link must lead to (the last one's is the ancestor).
    source_side: SmallVec<[Step; 8]>,
    /// The same on the target side.
    target_side: SmallVec<[Step; 8]>,
    /// Followed since another pair last wanted its slot: such a path is spared once (a pair
    /// asked all the time keeps its slot; two pairs sharing one slot do not evict each other
    /// on every lookup, each paying a walk to remember its path).
    used: Cell<bool>,
}

/// One link of a remembered path: its child frame, and the parent it leads to.
#[derive(Clone, Copy)]
struct Step {
    frame: FrameId,
    parent: FrameId,
}

/// The steps through the first `n` frames of a side's visits (each frame's parent being the
/// next one visited, the last one's the ancestor).
fn steps(visits: &[FrameId], n: usize, ancestor: FrameId) -> SmallVec<[Step; 8]> {
    (0..n)
        .map(|i| Step { frame: visits[i], parent: visits.get(i + 1).copied().unwrap_or(ancestor) })
        .collect()
}

/// Remembered paths, one per slot, each for the graph its `owner` names: a path is followed
/// only in the graph it was found in.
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

fn slot_of(owner: u64, target: &str, source: &str) -> usize {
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
        let is = |p: &&Path| {
            p.owner == owner && same_name(p.target.as_str(), target) && same_name(p.source.as_str(), source)
        };
        let last = self.last.get() % SLOTS;
        let path = match self.slots[last].as_ref().filter(is) {
            Some(path) => path,
            None => {
                let slot = slot_of(owner, target, source);
                let path = self.slots[slot].as_ref().filter(is)?;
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
    pub(crate) fn record<G: Graph>(&mut self, frames: &G, owner: u64, (target, source): (FrameId, FrameId)) {
        if target == source || !frames.uniform_history() {
            return;
        }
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
            source_side: steps(&visits.source, walked.source_steps, walked.ancestor),
            target_side: steps(&visits.target, down, walked.ancestor),
            used: Cell::new(true),
        });
    }
}

/// The walk along a remembered path: what the one walk would give, or `None` when a step does
/// not lead where the path says (the caller then walks).
#[inline]
pub(crate) fn walk_path<G: Graph, A: Accumulator>(
    frames: &G,
    acc: &mut A,
    path: &Path,
) -> Option<Walked<A::Acc>> {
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
    for &Step { frame, parent: next } in steps {
        let link = frames.link(frame)?;
        match acc.step(side, frame, &link, value) {
            Ok(Some((parent, up))) if parent == next => value = up,
            _ => return None,
        }
    }
    Some(value)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::buffer::query;
    use crate::{At, Buffer, BufferConfig, LookupError, Se2, Stamp, StampedTransform};
    use std::time::Duration;

    /// A small deterministic generator (the test must not depend on a seed it cannot print).
    struct Lcg(u64);

    impl Lcg {
        fn below(&mut self, n: u64) -> u64 {
            self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 33) % n
        }
    }

    fn bits(
        r: &Result<StampedTransform, LookupError>,
    ) -> Result<(String, String, i64, [u64; 5]), LookupError> {
        r.clone().map(|t| {
            let v = t.transform;
            let b = [v.x(), v.y(), v.cos(), v.sin(), v.theta()].map(f64::to_bits);
            (t.parent.to_string(), t.child.to_string(), t.stamp.as_nanos(), b)
        })
    }

    /// Random trees under re-parenting, out-of-order stamps, statics, clears and removals:
    /// wherever a remembered path is followed, its answer is the walk's, bit for bit; and the
    /// cached `lookup` always answers as a lookup with an empty cache does.
    #[test]
    fn a_remembered_path_answers_as_the_walk_does_bit_for_bit() {
        const FRAMES: u64 = 8;
        let config = BufferConfig { cache_duration: Duration::from_nanos(12_000), max_samples_per_link: 16 };
        let (mut followed, mut compared) = (0, 0);
        let mut answered = 0;
        for seed in 0..40 {
            let mut rng = Lcg(seed);
            let buffer = Buffer::with_config(config);
            let mut warm = Paths::new();
            let mut stamp = 0i64;
            for _ in 0..300 {
                let child = format!("f{}", rng.below(FRAMES));
                let parent = format!("f{}", rng.below(FRAMES));
                let value = Se2::new(
                    rng.below(100) as f64 / 7.0,
                    rng.below(100) as f64 / 9.0,
                    rng.below(629) as f64 / 100.0 - std::f64::consts::PI,
                );
                let link_parent = buffer.links().into_iter().find(|l| l.child == child).map(|l| l.parent);
                let same_parent = link_parent.map_or(parent.clone(), |p| p.to_string());
                let earlier = Stamp::from_nanos(stamp - rng.below(12_000) as i64);
                match rng.below(60) {
                    0 => {
                        drop(buffer.insert_static(StampedTransform::new(&parent, &child, Stamp::ZERO, value)))
                    }
                    1 => drop(buffer.clear_link(&child)),
                    2 => drop(buffer.remove_link(&child)),
                    // Re-parenting: now, or in the past (out of order), mixing the history.
                    3 => {
                        stamp += 1_000;
                        drop(buffer.insert(StampedTransform::new(
                            &parent,
                            &child,
                            Stamp::from_nanos(stamp),
                            value,
                        )));
                    }
                    4 => drop(buffer.insert(StampedTransform::new(&parent, &child, earlier, value))),
                    // Out of order, or a repeated stamp, with the link's parent.
                    5..=10 => {
                        drop(buffer.insert(StampedTransform::new(&same_parent, &child, earlier, value)))
                    }
                    // Mostly: the next sample of a link, keeping its parent.
                    _ => {
                        stamp += 1_000;
                        let at = Stamp::from_nanos(stamp);
                        drop(buffer.insert(StampedTransform::new(&same_parent, &child, at, value)));
                    }
                }
                for _ in 0..6 {
                    let (target, source) =
                        (format!("f{}", rng.below(FRAMES)), format!("f{}", rng.below(FRAMES)));
                    let at = match rng.below(3) {
                        0 => At::Latest,
                        _ => At::Stamp(Stamp::from_nanos(stamp - rng.below(14_000) as i64)),
                    };
                    let guard = crossbeam_epoch::pin();
                    let view = buffer.view(&guard);
                    let walked = query::lookup(&view, (&mut Paths::new(), 7), &target, &source, at);
                    if walked.is_ok() && target != source && view.uniform_history() {
                        answered += 1;
                    }
                    if let Some(found) = query::lookup_remembered(&view, &warm, 7, &target, &source, at) {
                        assert_eq!(bits(&Ok(found)), bits(&walked), "{target} <- {source} at {at:?}");
                        followed += 1;
                    }
                    let cached = query::lookup(&view, (&mut warm, 7), &target, &source, at);
                    assert_eq!(bits(&cached), bits(&walked), "{target} <- {source} at {at:?}");
                    compared += 1;
                }
            }
        }
        eprintln!(
            "{followed} of {answered} answered lookups followed a remembered path ({compared} compared)"
        );
        // The test means something only if paths were followed often: a good part of the
        // lookups that succeed while histories are uniform (56 pairs share 64 slots here).
        assert!(
            followed > answered / 3,
            "only {followed} of {answered} answered lookups (of {compared}) followed a remembered path"
        );
    }

    #[test]
    fn two_pairs_of_one_slot_do_not_evict_each_other_on_every_lookup() {
        let buffer = Buffer::new();
        for i in 1..200 {
            let (parent, child) = (format!("f{}", i - 1), format!("f{i}"));
            buffer
                .insert_static(StampedTransform::new(&parent, &child, Stamp::ZERO, Se2::identity()))
                .unwrap();
        }
        // Two pairs that share a slot.
        let pairs: Vec<(String, String)> = (1..200).map(|i| ("f0".to_owned(), format!("f{i}"))).collect();
        let slot = |p: &(String, String)| slot_of(1, &p.0, &p.1);
        let a = &pairs[0];
        let b = pairs[1..].iter().find(|p| slot(p) == slot(a)).expect("two pairs of one slot among 199");
        let guard = crossbeam_epoch::pin();
        let view = buffer.view(&guard);
        let mut paths = Paths::new();
        let ask = |paths: &mut Paths, (t, s): &(String, String)| {
            query::lookup(&view, (paths, 1), t, s, At::Latest).unwrap();
        };
        ask(&mut paths, a);
        // `a` is asked (a hit, through `get`) between every two lookups of `b`: it keeps the
        // slot, and `b` walks.
        for _ in 0..5 {
            ask(&mut paths, b);
            assert!(paths.get(1, &a.0, &a.1).is_some(), "a kept its slot");
        }
        // Once `a` is no longer asked, `b` takes the slot on its second miss.
        ask(&mut paths, b);
        ask(&mut paths, b);
        assert!(paths.get(1, &b.0, &b.1).is_some() && paths.get(1, &a.0, &a.1).is_none());
    }

    #[test]
    fn a_re_parented_link_is_walked_again_and_its_new_path_remembered() {
        let buffer = Buffer::new();
        let s = Stamp::from_nanos;
        for (parent, child) in [("map", "odom"), ("map", "dock")] {
            buffer
                .insert_static(StampedTransform::new(parent, child, s(0), Se2::new(1.0, 0.0, 0.0)))
                .unwrap();
        }
        buffer.insert(StampedTransform::new("odom", "base", s(10), Se2::new(1.0, 0.0, 0.0))).unwrap();
        let guard = crossbeam_epoch::pin();
        let mut paths = Paths::new();
        let view = buffer.view(&guard);
        query::lookup(&view, (&mut paths, 1), "map", "base", At::Latest).unwrap();
        assert_eq!(paths.get(1, "map", "base").unwrap().source_side.len(), 2);
        // The base docks: from now on its parent is the dock. Its history names two parents,
        // so no remembered path is followed until the old parent's samples are gone.
        buffer.insert(StampedTransform::new("dock", "base", s(20), Se2::new(0.5, 0.0, 0.0))).unwrap();
        assert!(!view.uniform_history());
        let t = query::lookup(&view, (&mut paths, 1), "map", "base", At::Stamp(s(20))).unwrap();
        assert!(t.transform.approx_eq(&Se2::new(1.5, 0.0, 0.0), 1e-12));
        let t = query::lookup(&view, (&mut paths, 1), "map", "base", At::Stamp(s(10))).unwrap();
        assert!(t.transform.approx_eq(&Se2::new(2.0, 0.0, 0.0), 1e-12));
        // Once the old sample is pruned the history is uniform again, and the new path is
        // remembered.
        buffer
            .insert(StampedTransform::new("dock", "base", s(20 + 11_000_000_000), Se2::identity()))
            .unwrap();
        assert!(view.uniform_history());
        query::lookup(&view, (&mut paths, 1), "map", "base", At::Latest).unwrap();
        let path = paths.get(1, "map", "base").unwrap();
        assert_eq!(path.source_side.len(), 2);
        assert_eq!(path.ancestor, view.id("map").unwrap());
    }
}
