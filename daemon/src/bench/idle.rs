//! The `idle` scenario: what a daemon that serves nobody costs, over 30 s, against the
//! housekeeping it would do if it still looked at its runtime directory every second (one
//! walk taking iceoryx2's extra modes away, one look for dead processes), measured in this
//! process on the same directory in the same run.
//!
//! The daemon gets a runtime directory of its own, so that other frametree processes on the
//! host (which would make it tighten and clean up, as they should) do not count as its idling.
//! CPU time is the kernel's on-CPU nanoseconds of every thread (`/proc/PID/task/*/schedstat`),
//! not the 10 ms ticks of `/proc/PID/stat`.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use frametree::ipc::domain;
use iceoryx2::prelude::*;

use super::{Goal, Options, Report, Throughput};
use crate::child::ChildProcess;

/// How long the daemon idles while measured.
const IDLE: Duration = Duration::from_secs(30);

/// The goal, in cores.
const GOAL: f64 = 0.001;

/// On-CPU time of every thread of process `pid` so far.
fn cpu_of(pid: u32) -> Duration {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else { return Duration::ZERO };
    let ns: u64 = tasks
        .flatten()
        .filter_map(|task| std::fs::read_to_string(task.path().join("schedstat")).ok())
        .filter_map(|stat| stat.split_whitespace().next()?.parse::<u64>().ok())
        .sum();
    Duration::from_nanos(ns)
}

/// This thread's CPU time so far.
fn thread_cpu() -> Duration {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: a valid, writable timespec; the clock always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

/// The CPU one second of polling housekeeping costs in `dir`: a tightening walk and a look
/// for dead processes, repeated and averaged.
fn polling_cost(dir: &Path) -> anyhow::Result<Duration> {
    let node = NodeBuilder::new()
        .config(&domain::config_in(dir))
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<domain::Service>()
        .map_err(|e| anyhow::anyhow!("a node in {}: {e}", dir.display()))?;
    const ROUNDS: u32 = 200;
    let start = thread_cpu();
    for _ in 0..ROUNDS {
        domain::tighten(dir);
        let _ = node.try_cleanup_dead_nodes();
    }
    Ok((thread_cpu() - start) / ROUNDS)
}

/// Runs the scenario.
///
/// # Errors
/// A daemon that does not start.
pub fn run(_opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    step("idle: a daemon serving nobody");
    let dir = tempfile::Builder::new().prefix("frametree-bench-idle-").tempdir()?;
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o700))?;
    }
    let root = format!("frametree-bench-{}-idle", std::process::id());
    let args = ["serve", "-q", "--no-state", "--service", root.as_str()];
    let daemon = ChildProcess::spawn_self_with(&args, domain::RUNTIME_DIR_ENV, dir.path().as_os_str())
        .context("cannot start a daemon")?;
    let deadline = Instant::now() + Duration::from_secs(10);
    let has_mirror = || {
        std::fs::read_dir(dir.path())
            .map(|mut entries| {
                entries.any(|e| e.is_ok_and(|e| e.path().extension().is_some_and(|x| x == "mirror")))
            })
            .unwrap_or(false)
    };
    while !has_mirror() {
        anyhow::ensure!(Instant::now() < deadline, "the idle daemon did not come up");
        std::thread::sleep(Duration::from_millis(20));
    }
    // Its start's own files are tightened and looked at by its first housekeeping rounds.
    std::thread::sleep(Duration::from_secs(3));
    // The daemon is two processes: the owner and its gateway child.
    let both = || {
        let owner = daemon.pid();
        cpu_of(owner) + crate::child::children_of(owner).into_iter().map(cpu_of).sum::<Duration>()
    };
    let before = both();
    std::thread::sleep(IDLE);
    let idle = both().saturating_sub(before).as_secs_f64() / IDLE.as_secs_f64();
    let polling = polling_cost(dir.path())?.as_secs_f64();
    drop(daemon);
    report.throughputs.push(Throughput {
        name: "idle daemon, 30 s".to_owned(),
        per_second: 0.0,
        lost: 0,
        daemon_cores: idle,
    });
    report.throughputs.push(Throughput {
        name: "baseline: polling housekeeping, 1/s".to_owned(),
        per_second: 1.0,
        lost: 0,
        daemon_cores: polling,
    });
    report.goals.push(Goal {
        goal: "idle daemon ≤ 0.1 % of a core over 30 s".to_owned(),
        measured: format!(
            "{:.4} % of a core (polling its runtime directory each second would add {:.4} %)",
            idle * 100.0,
            polling * 100.0
        ),
        met: idle <= GOAL,
    });
    Ok(())
}
