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
//! Control runs repeat the `stamp` reads without the writer, and every run reports the CPU
//! time the threads actually got (`/proc/thread-self/schedstat`) and the CPU time the
//! hypervisor stole, to tell what the writer costs from how the machine scales; a
//! `(compute only)` control has readers that share nothing compute the same answers: the best
//! scaling this machine allows. Each of the 14 configurations runs about 2 s, in 3 interleaved
//! rounds, and the median round is shown (about 90 s in all); a run during which other
//! processes took CPU is repeated (up to 5 times, then kept and flagged). Note the machine
//! this was written on has 2 cores: with 2 readers the writer shares a core with a reader.
//!
//! The same checks run as a test, without pacing or timing: `tests/torn_reads.rs`.
//!
//! Run: `cargo bench --bench concurrency`; add `-- --quick` (or set
//! `FRAMETREE_BENCH_QUICK=1`) for a short smoke run.

mod common;

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::sync::{Barrier, RwLock};
use std::time::{Duration, Instant};

use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource};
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
/// Cores used by other processes above which a run counts as disturbed.
const DISTURBED: f64 = 0.05;
/// How often a disturbed run is repeated before it is kept anyway (and flagged).
const RETRIES: usize = 5;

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

/// CPU time this thread has run so far (`/proc/thread-self/schedstat`, Linux), if known.
fn thread_cpu() -> Option<Duration> {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(Duration::from_nanos(stat.split_whitespace().next()?.parse().ok()?))
}

/// CPU time used between two readings of [`thread_cpu`].
fn cpu_since(start: Option<Duration>) -> Option<Duration> {
    Some(thread_cpu()?.saturating_sub(start?))
}

/// The machine's own scaling: readers that share nothing, computing the fixture's exact
/// answer (the same SE(2) arithmetic, five `sin_cos` and compositions) instead of looking it up.
struct Compute;

impl Shared for Compute {
    const NAME: &'static str = "(compute only)";
    type Out = (i64, Se2);

    fn insert(&self, _: usize, _: usize) {}

    fn read(&self, at: Option<i64>) -> Result<(i64, Se2), String> {
        let at = at.ok_or("only at a stamp")?;
        Ok((at, expected(DEPTH, index_of(at))))
    }

    fn decode(out: &(i64, Se2)) -> (i64, Se2) {
        *out
    }
}

#[derive(Default)]
struct ReaderStats {
    reads: u64,
    elapsed: Duration,
    cpu: Option<Duration>,
    checked: u64,
    failed: u64,
    torn: u64,
    first_problem: Option<String>,
}

#[derive(Default)]
struct WriterStats {
    writes: u64,
    elapsed: Duration,
    cpu: Option<Duration>,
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
    /// Reads per second of CPU time the readers got (all reads over all their CPU time).
    reads_per_cpu_s: Option<f64>,
    /// CPU time the readers got, in cores (summed over readers).
    reader_cores: Option<f64>,
    checked: u64,
    failed: u64,
    torn: u64,
    first_problem: Option<String>,
    /// `None` for the control runs without a writer.
    writer: Option<WriterStats>,
    /// The share of the machine's CPU time the hypervisor stole during the run.
    steal: Option<f64>,
    /// Cores other processes used during the run.
    others: Option<f64>,
    /// The lowest and highest reads/s over the rounds (set when rounds are merged).
    range: (f64, f64),
    rounds: usize,
}

/// CPU time of the whole machine so far, in clock ticks (`/proc/stat`, `/proc/self/stat`).
#[derive(Clone, Copy)]
struct Ticks {
    total: u64,
    idle: u64,
    steal: u64,
    this_process: u64,
}

fn machine_ticks() -> Option<Ticks> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let cpu: Vec<u64> =
        stat.lines().next()?.split_whitespace().skip(1).map_while(|v| v.parse().ok()).collect();
    let this = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The fields after the parenthesised command name; utime and stime are the 14th and 15th.
    let fields: Vec<&str> = this.rsplit_once(')')?.1.split_whitespace().collect();
    let this_process = fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
    Some(Ticks {
        total: cpu.iter().take(8).sum(),
        idle: cpu.get(3)? + cpu.get(4)?,
        steal: *cpu.get(7)?,
        this_process,
    })
}

/// Over a run: the share of CPU time the hypervisor stole, and the cores other processes of
/// this machine used (competing with the threads measured).
fn interference(before: Option<Ticks>, after: Option<Ticks>, cores: usize) -> Option<(f64, f64)> {
    let (b, a) = (before?, after?);
    let total = a.total.saturating_sub(b.total).max(1) as f64;
    let steal = a.steal.saturating_sub(b.steal) as f64;
    let busy = total - a.idle.saturating_sub(b.idle) as f64 - steal;
    let others = (busy - a.this_process.saturating_sub(b.this_process) as f64).max(0.0);
    Some((steal / total, others / total * cores as f64))
}

fn reader<S: Shared>(shared: &S, mode: Mode, published: &AtomicI64, stop: &AtomicBool) -> ReaderStats {
    fn problem(stats: &mut ReaderStats, message: String) {
        stats.first_problem.get_or_insert(message);
    }
    let mut stats = ReaderStats::default();
    let cpu = thread_cpu();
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
    stats.cpu = cpu_since(cpu);
    stats.reads = j;
    stats
}

fn writer<S: Shared>(shared: &S, published: &AtomicI64, stop: &AtomicBool) -> WriterStats {
    let mut stats = WriterStats::default();
    let cpu = thread_cpu();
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
    stats.cpu = cpu_since(cpu);
    stats.writes = n;
    stats
}

fn run<S: Shared>(shared: &S, mode: Mode, readers: usize, with_writer: bool, duration: Duration) -> Outcome {
    let published = AtomicI64::new(stamp_ns(SAMPLES - 1));
    let stop = AtomicBool::new(false);
    let barrier = Barrier::new(readers + 1 + usize::from(with_writer));
    let (writer_stats, reader_stats) = std::thread::scope(|scope| {
        let writer = with_writer.then(|| {
            scope.spawn(|| {
                barrier.wait();
                writer(shared, &published, &stop)
            })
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
        let ticks = machine_ticks();
        std::thread::sleep(duration);
        stop.store(true, Ordering::Relaxed);
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let interference = interference(ticks, machine_ticks(), cores);
        let readers: Vec<ReaderStats> = readers.into_iter().map(|r| r.join().unwrap()).collect();
        (writer.map(|w| w.join().unwrap()), (readers, interference))
    });
    let (reader_stats, interference) = reader_stats;
    let reads: u64 = reader_stats.iter().map(|r| r.reads).sum();
    let reads_per_s = reader_stats.iter().map(|r| r.reads as f64 / r.elapsed.as_secs_f64()).sum();
    let cpus: Option<Vec<Duration>> = reader_stats.iter().map(|r| r.cpu).collect();
    let reads_per_cpu_s =
        cpus.as_ref().map(|cpus| reads as f64 / cpus.iter().sum::<Duration>().as_secs_f64().max(1e-9));
    let reader_cores = cpus.as_ref().map(|cpus| {
        reader_stats.iter().zip(cpus).map(|(r, cpu)| cpu.as_secs_f64() / r.elapsed.as_secs_f64()).sum()
    });
    Outcome {
        library: S::NAME,
        mode,
        readers,
        reads,
        reads_per_s,
        reads_per_cpu_s,
        reader_cores,
        checked: reader_stats.iter().map(|r| r.checked).sum(),
        failed: reader_stats.iter().map(|r| r.failed).sum(),
        torn: reader_stats.iter().map(|r| r.torn).sum(),
        first_problem: reader_stats.into_iter().find_map(|r| r.first_problem),
        writer: writer_stats,
        steal: interference.map(|i| i.0),
        others: interference.map(|i| i.1),
        range: (reads_per_s, reads_per_s),
        rounds: 1,
    }
}

/// The run with the median reads/s stands for the configuration; counts are summed.
fn merge(mut runs: Vec<Outcome>) -> Outcome {
    runs.sort_by(|a, b| a.reads_per_s.total_cmp(&b.reads_per_s));
    let range = (runs[0].reads_per_s, runs[runs.len() - 1].reads_per_s);
    let rounds = runs.len();
    let (reads, checked, failed, torn) = runs
        .iter()
        .fold((0, 0, 0, 0), |(r, c, f, t), o| (r + o.reads, c + o.checked, f + o.failed, t + o.torn));
    let first_problem = runs.iter().find_map(|o| o.first_problem.clone());
    let mut median = runs.swap_remove(rounds / 2);
    median.range = range;
    median.rounds = rounds;
    (median.reads, median.checked, median.failed, median.torn) = (reads, checked, failed, torn);
    median.first_problem = first_problem;
    median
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

#[derive(Clone, Copy)]
enum Library {
    Frametree,
    Transforms,
    Compute,
}

fn main() -> ExitCode {
    let (duration, rounds) =
        if quick() { (Duration::from_millis(300), 1) } else { (Duration::from_secs(2), 3) };
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    println!(
        "concurrency: depth-{DEPTH} chain, {SAMPLES} samples/link, writer at {:.0} Hz, {:.1} s per run, \
         {rounds} rounds (median shown), {cores} cores",
        1.0 / WRITER_PERIOD.as_secs_f64(),
        duration.as_secs_f64()
    );

    let mut configs = Vec::new();
    for mode in [Mode::Stamp, Mode::Latest] {
        for readers in [1, 2] {
            configs.push((Library::Frametree, mode, readers, true));
            configs.push((Library::Transforms, mode, readers, true));
        }
    }
    // Controls: the same reads without the writer, to tell what the machine scales from what
    // the writer costs.
    for readers in [1, 2] {
        configs.push((Library::Frametree, Mode::Stamp, readers, false));
        configs.push((Library::Transforms, Mode::Stamp, readers, false));
        configs.push((Library::Compute, Mode::Stamp, readers, false));
    }
    // Rounds interleave the configurations, so that a slow spell of the machine does not
    // land on one configuration only.
    let mut runs: Vec<Vec<Outcome>> = configs.iter().map(|_| Vec::new()).collect();
    // A run during which other processes took CPU is repeated (a few times at most).
    let mut repeated = 0;
    for _ in 0..rounds {
        for (config, runs) in configs.iter().zip(&mut runs) {
            let &(library, mode, readers, with_writer) = config;
            for attempt in 0.. {
                let outcome = match library {
                    Library::Frametree => run(&fresh_frametree(), mode, readers, with_writer, duration),
                    Library::Transforms => run(&fresh_transforms(), mode, readers, with_writer, duration),
                    Library::Compute => run(&Compute, mode, readers, with_writer, duration),
                };
                if outcome.others.is_none_or(|c| c <= DISTURBED) || attempt == RETRIES {
                    runs.push(outcome);
                    break;
                }
                repeated += 1;
                std::thread::sleep(Duration::from_secs(1));
            }
        }
    }
    if repeated > 0 {
        println!("({repeated} runs repeated because other processes used CPU meanwhile)");
    }
    let slowest_writer = runs
        .iter()
        .flatten()
        .filter(|o| o.library == Ft::NAME)
        .filter_map(|o| o.writer.as_ref())
        .map(|w| w.writes as f64 / w.elapsed.as_secs_f64())
        .fold(f64::INFINITY, f64::min);
    let outcomes: Vec<Outcome> = runs.into_iter().map(merge).collect();

    print_table(&outcomes);
    print_summary(&outcomes, slowest_writer);

    let total_reads: u64 = outcomes.iter().map(|o| o.reads).sum();
    let bad: Vec<&Outcome> = outcomes.iter().filter(|o| o.failed > 0 || o.torn > 0).collect();
    if let Some(control) = outcomes.iter().find(|o| o.library == Compute::NAME && o.readers == 2) {
        let one = outcomes.iter().find(|o| o.library == Compute::NAME && o.readers == 1).unwrap();
        println!(
            "  the machine itself: threads sharing nothing scale {:.2}x from 1 to 2",
            control.reads_per_s / one.reads_per_s
        );
    }
    let disturbed = outcomes.iter().filter(|o| o.others.is_some_and(|c| c > DISTURBED)).count();
    if disturbed > 0 {
        println!(
            "  WARNING: other processes used CPU during {disturbed} of the runs shown: those numbers are disturbed"
        );
    }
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

fn print_table(outcomes: &[Outcome]) {
    let opt = |v: Option<f64>, precision: usize| v.map_or("?".to_owned(), |v| format!("{v:.precision$}"));
    println!();
    println!(
        "{:<18} {:<6} {:<6} {:>3} {:>10} {:>13} {:>10} {:>6} {:>10} {:>9} {:>6} {:>8} {:>8} {:>5} {:>6} {:>7} {:>6} {:>4}",
        "library",
        "mode",
        "writer",
        "rd",
        "reads/s",
        "range (M/s)",
        "per reader",
        "cores",
        "reads/CPUs",
        "writer Hz",
        "w CPU",
        "max lag",
        "late>1ms",
        "steal",
        "others",
        "checked",
        "failed",
        "torn"
    );
    for o in outcomes {
        let (hz, cpu, lag, late) = match &o.writer {
            Some(w) => (
                format!("{:.0}", w.writes as f64 / w.elapsed.as_secs_f64()),
                opt(w.cpu.map(|c| 100.0 * c.as_secs_f64() / w.elapsed.as_secs_f64()), 1) + "%",
                format!("{:.0}µs", w.max_lag.as_secs_f64() * 1e6),
                w.late.to_string(),
            ),
            None => ("-".into(), "-".into(), "-".into(), "-".into()),
        };
        println!(
            "{:<18} {:<6} {:<6} {:>3} {:>10.0} {:>13} {:>10.0} {:>6} {:>10} {:>9} {:>6} {:>8} {:>8} {:>5} {:>6} {:>7} {:>6} {:>4}",
            o.library,
            o.mode.name(),
            if o.writer.is_some() { "10kHz" } else { "none" },
            o.readers,
            o.reads_per_s,
            format!("{:.2}-{:.2}", o.range.0 / 1e6, o.range.1 / 1e6),
            o.reads_per_s / o.readers as f64,
            opt(o.reader_cores, 2),
            opt(o.reads_per_cpu_s, 0),
            hz,
            cpu,
            lag,
            late,
            opt(o.steal.map(|s| 100.0 * s), 0) + "%",
            opt(o.others, 2),
            o.checked,
            o.failed,
            o.torn
        );
    }
    println!(
        "(median of {} rounds; range: lowest-highest reads/s; cores: CPU time the readers got, in cores; \
         reads/CPUs: reads per second of reader CPU time; w CPU: the writer's CPU use; lag: how late a \
         tick was served; steal: machine CPU time the hypervisor took; others: cores other processes \
         used; checked/failed/torn: all rounds)",
        outcomes.first().map_or(0, |o| o.rounds)
    );
}

fn print_summary(outcomes: &[Outcome], slowest_writer: f64) {
    let find = |library: &str, mode: Mode, readers: usize, with_writer: bool| {
        outcomes
            .iter()
            .find(|o| {
                o.library == library
                    && o.mode == mode
                    && o.readers == readers
                    && o.writer.is_some() == with_writer
            })
            .unwrap()
    };
    println!();
    println!(
        "scaling 1 -> 2 readers (goal for frametree with the writer: >= 1.7x), frametree vs transforms+RwLock:"
    );
    for (mode, with_writer) in [(Mode::Stamp, true), (Mode::Latest, true), (Mode::Stamp, false)] {
        let (ft1, ft2) = (find(Ft::NAME, mode, 1, with_writer), find(Ft::NAME, mode, 2, with_writer));
        let (tf1, tf2) = (find(Tf::NAME, mode, 1, with_writer), find(Tf::NAME, mode, 2, with_writer));
        let scaling = ft2.reads_per_s / ft1.reads_per_s;
        let goal = if !with_writer {
            "control"
        } else if scaling >= 1.7 {
            "met"
        } else {
            "missed"
        };
        println!(
            "  {:<6} {:<11} frametree {:.2}x ({goal}), transforms+RwLock {:.2}x; \
             frametree/transforms {:.1}x with 1 reader, {:.1}x with 2",
            mode.name(),
            if with_writer { "with writer" } else { "no writer" },
            scaling,
            tf2.reads_per_s / tf1.reads_per_s,
            ft1.reads_per_s / tf1.reads_per_s,
            ft2.reads_per_s / tf2.reads_per_s
        );
    }
    println!(
        "  frametree writer: slowest run {:.0} Hz ({})",
        slowest_writer,
        if slowest_writer >= 0.99 / WRITER_PERIOD.as_secs_f64() { "holds 10 kHz" } else { "below 10 kHz" }
    );
}
