//! What the `stack` scenario reports: one [`Row`] per system and listener count, the table,
//! the break-even points, and the goals of issue #29 judged on the rows of the same run.

use std::fmt::Write as _;

use serde::Serialize;

use super::floor::Floor;
use super::{System, workload};
use crate::bench::Goal;

/// One system at one listener count.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// Which system.
    pub system: System,
    /// Listener processes.
    pub listeners: usize,
    /// The measured window, seconds.
    pub seconds: f64,
    /// CPU of every process involved, % of one core.
    pub cpu_pct: f64,
    /// The daemon's share (frametree only).
    pub daemon_pct: f64,
    /// The publisher's share.
    pub publisher_pct: f64,
    /// All listeners' share.
    pub listeners_pct: f64,
    /// Lookups answered in the window.
    pub lookups: u64,
    /// Lookups that failed.
    pub failed_lookups: u64,
    /// Median lookup time, µs.
    pub lookup_p50_us: f64,
    /// 99th percentile lookup time, µs.
    pub lookup_p99_us: f64,
    /// Median age of an answer (now minus its stamp), ms.
    pub age_p50_ms: f64,
    /// 99th percentile age, ms.
    pub age_p99_ms: f64,
    /// PSS of every process, KiB.
    pub pss_total_kib: u64,
    /// The daemon's PSS.
    pub pss_daemon_kib: u64,
    /// The publisher's PSS.
    pub pss_publisher_kib: u64,
    /// A listener's PSS (mean).
    pub pss_per_listener_kib: u64,
    /// The size of the daemon's mirror file on tmpfs, KiB (its pages mapped by the daemon and
    /// the listeners are already in their PSS).
    pub mirror_reserved_kib: u64,
    /// The mirror's pages actually held by tmpfs, KiB.
    pub mirror_resident_kib: u64,
    /// Updates the publisher sent in the window.
    pub sent: u64,
    /// Updates delivered: stored by the daemon (frametree), or received by all listeners
    /// together (tf2's models: each listener receives every update).
    pub delivered: u64,
    /// Updates lost or refused.
    pub lost: u64,
    /// The publisher's CPU per batch, µs.
    pub publisher_us_per_batch: f64,
    /// The publisher's median wall time per send, µs.
    pub send_p50_us: f64,
}

/// The row of `system` at `n` listeners.
fn find(rows: &[Row], system: System, n: usize) -> Option<&Row> {
    rows.iter().find(|r| r.system == system && r.listeners == n)
}

/// The smallest listener count at which frametree's host CPU is no more than `other`'s,
/// interpolated linearly between the measured counts: `Some(n)` (1.0 if already at one
/// listener), `None` when it is not reached within the measured range.
///
/// ```
/// use frametree_daemon::bench::stack::break_even;
/// assert_eq!(break_even(&[(1, 7.0, 2.0), (4, 8.0, 5.0), (16, 8.0, 11.0)]), Some(10.0));
/// assert_eq!(break_even(&[(1, 1.0, 2.0)]), Some(1.0));
/// assert_eq!(break_even(&[(1, 7.0, 2.0), (4, 8.0, 5.0)]), None);
/// ```
pub fn break_even(points: &[(usize, f64, f64)]) -> Option<f64> {
    let mut last: Option<(f64, f64)> = None;
    for &(n, ours, theirs) in points {
        let diff = ours - theirs;
        if diff <= 0.0 {
            return Some(match last {
                None => n as f64,
                Some((n0, d0)) => n0 + (n as f64 - n0) * d0 / (d0 - diff),
            });
        }
        last = Some((n as f64, diff));
    }
    None
}

/// The break-even of `ours` (one of frametree's systems) against `other` on `rows`.
pub fn break_even_against(rows: &[Row], ours: System, other: System) -> Option<f64> {
    let mut ns: Vec<usize> = rows.iter().map(|r| r.listeners).collect();
    ns.sort_unstable();
    ns.dedup();
    let points: Vec<(usize, f64, f64)> = ns
        .into_iter()
        .filter_map(|n| Some((n, find(rows, ours, n)?.cpu_pct, find(rows, other, n)?.cpu_pct)))
        .collect();
    break_even(&points)
}

/// The systems of kind `frametree` (frametree's own, or else the baselines) that `rows` hold.
fn measured(rows: &[Row], frametree: bool) -> Vec<System> {
    System::all()
        .into_iter()
        .filter(|&s| s.is_frametree() == frametree && rows.iter().any(|r| r.system == s))
        .collect()
}

/// Each of frametree's systems against each baseline that `rows` hold, with the break-even.
fn break_evens(rows: &[Row]) -> Vec<(System, System, Option<f64>)> {
    let mut out = Vec::new();
    for ours in measured(rows, true) {
        for other in measured(rows, false) {
            out.push((ours, other, break_even_against(rows, ours, other)));
        }
    }
    out
}

/// The table, the break-even points and the wake-up floor, as text.
pub fn text(rows: &[Row], floor: Option<&Floor>) -> String {
    let mut out = String::from("\nhost cost: one tree against every listener's own (CPU in % of one core)\n");
    let _ = writeln!(
        out,
        "{:<10} {:>3} {:>7} {:>7} {:>7} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9} {:>9} {:>6} {:>8}",
        "system",
        "N",
        "total",
        "daemon",
        "publ.",
        "listen.",
        "p50 µs",
        "p99 µs",
        "age p50",
        "age p99",
        "PSS KiB",
        "/listener",
        "mirror",
        "delivered",
        "lost",
        "µs/batch"
    );
    for r in rows {
        let _ = writeln!(
            out,
            "{:<10} {:>3} {:>7.2} {:>7.2} {:>7.2} {:>8.2} {:>8.2} {:>8.2} {:>6.1}ms {:>6.1}ms {:>9} {:>9} {:>9} {:>9} {:>6} {:>8.1}",
            r.system.name(),
            r.listeners,
            r.cpu_pct,
            r.daemon_pct,
            r.publisher_pct,
            r.listeners_pct,
            r.lookup_p50_us,
            r.lookup_p99_us,
            r.age_p50_ms,
            r.age_p99_ms,
            r.pss_total_kib,
            r.pss_per_listener_kib,
            if r.mirror_reserved_kib > 0 {
                format!("{}/{}", r.mirror_resident_kib, r.mirror_reserved_kib)
            } else {
                "-".to_owned()
            },
            r.delivered,
            r.lost,
            r.publisher_us_per_batch,
        );
    }
    for (ours, other, at) in break_evens(rows) {
        let (ours, other) = (ours.name(), other.label());
        let _ = match at {
            Some(n) => writeln!(out, "break-even of {ours} against {other}: {n:.1} listeners"),
            None => {
                writeln!(out, "break-even of {ours} against {other}: not within the measured listener counts")
            }
        };
    }
    if let Some(f) = floor {
        let batches = 1.0 / workload::TICK.as_secs_f64();
        let period = workload::LOOKUP_PERIOD.as_secs_f64();
        let _ = writeln!(
            out,
            "wake-up floor: a thread woken every {:.0} ms costs {:.1} µs of CPU a wake-up here ({} wake-ups); \
             two processes woken a batch ({batches:.0}/s) cost {:.2} % of a core, two every {:.0} ms {:.2} %",
            f.period_ms,
            f.us_per_wake,
            f.wakes,
            f.pct_at(2.0 * batches),
            period * 1e3,
            f.pct_at(2.0 / period),
        );
    }
    out
}

/// The goals of #29 on this run's rows, for each of frametree's systems.
pub fn judge(rows: &[Row], goals: &mut Vec<Goal>) {
    for ours in measured(rows, true) {
        judge_one(rows, ours, goals);
    }
    for r in rows {
        if r.lost > 0 || r.failed_lookups > 0 {
            goals.push(Goal {
                goal: format!(
                    "stack, {} × {}: nothing lost, every lookup answered",
                    r.system.name(),
                    r.listeners
                ),
                measured: format!("{} updates lost, {} lookups failed", r.lost, r.failed_lookups),
                met: false,
            });
        }
    }
}

fn judge_one(rows: &[Row], f: System, goals: &mut Vec<Goal>) {
    let at = |s: System, n: usize| find(rows, s, n);
    let name = f.name();
    if let Some(worst) = rows.iter().filter(|r| r.system == f).map(|r| r.daemon_pct).reduce(f64::max) {
        goals.push(Goal {
            goal: format!("stack, {name}: daemon ≤ 0.5 % of a core (worst N)"),
            measured: format!("{worst:.2} %"),
            met: worst <= 0.5,
        });
    }
    let mut ratio = |goal: &str, a: Option<&Row>, b: Option<&Row>, limit: f64| {
        if let (Some(a), Some(b)) = (a, b) {
            let r = a.cpu_pct / b.cpu_pct.max(1e-9);
            goals.push(Goal {
                goal: format!("stack, {name}, {goal}"),
                measured: format!("{r:.2}× ({:.2} % / {:.2} %)", a.cpu_pct, b.cpu_pct),
                met: r <= limit,
            });
        }
    };
    ratio("N = 4: host CPU ≤ tf2's model over iceoryx2", at(f, 4), at(System::Iceoryx2, 4), 1.0);
    ratio("N = 16: host CPU ≤ 0.5 × tf2's model over iceoryx2", at(f, 16), at(System::Iceoryx2, 16), 0.5);
    ratio("N = 4: host CPU ≤ 0.1 × tf2's model over DDS", at(f, 4), at(System::Dds, 4), 0.1);
    if let (Some(ours), Some(raw)) = (at(f, 1), at(System::Iceoryx2, 1)) {
        let r = ours.publisher_us_per_batch / raw.publisher_us_per_batch.max(1e-9);
        goals.push(Goal {
            goal: format!(
                "stack, {name}, N = 1: publisher CPU per batch ≤ 1.2 × a raw iceoryx2 publisher's (same bytes)"
            ),
            measured: format!(
                "{r:.2}× ({:.1} µs / {:.1} µs)",
                ours.publisher_us_per_batch, raw.publisher_us_per_batch
            ),
            met: r <= 1.2,
        });
    }
}

/// The plot: host CPU against listeners, one line per system, the break-even points under
/// the title.
pub fn plot(rows: &[Row]) -> String {
    let systems = System::all();
    let points: Vec<Vec<(f64, f64)>> = systems
        .iter()
        .map(|&s| rows.iter().filter(|r| r.system == s).map(|r| (r.listeners as f64, r.cpu_pct)).collect())
        .collect();
    let lines: Vec<crate::svg::Line<'_>> = systems
        .iter()
        .zip(&points)
        .filter(|(_, p)| !p.is_empty())
        .map(|(s, p)| crate::svg::Line { label: s.label(), points: p })
        .collect();
    let most = rows.iter().map(|r| r.listeners).max().unwrap_or(0);
    let note: Vec<String> = break_evens(rows)
        .into_iter()
        .map(|(ours, other, at)| match at {
            Some(n) => format!("{} / {}: {n:.1}", ours.name(), other.name()),
            None => format!("{} / {}: beyond {most}", ours.name(), other.name()),
        })
        .collect();
    crate::svg::lines(
        "Host CPU: one shared tree against a buffer in every listener",
        &format!("break-even (listeners): {}", note.join(", ")),
        &crate::svg::Axes {
            x: "listener processes (log scale)",
            y: "CPU, % of one core (all processes, log scale)",
            log_x: true,
            log_y: true,
        },
        &lines,
    )
}
