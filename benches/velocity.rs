//! The cost of a velocity lookup against a plain lookup at the same depth, and of adding a
//! message to a message filter that already holds 1,000 waiting ones, on the fixture of
//! `benches/buffer.rs` (`common/mod.rs`: a chain of dynamic links with 300 samples 10 ms apart).
//!
//! - `velocity/lookup/{1,5,20}`: `Buffer::lookup` of the leaf at that depth in the root, at a
//!   stamp between samples (the baseline of the same run).
//! - `velocity/lookup_velocity/{1,5,20}`: `lookup_velocity` of the same pair at the same stamps,
//!   over a 50 ms window that fits inside the data (two lookups and the difference).
//! - `velocity/filter_add/1000_waiting`: `MessageFilter::add` of a message that cannot be
//!   answered yet (its stamp is past the data) to a filter with 1,000 waiting and a queue of
//!   1,000: each add checks the message (a failed lookup), queues it and gives the oldest up as
//!   `queue_full`. `velocity/filter_add/ready` adds a message answerable at once.
//!
//! Goals: `lookup_velocity` at most 2.5× `lookup` at the same depth; `filter_add/1000_waiting`
//! at most 5 µs.
//!
//! Run: `cargo bench --bench velocity`.

mod common;

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use frametree::{At, MessageFilter, Stamp, TransformSource};

use common::{SAMPLES, STEP_NS, build_frametree, frame, query_stamps, stamp_ns};

const DEPTHS: [usize; 3] = [1, 5, 20];
const QUERIES: usize = 1024;
const INTERVAL: Duration = Duration::from_millis(50);

fn velocity(c: &mut Criterion) {
    let buffer = build_frametree(*DEPTHS.iter().max().unwrap(), SAMPLES, Duration::from_secs(10));
    let root = frame(0);
    // Stamps whose 50 ms window lies inside the data: the common case, no window shift.
    let (first, last) = (stamp_ns(0) + 30 * STEP_NS, stamp_ns(SAMPLES - 1) - 30 * STEP_NS);
    let queries: Vec<Stamp> = query_stamps(QUERIES)
        .into_iter()
        .map(|t| Stamp::from_nanos(first + (t - stamp_ns(0)).rem_euclid(last - first)))
        .collect();
    let mut group = c.benchmark_group("velocity");
    for depth in DEPTHS {
        let leaf = frame(depth);
        for &t in queries.iter().step_by(97) {
            let v = buffer.lookup_velocity(&leaf, &root, At::Stamp(t), INTERVAL).expect("velocity");
            assert_eq!((v.stamp, v.end.nanos_since(v.start)), (t, INTERVAL.as_nanos() as i64));
        }
        let mut i = 0;
        group.bench_function(BenchmarkId::new("lookup", depth), |b| {
            b.iter(|| {
                i = (i + 1) % QUERIES;
                black_box(buffer.lookup(&root, &leaf, At::Stamp(queries[i])).unwrap())
            })
        });
        group.bench_function(BenchmarkId::new("lookup_velocity", depth), |b| {
            b.iter(|| {
                i = (i + 1) % QUERIES;
                black_box(buffer.lookup_velocity(&leaf, &root, At::Stamp(queries[i]), INTERVAL).unwrap())
            })
        });
    }

    let leaf = frame(5);
    let future = stamp_ns(SAMPLES) + 1_000_000_000;
    let mut filter = MessageFilter::new(&buffer, &root, 1000);
    for k in 0..1000 {
        filter.add(&leaf, Stamp::from_nanos(future + k), k);
    }
    assert_eq!(filter.waiting(), 1000);
    let mut k = 1000;
    group.bench_function(BenchmarkId::new("filter_add", "1000_waiting"), |b| {
        b.iter(|| {
            k += 1;
            filter.add(&leaf, Stamp::from_nanos(future + k), k);
        })
    });
    assert_eq!((filter.waiting(), filter.counters().passed), (1000, 0));
    drop(filter.failures());
    let mut ready = MessageFilter::new(&buffer, &root, 1000);
    group.bench_function(BenchmarkId::new("filter_add", "ready"), |b| {
        b.iter(|| {
            k += 1;
            ready.add(&leaf, queries[k as usize % QUERIES], k);
            if ready.counters().passed % 1024 == 0 {
                black_box(ready.poll());
            }
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(Duration::from_secs(2)).warm_up_time(Duration::from_millis(500));
    targets = velocity
}
criterion_main!(benches);
