//! How cost grows with the work, one curve per scenario (each its own `--scenarios` name):
//! - `depth`: lookup time against path depth (1–64), the daemon's mirror and the in-process
//!   `Buffer` beside the `transforms` crate (when the build has that baseline);
//! - `frames`: lookup time of a depth-5 path against frames in the tree (10–100,000; the
//!   others in an 8-ary tree of statics under the root), `Buffer` and `transforms`, and the
//!   mirror up to 10,000 frames (a daemon made for them, 16 samples a link);
//! - `batch`: the daemon's CPU per update against batch size (1–1,000) at 10,000 updates/s;
//! - `rate`: the daemon's CPU against the update rate it stored (100 to 100,000 updates/s asked) in the
//!   robot's batches of 21.
//!
//! The publisher of the last two is a thread of the harness that wakes every millisecond and
//! sends what is due; the daemon's CPU (from `/proc`) is reported beside that of one listener
//! of tf2's model (the `stack` scenario's, fed the same batches on plain iceoryx2): what every
//! listener pays there, against what the one daemon pays here. Each curve's slope is
//! the least-squares fit of log y on log x: 0 is flat, 1 linear.

use std::time::{Duration, Instant};

use frametree::ipc::PublisherBuilder;
use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource};
use serde::Serialize;

use super::baseline;
use super::harness::{Daemon, SAMPLES, frame, measure, query_stamp};
use super::peers::chain_at;
use super::report::{Options, Report};

/// One measured curve.
#[derive(Clone, Debug, Serialize)]
pub struct Curve {
    /// The scenario (and plot) it belongs to.
    pub plot: String,
    /// Which system.
    pub label: String,
    /// What x is.
    pub x: String,
    /// What y is.
    pub y: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
}

impl Curve {
    /// The slope of log y against log x (least squares): 0 flat, 1 linear.
    ///
    /// ```
    /// use frametree_daemon::bench::Curve;
    /// let c = |points: Vec<(f64, f64)>| Curve { plot: String::new(), label: String::new(), x: String::new(), y: String::new(), points };
    /// assert!((c(vec![(1.0, 3.0), (10.0, 30.0), (100.0, 300.0)]).slope() - 1.0).abs() < 1e-9);
    /// assert!(c(vec![(10.0, 2.0), (1000.0, 2.0)]).slope().abs() < 1e-9);
    /// ```
    pub fn slope(&self) -> f64 {
        let pts: Vec<(f64, f64)> =
            self.points.iter().filter(|p| p.0 > 0.0 && p.1 > 0.0).map(|p| (p.0.ln(), p.1.ln())).collect();
        let n = pts.len() as f64;
        if n < 2.0 {
            return 0.0;
        }
        let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
        let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
        if sxx == 0.0 { 0.0 } else { sxy / sxx }
    }
}

/// The time of a point: a tenth of the run's duration, at least 0.2 s.
fn point_time(opts: &Options) -> Duration {
    (opts.duration / 10).max(Duration::from_millis(200))
}

/// The median time of `op` over `time`, nanoseconds.
fn p50_ns(time: Duration, op: impl FnMut(u64) -> anyhow::Result<()>) -> anyhow::Result<f64> {
    let (h, _) = measure(time, op)?;
    Ok(h.value_at_quantile(0.5) as f64)
}

fn curve(plot: &str, label: &str, x: &str, y: &str, points: Vec<(f64, f64)>) -> Curve {
    Curve { plot: plot.into(), label: label.into(), x: x.into(), y: y.into(), points }
}

/// The in-process trees of a point: frametree's `Buffer` and, when this build has it, the
/// baseline's registry, fed the same transforms.
struct InProcess {
    buffer: Buffer,
    registry: Option<baseline::Registry>,
}

impl InProcess {
    fn new() -> InProcess {
        let registry = baseline::Registry::new().map_err(|e| eprintln!("frametree bench: {e:#}")).ok();
        InProcess { buffer: Buffer::new(), registry }
    }

    fn add(&mut self, t: StampedTransform, is_static: bool) -> anyhow::Result<()> {
        if let Some(registry) = &mut self.registry {
            registry.add(&t, is_static)?;
        }
        match is_static {
            true => self.buffer.insert_static(t)?,
            false => self.buffer.insert(t)?,
        }
        Ok(())
    }

    /// The benchmark chain of `depth` links, [`SAMPLES`] stamps of it.
    fn add_chain(&mut self, depth: usize) -> anyhow::Result<()> {
        for k in 0..SAMPLES as i64 {
            for t in chain_at(depth, k) {
                self.add(t, false)?;
            }
        }
        Ok(())
    }

    /// The median lookup of `f0 ← leaf` in each: (Buffer, the baseline if built), ns.
    fn p50s(&self, time: Duration, leaf: &str) -> anyhow::Result<(f64, Option<f64>)> {
        let buffer =
            p50_ns(time, |i| Ok(self.buffer.lookup("f0", leaf, At::Stamp(query_stamp(i))).map(drop)?))?;
        let registry = match &self.registry {
            Some(registry) => Some(p50_ns(time, |i| registry.lookup("f0", leaf, query_stamp(i)))?),
            None => None,
        };
        Ok((buffer, registry))
    }
}

/// The median mirror lookup of `f0 ← leaf` through `client`, ns.
fn mirror_p50(client: &frametree::ipc::Client, time: Duration, leaf: &str) -> anyhow::Result<f64> {
    p50_ns(time, |i| Ok(client.lookup("f0", leaf, At::Stamp(query_stamp(i))).map(drop)?))
}

/// The three lookup curves of one plot: mirror, `Buffer`, the baseline.
#[derive(Default)]
struct LookupCurves([Vec<(f64, f64)>; 3]);

impl LookupCurves {
    fn push(&mut self, x: f64, mirror: Option<f64>, (buffer, registry): (f64, Option<f64>)) {
        if let Some(m) = mirror {
            self.0[0].push((x, m));
        }
        self.0[1].push((x, buffer));
        if let Some(r) = registry {
            self.0[2].push((x, r));
        }
    }

    fn report(self, report: &mut Report, plot: &str, x: &str, y: &str) {
        let baseline = format!("{}, in process", baseline::LABEL);
        let labels = ["frametree mirror (Client)", "frametree Buffer, in process", baseline.as_str()];
        for (label, points) in labels.into_iter().zip(self.0) {
            if !points.is_empty() {
                report.curves.push(curve(plot, label, x, y, points));
            }
        }
    }
}

/// Lookup time against depth.
pub fn depth(opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    const DEPTHS: [usize; 7] = [1, 2, 4, 8, 16, 32, 64];
    step("growth: lookup time against depth");
    let time = point_time(opts);
    let daemon = Daemon::start("depth", &[])?;
    daemon.fill(64)?;
    let client = daemon.client(Duration::ZERO)?;
    let mut curves = LookupCurves::default();
    for d in DEPTHS {
        let mut trees = InProcess::new();
        trees.add_chain(d)?;
        let leaf = frame(d);
        curves.push(d as f64, Some(mirror_p50(&client, time, &leaf)?), trees.p50s(time, &leaf)?);
    }
    curves.report(report, "depth", "path depth (links)", "lookup p50, ns");
    Ok(())
}

/// The `n - 6` frames besides the depth-5 path: an 8-ary tree of statics under `f0`.
fn side_frames(n: usize) -> Vec<StampedTransform> {
    (0..n.saturating_sub(6))
        .map(|i| {
            let parent = if i == 0 { "f0".to_owned() } else { format!("s{}", (i - 1) / 8) };
            StampedTransform::new(&parent, &format!("s{i}"), Stamp::ZERO, Se2::new(0.1, 0.0, 0.01))
        })
        .collect()
}

/// Lookup time against frames in the tree.
pub fn frames(opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    const FRAMES: [usize; 5] = [10, 100, 1_000, 10_000, 100_000];
    /// The mirror is measured up to here (each frame reserves its ring in tmpfs).
    const MIRROR_FRAMES: usize = 10_000;
    step("growth: lookup time against frames in the tree");
    let time = point_time(opts);
    let mut curves = LookupCurves::default();
    let leaf = frame(5);
    for n in FRAMES {
        let side = side_frames(n);
        let mut trees = InProcess::new();
        for t in &side {
            trees.add(t.clone(), true)?;
        }
        trees.add_chain(5)?;
        let mirror = match n <= MIRROR_FRAMES {
            true => {
                let cap = (n + 8).to_string();
                let daemon =
                    Daemon::start(&format!("frames-{n}"), &["--max-frames", &cap, "--max-samples", "128"])?;
                let mut p =
                    PublisherBuilder::new().service(&daemon.root).timeout(Duration::from_secs(30)).build()?;
                for chunk in side.chunks(256) {
                    p.send_static_batch(chunk)?;
                }
                p.flush()?;
                daemon.fill(5)?;
                Some(mirror_p50(&daemon.client(Duration::ZERO)?, time, &leaf)?)
            }
            false => None,
        };
        curves.push(n as f64, mirror, trees.p50s(time, &leaf)?);
    }
    curves.report(report, "frames", "frames in the tree", "depth-5 lookup p50, ns");
    Ok(())
}

/// The batches of `batch` updates of `tag`'s links, numbered on from `k`.
fn batch_of(batch: usize, tag: &str, k: &mut i64) -> Vec<StampedTransform> {
    (0..batch)
        .map(|i| {
            *k += 1;
            let child = format!("{tag}_{}", i % batch.min(64));
            StampedTransform::new(
                "world",
                &child,
                Stamp::from_nanos(*k * 1000),
                Se2::new(*k as f64, 0.0, 0.0),
            )
        })
        .collect()
}

/// Sends `rate` updates a second in batches of `batch` for `time`, waking every millisecond
/// and sending what is due (built before the window: only sending is in it); how long it took.
fn paced(
    batch: usize,
    rate: f64,
    time: Duration,
    tag: &str,
    mut send: impl FnMut(&[StampedTransform]) -> anyhow::Result<()>,
) -> anyhow::Result<Duration> {
    let mut k = 0i64;
    let batches = (time.as_secs_f64() * rate / batch as f64).ceil() as usize + 1;
    let all: Vec<Vec<StampedTransform>> = (0..batches).map(|_| batch_of(batch, tag, &mut k)).collect();
    let start = Instant::now();
    let mut sent = 0usize;
    while start.elapsed() < time {
        let due = ((start.elapsed().as_secs_f64() * rate / batch as f64) as usize).min(all.len());
        while sent < due {
            send(&all[sent])?;
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(start.elapsed())
}

/// The daemon's CPU in cores, and the updates it stored, under [`paced`] batches.
fn daemon_cpu_at(
    daemon: &Daemon,
    batch: usize,
    rate: f64,
    time: Duration,
    tag: &str,
) -> anyhow::Result<(f64, u64, Duration)> {
    let client = daemon.client(Duration::ZERO)?;
    let mut p = PublisherBuilder::new().service(&daemon.root).timeout(Duration::from_secs(5)).build()?;
    p.send_batch(&batch_of(batch, &format!("{tag}w"), &mut 0))?; // connects
    p.flush()?;
    let (before, _) = client.stats()?;
    let cpu_before = daemon.process.cpu_time_with_children().unwrap_or_default();
    let elapsed = paced(batch, rate, time, tag, |b| Ok(p.send_batch(b)?))?;
    p.flush()?;
    let cpu = daemon.process.cpu_time_with_children().unwrap_or_default().saturating_sub(cpu_before);
    let (after, _) = client.stats()?;
    Ok((cpu.as_secs_f64() / elapsed.as_secs_f64(), after.updates - before.updates, elapsed))
}

/// One listener of tf2's model over iceoryx2 (the `stack` scenario's: it drains every update
/// into its own `Buffer` before each round of lookups at 30 Hz) under [`paced`] batches on
/// plain iceoryx2: its CPU in cores, and the updates it received.
fn tf2_listener_cpu_at(
    batch: usize,
    rate: f64,
    time: Duration,
    tag: &str,
) -> anyhow::Result<(f64, u64, Duration)> {
    use super::stack::{
        System, listeners::ListenerResult, listeners::ready_marker, transport::Iceoryx2Publisher,
    };
    let dir = std::env::temp_dir().join(format!("frametree-bench-{}-growth-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let root = format!("frametree-bench-{}-growth-{tag}", std::process::id());
    let out = dir.join("listener.json");
    let out_s = out.to_str().ok_or_else(|| anyhow::anyhow!("a temporary path that is not UTF-8"))?;
    let listener = crate::child::ChildProcess::spawn_self(&[
        "bench-peer",
        "stack-listener",
        "--system",
        System::Iceoryx2.name(),
        "--root",
        &root,
        "--out",
        out_s,
    ])?;
    let deadline = Instant::now() + Duration::from_secs(30);
    while !ready_marker(&out).exists() {
        anyhow::ensure!(Instant::now() < deadline, "a tf2-model listener did not come up");
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut publisher = Iceoryx2Publisher::new(&root).map_err(anyhow::Error::msg)?;
    // SAFETY: kill(2) on our own child: its counts start now.
    unsafe { libc::kill(listener.pid() as i32, libc::SIGUSR1) };
    let cpu_before = listener.cpu_time().unwrap_or_default();
    let elapsed = paced(batch, rate, time, tag, |b| {
        publisher.send(b, frametree::wire::kind::DYNAMIC).map_err(anyhow::Error::msg)
    })?;
    // The last batches are drained at the listener's next round.
    std::thread::sleep(super::stack::workload::LOOKUP_PERIOD * 2);
    let cpu = listener.cpu_time().unwrap_or_default().saturating_sub(cpu_before);
    drop(listener);
    let heard: ListenerResult = serde_json::from_slice(&std::fs::read(&out)?)?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok((cpu.as_secs_f64() / elapsed.as_secs_f64(), heard.updates, elapsed))
}

/// CPU per update in ns from what a `*_cpu_at` measured.
fn ns_per_update((cores, updates, elapsed): (f64, u64, Duration)) -> f64 {
    cores * elapsed.as_secs_f64() * 1e9 / updates.max(1) as f64
}

/// The daemon's CPU per update against batch size, beside one listener of tf2's model.
pub fn batch(opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    const SIZES: [usize; 4] = [1, 10, 100, 1_000];
    const RATE: f64 = 10_000.0;
    step("growth: daemon CPU per update against batch size");
    let daemon = Daemon::start("batch", &[])?;
    let time = (opts.duration / 2).max(Duration::from_secs(1));
    let (mut ours, mut tf2) = (Vec::new(), Vec::new());
    for b in SIZES {
        ours.push((b as f64, ns_per_update(daemon_cpu_at(&daemon, b, RATE, time, &format!("b{b}"))?)));
        tf2.push((b as f64, ns_per_update(tf2_listener_cpu_at(b, RATE, time, &format!("b{b}"))?)));
    }
    let (x, y) = ("batch size (updates)", "CPU per update received, ns");
    report.curves.push(curve("batch", "frametree daemon, 10,000 updates/s", x, y, ours));
    report.curves.push(curve("batch", "one listener of tf2's model (iceoryx2), 10,000 updates/s", x, y, tf2));
    Ok(())
}

/// The daemon's CPU against the update rate, beside one listener of tf2's model.
pub fn rate(opts: &Options, report: &mut Report, step: &dyn Fn(&str)) -> anyhow::Result<()> {
    const RATES: [f64; 4] = [100.0, 1_000.0, 10_000.0, 100_000.0];
    step("growth: daemon CPU against the update rate");
    let daemon = Daemon::start("rate", &[])?;
    let time = (opts.duration / 2).max(Duration::from_secs(1));
    let (mut ours, mut tf2) = (Vec::new(), Vec::new());
    // x is the rate received, which a loaded machine (or a full queue) may keep below the target.
    let point = |(cores, updates, elapsed): (f64, u64, Duration)| {
        (updates as f64 / elapsed.as_secs_f64(), (cores * 100.0).max(0.01))
    };
    for r in RATES {
        ours.push(point(daemon_cpu_at(&daemon, 21, r, time, &format!("r{r}"))?));
        tf2.push(point(tf2_listener_cpu_at(21, r, time, &format!("r{r}"))?));
    }
    let (x, y) = ("updates per second", "CPU, % of a core");
    report.curves.push(curve("rate", "frametree daemon, batches of 21", x, y, ours));
    report.curves.push(curve("rate", "one listener of tf2's model (iceoryx2), batches of 21", x, y, tf2));
    Ok(())
}

/// The curves of `report` for one plot, as an SVG.
pub fn plot(report: &Report, which: &str) -> Option<String> {
    let curves: Vec<&Curve> = report.curves.iter().filter(|c| c.plot == which).collect();
    let first = curves.first()?;
    let labels: Vec<String> =
        curves.iter().map(|c| format!("{} (slope {:.2})", c.label, c.slope())).collect();
    let lines: Vec<crate::svg::Line<'_>> =
        curves.iter().zip(&labels).map(|(c, l)| crate::svg::Line { label: l, points: &c.points }).collect();
    let title = format!("{} against {}", first.y, first.x);
    Some(crate::svg::lines(
        &title,
        "slope: least-squares fit of log y on log x (0 flat, 1 linear)",
        &crate::svg::Axes { x: &first.x, y: &first.y, log_x: true, log_y: true },
        &lines,
    ))
}

/// The curves as text.
pub fn text(curves: &[Curve]) -> String {
    use std::fmt::Write as _;
    let mut out = String::from("\ngrowth curves (slope of log y on log x: 0 flat, 1 linear)\n");
    for c in curves {
        let pts: Vec<String> = c.points.iter().map(|(x, y)| format!("{x}: {y:.1}")).collect();
        let _ = writeln!(
            out,
            "{} / {}: {} against {}, slope {:.2}: {}",
            c.plot,
            c.label,
            c.y,
            c.x,
            c.slope(),
            pts.join(", ")
        );
    }
    out
}
