//! The lookups and velocity lookups of `benches/velocity.rs` in plain loops, for counting the
//! instructions one of them executes (an instruction count does not move from run to run as
//! timings on a shared machine do). The fixture is the benches' chain of dynamic links
//! (`frame_0 <- frame_1 <- ...`), 300 samples 10 ms apart, queried between samples.
//!
//! ```text
//! cargo build --profile bench -p frametree --example velocity_instructions
//! valgrind --tool=callgrind --toggle-collect='velocity_instructions::run' \
//!     target/release/examples/velocity_instructions velocity 1 100000
//! ```
//!
//! The total callgrind prints, divided by the operations made (the count asked for plus the
//! 1,000 of the warm-up), is the instructions per operation. Operations: `lookup` and
//! `velocity` (a 50 ms window inside the data), at a depth from 1 to 20. Without valgrind the
//! example prints the time per operation.

use std::hint::black_box;
use std::time::{Duration, Instant};

use frametree::{At, Buffer, BufferConfig, Se2, Stamp, StampedTransform, TransformSource};

const SAMPLES: i64 = 300;
const STEP_NS: i64 = 10_000_000;
const T0_NS: i64 = 1_000_000_000;
const QUERIES: usize = 1024;
const WARM_UP: usize = 1_000;
const INTERVAL: Duration = Duration::from_millis(50);

fn frame(i: usize) -> String {
    format!("frame_{i}")
}

/// The chain of `depth` links, round by round as publishers would insert it.
fn build(depth: usize) -> Buffer {
    let window = Duration::from_nanos((SAMPLES as u64 - 1) * STEP_NS as u64);
    let buffer = Buffer::with_config(BufferConfig { cache_duration: window, max_samples_per_link: 1 << 20 });
    for k in 0..SAMPLES {
        for i in 1..=depth {
            let (f, k_f) = (i as f64, k as f64);
            let pose = Se2::new(
                0.5 + 0.1 * f + 1e-3 * k_f,
                -0.2 + 0.05 * f + 5e-4 * k_f,
                0.1 * f - 0.3 + 2e-3 * k_f,
            );
            let stamp = Stamp::from_nanos(T0_NS + k * STEP_NS);
            buffer
                .insert(StampedTransform::new(&frame(i - 1), &frame(i), stamp, pose))
                .expect("fixture insert");
        }
    }
    buffer
}

/// Stamps 5 ms after a sample, scattered, whose 50 ms window lies inside the data.
fn queries() -> Vec<Stamp> {
    let intervals = SAMPLES - 61;
    (0..QUERIES as i64)
        .map(|q| Stamp::from_nanos(T0_NS + (30 + (q * 7919 + 13) % intervals) * STEP_NS + STEP_NS / 2))
        .collect()
}

#[inline(never)]
fn run(buffer: &Buffer, velocity: bool, (root, leaf): (&str, &str), queries: &[Stamp], n: usize) -> f64 {
    let mut sum = 0.0;
    for q in 0..n {
        let at = At::Stamp(queries[q % QUERIES]);
        sum += match velocity {
            true => {
                black_box(buffer.lookup_velocity(leaf, root, at, INTERVAL).expect("velocity")).velocity.vx
            }
            false => black_box(buffer.lookup(root, leaf, at).expect("lookup")).transform.x(),
        };
    }
    sum
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: velocity_instructions lookup|velocity DEPTH COUNT";
    let (op, depth, n) = match args.as_slice() {
        [_, op, depth, n] => (op.as_str(), depth.parse().expect(usage), n.parse().expect(usage)),
        _ => panic!("{usage}"),
    };
    let velocity = match op {
        "lookup" => false,
        "velocity" => true,
        _ => panic!("{usage}"),
    };
    let buffer = build(depth);
    let (root, leaf) = (frame(0), frame(depth));
    let queries = queries();
    black_box(run(&buffer, velocity, (&root, &leaf), &queries, WARM_UP));
    let start = Instant::now();
    black_box(run(&buffer, velocity, (&root, &leaf), &queries, n));
    println!("{op} depth {depth}: {:.1} ns per operation", start.elapsed().as_nanos() as f64 / n as f64);
}
