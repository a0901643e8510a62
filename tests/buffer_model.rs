//! The buffer against a naive reference model (proptest): random trees built by random
//! sequences of dynamic and static inserts (with re-parenting, repeats, out-of-order stamps and
//! a pruning window), queried at random stamps and at `At::Latest`.
//!
//! The model stores every link as a plain sorted `Vec`, computes each frame's full list of
//! ancestors at the query time and takes the lowest common one: a different computation from
//! the buffer's single meeting walk, with the same meaning.

use std::collections::BTreeMap;
use std::time::Duration;

use frametree::{
    At, Buffer, BufferConfig, InsertError, LookupError, Se2, Stamp, StampedTransform, TransformSource,
};
use proptest::prelude::*;

const FRAMES: usize = 7;
const WINDOW: i64 = 8_000; // ns
const UNIT: i64 = 1_000; // ns between integer stamps

#[derive(Clone, Debug)]
enum Op {
    Dynamic { child: usize, parent: usize, stamp: i64, value: Se2 },
    Static { child: usize, parent: usize, value: Se2 },
}

#[derive(Clone, Debug, Default)]
enum Link {
    #[default]
    Empty,
    Static(usize, Se2),
    Dynamic(Vec<(i64, usize, Se2)>),
}

#[derive(Debug, PartialEq)]
enum Outcome {
    Pose(Stamp, Se2),
    NotConnected,
    Extrapolation,
    Unknown,
}

#[derive(Default)]
struct Model {
    links: BTreeMap<usize, Link>,
    known: [bool; FRAMES],
}

fn name(i: usize) -> String {
    format!("f{i}")
}

impl Model {
    fn apply(&mut self, op: &Op) -> Result<(), ()> {
        match *op {
            Op::Static { child, parent, value } => {
                self.links.insert(child, Link::Static(parent, value));
                self.known[child] = true;
                self.known[parent] = true;
            }
            Op::Dynamic { child, parent, stamp, value } => {
                let link = self.links.entry(child).or_default();
                let mut samples = match std::mem::take(link) {
                    Link::Dynamic(s) => s,
                    Link::Empty | Link::Static(..) => Vec::new(),
                };
                if let Some(newest) = samples.last().map(|s| s.0)
                    && stamp < newest - WINDOW
                {
                    *link = Link::Dynamic(samples);
                    return Err(());
                }
                samples.retain(|s| s.0 != stamp);
                samples.push((stamp, parent, value));
                samples.sort_by_key(|s| s.0);
                let newest = samples.last().unwrap().0;
                samples.retain(|s| s.0 >= newest - WINDOW);
                *link = Link::Dynamic(samples);
                self.known[child] = true;
                self.known[parent] = true;
            }
        }
        Ok(())
    }

    /// parent and parent_from_child at t; Ok(None) at a root; Err on missing data.
    fn at(&self, frame: usize, t: i64) -> Result<Option<(usize, Se2)>, ()> {
        match self.links.get(&frame) {
            None | Some(Link::Empty) => Ok(None),
            Some(Link::Dynamic(s)) if s.is_empty() => Ok(None),
            Some(Link::Static(p, v)) => Ok(Some((*p, *v))),
            Some(Link::Dynamic(s)) => {
                if let Some(x) = s.iter().find(|x| x.0 == t) {
                    return Ok(Some((x.1, x.2)));
                }
                let before = s.iter().rev().find(|x| x.0 < t).ok_or(())?;
                let after = s.iter().find(|x| x.0 > t).ok_or(())?;
                if before.1 != after.1 {
                    return Ok(Some((before.1, before.2)));
                }
                let r = (t - before.0) as f64 / (after.0 - before.0) as f64;
                Ok(Some((before.1, before.2.interpolate(&after.2, r))))
            }
        }
    }

    fn newest(&self, frame: usize) -> Option<(usize, Option<i64>)> {
        match self.links.get(&frame) {
            Some(Link::Static(p, _)) => Some((*p, None)),
            Some(Link::Dynamic(s)) => s.last().map(|x| (x.1, Some(x.0))),
            _ => None,
        }
    }

    /// Every ancestor at t with `ancestor_from_frame`, and whether the list ended on missing data.
    fn ancestors(&self, frame: usize, t: i64) -> (Vec<(usize, Se2)>, bool) {
        let mut list = vec![(frame, Se2::identity())];
        loop {
            let (f, acc) = *list.last().unwrap();
            match self.at(f, t) {
                Ok(Some((p, v))) => list.push((p, v * acc)),
                Ok(None) => return (list, false),
                Err(()) => return (list, true),
            }
        }
    }

    fn newest_ancestors(&self, frame: usize) -> Vec<(usize, Option<i64>)> {
        let mut list: Vec<(usize, Option<i64>)> = vec![(frame, None)];
        while let Some((p, s)) = self.newest(list.last().unwrap().0) {
            let min = match (list.last().unwrap().1, s) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
            list.push((p, min));
        }
        list
    }

    fn lookup(&self, target: usize, source: usize, at: Option<i64>) -> Outcome {
        if target == source {
            let t = at.unwrap_or_else(|| match self.newest(source) {
                Some((_, Some(s))) => s,
                _ => 0,
            });
            return Outcome::Pose(Stamp::from_nanos(t), Se2::identity());
        }
        if !self.known[target] || !self.known[source] {
            return Outcome::Unknown;
        }
        let (src_now, tgt_now) = (self.newest_ancestors(source), self.newest_ancestors(target));
        let connected_now = lowest_common(&src_now, &tgt_now);
        let t = match (at, connected_now) {
            (Some(t), _) => t,
            (None, Some((i, j))) => [src_now[i].1, tgt_now[j].1].into_iter().flatten().min().unwrap_or(0),
            (None, None) => return Outcome::NotConnected,
        };
        let (src, src_cut) = self.ancestors(source, t);
        let (tgt, tgt_cut) = self.ancestors(target, t);
        match lowest_common(&src, &tgt) {
            // connected at t (perhaps through parents they no longer have)
            Some((i, j)) => Outcome::Pose(Stamp::from_nanos(t), tgt[j].1.inverse() * src[i].1),
            // not at t: missing data is only blamed when they are connected now
            None if connected_now.is_some() && (src_cut || tgt_cut) => Outcome::Extrapolation,
            None => Outcome::NotConnected,
        }
    }
}

/// The indices in `a` and `b` of their lowest common frame.
fn lowest_common<T>(a: &[(usize, T)], b: &[(usize, T)]) -> Option<(usize, usize)> {
    b.iter().enumerate().find_map(|(j, (f, _))| a.iter().position(|(g, _)| g == f).map(|i| (i, j)))
}

fn outcome(r: Result<StampedTransform, LookupError>) -> Outcome {
    match r {
        Ok(t) => Outcome::Pose(t.stamp, t.transform),
        Err(LookupError::NotConnected { .. }) => Outcome::NotConnected,
        Err(LookupError::Extrapolation { .. }) => Outcome::Extrapolation,
        Err(LookupError::UnknownFrame { .. }) => Outcome::Unknown,
        Err(e) => panic!("unexpected {e:?}"),
    }
}

fn same(a: &Outcome, b: &Outcome) -> bool {
    match (a, b) {
        (Outcome::Pose(s, x), Outcome::Pose(t, y)) => s == t && x.approx_eq(y, 1e-9),
        _ => a == b,
    }
}

fn arb_value() -> impl Strategy<Value = Se2> {
    (-5.0..5.0f64, -5.0..5.0f64, -4.0..4.0f64).prop_map(|(x, y, t)| Se2::new(x, y, t))
}

/// Parents always have a lower index than their child, so no history can hold a loop.
fn arb_op() -> impl Strategy<Value = Op> {
    (1..FRAMES, 0..100usize, 0..24i64, arb_value(), 0..10u8).prop_map(|(child, p, stamp, value, kind)| {
        let parent = p % child;
        if kind == 0 {
            Op::Static { child, parent, value }
        } else {
            Op::Dynamic { child, parent, stamp: stamp * UNIT, value }
        }
    })
}

fn arb_query() -> impl Strategy<Value = (usize, usize, Option<i64>)> {
    (0..FRAMES, 0..FRAMES, prop_oneof![Just(None), (-2..50i64).prop_map(|h| Some(h * UNIT / 2))])
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn buffer_matches_the_reference_model(
        ops in prop::collection::vec(arb_op(), 1..40),
        queries in prop::collection::vec(arb_query(), 1..40),
    ) {
        let buffer = Buffer::with_config(BufferConfig {
            cache_duration: Duration::from_nanos(WINDOW as u64),
            max_samples_per_link: 1 << 20,
        });
        let mut model = Model::default();
        for op in &ops {
            let expected = model.apply(op);
            let got = match *op {
                Op::Dynamic { child, parent, stamp, value } => {
                    buffer.insert(StampedTransform::new(&name(parent), &name(child), Stamp::from_nanos(stamp), value))
                }
                Op::Static { child, parent, value } => {
                    buffer.insert_static(StampedTransform::new(&name(parent), &name(child), Stamp::ZERO, value))
                }
            };
            match (expected, got) {
                (Ok(()), Ok(())) | (Err(()), Err(InsertError::TooOld { .. })) => {}
                (e, g) => prop_assert!(false, "{op:?}: model {e:?}, buffer {g:?}"),
            }
        }
        for (target, source, at) in queries {
            let when = at.map_or(At::Latest, |t| At::Stamp(Stamp::from_nanos(t)));
            let got = outcome(buffer.lookup(&name(target), &name(source), when));
            let expected = model.lookup(target, source, at);
            prop_assert!(same(&got, &expected), "f{target} <- f{source} at {when}: buffer {got:?}, model {expected:?}");
            let can = buffer.can_lookup(&name(target), &name(source), when).unwrap();
            prop_assert_eq!(can, matches!(expected, Outcome::Pose(..)));
        }
    }
}
