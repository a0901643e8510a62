//! What a `frametree bench` run reports: the options it ran with, its latency distributions
//! and rates, and the goals judged against the baselines of the same run.

use std::time::Duration;

use hdrhistogram::Histogram;
use serde::Serialize;

/// What to run.
#[derive(Clone, Debug)]
pub struct Options {
    /// How long each measurement runs.
    pub duration: Duration,
    /// Links on the looked-up path.
    pub depth: usize,
    /// Which scenarios (`lookup`, `stream`, `ingest`, `fanout`, `inprocess`, `flood`, `soak`).
    pub scenarios: Vec<String>,
    /// Show progress on stderr.
    pub progress: bool,
    /// The most listener processes the `stack` scenario starts (1, 4, 16, 64 up to it).
    pub max_listeners: usize,
    /// The systems the `stack` scenario measures, by name (empty: all).
    pub systems: Vec<String>,
}

/// One measured latency distribution, in microseconds.
#[derive(Clone, Debug, Serialize)]
pub struct Latency {
    /// What was measured.
    pub name: String,
    /// Samples.
    pub n: u64,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest.
    pub max_us: f64,
    /// Operations per second over the measurement.
    pub per_second: f64,
    /// (latency µs, quantile) points of the distribution, for plots.
    #[serde(skip)]
    pub curve: Vec<(f64, f64)>,
}

impl Latency {
    /// Summarises a histogram of nanoseconds recorded over `elapsed`.
    pub fn of(name: &str, h: &Histogram<u64>, elapsed: Duration) -> Latency {
        let us = |ns: u64| ns as f64 / 1000.0;
        let curve = [0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.95, 0.99, 0.995, 0.999, 0.9999, 1.0]
            .iter()
            .map(|&q| (us(h.value_at_quantile(q)).max(0.01), q))
            .collect();
        Latency {
            name: name.to_owned(),
            n: h.len(),
            p50_us: us(h.value_at_quantile(0.5)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
            per_second: h.len() as f64 / elapsed.as_secs_f64().max(1e-9),
            curve,
        }
    }
}

/// One throughput measurement.
#[derive(Clone, Debug, Serialize)]
pub struct Throughput {
    /// What was measured.
    pub name: String,
    /// Operations per second.
    pub per_second: f64,
    /// Operations lost (must be 0).
    pub lost: u64,
    /// CPU the daemon used, in cores (1.0: one core busy).
    pub daemon_cores: f64,
}

/// A goal and whether it was met.
#[derive(Clone, Debug, Serialize)]
pub struct Goal {
    /// The goal, in words.
    pub goal: String,
    /// The measured figure, in words.
    pub measured: String,
    /// Met or missed.
    pub met: bool,
}

/// Everything one run measured.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Report {
    /// Latency distributions.
    pub latencies: Vec<Latency>,
    /// Throughputs.
    pub throughputs: Vec<Throughput>,
    /// The goals, against the baselines of this run.
    pub goals: Vec<Goal>,
    /// The machine: cores, kernel.
    pub machine: String,
    /// The `stack` scenario's rows.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub stack: Vec<super::stack::Row>,
    /// What a wake-up costs on this host (with the `stack` scenario).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stack_floor: Option<super::stack::Floor>,
    /// The growth curves.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub curves: Vec<super::growth::Curve>,
}

impl Report {
    /// The latency named `name`.
    pub fn latency(&self, name: &str) -> Option<&Latency> {
        self.latencies.iter().find(|l| l.name == name)
    }

    /// Checks the goals that this run's figures allow checking, then those `more` checks (the
    /// scenarios' own).
    pub fn judge(&mut self, more: impl FnOnce(&Report, &mut Vec<Goal>)) {
        let mut goals = Vec::new();
        let mut ratio =
            |goal: &str, a: Option<&Latency>, b: Option<&Latency>, pick: fn(&Latency) -> f64, limit: f64| {
                if let (Some(a), Some(b)) = (a, b) {
                    let r = pick(a) / pick(b);
                    goals.push(Goal {
                        goal: goal.to_owned(),
                        measured: format!("{:.2}× ({:.2} µs / {:.2} µs)", r, pick(a), pick(b)),
                        met: r <= limit,
                    });
                }
            };
        let (spin, block) =
            (self.latency("lookup, frametree, spin"), self.latency("lookup, frametree, blocking"));
        let uds = self.latency("lookup, unix socket");
        ratio("lookup p50 ≤ 0.6 × Unix-socket p50", spin, uds, |l| l.p50_us, 0.6);
        ratio("lookup p99 ≤ Unix-socket p99", spin, uds, |l| l.p99_us, 1.0);
        ratio(
            "lookup p50 ≤ 1.3 × raw iceoryx2 p50 (spin)",
            spin,
            self.latency("lookup, raw iceoryx2, spin"),
            |l| l.p50_us,
            1.3,
        );
        ratio(
            "lookup p50 ≤ 1.3 × raw iceoryx2 p50 (blocking)",
            block,
            self.latency("lookup, raw iceoryx2, blocking"),
            |l| l.p50_us,
            1.3,
        );
        ratio(
            "stream p50 ≤ 3 × raw one-way pub/sub p50",
            self.latency("stream, frametree"),
            self.latency("stream, raw iceoryx2 pub/sub"),
            |l| l.p50_us,
            3.0,
        );
        for t in &self.throughputs {
            if t.name.starts_with("ingest") {
                goals.push(Goal {
                    goal: format!("{}: ≥ 1,000,000 updates/s, zero loss", t.name),
                    measured: format!(
                        "{:.0} updates/s, {} lost, daemon {:.2} cores",
                        t.per_second, t.lost, t.daemon_cores
                    ),
                    met: t.per_second >= 1e6 && t.lost == 0,
                });
            }
            if t.name == "idle daemon" {
                goals.push(Goal {
                    goal: "idle daemon ≈ 0% CPU".to_owned(),
                    measured: format!("{:.2}% of a core", t.daemon_cores * 100.0),
                    met: t.daemon_cores < 0.01,
                });
            }
        }
        more(self, &mut goals);
        // Scenarios may have judged their own goals already: keep them, after these.
        goals.append(&mut self.goals);
        self.goals = goals;
    }

    /// The report as text tables.
    pub fn text(&self) -> String {
        use std::fmt::Write as _;
        let mut out = format!("frametree bench on {}\n\n", self.machine);
        let _ = writeln!(
            out,
            "{:<40} {:>9} {:>10} {:>10} {:>10} {:>11} {:>12}",
            "latency", "n", "p50 µs", "p99 µs", "p99.9 µs", "max µs", "per second"
        );
        for l in &self.latencies {
            let _ = writeln!(
                out,
                "{:<40} {:>9} {:>10.2} {:>10.2} {:>10.2} {:>11.1} {:>12.0}",
                l.name, l.n, l.p50_us, l.p99_us, l.p999_us, l.max_us, l.per_second
            );
        }
        if !self.throughputs.is_empty() {
            let _ = writeln!(
                out,
                "\n{:<40} {:>14} {:>8} {:>14}",
                "throughput", "per second", "lost", "daemon cores"
            );
            for t in &self.throughputs {
                let _ = writeln!(
                    out,
                    "{:<40} {:>14.0} {:>8} {:>14.2}",
                    t.name, t.per_second, t.lost, t.daemon_cores
                );
            }
        }
        if !self.stack.is_empty() {
            out.push_str(&super::stack::text(&self.stack, self.stack_floor.as_ref()));
        }
        if !self.curves.is_empty() {
            out.push_str(&super::growth::text(&self.curves));
        }
        if !self.goals.is_empty() {
            let _ = writeln!(out, "\ngoals (ratios against baselines of this run):");
            for g in &self.goals {
                let _ =
                    writeln!(out, "  [{}] {}: {}", if g.met { "met" } else { "MISSED" }, g.goal, g.measured);
            }
        }
        out
    }
}
