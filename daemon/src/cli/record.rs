//! `frametree record FILE.mcap`: record the daemon's tree as a ROS 2 bag until SIGINT or
//! `--seconds`: its statics on `/tf_static` at the start (and again whenever they change), every
//! sample its dynamic links take on `/tf`, and with `--foxglove` a `foxglove.FrameTransforms`
//! channel too. A recording is a reader like any client: it walks the daemon's mirror
//! ([`MirrorTail`]), taking every sample each link's ring took since the last visit, and
//! counts those the rings dropped before it got to them; it never sends the daemon a request,
//! so it never slows a publisher. The bag is encoded and compressed by a thread of its own, so
//! the walk keeps its pace.

use std::io::{IsTerminal, Write as _};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use clap::Args;
use frametree::bag::{BagWriter, WriteSummary};
use frametree::ipc::names::Names;
use frametree::mirror::{MirrorError, MirrorTail, TailFrom};
use frametree::{Stamp, StampedTransform};

use super::Service;

/// Arguments of `frametree record`.
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// The bag to write: an MCAP file (`NAME.mcap`, replaced if it exists), or else a ROS 2
    /// bag directory (created; `NAME_0.mcap` and the `metadata.yaml` of `ros2 bag info`).
    file: PathBuf,
    #[command(flatten)]
    service: Service,
    /// Stop after this many seconds (default: at SIGINT/SIGTERM).
    #[arg(long, value_name = "SECONDS")]
    seconds: Option<f64>,
    /// Record only the links with one of these frames as child or parent (comma-separated).
    #[arg(long, value_delimiter = ',', value_name = "FRAME,...")]
    frames: Vec<String>,
    /// Leave out the links with one of these frames as child or parent.
    #[arg(long, value_delimiter = ',', value_name = "FRAME,...")]
    exclude: Vec<String>,
    /// Visits of the mirror per second. Each takes every sample since the last; a link that
    /// takes more than the daemon's `--max-samples` between two visits loses the oldest.
    #[arg(long, default_value_t = 2000.0, value_name = "HZ")]
    poll: f64,
    /// Chunk compression of the bag.
    #[arg(long, value_enum, default_value_t = Compression::Zstd)]
    compression: Compression,
    /// Also write a `foxglove.FrameTransforms` channel (protobuf, topic /foxglove/tf), which
    /// Foxglove shows without a ROS message definition.
    #[cfg(feature = "web")]
    #[arg(long)]
    foxglove: bool,
}

/// The chunk compressions `record` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Compression {
    /// zstd (what ROS 2's recorder writes).
    Zstd,
    /// lz4 (faster, larger).
    Lz4,
    /// None.
    None,
}

impl From<Compression> for frametree::bag::Compression {
    fn from(c: Compression) -> frametree::bag::Compression {
        match c {
            Compression::Zstd => frametree::bag::Compression::Zstd,
            Compression::Lz4 => frametree::bag::Compression::Lz4,
            Compression::None => frametree::bag::Compression::None,
        }
    }
}

/// Which links a recording takes.
#[derive(Clone, Debug, Default)]
struct Choice {
    frames: Vec<String>,
    exclude: Vec<String>,
}

impl Choice {
    fn takes(&self, parent: &str, child: &str) -> bool {
        let named = |list: &[String]| list.iter().any(|f| f == parent || f == child);
        (self.frames.is_empty() || named(&self.frames)) && !named(&self.exclude)
    }
}

/// What the walk hands the bag's thread: one `/tf` message of the samples of a visit, or the
/// statics as they are now, logged at the visit's time.
enum Batch {
    Dynamic(Stamp, Vec<StampedTransform>),
    Statics(Stamp, Vec<StampedTransform>),
}

/// Visits the bag's thread may lag behind the walk before the walk waits for it (and its
/// waits show as missed samples, never as a slower daemon).
const QUEUED_VISITS: usize = 8192;

/// What a recording took and missed.
#[derive(Debug, Default)]
struct Counts {
    updates: u64,
    missed: u64,
    dynamic_links: usize,
    statics: usize,
}

/// Records until the time is up or a signal comes; a summary at the end.
///
/// # Errors
/// No daemon at the start, bad arguments, or a file that cannot be written.
pub fn run(args: RecordArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.poll.is_finite() && args.poll > 0.0,
        "--poll must be a positive number of visits per second"
    );
    let until = match args.seconds {
        Some(s) if s.is_finite() && s > 0.0 => Some(Duration::from_secs_f64(s)),
        Some(s) => anyhow::bail!("--seconds must be a positive number, not {s}"),
        None => None,
    };
    let mirror = Names::new(&args.service.root)?.mirror_path();
    let mut tail = Some(MirrorTail::open(&mirror, TailFrom::Now).context("cannot record")?);
    let layout = Layout::of(&args.file)?;
    let mut writer = BagWriter::create_with(&layout.mcap, args.compression.into())?;
    #[cfg(feature = "web")]
    let foxglove = args.foxglove.then(|| foxglove_channel(&mut writer)).transpose()?;
    #[cfg(not(feature = "web"))]
    let foxglove = None;
    let (to_bag, batches) = mpsc::sync_channel(QUEUED_VISITS);
    let bag = std::thread::Builder::new()
        .name("frametree-record-bag".into())
        .spawn(move || write_bag(writer, foxglove, batches))
        .context("cannot start the bag's thread")?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
    }
    let choice = Choice { frames: args.frames.clone(), exclude: args.exclude.clone() };
    let takes = |parent: &str, child: &str| choice.takes(parent, child);
    let period = Duration::from_secs_f64(1.0 / args.poll);
    let live = std::io::stderr().is_terminal();
    let mut counts = Counts::default();
    let began = Instant::now();
    let mut shown = Instant::now();
    let mut last_attempt = Instant::now();
    let mut bag_open = true;
    loop {
        // Once more after the stop, so that the newest sample of every link is in the bag.
        let last = stop.load(Ordering::Relaxed) || until.is_some_and(|u| began.elapsed() >= u);
        let now = Instant::now();
        if tail.is_none() && (last || now.duration_since(last_attempt) >= Duration::from_millis(100)) {
            last_attempt = now;
            // A daemon that came back: everything it took since its start is new.
            tail = MirrorTail::open(&mirror, TailFrom::DaemonStart).ok();
        }
        if let Some(t) = tail.as_mut() {
            let mut samples = Vec::new();
            match t.visit(takes, &mut samples) {
                Ok(visit) => {
                    counts.updates += visit.taken;
                    counts.missed += visit.missed;
                    counts.dynamic_links = t.dynamic_links();
                    let at = Stamp::now();
                    if visit.statics_changed {
                        let statics = t.statics();
                        counts.statics = statics.len();
                        bag_open &= to_bag.send(Batch::Statics(at, statics)).is_ok();
                    }
                    if !samples.is_empty() {
                        bag_open &= to_bag.send(Batch::Dynamic(at, samples)).is_ok();
                    }
                }
                Err(e) if gone(&e) => tail = None,
                Err(e) => return Err(anyhow::anyhow!(e).context("cannot read the daemon's mirror")),
            }
        }
        if last || !bag_open {
            break;
        }
        if live && now.duration_since(shown) >= Duration::from_millis(500) {
            shown = now;
            let state = if tail.is_none() { " (the daemon is gone; waiting for it)" } else { "" };
            eprint!("\r\x1b[K{}{state}", live_line(&layout.mcap, &counts, began.elapsed()));
            let _ = std::io::stderr().flush();
        }
        std::thread::sleep(period.saturating_sub(now.elapsed()));
    }
    drop(to_bag);
    let written = bag.join().map_err(|_| anyhow::anyhow!("the bag's thread panicked"))??;
    layout.finish(&written)?;
    if live {
        eprintln!();
    }
    println!(
        "recorded {}: {} updates of {} dynamic links and {} statics in {:.1} s, {} messages, {}; {} missed",
        args.file.display(),
        counts.updates,
        counts.dynamic_links,
        counts.statics,
        began.elapsed().as_secs_f64(),
        written.messages,
        megabytes(&layout.mcap),
        counts.missed
    );
    if counts.missed > 0 {
        eprintln!(
            "frametree record: {} samples were dropped by the daemon's rings before the recording \
             read them (more than its --max-samples between two visits); raise --poll (now {}) \
             or the daemon's --max-samples",
            counts.missed, args.poll
        );
    }
    Ok(())
}

/// Whether the mirror cannot be read because its daemon is gone or stuck (waited out).
fn gone(e: &MirrorError) -> bool {
    e.is_unavailable() || matches!(e, MirrorError::Stuck { .. })
}

/// The bag's thread: writes what the walk hands it until the walk ends, then finishes the bag.
fn write_bag(
    mut writer: BagWriter,
    foxglove: Option<frametree::bag::Channel>,
    batches: mpsc::Receiver<Batch>,
) -> anyhow::Result<WriteSummary> {
    for batch in batches {
        match batch {
            Batch::Statics(at, statics) => writer.write_static(at, &statics)?,
            Batch::Dynamic(at, samples) => {
                writer.write_dynamic(at, &samples)?;
                #[cfg(feature = "web")]
                if let Some(channel) = foxglove {
                    writer.write_raw(channel, at, &foxglove_message(&samples))?;
                }
            }
        }
    }
    #[cfg(not(feature = "web"))]
    let _ = foxglove;
    Ok(writer.finish()?)
}

/// Where a recording goes: the `.mcap`, and for a bag directory its `metadata.yaml`.
struct Layout {
    mcap: PathBuf,
    metadata: Option<PathBuf>,
}

impl Layout {
    fn of(path: &Path) -> anyhow::Result<Layout> {
        if path.extension().is_some_and(|e| e == "mcap") {
            return Ok(Layout { mcap: path.to_owned(), metadata: None });
        }
        let name = path.file_name().and_then(|n| n.to_str()).context("a bag directory needs a UTF-8 name")?;
        std::fs::create_dir_all(path).with_context(|| format!("cannot create {}", path.display()))?;
        Ok(Layout { mcap: path.join(format!("{name}_0.mcap")), metadata: Some(path.join("metadata.yaml")) })
    }

    fn finish(&self, written: &frametree::bag::WriteSummary) -> anyhow::Result<()> {
        let Some(metadata) = &self.metadata else { return Ok(()) };
        let name = self.mcap.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        std::fs::write(metadata, frametree::bag::metadata_yaml(name, written))
            .with_context(|| format!("cannot write {}", metadata.display()))
    }
}

fn megabytes(path: &Path) -> String {
    std::fs::metadata(path).map_or_else(|_| "? MB".to_owned(), |m| format!("{:.2} MB", m.len() as f64 / 1e6))
}

fn live_line(file: &Path, counts: &Counts, took: Duration) -> String {
    format!(
        "recording {}: {:.0} s, {} updates, {} links, {}, {} missed",
        file.display(),
        took.as_secs_f64(),
        counts.updates,
        counts.dynamic_links + counts.statics,
        megabytes(file),
        counts.missed
    )
}

/// The topic of the Foxglove channel.
#[cfg(feature = "web")]
const FOXGLOVE_TOPIC: &str = "/foxglove/tf";

#[cfg(feature = "web")]
fn foxglove_channel(writer: &mut BagWriter) -> anyhow::Result<frametree::bag::Channel> {
    use foxglove::Encode as _;
    use foxglove::schemas::FrameTransforms;
    let schema = FrameTransforms::get_schema().context("the Foxglove SDK has no FrameTransforms schema")?;
    let channel = writer.add_channel(
        (&schema.name, &schema.encoding, &schema.data),
        FOXGLOVE_TOPIC,
        &FrameTransforms::get_message_encoding(),
    )?;
    Ok(channel)
}

/// The links as Foxglove sees them: through the web view's own mapping.
#[cfg(feature = "web")]
fn foxglove_message(links: &[StampedTransform]) -> Vec<u8> {
    use crate::web::view::LinkRow;
    use foxglove::Encode as _;
    let rows: Vec<LinkRow> = links
        .iter()
        .map(|t| {
            LinkRow::bare(t.parent.as_str(), t.child.as_str(), "dynamic", t.transform, t.stamp.as_nanos())
        })
        .collect();
    let mut out = Vec::new();
    // Encoding into a Vec cannot run out of room.
    let _ = crate::web::foxglove::frame_transforms(&rows).encode(&mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_and_exclusions_choose_links() {
        let choice = Choice { frames: vec!["base_link".into()], exclude: vec!["laser".into()] };
        assert!(choice.takes("odom", "base_link"));
        assert!(!choice.takes("base_link", "laser"));
        assert!(!choice.takes("map", "odom"));
        assert!(Choice::default().takes("map", "odom"));
    }
}
