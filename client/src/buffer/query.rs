//! The queries (lookup, time travel, latest common time, the frame chain, the frame list),
//! written once over a [`Graph`]: the in-process buffer and the shared-memory mirror answer
//! them with this same code, so their answers (and errors) agree bit for bit.

use super::graph::{AtStamp, End, Graph, MissingAt, NewestStamps, Visits, WalkError, Walked, walk};
use super::link::{Missing, Newest, Store};
use super::paths::{Path, Paths, walk_path};
use crate::error::{Extrapolation, LookupError};
use crate::frame::{self, FrameId, FrameName};
use crate::se2::Se2;
use crate::stamped::StampedTransform;
use crate::time::{At, Stamp};

/// How often a lookup at [`At::Latest`] resolves the latest common time again when a writer
/// pruned it between resolving and reading.
const LATEST_RETRIES: u32 = 8;

/// `target_from_source` at `at`, as the [lookup](crate::TransformSource::lookup) documents it:
/// along the path `paths` remembers for the pair in this graph when it still holds, else
/// by the walk (remembering the path it found).
#[inline]
pub(crate) fn lookup<G: Graph>(
    frames: &G,
    paths: &mut Paths,
    target: &str,
    source: &str,
    at: At,
) -> Result<StampedTransform, LookupError> {
    if let Some(found) = lookup_remembered(frames, paths, target, source, at) {
        return Ok(found);
    }
    let (found, ids) = lookup_by_walk(frames, target, source, at)?;
    paths.record(frames, ids);
    Ok(found)
}

/// The lookup along the path remembered for the pair, or `None` when no path is remembered,
/// the history is not uniform, the path no longer holds or a link on it has no data at the
/// stamp (the walk then gives the answer or the error).
#[inline]
pub(crate) fn lookup_remembered<G: Graph>(
    frames: &G,
    paths: &Paths,
    target: &str,
    source: &str,
    at: At,
) -> Option<StampedTransform> {
    if !frames.uniform_history() {
        return None;
    }
    let path = paths.get(frames.owner(), target, source)?;
    let (stamp, transform) = lookup_on_path(frames, path, at)?;
    // The path's names are the ones asked (`get` compared them): copies of a fixed size.
    Some(StampedTransform { parent: path.target.clone(), child: path.source.clone(), stamp, transform })
}

/// `target_from_source` at each of two stamps, as two [`lookup`]s answer (the first failing
/// one's error): the pair's remembered path is found once and followed at both stamps; when
/// it does not hold at either, the two lookups answer.
#[inline]
pub(crate) fn lookup_pair<G: Graph>(
    frames: &G,
    paths: &mut Paths,
    target: &str,
    source: &str,
    stamps: [Stamp; 2],
) -> Result<[Se2; 2], LookupError> {
    if frames.uniform_history()
        && let Some(path) = paths.get(frames.owner(), target, source)
    {
        let at = |stamp| walk_path(frames, &mut AtStamp { stamp }, path).map(|walked| compose(&walked));
        if let Some(both) = at(stamps[0]).and_then(|first| Some([first, at(stamps[1])?])) {
            return Ok(both);
        }
    }
    let [first, second] = stamps.map(At::Stamp);
    Ok([
        lookup(frames, paths, target, source, first)?.transform,
        lookup(frames, paths, target, source, second)?.transform,
    ])
}

/// The lookup along `path`.
#[inline]
pub(crate) fn lookup_on_path<G: Graph>(frames: &G, path: &Path, at: At) -> Option<(Stamp, Se2)> {
    let stamp = match at {
        At::Stamp(stamp) => stamp,
        At::Latest => {
            let walked = walk_path(frames, &mut NewestStamps, path)?;
            let lct = walked.source_acc.min(walked.target_acc);
            if lct == Stamp::MAX { Stamp::ZERO } else { lct }
        }
    };
    let walked = walk_path(frames, &mut AtStamp { stamp }, path)?;
    Some((stamp, compose(&walked)))
}

/// The lookup by the walk, with the two frames' ids (for remembering the path). Out of line:
/// a pair's lookups mostly follow its remembered path, and the code a lookup crosses is kept
/// small for lookups after a pause, on cold caches.
#[inline(never)]
fn lookup_by_walk<G: Graph>(
    frames: &G,
    target: &str,
    source: &str,
    at: At,
) -> Result<(StampedTransform, (FrameId, FrameId)), LookupError> {
    let (target_id, source_id) = resolve(frames, target, source)?;
    let found = lookup_walking(frames, target_id, source_id, target, source, at)?;
    Ok((found, (target_id, source_id)))
}

/// The lookup by the walk, for resolved frames.
#[inline]
fn lookup_walking<G: Graph>(
    frames: &G,
    target_id: FrameId,
    source_id: FrameId,
    target: &str,
    source: &str,
    at: At,
) -> Result<StampedTransform, LookupError> {
    let mut attempts = 0;
    loop {
        let stamp = resolve_at(frames, target_id, source_id, at)?;
        match transform_at(frames, target_id, source_id, stamp) {
            Ok(transform) => {
                // The interned names: a fixed-size copy, no zeroing.
                let name = |id: FrameId, given: &str| match id.index() < frames.frame_count() {
                    true => frames.name(id.0),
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

/// tf2's time-travel lookup, as [`lookup_between`](crate::TransformSource::lookup_between).
pub(crate) fn lookup_between<G: Graph>(
    frames: &G,
    paths: &mut Paths,
    target: &str,
    target_at: At,
    source: &str,
    source_at: At,
    fixed: &str,
) -> Result<StampedTransform, LookupError> {
    // Every name first, in the order of the arguments: the first invalid one is the error,
    // whichever lookup would have met it.
    validate(&[target, source, fixed])?;
    let fixed_from_source = lookup(frames, paths, fixed, source, source_at)?;
    let target_from_fixed = lookup(frames, paths, target, fixed, target_at)?;
    Ok(StampedTransform {
        parent: target_from_fixed.parent,
        child: fixed_from_source.child,
        stamp: target_from_fixed.stamp,
        transform: target_from_fixed.transform * fixed_from_source.transform,
    })
}

/// The latest common time of the path between the two frames.
pub(crate) fn latest_common_time<G: Graph>(
    frames: &G,
    target: &str,
    source: &str,
) -> Result<Stamp, LookupError> {
    let (target_id, source_id) = resolve(frames, target, source)?;
    resolve_at(frames, target_id, source_id, At::Latest)
}

/// The frames the lookup passes through, as [`chain`](crate::TransformSource::chain).
pub(crate) fn chain<G: Graph>(
    frames: &G,
    target: &str,
    source: &str,
    at: At,
) -> Result<Vec<String>, LookupError> {
    let (target_id, source_id) = resolve(frames, target, source)?;
    let stamp = resolve_at(frames, target_id, source_id, at)?;
    if target_id == source_id {
        return Ok(vec![target.to_owned()]);
    }
    let mut visits = Visits { inner: AtStamp { stamp }, source: vec![source_id], target: vec![target_id] };
    let walked = walk(frames, &mut visits, target_id, source_id)
        .map_err(|e| walk_error(frames, e, target_id, source_id, stamp))?;
    let name = |id: &FrameId| frames.name(id.0).to_string();
    let up = visits.source[..=walked.source_steps].iter().map(name);
    let down_len = visits.target.iter().position(|f| *f == walked.ancestor).unwrap_or(visits.target.len());
    let down = visits.target[..down_len].iter().rev().map(name);
    Ok(up.chain(down).collect())
}

/// The frames in the tree now (those with a link, or the parent of one), sorted.
pub(crate) fn frames<G: Graph>(frames: &G) -> Vec<String> {
    let mut in_tree = std::collections::BTreeSet::new();
    for id in 0..frames.frame_count() as u32 {
        if let Some(parent) = frames.link(FrameId(id)).and_then(|l| l.newest().parent()) {
            in_tree.insert(id);
            in_tree.insert(parent);
        }
    }
    let mut names: Vec<String> = in_tree.into_iter().map(|id| frames.name(id).to_string()).collect();
    names.sort();
    names
}

/// The first of `names` that is not a valid frame id, as the error.
fn validate(names: &[&str]) -> Result<(), LookupError> {
    for frame in names {
        frame::validate(frame)
            .map_err(|reason| LookupError::InvalidFrame { frame: (*frame).to_owned(), reason })?;
    }
    Ok(())
}

/// Validates and interns the two frames of a query.
fn resolve<G: Graph>(frames: &G, target: &str, source: &str) -> Result<(FrameId, FrameId), LookupError> {
    validate(&[target, source])?;
    let id =
        |frame: &str| frames.id(frame).ok_or_else(|| LookupError::UnknownFrame { frame: frame.to_owned() });
    if target == source {
        // Identity, even for a frame never seen: give it no id but the other's.
        let id = frames.id(target).unwrap_or(FrameId(u32::MAX));
        return Ok((id, id));
    }
    Ok((id(target)?, id(source)?))
}

/// The stamp a query at `at` uses.
fn resolve_at<G: Graph>(frames: &G, target: FrameId, source: FrameId, at: At) -> Result<Stamp, LookupError> {
    match at {
        At::Stamp(stamp) => Ok(stamp),
        At::Latest if target == source => Ok(match frames.link(source).map(|l| l.newest()) {
            Some(Newest::Dynamic { stamp, .. }) => stamp,
            _ => Stamp::ZERO,
        }),
        At::Latest => {
            let walked = walk_newest(frames, target, source)?;
            let lct = walked.source_acc.min(walked.target_acc);
            Ok(if lct == Stamp::MAX { Stamp::ZERO } else { lct })
        }
    }
}

/// The walk over the newest parents.
fn walk_newest<G: Graph>(frames: &G, target: FrameId, source: FrameId) -> Result<Walked<Stamp>, LookupError> {
    walk(frames, &mut NewestStamps, target, source).map_err(|e| match e {
        WalkError::NotConnected { source_root, target_root } => {
            not_connected(frames, target, source, target_root, source_root)
        }
        WalkError::Loop { frame } => {
            LookupError::Loop { frame: frames.name(frame.0).to_string(), at: Stamp::MAX }
        }
        WalkError::Step(never) => match never {},
    })
}

/// `target_from_source` at `stamp`.
#[inline]
fn transform_at<G: Graph>(
    frames: &G,
    target: FrameId,
    source: FrameId,
    stamp: Stamp,
) -> Result<Se2, LookupError> {
    let walked = walk(frames, &mut AtStamp { stamp }, target, source)
        .map_err(|e| walk_error(frames, e, target, source, stamp))?;
    Ok(compose(&walked))
}

/// `target_from_source` from what the walk accumulated on each side.
#[inline]
fn compose(walked: &Walked<Se2>) -> Se2 {
    match walked.end {
        End::Identity => Se2::identity(),
        End::TargetIsAncestor => walked.source_acc,
        End::SourceIsAncestor => walked.target_acc.inverse(),
        End::Full => walked.target_acc.inv_mul(&walked.source_acc),
    }
}

/// Turns a failed walk at `stamp` into the error the user sees. A link without data is
/// reported only if the frames are connected now: disconnected trees are `NotConnected`
/// whatever the stamps.
#[cold]
fn walk_error<G: Graph>(
    frames: &G,
    error: WalkError<MissingAt>,
    target: FrameId,
    source: FrameId,
    stamp: Stamp,
) -> LookupError {
    match error {
        WalkError::NotConnected { source_root, target_root } => match walk_newest(frames, target, source) {
            // Connected now, but not at `stamp` (a re-parent in between).
            Ok(_) => not_connected(frames, target, source, target_root, source_root),
            Err(e) => e,
        },
        WalkError::Loop { frame } => LookupError::Loop { frame: frames.name(frame.0).to_string(), at: stamp },
        WalkError::Step(MissingAt { child, missing: Missing { kind, oldest, newest, parent } }) => {
            match walk_newest(frames, target, source) {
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

fn not_connected<G: Graph>(
    frames: &G,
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

#[cfg(test)]
mod tests {
    //! The path cache (`paths.rs`), through the lookups that use it.
    use super::super::paths::slot_of;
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
                    let walked = query::lookup(&view, &mut Paths::new(), &target, &source, at);
                    if walked.is_ok() && target != source && view.uniform_history() {
                        answered += 1;
                    }
                    if let Some(found) = query::lookup_remembered(&view, &warm, &target, &source, at) {
                        assert_eq!(bits(&Ok(found)), bits(&walked), "{target} <- {source} at {at:?}");
                        followed += 1;
                    }
                    let cached = query::lookup(&view, &mut warm, &target, &source, at);
                    assert_eq!(bits(&cached), bits(&walked), "{target} <- {source} at {at:?}");
                    compared += 1;
                    // Two stamps at once answer as two walked lookups, the first error first.
                    let other = Stamp::from_nanos(stamp - rng.below(14_000) as i64);
                    if let At::Stamp(first) = at {
                        let pair = query::lookup_pair(&view, &mut warm, &target, &source, [first, other]);
                        let second =
                            query::lookup(&view, &mut Paths::new(), &target, &source, At::Stamp(other));
                        let both = walked.clone().and_then(|a| second.map(|b| [a.transform, b.transform]));
                        let as_bits = |r: Result<[Se2; 2], LookupError>| {
                            r.map(|p| p.map(|v| [v.x(), v.y(), v.cos(), v.sin()].map(f64::to_bits)))
                        };
                        assert_eq!(
                            as_bits(pair),
                            as_bits(both),
                            "{target} <- {source} at {first:?}, {other:?}"
                        );
                    }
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
        let slot = |p: &(String, String)| slot_of(buffer.id, &p.0, &p.1);
        // 199 pairs in 64 slots: some two share one.
        let (a, b) = (0..pairs.len())
            .find_map(|i| pairs[i + 1..].iter().find(|p| slot(p) == slot(&pairs[i])).map(|b| (&pairs[i], b)))
            .expect("two pairs of one slot among 199");
        let guard = crossbeam_epoch::pin();
        let view = buffer.view(&guard);
        let mut paths = Paths::new();
        let ask = |paths: &mut Paths, (t, s): &(String, String)| {
            query::lookup(&view, paths, t, s, At::Latest).unwrap();
        };
        ask(&mut paths, a);
        // `a` is asked (a hit, through `get`) between every two lookups of `b`: it keeps the
        // slot, and `b` walks.
        for _ in 0..5 {
            ask(&mut paths, b);
            assert!(paths.get(buffer.id, &a.0, &a.1).is_some(), "a kept its slot");
        }
        // Once `a` is no longer asked, `b` takes the slot on its second miss.
        ask(&mut paths, b);
        ask(&mut paths, b);
        assert!(paths.get(buffer.id, &b.0, &b.1).is_some() && paths.get(buffer.id, &a.0, &a.1).is_none());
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
        query::lookup(&view, &mut paths, "map", "base", At::Latest).unwrap();
        assert_eq!(paths.get(buffer.id, "map", "base").unwrap().source_side.len(), 2);
        // The base docks: from now on its parent is the dock. Its history names two parents,
        // so no remembered path is followed until the old parent's samples are gone.
        buffer.insert(StampedTransform::new("dock", "base", s(20), Se2::new(0.5, 0.0, 0.0))).unwrap();
        assert!(!view.uniform_history());
        let t = query::lookup(&view, &mut paths, "map", "base", At::Stamp(s(20))).unwrap();
        assert!(t.transform.approx_eq(&Se2::new(1.5, 0.0, 0.0), 1e-12));
        let t = query::lookup(&view, &mut paths, "map", "base", At::Stamp(s(10))).unwrap();
        assert!(t.transform.approx_eq(&Se2::new(2.0, 0.0, 0.0), 1e-12));
        // Once the old sample is pruned the history is uniform again, and the new path is
        // remembered.
        buffer
            .insert(StampedTransform::new("dock", "base", s(20 + 11_000_000_000), Se2::identity()))
            .unwrap();
        assert!(view.uniform_history());
        query::lookup(&view, &mut paths, "map", "base", At::Latest).unwrap();
        let path = paths.get(buffer.id, "map", "base").unwrap();
        assert_eq!(path.source_side.len(), 2);
        assert_eq!(path.ancestor, view.id("map").unwrap());
    }
}
