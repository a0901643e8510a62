//! `frametree play FILE.mcap`: publish the `/tf` and `/tf_static` of a bag (or any topic of
//! `tf2_msgs/msg/TFMessage`) into the daemon, at the recorded pace or faster, with the recorded
//! stamps or shifted to now. Statics go in as statics; links another live publisher owns stay
//! its own unless `--takeover`; tilted links are refused and counted unless `--project`; a
//! daemon that restarts meanwhile is waited for (the statics are sent again).

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use clap::Args;
use frametree::bag::{BagReader, ReadOptions};
use frametree::ipc::{Publisher, PublisherBuilder, PublisherError};
use frametree::{FrameName, LinkKind, Stamp, StampedTransform};
use indicatif::{ProgressBar, ProgressStyle};

use super::Service;
use crate::planar::Planar;

/// Arguments of `frametree play`.
#[derive(Debug, Args)]
pub struct PlayArgs {
    /// The bag: an MCAP file (a ROS 2 bag's `.mcap`, or what `frametree record` wrote).
    file: PathBuf,
    #[command(flatten)]
    service: Service,
    /// Topics to play (each `tf2_msgs/msg/TFMessage`; a name ending in `tf_static` holds
    /// statics). Default: /tf and /tf_static.
    #[arg(long, value_name = "TOPIC")]
    topic: Vec<String>,
    /// Speed: a factor of the recorded pace (2: twice as fast), or `max`.
    #[arg(long, default_value = "1", value_name = "N|max")]
    rate: String,
    /// Start this many seconds into the bag (statics before it are still stored).
    #[arg(long, default_value_t = 0.0, value_name = "SECONDS")]
    start: f64,
    /// End this many seconds into the bag.
    #[arg(long, value_name = "SECONDS")]
    end: Option<f64>,
    /// Play again from the start when the end is reached, until SIGINT.
    #[arg(long = "loop")]
    repeat: bool,
    /// Shift every stamp so the bag's start is now (for code that asks for the latest pose).
    #[arg(long)]
    restamp: bool,
    /// Keep the yaw of transforms tilted out of the plane instead of refusing them.
    #[arg(long)]
    project: bool,
    /// Largest roll or pitch (radians) still taken as planar.
    #[arg(long, default_value_t = 1e-3, value_name = "RAD")]
    tilt_tolerance: f64,
    /// Take over links another live publisher owns (a deliberate hand-over).
    #[arg(long)]
    takeover: bool,
    /// The name the daemon shows for this publisher.
    #[arg(long, default_value = "frametree-play")]
    name: String,
    /// Dynamic transforms sent in one batch at `--rate max` (one zero-copy sample, one
    /// wake-up of the daemon).
    #[arg(long, default_value_t = MAX_BATCH, value_name = "N")]
    batch: usize,
    /// Seconds to wait for the daemon to take a batch, and to confirm the last ones.
    #[arg(long, default_value_t = 10.0, value_name = "SECONDS")]
    timeout: f64,
}

/// How fast to play.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Rate {
    /// A factor of the recorded pace.
    Times(f64),
    /// As fast as the daemon takes it.
    Max,
}

fn rate(given: &str) -> anyhow::Result<Rate> {
    if given == "max" {
        return Ok(Rate::Max);
    }
    match given.parse::<f64>() {
        Ok(n) if n.is_finite() && n > 0.0 => Ok(Rate::Times(n)),
        _ => anyhow::bail!("--rate must be a positive number or `max`, not {given:?}"),
    }
}

/// Which messages of a pass are played, when, and with which stamps: the pure part of a play.
#[derive(Clone, Copy, Debug)]
struct Pace {
    /// Log time of the bag's first message.
    origin: Stamp,
    /// Offsets into the bag, ns.
    start: i64,
    end: Option<i64>,
    rate: Rate,
    /// Added to every stamp (0 unless restamping).
    shift: i64,
}

/// What to do with a message.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Step {
    /// Before the window: only its statics are stored.
    Before,
    /// Send it at this time after the pass began (now, at `max`).
    At(Duration),
    /// After the window: the pass is over.
    After,
}

impl Pace {
    fn step(&self, log_time: Stamp) -> Step {
        let offset = log_time.nanos_since(self.origin);
        if offset < self.start {
            return Step::Before;
        }
        if self.end.is_some_and(|end| offset > end) {
            return Step::After;
        }
        match self.rate {
            Rate::Max => Step::At(Duration::ZERO),
            Rate::Times(n) => Step::At(Duration::from_nanos(((offset - self.start) as f64 / n) as u64)),
        }
    }

    fn stamp(&self, stamp: Stamp) -> Stamp {
        Stamp::from_nanos(stamp.as_nanos().saturating_add(self.shift))
    }
}

/// Dynamic links sent in one batch at `--rate max` by default.
const MAX_BATCH: usize = 1024;

/// What a play did.
#[derive(Debug, Default)]
struct Played {
    messages: u64,
    links: u64,
    statics: u64,
    tilted: BTreeMap<String, u64>,
    problems: u64,
    passes: u64,
    restarts: u64,
}

/// The publisher's side of a play: batches, the statics kept for a restarted daemon, and the
/// wait for a daemon that is gone.
struct Sender<'a> {
    publisher: Publisher,
    batch: Vec<StampedTransform>,
    /// Transforms per batch at `--rate max`.
    batch_len: usize,
    statics: BTreeMap<FrameName, StampedTransform>,
    stop: &'a AtomicBool,
    bar: &'a ProgressBar,
    played: &'a mut Played,
}

impl Sender<'_> {
    fn flush_batch(&mut self) -> anyhow::Result<()> {
        if self.batch.is_empty() {
            return Ok(());
        }
        let batch = std::mem::take(&mut self.batch);
        self.deliver(&batch, LinkKind::Dynamic)?;
        self.batch = batch;
        self.batch.clear();
        Ok(())
    }

    fn store_statics(&mut self, links: Vec<StampedTransform>) -> anyhow::Result<()> {
        for link in &links {
            self.statics.insert(link.child.clone(), link.clone());
        }
        self.deliver(&links, LinkKind::Static)
    }

    /// Sends a batch (counted once sent); while the daemon is gone (a restart), waits for it
    /// and then sends the statics again before the batch. Ends early (Ok, not sent) at SIGINT.
    fn deliver(&mut self, batch: &[StampedTransform], kind: LinkKind) -> anyhow::Result<()> {
        let mut waiting_since: Option<Instant> = None;
        loop {
            if self.stop.load(Ordering::Relaxed) {
                return Ok(());
            }
            let sent = match kind {
                LinkKind::Dynamic => self.publisher.send_batch(batch),
                LinkKind::Static => self.publisher.send_static_batch(batch),
            };
            match sent {
                Ok(()) => {
                    match kind {
                        LinkKind::Dynamic => self.played.links += batch.len() as u64,
                        LinkKind::Static => self.played.statics += batch.len() as u64,
                    }
                    if waiting_since.is_some() {
                        self.played.restarts += 1;
                        say(self.bar, "frametree play: the daemon is back; statics sent again");
                        let statics: Vec<_> = self.statics.values().cloned().collect();
                        if kind == LinkKind::Dynamic && !statics.is_empty() {
                            self.publisher.send_static_batch(&statics).context("statics not sent again")?;
                        }
                    }
                    return Ok(());
                }
                Err(PublisherError::DaemonUnavailable { .. }) => {
                    if waiting_since.is_none() {
                        say(self.bar, "frametree play: the daemon is gone; waiting for it (Ctrl-C ends)");
                        waiting_since = Some(Instant::now());
                    }
                    std::thread::sleep(Duration::from_millis(50));
                }
                Err(PublisherError::Backpressure { .. }) => {}
                Err(e) => return Err(anyhow::anyhow!(e).context("update not delivered")),
            }
        }
    }
}

/// Plays the bag; the summary at the end.
///
/// # Errors
/// Bad arguments, a file that cannot be read at all, or a daemon that takes nothing.
pub fn run(args: PlayArgs) -> anyhow::Result<()> {
    let rate = rate(&args.rate)?;
    let seconds = |what: &str, s: f64| -> anyhow::Result<i64> {
        anyhow::ensure!(
            s.is_finite() && s >= 0.0,
            "{what} must be a non-negative number of seconds, not {s}"
        );
        Ok((s * 1e9) as i64)
    };
    let (start, end) = (seconds("--start", args.start)?, args.end.map(|e| seconds("--end", e)).transpose()?);
    anyhow::ensure!(end.is_none_or(|end| end >= start), "--end must not be before --start");
    anyhow::ensure!(args.batch > 0, "--batch must be at least 1");
    anyhow::ensure!(
        args.tilt_tolerance.is_finite() && args.tilt_tolerance >= 0.0,
        "--tilt-tolerance must be a non-negative number of radians"
    );
    let reader = BagReader::open(&args.file)?;
    let mut options = ReadOptions {
        planar: Planar { tolerance: args.tilt_tolerance, project: args.project },
        ..ReadOptions::default()
    };
    if !args.topic.is_empty() {
        options.topics = args.topic.clone();
    }
    let info = reader.info();
    let origin = match info {
        Some(i) => i.start,
        None => first_log_time(&reader, &options).context("the bag holds no message to play")?,
    };
    let timeout = Duration::try_from_secs_f64(args.timeout).context("--timeout must be a positive number")?;
    let mut publisher = PublisherBuilder::new()
        .service(&args.service.root)
        .name(&args.name)
        .takeover(args.takeover)
        .timeout(timeout);
    if rate == Rate::Max {
        // Every batch is `--batch` long: its shared memory is made for that at once.
        publisher = publisher.batch(args.batch);
    }
    let publisher = publisher.build()?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
    }
    let span = info.map(|i| end.unwrap_or(i64::MAX).min(i.end.nanos_since(i.start)) - start);
    let bar = progress_bar(span);
    let mut played = Played::default();
    let mut sender = Sender {
        publisher,
        batch: Vec::with_capacity(args.batch),
        batch_len: args.batch,
        statics: BTreeMap::new(),
        stop: &stop,
        bar: &bar,
        played: &mut played,
    };
    let began = Instant::now();
    loop {
        let shift = if args.restamp { Stamp::now().nanos_since(origin) - start } else { 0 };
        let pace = Pace { origin, start, end, rate, shift };
        play_pass(&reader, &options, pace, &mut sender)?;
        sender.played.passes += 1;
        if !args.repeat || stop.load(Ordering::Relaxed) {
            break;
        }
    }
    sender.flush_batch()?;
    bar.finish_and_clear();
    let mut publisher = sender.publisher;
    let flushed = publisher.flush();
    let delivery = publisher.delivery();
    println!("{}", summary(&args.file, &played, began.elapsed(), &delivery));
    for (child, n) in &played.tilted {
        eprintln!("  {child}: {n} transforms tilted out of the plane refused (--project keeps their yaw)");
    }
    super::odometry::report(&delivery)?;
    flushed.context("the daemon did not confirm the last updates")?;
    anyhow::ensure!(
        played.problems == 0,
        "{} problems in {} (above): those parts were skipped, the rest was played",
        played.problems,
        args.file.display()
    );
    Ok(())
}

/// One pass over the bag.
fn play_pass(
    reader: &BagReader,
    options: &ReadOptions,
    pace: Pace,
    sender: &mut Sender<'_>,
) -> anyhow::Result<()> {
    let began = Instant::now();
    let mut shown_ms = u64::MAX;
    for item in reader.messages(options) {
        if sender.stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        let msg = match item {
            Ok(msg) => msg,
            Err(e) => {
                sender.played.problems += 1;
                say(sender.bar, &format!("frametree play: {e}"));
                continue;
            }
        };
        for refusal in &msg.tilted {
            let child = match refusal {
                frametree::bag::msgs::Refusal::Planar { child, .. } => child.clone(),
                other => other.to_string(),
            };
            *sender.played.tilted.entry(child).or_default() += 1;
        }
        let step = pace.step(msg.log_time);
        let mut links = msg.links;
        for l in &mut links {
            l.stamp = pace.stamp(l.stamp);
        }
        match (step, msg.kind) {
            (Step::After, _) => break,
            (Step::Before, LinkKind::Dynamic) => continue,
            (_, LinkKind::Static) => {
                sender.flush_batch()?;
                sender.store_statics(links)?;
            }
            (Step::At(due), LinkKind::Dynamic) => {
                let wait = if due.is_zero() { Duration::ZERO } else { due.saturating_sub(began.elapsed()) };
                if !wait.is_zero() {
                    sender.flush_batch()?;
                    std::thread::sleep(wait);
                }
                sender.batch.extend(links);
                if pace.rate != Rate::Max || sender.batch.len() >= sender.batch_len {
                    sender.flush_batch()?;
                }
            }
        }
        sender.played.messages += 1;
        // The bar shows the bag's time played (at `max` too), redrawn once per millisecond of
        // it rather than per message.
        let played_ms = (msg.log_time.nanos_since(pace.origin) - pace.start).max(0) as u64 / 1_000_000;
        if played_ms != shown_ms {
            shown_ms = played_ms;
            sender.bar.set_position(played_ms);
        }
    }
    sender.flush_batch()
}

/// A line on stderr, above the progress bar (if one is drawn).
fn say(bar: &ProgressBar, line: &str) {
    bar.suspend(|| eprintln!("{line}"));
}

/// The log time of the first message (a bag without a summary).
fn first_log_time(reader: &BagReader, options: &ReadOptions) -> Option<Stamp> {
    reader.messages(options).find_map(Result::ok).map(|m| m.log_time)
}

fn progress_bar(span_ns: Option<i64>) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    match span_ns {
        Some(ns) => {
            let bar = ProgressBar::new((ns.max(0) / 1_000_000) as u64);
            let style = ProgressStyle::with_template("{bar:40} {msg} played {pos}/{len} ms of the bag")
                .unwrap_or_else(|_| ProgressStyle::default_bar());
            bar.set_style(style);
            bar
        }
        None => ProgressBar::new_spinner(),
    }
}

fn summary(file: &std::path::Path, p: &Played, took: Duration, d: &frametree::ipc::Delivery) -> String {
    let tilted: u64 = p.tilted.values().sum();
    let rate = (p.links + p.statics) as f64 / took.as_secs_f64().max(1e-9);
    format!(
        "played {}: {} messages, {} dynamic and {} static transforms in {:.3} s ({:.0} transforms/s), \
         {} pass(es); daemon stored {}, refused {}, lost {}; {tilted} tilted refused, {} problems in the file, \
         {} daemon restarts ridden out",
        file.display(),
        p.messages,
        p.links,
        p.statics,
        took.as_secs_f64(),
        rate,
        p.passes,
        d.stored,
        d.refused,
        d.lost,
        p.problems,
        p.restarts
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_and_the_pace_follow_the_log_times() {
        let origin = Stamp::from_nanos(1_000_000_000);
        let pace =
            Pace { origin, start: 1_000_000_000, end: Some(3_000_000_000), rate: Rate::Times(2.0), shift: 0 };
        assert_eq!(pace.step(Stamp::from_nanos(1_500_000_000)), Step::Before);
        assert_eq!(pace.step(Stamp::from_nanos(2_000_000_000)), Step::At(Duration::ZERO));
        assert_eq!(pace.step(Stamp::from_nanos(4_000_000_000)), Step::At(Duration::from_secs(1)));
        assert_eq!(pace.step(Stamp::from_nanos(4_000_000_001)), Step::After);
        let max = Pace { rate: Rate::Max, end: None, ..pace };
        assert_eq!(max.step(Stamp::from_nanos(90_000_000_000)), Step::At(Duration::ZERO));
    }

    #[test]
    fn restamping_shifts_every_stamp_and_rates_are_checked() {
        let pace = Pace { origin: Stamp::ZERO, start: 0, end: None, rate: Rate::Max, shift: 5 };
        assert_eq!(pace.stamp(Stamp::from_nanos(-7)), Stamp::from_nanos(-2));
        assert_eq!(rate("max").unwrap(), Rate::Max);
        assert_eq!(rate("2.5").unwrap(), Rate::Times(2.5));
        for bad in ["0", "-1", "fast", "inf", "NaN"] {
            assert!(rate(bad).is_err(), "{bad}");
        }
    }
}
