//! The `sporadic` scenario: how a lookup fares when robot code asks now and then (a laser
//! callback at 40 Hz, a controller at 100 Hz) rather than back to back. Depth-N interpolated
//! lookups from this process, one every 0, 1, 10 and 25 ms, through four paths interleaved in
//! one run (each op preceded by the gap, the paths taking turns): the `Client` reading the
//! daemon's shared-memory mirror, the same lookup as a request through the daemon's loop (the
//! path before the mirror), a blocking Unix-socket server doing it in its own `Buffer`, and
//! the in-process `Buffer`. Then back to back, mirror against in-process; and the `readers`
//! scenario: the daemon's ingest rate alone, then with 16 reader processes looking up flat out.

use std::time::{Duration, Instant};

use anyhow::Context as _;
use frametree::ipc::names::monotonic_ns;
use frametree::{At, Buffer, TransformSource};

use super::harness::{Daemon, SAMPLES, frame, histogram, measure, publish_for, query_stamp, uds_peer};
use super::peers;
use super::report::{Goal, Latency, Options, Report, Throughput};
use crate::child::ChildProcess;

/// The gaps between lookups, in milliseconds.
pub const GAPS_MS: [u64; 4] = [0, 1, 10, 25];

/// The paths, in the order they take turns, as named in the report.
pub const PATHS: [&str; 4] = ["mirror", "daemon request", "unix socket", "in-process Buffer"];

/// The report's name of one path at one gap.
pub fn name(gap_ms: u64, path: &str) -> String {
    format!("sporadic {gap_ms} ms, {path}")
}

/// Runs the sporadic lookups and the back-to-back pair.
///
/// # Errors
/// A peer that does not start, or a failed lookup.
pub fn sporadic(opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    let (depth, leaf) = (opts.depth, frame(opts.depth));
    let daemon = Daemon::start("sporadic", &[])?;
    daemon.fill(depth)?;
    let client = daemon.client(frametree::ipc::DEFAULT_SPIN)?;
    let (_peer, mut uds) = uds_peer("sporadic", depth)?;
    let buffer = Buffer::new();
    peers::fill_chain(&buffer, depth, SAMPLES);

    for gap_ms in GAPS_MS {
        step(&format!("sporadic: one lookup every {gap_ms} ms"));
        let gap = Duration::from_millis(gap_ms);
        // Enough samples per path for a p99 within a bounded time.
        let per_path = match gap_ms {
            0 => u64::MAX,
            _ => (opts.duration.as_millis() as u64 / (gap_ms * PATHS.len() as u64)).clamp(200, 1000),
        };
        let mut h = [histogram(), histogram(), histogram(), histogram()];
        let start = Instant::now();
        let mut i = 0u64;
        loop {
            let path = (i % PATHS.len() as u64) as usize;
            if gap > Duration::ZERO {
                std::thread::sleep(gap);
            }
            let at = query_stamp(i);
            let t0 = monotonic_ns();
            match path {
                0 => drop(client.lookup("f0", &leaf, At::Stamp(at))?),
                1 => drop(client.lookup_through_daemon("f0", &leaf, At::Stamp(at))?),
                2 => drop(uds.lookup("f0", &leaf, at).map_err(anyhow::Error::msg)?),
                _ => drop(buffer.lookup("f0", &leaf, At::Stamp(at))?),
            }
            let ns = (monotonic_ns() - t0).max(1) as u64;
            // The first round of each path warms it up.
            if i >= PATHS.len() as u64 {
                h[path].record(ns)?;
            }
            i += 1;
            let done = match gap_ms {
                0 => start.elapsed() >= opts.duration,
                _ => i >= (per_path + 1) * PATHS.len() as u64,
            };
            if done {
                break;
            }
        }
        let elapsed = start.elapsed();
        for (path, h) in PATHS.iter().zip(&h) {
            report.latencies.push(Latency::of(&name(gap_ms, path), h, elapsed));
        }
    }

    step("back to back: mirror and in-process Buffer");
    let half = opts.duration / 2;
    let (h, t) = measure(half, |i| Ok(client.lookup("f0", &leaf, At::Stamp(query_stamp(i))).map(drop)?))?;
    report.latencies.push(Latency::of("back to back, mirror", &h, t));
    let (h, t) = measure(half, |i| Ok(buffer.lookup("f0", &leaf, At::Stamp(query_stamp(i))).map(drop)?))?;
    report.latencies.push(Latency::of("back to back, in-process Buffer", &h, t));
    Ok(())
}

/// How many reader processes the `readers` scenario starts.
pub const READERS: usize = 16;

/// The SCHED_FIFO priority of the daemon and the publisher in the real-time round.
pub const REALTIME_PRIORITY: u8 = 10;

/// The daemon's ingest (one publisher) alone, then with [`READERS`] processes looking up on
/// the mirror as fast as they can: at their normal priority, at nice 19, and with the daemon
/// and the publisher at SCHED_FIFO (as a robot's drivers run), each round against its own
/// solo rate.
///
/// # Errors
/// A peer that does not start, or a failed send.
pub fn readers(opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    let daemon = Daemon::start("readers", &[])?;
    daemon.fill(opts.depth)?;
    step("readers: ingest alone");
    let solo = publish_for(&daemon, 1, opts.duration, "solo")?;
    report.throughputs.push(Throughput { name: SOLO.into(), ..solo });
    for (round, nice) in [("", false), (NICED, true)] {
        step(&format!("readers: ingest with {READERS} reader processes{round}"));
        let peers = start_readers(&daemon, opts.depth, nice)?;
        let loaded = publish_for(&daemon, 1, opts.duration, if nice { "niced" } else { "readers" })?;
        drop(peers);
        report.throughputs.push(Throughput { name: loaded_name(round), ..loaded });
    }
    drop(daemon);

    // The real-time round needs the right to SCHED_FIFO; without it, it says so in the report.
    let priority = REALTIME_PRIORITY.to_string();
    let permitted = std::thread::spawn(|| crate::realtime::make_current_thread_realtime(REALTIME_PRIORITY))
        .join()
        .map_err(|_| anyhow::anyhow!("the real-time probe panicked"))?;
    if let Err(e) = permitted {
        step(&format!("readers: the real-time round is not measured: {e}"));
        report.goals.push(super::Goal {
            goal: format!("ingest with {READERS} reader processes{REALTIME} ≥ 90 % of alone"),
            measured: format!("not measured: {e}"),
            met: false,
        });
        return Ok(());
    }
    let daemon = Daemon::start("readers-rt", &["--realtime", &priority])?;
    daemon.fill(opts.depth)?;
    step("readers: ingest alone, daemon and publisher real-time");
    let rt = Some(REALTIME_PRIORITY);
    let solo = super::harness::publish_at(&daemon, 1, opts.duration, "solo_rt", rt)?;
    report.throughputs.push(Throughput { name: format!("{SOLO}{REALTIME}"), ..solo });
    step(&format!("readers: ingest with {READERS} reader processes{REALTIME}"));
    let peers = start_readers(&daemon, opts.depth, false)?;
    let loaded = super::harness::publish_at(&daemon, 1, opts.duration, "readers_rt", rt)?;
    drop(peers);
    report.throughputs.push(Throughput { name: loaded_name(REALTIME), ..loaded });
    Ok(())
}

const SOLO: &str = "readers: ingest alone, 1 publisher";
const NICED: &str = " at nice 19";
const REALTIME: &str = ", daemon and publisher SCHED_FIFO";

fn loaded_name(round: &str) -> String {
    format!("readers: ingest with {READERS} reader processes{round}")
}

/// Starts [`READERS`] reader processes on `daemon`'s mirror and lets them get going.
fn start_readers(daemon: &Daemon, depth: usize, nice: bool) -> anyhow::Result<Vec<ChildProcess>> {
    let depth = depth.to_string();
    let mut args = vec!["bench-peer", "reader", "--service", &daemon.root, "--depth", &depth];
    if nice {
        args.push("--nice");
    }
    let peers = (0..READERS)
        .map(|_| ChildProcess::spawn_self(&args))
        .collect::<Result<Vec<_>, _>>()
        .context("cannot start the reader processes")?;
    // Let them map the mirror and get going.
    std::thread::sleep(Duration::from_millis(300));
    Ok(peers)
}

/// A reader process of the `readers` scenario: looks up the benchmark chain on the mirror of
/// `root` until told to stop.
///
/// # Errors
/// When the daemon is not there.
pub fn reader_peer(
    root: &str,
    depth: usize,
    nice: bool,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<(), String> {
    if nice {
        // SAFETY: nice(2) on this process.
        unsafe { libc::nice(19) };
    }
    let client = frametree::ipc::ClientBuilder::new().service(root).build().map_err(|e| e.to_string())?;
    let leaf = frame(depth);
    let mut i = 0u64;
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        std::hint::black_box(
            client.lookup("f0", &leaf, At::Stamp(query_stamp(i))).map_err(|e| e.to_string())?,
        );
        i += 1;
    }
    Ok(())
}

/// The goals of these scenarios, against the baselines of the same run.
pub fn judge(report: &Report, goals: &mut Vec<Goal>) {
    let get = |gap: u64, path: &str| report.latency(&name(gap, path));
    let mut ratio =
        |goal: String, a: Option<&Latency>, b: Option<&Latency>, pick: fn(&Latency) -> f64, limit: f64| {
            if let (Some(a), Some(b)) = (a, b) {
                let r = pick(a) / pick(b);
                goals.push(super::Goal {
                    goal,
                    measured: format!("{:.2}× ({:.2} µs / {:.2} µs)", r, pick(a), pick(b)),
                    met: r <= limit,
                });
            }
        };
    for gap in GAPS_MS {
        let mirror = get(gap, PATHS[0]);
        let (uds, inproc) = (get(gap, PATHS[2]), get(gap, PATHS[3]));
        ratio(
            format!("sporadic {gap} ms: mirror p50 ≤ 1.5 × in-process p50"),
            mirror,
            inproc,
            |l| l.p50_us,
            1.5,
        );
        ratio(
            format!("sporadic {gap} ms: mirror p50 ≤ 0.25 × Unix-socket p50"),
            mirror,
            uds,
            |l| l.p50_us,
            0.25,
        );
        ratio(format!("sporadic {gap} ms: mirror p99 ≤ Unix-socket p99"), mirror, uds, |l| l.p99_us, 1.0);
    }
    ratio(
        "back to back: mirror p50 ≤ 2 × in-process p50".into(),
        report.latency("back to back, mirror"),
        report.latency("back to back, in-process Buffer"),
        |l| l.p50_us,
        2.0,
    );
    let rate = |name: &str| report.throughputs.iter().find(|t| t.name == name).map(|t| t.per_second);
    for suffix in ["", NICED, REALTIME] {
        let solo = if suffix == REALTIME { format!("{SOLO}{REALTIME}") } else { SOLO.to_owned() };
        if let (Some(alone), Some(loaded)) = (rate(&solo), rate(&loaded_name(suffix))) {
            goals.push(super::Goal {
                goal: format!("ingest with {READERS} reader processes{suffix} ≥ 90 % of alone"),
                measured: format!("{:.0} % ({loaded:.0} / {alone:.0} updates/s)", 100.0 * loaded / alone),
                met: loaded >= 0.9 * alone,
            });
        }
    }
}
