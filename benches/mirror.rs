//! Single-threaded speed of the daemon's buffer (`Buffer<MirrorWriter>`, its links in the
//! mapped mirror, its structure in the daemon's own memory) against the in-process buffer
//! (`Buffer`, links on the heap), side by side in the same run on the same fixture as
//! `benches/buffer.rs` (a chain of dynamic links, 300 samples 10 ms apart each).
//!
//! - `mirror-lookup/{heap,mirror}/5`: the pose of the depth-5 leaf in the root, 5 ms after a
//!   stored stamp (every link interpolates), query stamps spread over the whole history;
//! - `mirror-insert/{heap,mirror}`: steady state with pruning (one link with a full window of
//!   300 samples, each iteration inserts the next, newer one).
//!
//! Run: `cargo bench --bench mirror` (about 20 s). The mirror file goes to the temporary
//! directory and is removed at the end.

mod common;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use frametree::mirror::{Capacity, MirrorWriter};
use frametree::{At, Buffer, BufferConfig, Se2, Stamp, StampedTransform, Storage, TransformSource};

use common::{SAMPLES, expected, frame, ft_sample, index_of, link_pose, query_stamps, stamp_ns, window};

const DEPTH: usize = 5;
/// Query stamps and insert values cycled through (a power of two).
const CYCLE: usize = 1024;

/// A buffer of each kind fed `samples` samples of links `1..=depth`.
fn both(
    depth: usize,
    samples: usize,
    window: std::time::Duration,
    tag: &str,
) -> (Buffer, Buffer<MirrorWriter>) {
    let config = BufferConfig { cache_duration: window, ..BufferConfig::default() };
    let path = std::env::temp_dir().join(format!("frametree-bench-{tag}-{}.mirror", std::process::id()));
    let capacity = Capacity { frames: 64, samples_per_link: 512 };
    let mirror = MirrorWriter::create(&path, capacity).expect("the mirror").into_buffer(config);
    let heap = Buffer::with_config(config);
    for k in 0..samples {
        for i in 1..=depth {
            heap.insert(ft_sample(i, k)).expect("fixture insert");
            mirror.insert(ft_sample(i, k)).expect("fixture insert");
        }
    }
    (heap, mirror)
}

fn lookup_in<S: Storage>(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    buffer: &Buffer<S>,
) {
    let (root, leaf, queries) = (frame(0), frame(DEPTH), query_stamps(CYCLE));
    for &t in queries.iter().step_by(37) {
        let got = buffer.lookup(&root, &leaf, At::Stamp(Stamp::from_nanos(t))).expect("lookup");
        assert!(got.transform.approx_eq(&expected(DEPTH, index_of(t)), 1e-9), "{name}: {got:?}");
    }
    c.bench_function(format!("{name}/{DEPTH}"), |b| {
        let mut q = 0usize;
        b.iter(|| {
            let t = Stamp::from_nanos(queries[q % CYCLE]);
            q = q.wrapping_add(1);
            black_box(buffer.lookup(black_box(&root), black_box(&leaf), At::Stamp(t)).unwrap())
        });
    });
}

fn lookup(c: &mut Criterion) {
    let (heap, mirror) = both(DEPTH, SAMPLES, std::time::Duration::from_secs(10), "lookup");
    let mut group = c.benchmark_group("mirror-lookup");
    lookup_in(&mut group, "heap", &heap);
    lookup_in(&mut group, "mirror", &mirror);
    group.finish();
}

fn insert_in<S: Storage>(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    buffer: &Buffer<S>,
) {
    let (parent, child) = (frame(0), frame(1));
    let values: Vec<Se2> =
        (0..CYCLE).map(|k| link_pose(1, k as f64)).map(|(x, y, t)| Se2::new(x, y, t)).collect();
    let mut next = SAMPLES;
    c.bench_function(name, |b| {
        b.iter(|| {
            let k = next;
            next += 1;
            let t = StampedTransform::new(&parent, &child, Stamp::from_nanos(stamp_ns(k)), values[k % CYCLE]);
            buffer.insert(black_box(t)).unwrap();
        });
    });
    let held = buffer.links().into_iter().find(|l| l.child == child).expect("the link");
    assert_eq!(held.samples, SAMPLES, "{name}: the window holds 300 samples");
}

fn insert(c: &mut Criterion) {
    let (heap, mirror) = both(1, SAMPLES, window(), "insert");
    let mut group = c.benchmark_group("mirror-insert");
    insert_in(&mut group, "heap", &heap);
    insert_in(&mut group, "mirror", &mirror);
    group.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .measurement_time(std::time::Duration::from_secs(3))
        .warm_up_time(std::time::Duration::from_secs(1))
        .sample_size(50)
}

criterion_group! {
    name = benches;
    config = config();
    targets = lookup, insert
}
criterion_main!(benches);
