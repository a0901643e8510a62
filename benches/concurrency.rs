//! Read throughput under a concurrent writer: `frametree::Buffer` (lock-free readers) against
//! `transforms::Registry` behind a `std::sync::RwLock` (how one would share it), same run,
//! same fixture: a chain of 5 dynamic links, 300 samples 10 ms apart each (`common/mod.rs`).
//!
//! One writer thread appends a new newest sample at 10 kHz, paced on a deadline schedule
//! (tick `n` is due at `start + n × 100 µs`; it sleeps while ahead and catches up when late),
//! round-robin over the 5 links, so readers keep hitting links that are being written; both
//! libraries keep a window of 300 samples, so each insert also prunes. After each full round
//! it publishes the round's stamp, the newest one every link has.
//!
//! Reader threads (1, then 2) look up `frame_0 <- frame_5`:
//! - mode `stamp`: at a recent stamp inside the window (5 ms after one of the last 8 published
//!   rounds), so every link interpolates;
//! - mode `latest`: the latest common time (`At::Latest`; for transforms
//!   `latest_common_time` then `get_transform` under one read guard).
//!
//! Every 16th result is checked against the exact answer of the fixture, and every result's
//! stamp against the one asked for: a failed lookup or a torn result makes the run exit
//! non-zero. Prints reads/s with 1 and 2 readers, their ratio (goal ≥ 1.7×), the writer's
//! achieved rate (goal: holds 10 kHz) and lateness, and failure counts.
//!
//! Each configuration runs about 2 s. Note the machine this was written on has 2 cores: with
//! 2 readers the writer shares a core with a reader.
//!
//! Run: `cargo bench --bench concurrency`; add `-- --quick` (or set
//! `FRAMETREE_BENCH_QUICK=1`) for a short smoke run.

mod common;

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::sync::{Barrier, RwLock};
use std::time::{Duration, Instant};

use frametree::{At, Buffer, Se2, Stamp, StampedTransform};
use transforms::Registry;
use transforms::geometry::{Transform, Vector3};
use transforms::time::Stamp as TfStamp;

use common::{
    SAMPLES, STEP_NS, build_frametree, build_transforms, expected, frame, index_of, link_pose, stamp_ns,
    tf_time, tf_to_se2, window, yaw_quaternion,
};

const DEPTH: usize = 5;
const WRITER_PERIOD: Duration = Duration::from_micros(100);
/// Every how many reads one is checked against the exact answer.
const CHECK_EVERY: u64 = 16;
/// Reads between two looks at the stop flag.
const BATCH: u64 = 64;
const TOLERANCE: f64 = 1e-9;

#[derive(Clone, Copy, PartialEq, Eq)]
enum Mode {
    Stamp,
    Latest,
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Mode::Stamp => "stamp",
            Mode::Latest => "latest",
        }
    }
}

/// What a library under test must do: the writer's insert and the readers' lookup.
trait Shared: Sync {
    const NAME: &'static str;
    type Out;
    /// Stores sample `k` of link `i`.
    fn insert(&self, i: usize, k: usize);
    /// `frame_0 <- frame_DEPTH` at `at` (`None`: the latest common time).
    fn read(&self, at: Option<i64>) -> Result<Self::Out, String>;
    /// The stamp and value of a result.
    fn decode(out: &Self::Out) -> (i64, Se2);
}

struct Ft {
    buffer: Buffer,
    names: Vec<String>,
}

impl Shared for Ft {
    const NAME: &'static str = "frametree";
    type Out = StampedTransform;

    fn insert(&self, i: usize, k: usize) {
        let (x, y, theta) = link_pose(i, k as f64);
        let t = StampedTransform::new(
            &self.names[i - 1],
            &self.names[i],
            Stamp::from_nanos(stamp_ns(k)),
            Se2::new(x, y, theta),
        );
        self.buffer.insert(t).expect("writer insert");
    }

    fn read(&self, at: Option<i64>) -> Result<StampedTransform, String> {
        let at = at.map_or(At::Latest, |t| At::Stamp(Stamp::from_nanos(t)));
        self.buffer.lookup(&self.names[0], &self.names[DEPTH], at).map_err(|e| e.to_string())
    }

    fn decode(out: &StampedTransform) -> (i64, Se2) {
        (out.stamp.as_nanos(), out.transform)
    }
}

struct Tf {
    registry: RwLock<Registry>,
    names: Vec<String>,
}

impl Shared for Tf {
    const NAME: &'static str = "transforms+RwLock";
    type Out = Transform;

    fn insert(&self, i: usize, k: usize) {
        let (x, y, theta) = link_pose(i, k as f64);
        // Built outside the lock, as a careful user would.
        let t = Transform::new(
            &self.names[i - 1],
            &self.names[i],
            Vector3::new(x, y, 0.0),
            yaw_quaternion(theta),
            TfStamp::At(tf_time(stamp_ns(k))),
        )
        .expect("a valid transform");
        self.registry.write().unwrap().add_transform(t).expect("writer insert");
    }

    fn read(&self, at: Option<i64>) -> Result<Transform, String> {
        let (target, source) = (&self.names[0], &self.names[DEPTH]);
        let registry = self.registry.read().unwrap();
        let t = match at {
            Some(t) => tf_time(t),
            None => match registry.latest_common_time(target, source).map_err(|e| e.to_string())? {
                TfStamp::At(t) => t,
                TfStamp::Static => return Err("latest common time is static".into()),
            },
        };
        registry.get_transform(target, source, t).map_err(|e| e.to_string())
    }

    fn decode(out: &Transform) -> (i64, Se2) {
        let stamp = out.timestamp().at().map_or(-1, |t| t.as_nanos() as i64);
        (stamp, tf_to_se2(out))
    }
}

#[derive(Default)]
struct ReaderStats {
    reads: u64,
    elapsed: Duration,
    checked: u64,
    failed: u64,
    torn: u64,
    first_problem: Option<String>,
}

#[derive(Default)]
struct WriterStats {
    writes: u64,
    elapsed: Duration,
    max_lag: Duration,
    /// Ticks served more than 1 ms after their deadline.
    late: u64,
}

struct Outcome {
    library: &'static str,
    mode: Mode,
    readers: usize,
    reads: u64,
    reads_per_s: f64,
    checked: u64,
    failed: u64,
    torn: u64,
    first_problem: Option<String>,
    writer: WriterStats,
}

fn reader<S: Shared>(shared: &S, mode: Mode, published: &AtomicI64, stop: &AtomicBool) -> ReaderStats {
    fn problem(stats: &mut ReaderStats, message: String) {
        stats.first_problem.get_or_insert(message);
    }
    let mut stats = ReaderStats::default();
    let start = Instant::now();
    let mut j = 0u64;
    while !stop.load(Ordering::Relaxed) {
        for _ in 0..BATCH {
            let common = published.load(Ordering::Acquire);
            let at = match mode {
                Mode::Stamp => Some(common - STEP_NS / 2 - (j % 8) as i64 * STEP_NS),
                Mode::Latest => None,
            };
            match shared.read(at) {
                Ok(out) => {
                    let out = std::hint::black_box(out);
                    if j.is_multiple_of(CHECK_EVERY) {
                        stats.checked += 1;
                        let (stamp, value) = S::decode(&out);
                        let stamp_ok = match at {
                            Some(t) => stamp == t,
                            // The newest stamp every link had when the read began, or later.
                            None => stamp >= common && (stamp - common) % STEP_NS == 0,
                        };
                        let want = expected(DEPTH, index_of(stamp));
                        if !stamp_ok || !value.approx_eq(&want, TOLERANCE) {
                            stats.torn += 1;
                            problem(
                                &mut stats,
                                format!(
                                    "asked {at:?} (published {common}), got {stamp}: {value:?}, want {want:?}"
                                ),
                            );
                        }
                    }
                }
                Err(e) => {
                    stats.failed += 1;
                    problem(&mut stats, format!("lookup at {at:?} (published {common}) failed: {e}"));
                }
            }
            j += 1;
        }
    }
    stats.elapsed = start.elapsed();
    stats.reads = j;
    stats
}

fn writer<S: Shared>(shared: &S, published: &AtomicI64, stop: &AtomicBool) -> WriterStats {
    let mut stats = WriterStats::default();
    let start = Instant::now();
    let mut n = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let deadline = start + Duration::from_nanos(WRITER_PERIOD.as_nanos() as u64 * n);
        let now = Instant::now();
        if now < deadline {
            std::thread::sleep(deadline - now);
            continue;
        }
        let lag = now - deadline;
        stats.max_lag = stats.max_lag.max(lag);
        stats.late += u64::from(lag > Duration::from_millis(1));
        let i = (n % DEPTH as u64) as usize + 1;
        let k = SAMPLES + (n / DEPTH as u64) as usize;
        shared.insert(i, k);
        if i == DEPTH {
            published.store(stamp_ns(k), Ordering::Release);
        }
        n += 1;
    }
    stats.elapsed = start.elapsed();
    stats.writes = n;
    stats
}

fn run<S: Shared>(shared: &S, mode: Mode, readers: usize, duration: Duration) -> Outcome {
    let published = AtomicI64::new(stamp_ns(SAMPLES - 1));
    let stop = AtomicBool::new(false);
    let barrier = Barrier::new(readers + 2);
    let (writer_stats, reader_stats) = std::thread::scope(|scope| {
        let writer = scope.spawn(|| {
            barrier.wait();
            writer(shared, &published, &stop)
        });
        let readers: Vec<_> = (0..readers)
            .map(|_| {
                scope.spawn(|| {
                    barrier.wait();
                    reader(shared, mode, &published, &stop)
                })
            })
            .collect();
        barrier.wait();
        std::thread::sleep(duration);
        stop.store(true, Ordering::Relaxed);
        let readers: Vec<ReaderStats> = readers.into_iter().map(|r| r.join().unwrap()).collect();
        (writer.join().unwrap(), readers)
    });
    let reads: u64 = reader_stats.iter().map(|r| r.reads).sum();
    let reads_per_s = reader_stats.iter().map(|r| r.reads as f64 / r.elapsed.as_secs_f64()).sum();
    Outcome {
        library: S::NAME,
        mode,
        readers,
        reads,
        reads_per_s,
        checked: reader_stats.iter().map(|r| r.checked).sum(),
        failed: reader_stats.iter().map(|r| r.failed).sum(),
        torn: reader_stats.iter().map(|r| r.torn).sum(),
        first_problem: reader_stats.into_iter().find_map(|r| r.first_problem),
        writer: writer_stats,
    }
}

fn names() -> Vec<String> {
    (0..=DEPTH).map(frame).collect()
}

fn fresh_frametree() -> Ft {
    Ft { buffer: build_frametree(DEPTH, SAMPLES, window()), names: names() }
}

fn fresh_transforms() -> Tf {
    Tf { registry: RwLock::new(build_transforms(DEPTH, SAMPLES, window())), names: names() }
}

fn quick() -> bool {
    std::env::args().any(|a| a == "--quick")
        || std::env::var_os("FRAMETREE_BENCH_QUICK").is_some_and(|v| !v.is_empty() && v != "0")
}

fn main() -> ExitCode {
    let duration = if quick() { Duration::from_millis(300) } else { Duration::from_secs(2) };
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    println!(
        "concurrency: depth-{DEPTH} chain, {SAMPLES} samples/link, writer at {:.0} Hz, {:.1} s per run, {cores} cores",
        1.0 / WRITER_PERIOD.as_secs_f64(),
        duration.as_secs_f64()
    );

    let mut outcomes = Vec::new();
    for mode in [Mode::Stamp, Mode::Latest] {
        for readers in [1, 2] {
            outcomes.push(run(&fresh_frametree(), mode, readers, duration));
            outcomes.push(run(&fresh_transforms(), mode, readers, duration));
        }
    }

    println!();
    println!(
        "{:<18} {:<6} {:>7} {:>12} {:>12} {:>10} {:>9} {:>8} {:>8} {:>6} {:>5}",
        "library",
        "mode",
        "readers",
        "reads/s",
        "per reader",
        "writer Hz",
        "max lag",
        "late>1ms",
        "checked",
        "failed",
        "torn"
    );
    for o in &outcomes {
        println!(
            "{:<18} {:<6} {:>7} {:>12.0} {:>12.0} {:>10.0} {:>7.0}µs {:>8} {:>8} {:>6} {:>5}",
            o.library,
            o.mode.name(),
            o.readers,
            o.reads_per_s,
            o.reads_per_s / o.readers as f64,
            o.writer.writes as f64 / o.writer.elapsed.as_secs_f64(),
            o.writer.max_lag.as_secs_f64() * 1e6,
            o.writer.late,
            o.checked,
            o.failed,
            o.torn
        );
    }

    let find = |library: &str, mode: Mode, readers: usize| {
        outcomes.iter().find(|o| o.library == library && o.mode == mode && o.readers == readers).unwrap()
    };
    println!();
    println!("scaling 1 -> 2 readers (goal for frametree: >= 1.7x), and frametree vs transforms+RwLock:");
    for mode in [Mode::Stamp, Mode::Latest] {
        let (ft1, ft2) = (find(Ft::NAME, mode, 1), find(Ft::NAME, mode, 2));
        let (tf1, tf2) = (find(Tf::NAME, mode, 1), find(Tf::NAME, mode, 2));
        let scaling = ft2.reads_per_s / ft1.reads_per_s;
        println!(
            "  {:<6} frametree {:.2}x ({}), transforms+RwLock {:.2}x; frametree/transforms: {:.1}x with 1 reader, {:.1}x with 2",
            mode.name(),
            scaling,
            if scaling >= 1.7 { "met" } else { "missed" },
            tf2.reads_per_s / tf1.reads_per_s,
            ft1.reads_per_s / tf1.reads_per_s,
            ft2.reads_per_s / tf2.reads_per_s
        );
    }
    let slowest_writer = outcomes
        .iter()
        .filter(|o| o.library == Ft::NAME)
        .map(|o| o.writer.writes as f64 / o.writer.elapsed.as_secs_f64())
        .fold(f64::INFINITY, f64::min);
    println!(
        "  frametree writer: slowest run {:.0} Hz ({})",
        slowest_writer,
        if slowest_writer >= 0.99 / WRITER_PERIOD.as_secs_f64() { "holds 10 kHz" } else { "below 10 kHz" }
    );

    let total_reads: u64 = outcomes.iter().map(|o| o.reads).sum();
    let bad: Vec<&Outcome> = outcomes.iter().filter(|o| o.failed > 0 || o.torn > 0).collect();
    if bad.is_empty() {
        println!("  {total_reads} reads, 0 failed lookups, 0 torn results");
        ExitCode::SUCCESS
    } else {
        for o in bad {
            eprintln!(
                "FAILED: {} {} with {} readers: {} failed lookups, {} torn results; first: {}",
                o.library,
                o.mode.name(),
                o.readers,
                o.failed,
                o.torn,
                o.first_problem.as_deref().unwrap_or("?")
            );
        }
        ExitCode::FAILURE
    }
}
