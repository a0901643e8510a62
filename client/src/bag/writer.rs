//! Writing the tree as a ROS 2 bag: an MCAP file of profile `ros2` with `/tf` and `/tf_static`
//! (`tf2_msgs/msg/TFMessage`, its full `ros2msg` definition, CDR messages), each channel with
//! the `offered_qos_profiles` ROS 2's readers need (`/tf_static` transient local), in
//! compressed chunks (zstd by default, or lz4, or none) with the index and summary, so a large file seeks. Other channels
//! (a Foxglove schema, say) can be added raw.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use super::msgs::{CDR, ROS2MSG, TF_MESSAGE, TF_MESSAGE_DEFINITION, TfMessage, TransformStamped};
use crate::{Stamp, StampedTransform};

/// `/tf`: every dynamic link.
pub const TF: &str = "/tf";
/// `/tf_static`: the static links.
pub const TF_STATIC: &str = "/tf_static";

/// A channel's `offered_qos_profiles` as ROS 2's recorder writes it: reliable, keep last
/// `depth`, `durability` 1 (transient local) or 2 (volatile); enum values of
/// `rmw_qos_profile_t`, durations 0 (the default).
fn offered_qos(depth: u32, durability: u8) -> String {
    let zero = "\n    sec: 0\n    nsec: 0";
    format!(
        "- history: 1\n  depth: {depth}\n  reliability: 1\n  durability: {durability}\n  deadline:{zero}\n  \
         lifespan:{zero}\n  liveliness: 1\n  liveliness_lease_duration:{zero}\n  avoid_ros_namespace_conventions: false\n"
    )
}

/// tf2_ros' QoS of `/tf` (volatile, keep last 100) and of `/tf_static` (transient local, keep
/// last 1, so a late reader still gets every static).
pub(crate) fn tf_qos(topic: &str) -> String {
    if topic == TF_STATIC { offered_qos(1, 1) } else { offered_qos(100, 2) }
}

/// Why a bag could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The file cannot be created.
    #[error("cannot create {}: {source}", path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Writing failed (disk full, a closed file).
    #[error("cannot write {}: {detail}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// What the MCAP writer said.
        detail: String,
    },
}

/// A channel added with [`BagWriter::add_channel`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Channel(u16);

/// What a finished bag holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriteSummary {
    /// Messages written, on every channel.
    pub messages: u64,
    /// Transforms in the `/tf` and `/tf_static` messages.
    pub transforms: u64,
    /// Messages on `/tf`.
    pub tf_messages: u64,
    /// Messages on `/tf_static`.
    pub tf_static_messages: u64,
    /// Log time of the first message, and of the last.
    pub span: Option<(Stamp, Stamp)>,
}

/// Writes a bag; [`BagWriter::finish`] writes the index and summary (a bag not finished
/// still reads linearly, up to its last complete chunk).
///
/// ```
/// use frametree::bag::{BagReader, BagWriter};
/// use frametree::{Se2, Stamp, StampedTransform};
/// let dir = std::env::temp_dir().join(format!("frametree-doc-{}", std::process::id()));
/// std::fs::create_dir_all(&dir)?;
/// let path = dir.join("writer.mcap");
/// let mut bag = BagWriter::create(&path)?;
/// let t = Stamp::from_secs_f64(1.0);
/// bag.write_static(t, &[StampedTransform::new("base_link", "laser", t, Se2::new(0.2, 0.0, 0.0))])?;
/// bag.write_dynamic(t, &[StampedTransform::new("odom", "base_link", t, Se2::new(1.0, 0.0, 0.5))])?;
/// assert_eq!(bag.finish()?.transforms, 2);
/// let read: Vec<_> = BagReader::open(&path)?.messages(&Default::default()).collect::<Result<_, _>>()?;
/// assert_eq!(read.len(), 2);
/// # std::fs::remove_dir_all(&dir)?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct BagWriter<W: Write + Seek = BufWriter<File>> {
    path: PathBuf,
    writer: mcap::Writer<W>,
    tf: Channel,
    tf_static: Channel,
    sequence: u32,
    summary: WriteSummary,
}

impl std::fmt::Debug for BagWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BagWriter").field("path", &self.path).field("summary", &self.summary).finish()
    }
}

/// Bytes of uncompressed messages per chunk (ROS 2's recorder uses 768 KiB for its default
/// zstd preset; 1 MiB is close, and seeks land within a few milliseconds of a 2 kHz bag).
const CHUNK_SIZE: u64 = 1 << 20;

/// How a bag's chunks are compressed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Compression {
    /// zstd: what ROS 2's recorder writes by default.
    #[default]
    Zstd,
    /// lz4: faster, larger.
    Lz4,
    /// Uncompressed chunks.
    None,
}

impl Compression {
    fn mcap(self) -> Option<mcap::Compression> {
        match self {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        }
    }
}

impl BagWriter {
    /// Creates (or truncates) `path` and writes the header, schema and both channels; zstd
    /// chunks.
    ///
    /// # Errors
    /// [`WriteError`].
    pub fn create(path: &Path) -> Result<BagWriter, WriteError> {
        BagWriter::create_with(path, Compression::Zstd)
    }

    /// As [`BagWriter::create`], with chunks compressed as `compression` says.
    ///
    /// # Errors
    /// [`WriteError`].
    pub fn create_with(path: &Path, compression: Compression) -> Result<BagWriter, WriteError> {
        let file =
            File::create(path).map_err(|source| WriteError::Create { path: path.to_owned(), source })?;
        BagWriter::with_compression(path, BufWriter::with_capacity(1 << 16, file), compression)
    }
}

impl<W: Write + Seek> BagWriter<W> {
    /// A bag written to `out` in zstd chunks; `path` only names it in errors.
    ///
    /// # Errors
    /// [`WriteError::Write`].
    pub fn new(path: &Path, out: W) -> Result<BagWriter<W>, WriteError> {
        BagWriter::with_compression(path, out, Compression::Zstd)
    }

    /// A bag written to `out` with chunks compressed as `compression` says.
    ///
    /// # Errors
    /// [`WriteError::Write`].
    pub fn with_compression(
        path: &Path,
        out: W,
        compression: Compression,
    ) -> Result<BagWriter<W>, WriteError> {
        let failed = |e: mcap::McapError| WriteError::Write { path: path.to_owned(), detail: e.to_string() };
        let mut writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("frametree ", env!("CARGO_PKG_VERSION")))
            .compression(compression.mcap())
            .chunk_size(Some(CHUNK_SIZE))
            .create(out)
            .map_err(failed)?;
        let schema =
            writer.add_schema(TF_MESSAGE, ROS2MSG, TF_MESSAGE_DEFINITION.as_bytes()).map_err(failed)?;
        let mut channel = |topic: &str| {
            let metadata = BTreeMap::from([("offered_qos_profiles".to_owned(), tf_qos(topic))]);
            writer.add_channel(schema, topic, CDR, &metadata).map(Channel).map_err(failed)
        };
        let (tf, tf_static) = (channel(TF)?, channel(TF_STATIC)?);
        Ok(BagWriter {
            path: path.to_owned(),
            writer,
            tf,
            tf_static,
            sequence: 0,
            summary: WriteSummary::default(),
        })
    }

    /// The file's name, as errors give it.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What was written so far.
    pub fn summary(&self) -> WriteSummary {
        self.summary
    }

    /// Writes dynamic links as one `/tf` message received at `log_time`.
    ///
    /// # Errors
    /// [`WriteError::Write`].
    pub fn write_dynamic(&mut self, log_time: Stamp, links: &[StampedTransform]) -> Result<(), WriteError> {
        self.write_tf(self.tf, log_time, links)
    }

    /// Writes static links as one `/tf_static` message received at `log_time` (tf2's static
    /// broadcaster sends every static in one message; so does [`write_static`](Self::write_static)).
    ///
    /// # Errors
    /// [`WriteError::Write`].
    pub fn write_static(&mut self, log_time: Stamp, links: &[StampedTransform]) -> Result<(), WriteError> {
        self.write_tf(self.tf_static, log_time, links)
    }

    fn write_tf(
        &mut self,
        channel: Channel,
        log_time: Stamp,
        links: &[StampedTransform],
    ) -> Result<(), WriteError> {
        let msg = TfMessage { transforms: links.iter().map(TransformStamped::from_stamped).collect() };
        self.write_raw(channel, log_time, &msg.encode())?;
        self.summary.transforms += links.len() as u64;
        match channel == self.tf {
            true => self.summary.tf_messages += 1,
            false => self.summary.tf_static_messages += 1,
        }
        Ok(())
    }

    /// Adds a channel of another kind: its schema (name, encoding, definition), topic and
    /// message encoding (a `foxglove.FrameTransforms` in protobuf, say).
    ///
    /// # Errors
    /// [`WriteError::Write`].
    pub fn add_channel(
        &mut self,
        schema: (&str, &str, &[u8]),
        topic: &str,
        message_encoding: &str,
    ) -> Result<Channel, WriteError> {
        let (name, encoding, data) = schema;
        let id = self.writer.add_schema(name, encoding, data).map_err(|e| self.failed(e))?;
        self.writer
            .add_channel(id, topic, message_encoding, &BTreeMap::new())
            .map(Channel)
            .map_err(|e| self.failed(e))
    }

    /// Writes one message, already encoded, on a channel (log and publish time `log_time`;
    /// times before 1970 are written as 0, which MCAP cannot go below).
    ///
    /// # Errors
    /// [`WriteError::Write`].
    pub fn write_raw(&mut self, channel: Channel, log_time: Stamp, data: &[u8]) -> Result<(), WriteError> {
        let time = log_time.as_nanos().max(0) as u64;
        let header = mcap::records::MessageHeader {
            channel_id: channel.0,
            sequence: self.sequence,
            log_time: time,
            publish_time: time,
        };
        self.writer.write_to_known_channel(&header, data).map_err(|e| self.failed(e))?;
        self.sequence = self.sequence.wrapping_add(1);
        self.summary.messages += 1;
        let (first, last) = self.summary.span.unwrap_or((log_time, log_time));
        self.summary.span = Some((first.min(log_time), last.max(log_time)));
        Ok(())
    }

    /// Writes what is buffered to the file (the current chunk is closed), so a reader sees it.
    ///
    /// # Errors
    /// [`WriteError::Write`].
    pub fn flush(&mut self) -> Result<(), WriteError> {
        self.writer.flush().map_err(|e| self.failed(e))
    }

    /// Writes the last chunk, the index and the summary; what the bag holds.
    ///
    /// # Errors
    /// [`WriteError::Write`].
    pub fn finish(mut self) -> Result<WriteSummary, WriteError> {
        self.writer.finish().map_err(|e| self.failed(e))?;
        let mut out = self.writer.into_inner();
        out.flush().map_err(|e| WriteError::Write { path: self.path.clone(), detail: e.to_string() })?;
        Ok(self.summary)
    }

    fn failed(&self, e: mcap::McapError) -> WriteError {
        WriteError::Write { path: self.path.clone(), detail: e.to_string() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channels_carry_tf2s_qos_as_the_recorder_writes_it() {
        let statics = tf_qos(TF_STATIC);
        assert!(statics.starts_with("- history: 1\n  depth: 1\n  reliability: 1\n  durability: 1\n"));
        assert!(statics.contains("\n  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n"), "{statics}");
        assert!(statics.ends_with("\n  avoid_ros_namespace_conventions: false\n"));
        assert!(tf_qos(TF).contains("depth: 100\n  reliability: 1\n  durability: 2\n"));
    }

    #[test]
    fn a_bag_is_a_ros2_profile_with_indexed_compressed_chunks_and_qos() {
        let path = std::env::temp_dir().join(format!("frametree-writer-test-{}.mcap", std::process::id()));
        let mut bag = BagWriter::create(&path).unwrap();
        let t = Stamp::from_nanos(1_000);
        bag.write_dynamic(t, &[StampedTransform::new("odom", "base", t, crate::Se2::new(1.0, 0.0, 0.0))])
            .unwrap();
        bag.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
        assert!(
            summary.chunk_indexes.iter().all(|c| c.compression == "zstd")
                && !summary.chunk_indexes.is_empty()
        );
        let mut topics: Vec<_> = summary.channels.values().map(|c| c.topic.as_str()).collect();
        topics.sort();
        assert_eq!(topics, [TF, TF_STATIC]);
        for c in summary.channels.values() {
            assert_eq!(c.metadata.get("offered_qos_profiles"), Some(&tf_qos(&c.topic)));
            let schema = c.schema.as_ref().unwrap();
            assert_eq!(
                (schema.name.as_str(), schema.encoding.as_str(), c.message_encoding.as_str()),
                (TF_MESSAGE, ROS2MSG, CDR)
            );
            assert_eq!(&schema.data[..], TF_MESSAGE_DEFINITION.as_bytes());
        }
        let header = mcap::read::LinearReader::new(&bytes).unwrap().next().unwrap().unwrap();
        assert!(matches!(header, mcap::records::Record::Header(h) if h.profile == "ros2"));
    }
}
