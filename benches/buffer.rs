//! Single-threaded speed of `frametree::Buffer` against `transforms::Registry` (the 3D tf-like
//! crate), side by side in the same run on the same fixture (see `common/mod.rs`: a chain of
//! dynamic links with 300 samples 10 ms apart each).
//!
//! - `lookup/{frametree,transforms}/{1,5,20}`: the pose of the leaf at that depth in the root
//!   (`frame_0`), at a stamp 5 ms after a stored one, so every link on the path interpolates;
//!   the query stamps are spread over the whole history. `lookup/frametree-walk` is the same
//!   lookup in a buffer where the path cache is off (a side link was re-parented): the walk.
//! - `insert/{frametree,transforms}`: steady state with pruning. One link already holds a full
//!   window of 300 samples (both libraries keep `299 × 10 ms`); every iteration inserts the next,
//!   newer sample, so the oldest is pruned. Building the transform to insert is part of the
//!   iteration (for `transforms` that includes its two frame-name `String`s).
//!
//! Goals: depth-5 lookup at least 5× faster than `transforms`, insert at least 2× faster.
//!
//! Run: `cargo bench --bench buffer` (criterion prints the times; about half a minute), or
//! `cargo bench --bench buffer -- lookup/frametree/5` for one benchmark.

mod common;

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};
use transforms::geometry::{Quaternion, Transform, Vector3};
use transforms::time::Stamp as TfStamp;

use common::{
    SAMPLES, STEP_NS, build_frametree, build_transforms, expected, frame, index_of, link_pose, query_stamps,
    stamp_ns, tf_time, tf_to_se2, window, yaw_quaternion,
};

const DEPTHS: [usize; 3] = [1, 5, 20];
/// Query stamps cycled through (a power of two).
const QUERIES: usize = 1024;

fn lookup(c: &mut Criterion) {
    let max_depth = *DEPTHS.iter().max().unwrap();
    // Long enough to keep all 300 samples: nothing is pruned in this fixture.
    let history = Duration::from_secs(10);
    let buffer = build_frametree(max_depth, SAMPLES, history);
    let registry = build_transforms(max_depth, SAMPLES, history);
    let queries = query_stamps(QUERIES);
    let root = frame(0);

    // Both libraries must give the right answer before their speed means anything.
    for depth in DEPTHS {
        let leaf = frame(depth);
        for &t in queries.iter().step_by(37) {
            let want = expected(depth, index_of(t));
            let ft = buffer.lookup(&root, &leaf, At::Stamp(Stamp::from_nanos(t))).expect("frametree lookup");
            let tf = registry.get_transform(&root, &leaf, tf_time(t)).expect("transforms lookup");
            assert!(ft.transform.approx_eq(&want, 1e-9), "frametree at depth {depth}: {ft:?} != {want:?}");
            assert!(tf_to_se2(&tf).approx_eq(&want, 1e-9), "transforms at depth {depth}: {tf:?} != {want:?}");
        }
    }

    // The same chain plus a side link whose history names two parents: no remembered path is
    // followed in this buffer (see `client/src/buffer/paths.rs`), every lookup walks.
    let walking = build_frametree(max_depth, SAMPLES, history);
    for (k, parent) in [(0, frame(0)), (1, frame(1))] {
        let side = StampedTransform::new(&parent, "side", Stamp::from_nanos(stamp_ns(k)), Se2::identity());
        walking.insert(side).expect("side link");
    }

    let mut group = c.benchmark_group("lookup");
    for depth in DEPTHS {
        let leaf = frame(depth);
        for (name, buffer) in [("frametree", &buffer), ("frametree-walk", &walking)] {
            let want = buffer.lookup(&root, &leaf, At::Stamp(Stamp::from_nanos(queries[0]))).unwrap();
            assert!(want.transform.approx_eq(&expected(depth, index_of(queries[0])), 1e-9));
            group.bench_with_input(BenchmarkId::new(name, depth), &depth, |b, _| {
                let mut q = 0usize;
                b.iter(|| {
                    let t = Stamp::from_nanos(queries[q % QUERIES]);
                    q = q.wrapping_add(1);
                    black_box(buffer.lookup(black_box(&root), black_box(&leaf), At::Stamp(t)).unwrap())
                });
            });
        }
        group.bench_with_input(BenchmarkId::new("transforms", depth), &depth, |b, _| {
            let mut q = 0usize;
            b.iter(|| {
                let t = tf_time(queries[q % QUERIES]);
                q = q.wrapping_add(1);
                black_box(registry.get_transform(black_box(&root), black_box(&leaf), t).unwrap())
            });
        });
    }
    group.finish();
}

/// Link values cycled through by the insert benchmark (precomputed: no trigonometry in the
/// measured loop, for either library).
const VALUES: usize = 1024;

fn insert(c: &mut Criterion) {
    let (parent, child) = (frame(0), frame(1));
    let poses: Vec<(f64, f64, f64)> = (0..VALUES).map(|k| link_pose(1, k as f64)).collect();
    let ft_values: Vec<Se2> = poses.iter().map(|&(x, y, theta)| Se2::new(x, y, theta)).collect();
    let tf_values: Vec<(Vector3, Quaternion)> =
        poses.iter().map(|&(x, y, theta)| (Vector3::new(x, y, 0.0), yaw_quaternion(theta))).collect();

    let buffer = build_frametree(1, SAMPLES, window());
    let mut registry = build_transforms(1, SAMPLES, window());

    let mut group = c.benchmark_group("insert");
    let mut next = SAMPLES;
    group.bench_function("frametree", |b| {
        b.iter(|| {
            let k = next;
            next += 1;
            let t =
                StampedTransform::new(&parent, &child, Stamp::from_nanos(stamp_ns(k)), ft_values[k % VALUES]);
            buffer.insert(black_box(t)).unwrap();
        });
    });
    check_window_frametree(&buffer, next);

    let mut next = SAMPLES;
    group.bench_function("transforms", |b| {
        b.iter(|| {
            let k = next;
            next += 1;
            let (v, q) = tf_values[k % VALUES];
            let t = Transform::new(&parent, &child, v, q, TfStamp::At(tf_time(stamp_ns(k)))).unwrap();
            registry.add_transform(black_box(t)).unwrap();
        });
    });
    check_window_transforms(&registry, next);
    group.finish();
}

/// After inserting samples `0..next`, the link holds exactly the last 300 of them.
fn check_window_frametree(buffer: &frametree::Buffer, next: usize) {
    let links = buffer.links();
    let link = links.iter().find(|l| l.child == "frame_1").expect("the link");
    assert_eq!(link.samples, SAMPLES, "frametree keeps the window: {link:?}");
    assert_eq!(link.newest.as_nanos(), stamp_ns(next - 1));
    assert_eq!(link.oldest.map(Stamp::as_nanos), Some(stamp_ns(next - SAMPLES)));
}

/// The same for transforms, which has no sample count: the oldest kept stamp is served, the
/// stamp just before it is not.
fn check_window_transforms(registry: &transforms::Registry, next: usize) {
    let oldest = stamp_ns(next - SAMPLES);
    let (parent, child) = (frame(0), frame(1));
    assert!(registry.get_transform(&parent, &child, tf_time(oldest)).is_ok(), "transforms keeps the window");
    assert!(registry.get_transform(&parent, &child, tf_time(oldest - STEP_NS / 2)).is_err(), "and prunes");
}

/// Adding frames: 100,000 new frames (each a new child under one of the frames already there,
/// as a static link) onto a tree of 7,500, while nothing else runs. Issue 9's goal: ≤ 2 s.
fn new_frames(c: &mut Criterion) {
    const EXISTING: usize = 7_500;
    const NEW: usize = 100_000;
    let names: Vec<String> = (0..EXISTING + NEW).map(|i| format!("n{i}")).collect();
    let mut group = c.benchmark_group("new_frames");
    group.sample_size(10);
    group.bench_function("100k onto 7.5k", |b| {
        b.iter_batched(
            || {
                let buffer = frametree::Buffer::new();
                for i in 1..EXISTING {
                    let t = StampedTransform::new(&names[i / 2], &names[i], Stamp::ZERO, Se2::identity());
                    buffer.insert_static(t).unwrap();
                }
                buffer
            },
            |buffer| {
                for i in EXISTING..EXISTING + NEW {
                    let t =
                        StampedTransform::new(&names[i % EXISTING], &names[i], Stamp::ZERO, Se2::identity());
                    buffer.insert_static(black_box(t)).unwrap();
                }
                buffer
            },
            criterion::BatchSize::PerIteration,
        );
    });
    group.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_secs(1))
        .sample_size(50)
}

criterion_group! {
    name = benches;
    config = config();
    targets = lookup, insert, new_frames
}
criterion_main!(benches);
