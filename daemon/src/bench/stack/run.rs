//! The harness side of the `stack` scenario: starts one system's processes for one N, opens
//! and closes the measured window, and turns what `/proc` and the peers say into a [`Row`].

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use frametree::ipc::names::Names;

use super::System;
use super::listeners::{ListenerResult, ready_marker};
use super::publishers::PublisherResult;
use super::report::{Row, judge};
use crate::bench::harness::{Daemon, histogram};
use crate::bench::{Options, Report};
use crate::child::ChildProcess;

/// The listener counts measured, up to `--max-listeners`.
pub const LISTENERS: [usize; 4] = [1, 4, 16, 64];

/// Runs the scenario: for each N, every system in turn (so that a change of the machine's
/// load touches them alike).
///
/// # Errors
/// A peer that does not start or does not report.
pub fn run(opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    for (i, n) in LISTENERS.iter().copied().filter(|&n| n <= opts.max_listeners).enumerate() {
        for system in chosen(opts) {
            step(&format!("stack: {} with {n} listener(s)", system.name()));
            let row =
                measure(system, n, i, opts).with_context(|| format!("stack: {} × {n}", system.name()))?;
            report.stack.push(row);
        }
    }
    step("stack: what a wake-up costs here");
    let window = opts.duration.clamp(Duration::from_millis(500), Duration::from_secs(10));
    report.stack_floor =
        Some(super::floor::measure(super::workload::TICK, window).context("stack: the wake-up floor")?);
    judge(&report.stack.clone(), &mut report.goals);
    Ok(())
}

/// The systems `opts` asks for (all when it names none).
fn chosen(opts: &Options) -> Vec<System> {
    System::all()
        .into_iter()
        .filter(|s| opts.systems.is_empty() || opts.systems.iter().any(|n| n == s.name()))
        .collect()
}

/// How long the systems run before the window opens: DDS discovery takes a few seconds, and
/// longer the more participants there are (every pair meets).
fn warm_up(system: System, listeners: usize) -> Duration {
    match system {
        System::Dds => Duration::from_secs(4) + Duration::from_millis(250) * listeners as u32,
        _ => Duration::from_secs(1),
    }
}

/// A DDS domain of this run's own for the `index`th N (tests use 100 and up).
fn dds_domain(index: usize) -> u16 {
    1 + (std::process::id() % 20) as u16 * 4 + index as u16
}

fn peer(kind: &str, system: System, root: &str, out: &Path) -> anyhow::Result<ChildProcess> {
    let out_s = out.to_str().context("a temporary path that is not UTF-8")?;
    ChildProcess::spawn_self(&["bench-peer", kind, "--system", system.name(), "--root", root, "--out", out_s])
        .with_context(|| format!("cannot start a {kind}"))
}

fn wait_ready(outs: &[PathBuf]) -> anyhow::Result<()> {
    let deadline = Instant::now() + Duration::from_secs(30);
    for out in outs {
        while !ready_marker(out).exists() {
            anyhow::ensure!(Instant::now() < deadline, "{} did not come up", out.display());
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    Ok(())
}

fn signal(process: &ChildProcess, signal: i32) {
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(process.pid() as i32, signal) };
}

/// A process's proportional set size, KiB (`/proc/PID/smaps_rollup`).
pub fn pss_kib(pid: u32) -> u64 {
    let text = std::fs::read_to_string(format!("/proc/{pid}/smaps_rollup")).unwrap_or_default();
    text.lines()
        .find_map(|l| l.strip_prefix("Pss:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

/// A file's size and the bytes it holds on its file system, KiB.
fn file_kib(path: &Path) -> (u64, u64) {
    use std::os::unix::fs::MetadataExt as _;
    std::fs::metadata(path).map(|m| (m.size() / 1024, m.blocks() * 512 / 1024)).unwrap_or((0, 0))
}

fn read<T: serde::de::DeserializeOwned>(out: &Path) -> anyhow::Result<T> {
    let bytes = std::fs::read(out).with_context(|| format!("no result in {}", out.display()))?;
    serde_json::from_slice(&bytes)
        .with_context(|| format!("a result in {} that does not parse", out.display()))
}

fn measure(system: System, n: usize, index: usize, opts: &Options) -> anyhow::Result<Row> {
    let tag = format!("stack-{}-{n}", system.name());
    let dir = std::env::temp_dir().join(format!("frametree-bench-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot make {}", dir.display()))?;
    let daemon = match system.serve_args() {
        Some(args) => Some(Daemon::start(&tag, &args.iter().map(String::as_str).collect::<Vec<_>>())?),
        None => None,
    };
    let root = match (system, &daemon) {
        (_, Some(d)) => d.root.clone(),
        (System::Socket, _) => dir.join("tf.sock").to_string_lossy().into_owned(),
        (System::Dds, _) => dds_domain(index).to_string(),
        _ => format!("frametree-bench-{}-{tag}", std::process::id()),
    };
    let pub_out = dir.join("publisher.json");
    let outs: Vec<PathBuf> = (0..n).map(|i| dir.join(format!("listener-{i}.json"))).collect();
    // The socket publisher is the server its listeners connect to; elsewhere the listeners
    // subscribe first, so that they see the statics and every batch from the first.
    let mut publisher = None;
    if system == System::Socket {
        publisher = Some(peer("stack-publisher", system, &root, &pub_out)?);
        wait_ready(std::slice::from_ref(&pub_out))?;
    }
    let listeners =
        outs.iter().map(|o| peer("stack-listener", system, &root, o)).collect::<anyhow::Result<Vec<_>>>()?;
    wait_ready(&outs)?;
    let publisher = match publisher {
        Some(p) => p,
        None => peer("stack-publisher", system, &root, &pub_out)?,
    };
    wait_ready(std::slice::from_ref(&pub_out))?;
    std::thread::sleep(warm_up(system, n));

    let client = match &daemon {
        Some(d) => Some(d.client(Duration::ZERO)?),
        None => None,
    };
    let stats = |c: &Option<frametree::ipc::Client>| -> anyhow::Result<Option<frametree::wire::DaemonStats>> {
        Ok(match c {
            Some(c) => Some(c.stats()?.0),
            None => None,
        })
    };
    let cpu = |p: &ChildProcess| p.cpu_time().unwrap_or_default();
    let cpu_all = || {
        (
            // The daemon is two processes: the owner and its gateway child.
            daemon.as_ref().and_then(|d| d.process.cpu_time_with_children()).unwrap_or_default(),
            cpu(&publisher),
            listeners.iter().map(cpu).sum::<Duration>(),
        )
    };
    for p in listeners.iter().chain([&publisher]) {
        signal(p, libc::SIGUSR1);
    }
    let before_stats = stats(&client)?;
    let before = cpu_all();
    let start = Instant::now();
    std::thread::sleep(opts.duration);
    let after = cpu_all();
    let elapsed = start.elapsed();
    let after_stats = stats(&client)?;
    let pss_daemon = daemon.as_ref().map_or(0, |d| {
        let owner = d.process.pid();
        pss_kib(owner) + crate::child::children_of(owner).into_iter().map(pss_kib).sum::<u64>()
    });
    let pss_publisher = pss_kib(publisher.pid());
    let pss_listeners: u64 = listeners.iter().map(|l| pss_kib(l.pid())).sum();
    let (mirror_reserved_kib, mirror_resident_kib) = match &daemon {
        Some(d) => file_kib(&Names::new(&d.root)?.mirror_path()),
        None => (0, 0),
    };
    drop(client);
    drop(listeners);
    drop(publisher);
    drop(daemon);

    let published: PublisherResult = read(&pub_out)?;
    let heard: Vec<ListenerResult> = outs.iter().map(|o| read(o)).collect::<anyhow::Result<_>>()?;
    let _ = std::fs::remove_dir_all(&dir);

    let pct = |a: Duration, b: Duration| 100.0 * a.saturating_sub(b).as_secs_f64() / elapsed.as_secs_f64();
    let (mut lookups, mut ages) = (histogram(), histogram());
    for h in &heard {
        for &ns in &h.lookup_ns {
            lookups.record(ns.max(1))?;
        }
        for &ns in &h.age_ns {
            ages.record(ns.clamp(1, 60_000_000_000))?;
        }
    }
    let mut sends = histogram();
    for &ns in &published.send_ns {
        sends.record(ns.max(1))?;
    }
    let (delivered, lost) = match (before_stats, after_stats) {
        (Some(b), Some(a)) => (
            a.updates - b.updates,
            (a.gaps - b.gaps) + (a.refused - b.refused) + published.refused + published.lost,
        ),
        _ => (
            heard.iter().map(|h| h.updates).sum(),
            heard.iter().map(|h| h.lost).sum::<u64>() * super::workload::BATCH as u64,
        ),
    };
    let publisher_cpu = after.1.saturating_sub(before.1);
    Ok(Row {
        system,
        listeners: n,
        seconds: elapsed.as_secs_f64(),
        cpu_pct: pct(after.0 + after.1 + after.2, before.0 + before.1 + before.2),
        daemon_pct: pct(after.0, before.0),
        publisher_pct: pct(after.1, before.1),
        listeners_pct: pct(after.2, before.2),
        lookups: lookups.len(),
        failed_lookups: heard.iter().map(|h| h.failed).sum(),
        lookup_p50_us: lookups.value_at_quantile(0.5) as f64 / 1e3,
        lookup_p99_us: lookups.value_at_quantile(0.99) as f64 / 1e3,
        age_p50_ms: ages.value_at_quantile(0.5) as f64 / 1e6,
        age_p99_ms: ages.value_at_quantile(0.99) as f64 / 1e6,
        pss_total_kib: pss_daemon + pss_publisher + pss_listeners,
        pss_daemon_kib: pss_daemon,
        pss_publisher_kib: pss_publisher,
        pss_per_listener_kib: pss_listeners / n.max(1) as u64,
        mirror_reserved_kib,
        mirror_resident_kib,
        sent: published.updates,
        delivered,
        lost,
        // The publisher's own count, to the nanosecond, over the batches it counted.
        publisher_us_per_batch: match published.cpu_ns {
            0 => publisher_cpu.as_secs_f64() * 1e6 / published.batches.max(1) as f64,
            ns => ns as f64 / 1e3 / published.batches.max(1) as f64,
        },
        send_p50_us: sends.value_at_quantile(0.5) as f64 / 1e3,
    })
}

/// The progress steps of a run of `opts`.
pub fn steps(opts: &Options) -> u64 {
    // Each system at each N, then the wake-up floor.
    (LISTENERS.iter().filter(|&&n| n <= opts.max_listeners).count() * chosen(opts).len()) as u64 + 1
}
