//! `frametree record FILE.mcap`: record the daemon's tree as a ROS 2 bag until SIGINT or
//! `--seconds`: its statics on `/tf_static` at the start (and again whenever they change), every
//! new sample of its dynamic links on `/tf`, and with `--foxglove` a `foxglove.FrameTransforms`
//! channel too. A recording is a reader like any client: it reads the daemon's mirror (no
//! request per sample, never slowing a publisher), and counts the samples it missed (those a
//! link took between two of its reads) from the daemon's insert counters.

use std::collections::BTreeMap;
use std::io::{IsTerminal, Write as _};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use clap::Args;
use frametree::bag::BagWriter;
use frametree::ipc::{Client, ClientBuilder, ClientError};
use frametree::{At, FrameName, LinkInfo, LinkKind, Stamp, StampedTransform};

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
    /// Reads of the mirror per second (each sees every link's newest sample).
    #[arg(long, default_value_t = 2000.0, value_name = "HZ")]
    poll: f64,
    /// Also write a `foxglove.FrameTransforms` channel (protobuf, topic /foxglove/tf), which
    /// Foxglove shows without a ROS message definition.
    #[cfg(feature = "web")]
    #[arg(long)]
    foxglove: bool,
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

/// A dynamic link being recorded.
#[derive(Debug)]
struct Tracked {
    parent: FrameName,
    /// The newest stamp recorded.
    last: Option<Stamp>,
    /// The daemon's insert count of the link when the recording began (or it appeared).
    inserts_at_start: u64,
    /// The daemon's newest insert count.
    inserts: u64,
    /// Samples recorded that the daemon inserted after the recording began.
    recorded: u64,
    /// Whether the link appeared after the recording began (so its first sample is new).
    new: bool,
}

impl Tracked {
    /// Samples the daemon took that the recording did not see.
    fn missed(&self) -> u64 {
        (self.inserts - self.inserts_at_start).saturating_sub(self.recorded)
    }
}

/// What a recording holds and missed.
#[derive(Debug, Default)]
struct Recording {
    dynamic: BTreeMap<FrameName, Tracked>,
    statics: BTreeMap<FrameName, StampedTransform>,
    updates: u64,
    static_messages: u64,
    /// Whether the daemon's links were listed before.
    listed: bool,
}

impl Recording {
    /// Takes the daemon's list of links: new and changed statics (whether any changed), new
    /// dynamic links, and the insert counters the missed samples are counted from.
    fn on_links(&mut self, links: &[LinkInfo], choice: &Choice) -> bool {
        let mut statics_changed = false;
        let new = std::mem::replace(&mut self.listed, true);
        for l in links.iter().filter(|l| choice.takes(&l.parent, &l.child)) {
            match l.kind {
                LinkKind::Static => {
                    let t = StampedTransform::new(&l.parent, &l.child, l.newest, l.value);
                    if self.statics.get(&l.child) != Some(&t) {
                        self.statics.insert(l.child.clone(), t);
                        statics_changed = true;
                    }
                }
                LinkKind::Dynamic => {
                    let tracked = self.dynamic.entry(l.child.clone()).or_insert(Tracked {
                        parent: l.parent.clone(),
                        last: None,
                        // A link that appeared during the recording: every insert is new.
                        inserts_at_start: if new { 0 } else { l.inserts },
                        inserts: l.inserts,
                        recorded: 0,
                        new,
                    });
                    tracked.parent = l.parent.clone();
                    tracked.inserts = tracked.inserts.max(l.inserts);
                }
            }
        }
        statics_changed
    }

    fn missed(&self) -> u64 {
        self.dynamic.values().map(Tracked::missed).sum()
    }

    /// The samples newer than what was recorded, read from the mirror.
    fn poll(&mut self, client: &Client, out: &mut Vec<StampedTransform>) -> Result<(), ClientError> {
        for (child, tracked) in &mut self.dynamic {
            let t = match client.lookup(&tracked.parent, child, At::Latest) {
                Ok(t) => t,
                // Removed or re-parented meanwhile: the next list of links says how it is.
                Err(ClientError::Lookup(_)) => continue,
                Err(e) => return Err(e),
            };
            if tracked.last.is_some_and(|last| t.stamp <= last) {
                continue;
            }
            // The sample a link held when the recording began is not one it missed.
            if tracked.last.is_some() || tracked.new {
                tracked.recorded += 1;
            }
            tracked.last = Some(t.stamp);
            out.push(t);
        }
        Ok(())
    }
}

/// Records until the time is up or a signal comes; a summary at the end.
///
/// # Errors
/// No daemon at the start, bad arguments, or a file that cannot be written.
pub fn run(args: RecordArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.poll.is_finite() && args.poll > 0.0,
        "--poll must be a positive number of reads per second"
    );
    let until = match args.seconds {
        Some(s) if s.is_finite() && s > 0.0 => Some(Duration::from_secs_f64(s)),
        Some(s) => anyhow::bail!("--seconds must be a positive number, not {s}"),
        None => None,
    };
    let client = ClientBuilder::new().service(&args.service.root).timeout(Duration::from_secs(1)).build()?;
    client.hello().context("cannot record")?;
    let layout = Layout::of(&args.file)?;
    let mut writer = BagWriter::create(&layout.mcap)?;
    #[cfg(feature = "web")]
    let foxglove = args.foxglove.then(|| foxglove_channel(&mut writer)).transpose()?;
    #[cfg(not(feature = "web"))]
    let foxglove = None;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
    }
    let choice = Choice { frames: args.frames.clone(), exclude: args.exclude.clone() };
    let period = Duration::from_secs_f64(1.0 / args.poll);
    let live = std::io::stderr().is_terminal();
    let mut rec = Recording::default();
    let mut batch = Vec::new();
    let began = Instant::now();
    let (mut listed, mut shown) = (None::<Instant>, Instant::now());
    let mut gone = false;
    let mut known_frames = 0;
    while !stop.load(Ordering::Relaxed) && until.is_none_or(|u| began.elapsed() < u) {
        let now = Instant::now();
        // A new frame (read from the mirror, no request) is a new link: listed at once, so
        // that its first samples are not missed; statics and counters every 200 ms.
        let frames = client.frames().map_or(known_frames, |f| f.len());
        if listed.is_none_or(|l| now.duration_since(l) >= Duration::from_millis(200))
            || frames != known_frames
        {
            known_frames = frames;
            listed = Some(now);
            match client.links() {
                Ok(links) => {
                    let links: Vec<LinkInfo> = links.into_iter().map(|l| l.info).collect();
                    if rec.on_links(&links, &choice) {
                        let statics: Vec<_> = rec.statics.values().cloned().collect();
                        writer.write_static(Stamp::now(), &statics)?;
                        rec.static_messages += 1;
                    }
                    gone = false;
                }
                Err(e) if e.is_transport() => gone = true,
                Err(e) => return Err(anyhow::anyhow!(e).context("cannot list the daemon's links")),
            }
        }
        if !gone {
            match rec.poll(&client, &mut batch) {
                Ok(()) => {}
                Err(e) if e.is_transport() => gone = true,
                Err(e) => return Err(anyhow::anyhow!(e).context("cannot read the daemon's mirror")),
            }
        }
        write_batch(&mut writer, foxglove, &mut batch, &mut rec)?;
        if live && now.duration_since(shown) >= Duration::from_millis(500) {
            shown = now;
            let state = if gone { " (the daemon is gone; waiting for it)" } else { "" };
            eprint!("\r\x1b[K{}{state}", live_line(&layout.mcap, &rec, began.elapsed()));
            let _ = std::io::stderr().flush();
        }
        std::thread::sleep(period.saturating_sub(now.elapsed()));
    }
    // A last read, so the newest sample of every link at the stop is in the bag; and the last
    // counts, so that what was missed up to the end is said.
    if let Ok(links) = client.links() {
        rec.on_links(&links.into_iter().map(|l| l.info).collect::<Vec<_>>(), &choice);
    }
    if rec.poll(&client, &mut batch).is_ok() {
        write_batch(&mut writer, foxglove, &mut batch, &mut rec)?;
    }
    let written = writer.finish()?;
    layout.finish(&written)?;
    if live {
        eprintln!();
    }
    println!(
        "recorded {}: {} updates of {} dynamic links and {} statics in {:.1} s, {} messages, {}; {} missed",
        args.file.display(),
        rec.updates,
        rec.dynamic.len(),
        rec.statics.len(),
        began.elapsed().as_secs_f64(),
        written.messages,
        megabytes(&layout.mcap),
        rec.missed()
    );
    if rec.missed() > 0 {
        eprintln!(
            "frametree record: {} samples were taken by the daemon between two reads of the mirror \
             (links faster than --poll {}); raise --poll to keep more",
            rec.missed(),
            args.poll
        );
    }
    Ok(())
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

/// Writes what a read found as one `/tf` message (and one Foxglove message), and empties it.
fn write_batch(
    writer: &mut BagWriter,
    foxglove: Option<frametree::bag::Channel>,
    batch: &mut Vec<StampedTransform>,
    rec: &mut Recording,
) -> anyhow::Result<()> {
    if batch.is_empty() {
        return Ok(());
    }
    let at = Stamp::now();
    writer.write_dynamic(at, batch)?;
    #[cfg(feature = "web")]
    if let Some(channel) = foxglove {
        writer.write_raw(channel, at, &foxglove_message(batch))?;
    }
    #[cfg(not(feature = "web"))]
    let _ = foxglove;
    rec.updates += batch.len() as u64;
    batch.clear();
    Ok(())
}

fn megabytes(path: &Path) -> String {
    std::fs::metadata(path).map_or_else(|_| "? MB".to_owned(), |m| format!("{:.2} MB", m.len() as f64 / 1e6))
}

fn live_line(file: &Path, rec: &Recording, took: Duration) -> String {
    format!(
        "recording {}: {:.0} s, {} updates, {} links, {}, {} missed",
        file.display(),
        took.as_secs_f64(),
        rec.updates,
        rec.dynamic.len() + rec.statics.len(),
        megabytes(file),
        rec.missed()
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
    use frametree::Se2;

    fn link(parent: &str, child: &str, kind: LinkKind, inserts: u64) -> LinkInfo {
        LinkInfo {
            child: child.into(),
            parent: parent.into(),
            kind,
            samples: 1,
            oldest: None,
            newest: Stamp::from_nanos(5),
            value: Se2::new(1.0, 0.0, 0.0),
            inserts,
            pruned: 0,
        }
    }

    #[test]
    fn frames_and_exclusions_choose_links() {
        let choice = Choice { frames: vec!["base_link".into()], exclude: vec!["laser".into()] };
        assert!(choice.takes("odom", "base_link"));
        assert!(!choice.takes("base_link", "laser"));
        assert!(!choice.takes("map", "odom"));
        assert!(Choice::default().takes("map", "odom"));
    }

    #[test]
    fn statics_are_written_when_they_change_and_misses_are_counted_from_inserts() {
        let mut rec = Recording::default();
        let links = [link("base", "laser", LinkKind::Static, 1), link("odom", "base", LinkKind::Dynamic, 10)];
        assert!(rec.on_links(&links, &Choice::default()));
        assert!(!rec.on_links(&links, &Choice::default()), "unchanged");
        let tracked = rec.dynamic.get_mut(&FrameName::new("base")).unwrap();
        tracked.last = Some(Stamp::from_nanos(5));
        tracked.recorded = 3;
        assert_eq!(rec.missed(), 0);
        rec.on_links(&[link("odom", "base", LinkKind::Dynamic, 17)], &Choice::default());
        assert_eq!(rec.missed(), 4, "7 inserted, 3 recorded");
        // A link that appears later: all of its inserts were made during the recording.
        rec.on_links(&[link("odom", "wheel", LinkKind::Dynamic, 6)], &Choice::default());
        assert_eq!(rec.missed(), 4 + 6);
    }
}
