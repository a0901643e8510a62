//! The lookups and inserts of `benches/mirror.rs` in plain loops, for counting the instructions
//! one of them executes in the in-process buffer (`heap`), in the daemon's buffer, whose
//! links live in the mirror (`mirror`), and (lookups only) in a client's
//! [`MirrorReader`](frametree::mirror::MirrorReader) of that mirror (`reader`): on a loaded
//! machine timings move by ±2× from run to run, an instruction count does not move at all.
//!
//! ```text
//! cargo build --release --example mirror_instructions
//! valgrind --tool=callgrind --toggle-collect='mirror_instructions::run_*' \
//!     target/release/examples/mirror_instructions lookup mirror 20000
//! ```
//!
//! The total callgrind prints, divided by the operations made (the count asked for plus the
//! 1,000 of the warm-up), is the instructions per operation. Storages: `heap`, `mirror`, `reader`;
//! operations: `lookup` (depth 5, every link interpolating) and `insert` (steady state with
//! pruning).

#[path = "../benches/common/mod.rs"]
mod common;

use std::hint::black_box;

use common::{SAMPLES, expected, frame, ft_sample, index_of, link_pose, query_stamps, stamp_ns, window};
use frametree::mirror::{Capacity, MirrorBuffer, MirrorReader, MirrorWriter};
use frametree::{At, Buffer, BufferConfig, Se2, Stamp, StampedTransform, Storage, TransformSource};

const DEPTH: usize = 5;
const CYCLE: usize = 1024;
const WARM_UP: usize = 1_000;

#[inline(never)]
fn run_lookup<S: Storage>(buffer: &Buffer<S>, (root, leaf): (&str, &str), queries: &[i64], n: usize) -> f64 {
    let mut sum = 0.0;
    for q in 0..n {
        let t = At::Stamp(Stamp::from_nanos(queries[q % CYCLE]));
        sum += black_box(buffer.lookup(black_box(root), black_box(leaf), t).expect("lookup")).transform.x();
    }
    sum
}

#[inline(never)]
fn run_reader_lookup(reader: &MirrorReader, (root, leaf): (&str, &str), queries: &[i64], n: usize) -> f64 {
    let mut sum = 0.0;
    for q in 0..n {
        let t = At::Stamp(Stamp::from_nanos(queries[q % CYCLE]));
        sum += black_box(reader.lookup(black_box(root), black_box(leaf), t).expect("lookup")).transform.x();
    }
    sum
}

#[inline(never)]
fn run_insert<S: Storage>(buffer: &Buffer<S>, values: &[Se2], from: usize, n: usize) {
    let (parent, child) = (frame(0), frame(1));
    for k in from..from + n {
        let t = StampedTransform::new(&parent, &child, Stamp::from_nanos(stamp_ns(k)), values[k % CYCLE]);
        buffer.insert(black_box(t)).expect("insert");
    }
}

/// Feeds `depth` links `SAMPLES` samples each.
fn feed<S: Storage>(buffer: &Buffer<S>, depth: usize) {
    for k in 0..SAMPLES {
        for i in 1..=depth {
            buffer.insert(ft_sample(i, k)).expect("fixture insert");
        }
    }
}

/// Feeds the links, then makes `n` operations after a warm-up.
fn measure<S: Storage>(buffer: Buffer<S>, operation: &str, n: usize) {
    feed(&buffer, if operation == "lookup" { DEPTH } else { 1 });
    match operation {
        "lookup" => {
            let (root, leaf, queries) = (frame(0), frame(DEPTH), query_stamps(CYCLE));
            let got = buffer.lookup(&root, &leaf, At::Stamp(Stamp::from_nanos(queries[0]))).expect("lookup");
            assert!(got.transform.approx_eq(&expected(DEPTH, index_of(queries[0])), 1e-9));
            black_box(run_lookup(&buffer, (&root, &leaf), &queries, WARM_UP + n));
        }
        "insert" => {
            let values: Vec<Se2> =
                (0..CYCLE).map(|k| link_pose(1, k as f64)).map(|(x, y, t)| Se2::new(x, y, t)).collect();
            run_insert(&buffer, &values, SAMPLES, WARM_UP + n);
        }
        other => panic!("no operation {other:?}: lookup or insert"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [operation, storage, n] = &args[..] else {
        panic!("usage: mirror_instructions lookup|insert heap|mirror|reader COUNT");
    };
    let n: usize = n.parse().expect("a count");
    let config = BufferConfig { cache_duration: window(), ..BufferConfig::default() };
    let config = if operation == "lookup" {
        BufferConfig { cache_duration: std::time::Duration::from_secs(10), ..config }
    } else {
        config
    };
    let path = std::env::temp_dir().join(format!("frametree-instructions-{}.mirror", std::process::id()));
    let mirrored = || -> MirrorBuffer {
        let capacity = Capacity { frames: 64, samples_per_link: 512 };
        MirrorWriter::create(&path, capacity).expect("the mirror").into_buffer(config)
    };
    match (storage.as_str(), operation.as_str()) {
        ("heap", _) => measure(Buffer::with_config(config), operation, n),
        ("mirror", _) => measure(mirrored(), operation, n),
        ("reader", "lookup") => {
            let buffer = mirrored();
            feed(&buffer, DEPTH);
            let reader = MirrorReader::open(&path).expect("a reader");
            let (root, leaf, queries) = (frame(0), frame(DEPTH), query_stamps(CYCLE));
            let first = At::Stamp(Stamp::from_nanos(queries[0]));
            assert_eq!(
                reader.lookup(&root, &leaf, first),
                Ok(buffer.lookup(&root, &leaf, first).expect("lookup"))
            );
            black_box(run_reader_lookup(&reader, (&root, &leaf), &queries, WARM_UP + n));
        }
        (other, _) => panic!("no storage {other:?} for {operation}: heap, mirror, or reader (lookups)"),
    }
}
