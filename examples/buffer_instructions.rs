//! The lookups and inserts of `benches/buffer.rs` in plain loops, for counting the instructions
//! one of them executes: on a noisy machine the timings of one build move by ±25 % from run to
//! run, and an instruction count does not move at all.
//!
//! ```text
//! cargo build --release --example buffer_instructions
//! valgrind --tool=callgrind --toggle-collect='buffer_instructions::run_*' \
//!     target/release/examples/buffer_instructions lookup frametree 5 100000
//! ```
//!
//! The total callgrind prints, divided by the operations made (the count asked for plus the
//! 1,000 of the warm-up), is the instructions per operation. Libraries: `frametree`,
//! `frametree-walk` (lookups with the path cache off) and `transforms`; operations: `lookup`
//! (at a depth from 1 to 20) and `insert` (steady state with pruning; the depth is ignored).
//! Without valgrind the example prints the time per operation, as noisy as any timing.
//!
//! `ratio DEPTH ROUNDS` instead times the two libraries' lookups against each other in
//! alternating batches (frametree then `transforms`, then the other way round, `ROUNDS`
//! times) and prints the median of the rounds' ratios. Each batch starts less than 2 ms after
//! the one before, so the machine's slow drifts, which moved one library's criterion times by
//! up to 1.7× from run to run, fall on both libraries alike.
//!
//! ```text
//! cargo run --release --example buffer_instructions -- ratio 5 3000
//! ```

#[path = "../benches/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use common::{
    SAMPLES, build_frametree, build_transforms, expected, frame, index_of, link_pose, query_stamps, stamp_ns,
    tf_time, tf_to_se2, window, yaw_quaternion,
};
use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource};
use transforms::Registry;
use transforms::geometry::{Transform, Vector3};
use transforms::time::Stamp as TfStamp;

const QUERIES: usize = 1024;
const WARM_UP: usize = 1_000;

#[inline(never)]
fn run_lookup_frametree(buffer: &Buffer, (root, leaf): (&str, &str), queries: &[i64], n: usize) -> f64 {
    let mut sum = 0.0;
    for q in 0..n {
        let t = At::Stamp(Stamp::from_nanos(queries[q % QUERIES]));
        sum += black_box(buffer.lookup(black_box(root), black_box(leaf), t).expect("lookup")).transform.x();
    }
    sum
}

#[inline(never)]
fn run_lookup_transforms(registry: &Registry, (root, leaf): (&str, &str), queries: &[i64], n: usize) -> f64 {
    let mut sum = 0.0;
    for q in 0..n {
        let t = tf_time(queries[q % QUERIES]);
        let found = registry.get_transform(black_box(root), black_box(leaf), t).expect("lookup");
        sum += black_box(found).translation().x;
    }
    sum
}

/// Inserts samples `from..from + n` of link 1 (as the insert benchmark: the value is built in
/// the loop, from precomputed poses).
#[inline(never)]
fn run_insert_frametree(buffer: &Buffer, poses: &[Se2], from: usize, n: usize) {
    let (parent, child) = (frame(0), frame(1));
    for k in from..from + n {
        let t = StampedTransform::new(&parent, &child, Stamp::from_nanos(stamp_ns(k)), poses[k % QUERIES]);
        buffer.insert(black_box(t)).expect("insert");
    }
}

#[inline(never)]
fn run_insert_transforms(registry: &mut Registry, poses: &[(f64, f64, f64)], from: usize, n: usize) {
    let (parent, child) = (frame(0), frame(1));
    for k in from..from + n {
        let (x, y, theta) = poses[k % QUERIES];
        let stamp = TfStamp::At(tf_time(stamp_ns(k)));
        let t = Transform::new(&parent, &child, Vector3::new(x, y, 0.0), yaw_quaternion(theta), stamp)
            .expect("a valid transform");
        registry.add_transform(black_box(t)).expect("insert");
    }
}

/// Lookups per timed batch of the `ratio` mode.
const BATCH: usize = 1024;

/// The `ratio` mode: see the header.
fn ratio(depth: usize, rounds: usize) {
    let buffer = build_frametree(depth, SAMPLES, Duration::from_secs(10));
    let registry = build_transforms(depth, SAMPLES, Duration::from_secs(10));
    let queries = query_stamps(QUERIES);
    let (root, leaf) = (frame(0), frame(depth));
    for &q in &queries {
        let want = expected(depth, index_of(q));
        let ft = buffer.lookup(&root, &leaf, At::Stamp(Stamp::from_nanos(q))).expect("lookup");
        let tf = registry.get_transform(&root, &leaf, tf_time(q)).expect("lookup");
        assert!(ft.transform.approx_eq(&want, 1e-9), "frametree: {ft:?} != {want:?}");
        assert!(tf_to_se2(&tf).approx_eq(&want, 1e-9), "transforms: {tf:?} != {want:?}");
    }
    let time_frametree = || {
        let start = Instant::now();
        black_box(run_lookup_frametree(&buffer, (&root, &leaf), &queries, BATCH));
        start.elapsed().as_secs_f64()
    };
    let time_transforms = || {
        let start = Instant::now();
        black_box(run_lookup_transforms(&registry, (&root, &leaf), &queries, BATCH));
        start.elapsed().as_secs_f64()
    };
    for _ in 0..WARM_UP / 10 {
        time_frametree();
        time_transforms();
    }
    let (mut ft, mut tf, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for round in 0..rounds {
        // Each library goes first in every other round, so neither always follows the other.
        let (f, t) = if round % 2 == 0 {
            let f = time_frametree();
            (f, time_transforms())
        } else {
            let t = time_transforms();
            (time_frametree(), t)
        };
        ft.push(f);
        tf.push(t);
        ratios.push(t / f);
    }
    let quantile = |v: &mut Vec<f64>, q: f64| {
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * q).round() as usize]
    };
    let per = |v: &mut Vec<f64>| quantile(v, 0.5) / BATCH as f64 * 1e9;
    println!(
        "lookup depth {depth}, {rounds} rounds of {BATCH}: frametree {:.1} ns, transforms {:.1} ns (medians); \
         transforms / frametree in one round: median {:.2}x, 10th percentile {:.2}x, 90th {:.2}x",
        per(&mut ft),
        per(&mut tf),
        quantile(&mut ratios, 0.5),
        quantile(&mut ratios, 0.1),
        quantile(&mut ratios, 0.9),
    );
}

fn main() {
    let usage = "usage: buffer_instructions lookup|insert frametree|frametree-walk|transforms DEPTH COUNT, or ratio DEPTH ROUNDS";
    let mut args = std::env::args().skip(1);
    let operation = args.next().expect(usage);
    if operation == "ratio" {
        let depth: usize = args.next().and_then(|a| a.parse().ok()).expect(usage);
        let rounds: usize = args.next().and_then(|a| a.parse().ok()).expect(usage);
        assert!((1..=20).contains(&depth) && rounds > 0, "{usage}: DEPTH from 1 to 20, ROUNDS at least 1");
        return ratio(depth, rounds);
    }
    let library = args.next().expect(usage);
    let depth: usize = args.next().and_then(|a| a.parse().ok()).expect(usage);
    let n: usize = args.next().and_then(|a| a.parse().ok()).expect(usage);
    assert!((1..=20).contains(&depth), "{usage}: DEPTH from 1 to 20");

    let start = match (operation.as_str(), library.as_str()) {
        ("lookup", "frametree" | "frametree-walk") => {
            let buffer = build_frametree(depth, SAMPLES, Duration::from_secs(10));
            if library == "frametree-walk" {
                // A side link whose history names two parents: every lookup walks.
                for (k, parent) in [(0, frame(0)), (1, frame(1))] {
                    let side = StampedTransform::new(
                        &parent,
                        "side",
                        Stamp::from_nanos(stamp_ns(k)),
                        Se2::identity(),
                    );
                    buffer.insert(side).expect("side link");
                }
            }
            let queries = query_stamps(QUERIES);
            let (root, leaf) = (frame(0), frame(depth));
            let want = expected(depth, index_of(queries[0]));
            let got = buffer.lookup(&root, &leaf, At::Stamp(Stamp::from_nanos(queries[0]))).expect("lookup");
            assert!(got.transform.approx_eq(&want, 1e-9), "{got:?} != {want:?}");
            black_box(run_lookup_frametree(&buffer, (&root, &leaf), &queries, WARM_UP));
            let start = Instant::now();
            black_box(run_lookup_frametree(&buffer, (&root, &leaf), &queries, n));
            start
        }
        ("lookup", "transforms") => {
            let registry = build_transforms(depth, SAMPLES, Duration::from_secs(10));
            let queries = query_stamps(QUERIES);
            let (root, leaf) = (frame(0), frame(depth));
            black_box(run_lookup_transforms(&registry, (&root, &leaf), &queries, WARM_UP));
            let start = Instant::now();
            black_box(run_lookup_transforms(&registry, (&root, &leaf), &queries, n));
            start
        }
        ("insert", "frametree") => {
            let poses: Vec<Se2> = (0..QUERIES)
                .map(|k| link_pose(1, k as f64))
                .map(|(x, y, theta)| Se2::new(x, y, theta))
                .collect();
            let buffer = build_frametree(1, SAMPLES, window());
            run_insert_frametree(&buffer, &poses, SAMPLES, WARM_UP);
            let start = Instant::now();
            run_insert_frametree(&buffer, &poses, SAMPLES + WARM_UP, n);
            let link = buffer.links().into_iter().find(|l| l.child == "frame_1").expect("the link");
            assert_eq!(link.samples, SAMPLES, "the window holds: {link:?}");
            start
        }
        ("insert", "transforms") => {
            let poses: Vec<(f64, f64, f64)> = (0..QUERIES).map(|k| link_pose(1, k as f64)).collect();
            let mut registry = build_transforms(1, SAMPLES, window());
            run_insert_transforms(&mut registry, &poses, SAMPLES, WARM_UP);
            let start = Instant::now();
            run_insert_transforms(&mut registry, &poses, SAMPLES + WARM_UP, n);
            start
        }
        _ => panic!("{usage}: not {operation} {library}"),
    };
    let per = start.elapsed().as_nanos() as f64 / n.max(1) as f64;
    println!("{operation} {library} depth {depth}: {n} (+{WARM_UP} warm-up), {per:.1} ns each");
}
