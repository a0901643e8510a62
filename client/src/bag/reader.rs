//! Reading the tree out of an MCAP file written by anyone (ROS 2's recorder, zstd-compressed;
//! `mcap-ros2-support`; frametree's own writer; with or without QoS metadata): the
//! `tf2_msgs/msg/TFMessage` messages of the chosen topics, in file order, each made planar.
//!
//! The records are walked one by one (their framing read here, each record parsed by the
//! `mcap` crate; a chunk decompressed whole, see `chunk.rs`), so every problem names the file and the byte offset where it is, and a
//! problem costs only what it touches: a message that does not decode is skipped whole (none
//! of its transforms is used), a chunk that cannot be decompressed is skipped whole, and
//! reading goes on after both; only a file cut short ends it.

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::{Record, op};

use super::msgs::{CDR, CdrError, Refusal, TF_MESSAGE, to_stamped};
use super::{chunk, in_place};
use crate::planar::Planar;
use crate::{LinkKind, Stamp, StampedTransform};

/// Which messages to read, and how to make them planar.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadOptions {
    /// The topics read (each must carry `tf2_msgs/msg/TFMessage`); a topic whose name ends
    /// in `tf_static` holds statics. Default `/tf` and `/tf_static`.
    pub topics: Vec<String>,
    /// The planar rule for rotations out of the plane.
    pub planar: Planar,
}

impl Default for ReadOptions {
    fn default() -> ReadOptions {
        ReadOptions {
            topics: vec![super::writer::TF.to_owned(), super::writer::TF_STATIC.to_owned()],
            planar: Planar::default(),
        }
    }
}

/// Where in a file something is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Place {
    /// Byte offset of the record in the file (of the chunk, for what is inside one).
    pub offset: u64,
    /// For a record inside a chunk: its index among the chunk's records.
    pub in_chunk: Option<u32>,
}

impl fmt::Display for Place {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.in_chunk {
            None => write!(f, "offset {}", self.offset),
            Some(i) => write!(f, "record {i} of the chunk at offset {}", self.offset),
        }
    }
}

/// Why (part of) a file was not read. Each names the file and the place.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ReadError {
    /// The file cannot be read at all.
    #[error("cannot read {}: {detail}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        detail: String,
    },
    /// Not an MCAP file: it does not begin with MCAP's magic bytes.
    #[error("{} is not an MCAP file (no MCAP magic at offset 0)", path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// The file ends inside a record, or before its footer (cut short, or still being
    /// written): reading ends here, what came before was read.
    #[error("{} is truncated at offset {offset}: {detail}", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Where the incomplete record begins.
        offset: u64,
        /// What is missing.
        detail: String,
    },
    /// A record that does not parse.
    #[error("{}: {place}: bad record: {detail}", path.display())]
    Record {
        /// The file.
        path: PathBuf,
        /// Where.
        place: Place,
        /// What the parser said.
        detail: String,
    },
    /// A chunk that cannot be decompressed (an unknown compression, corrupt data): its
    /// messages are skipped, reading goes on after it.
    #[error("{}: chunk at offset {offset} skipped: {detail}", path.display())]
    Chunk {
        /// The file.
        path: PathBuf,
        /// Where the chunk begins.
        offset: u64,
        /// Why.
        detail: String,
    },
    /// A chosen topic whose channel is not `tf2_msgs/msg/TFMessage` in CDR: reported once
    /// (at its first message); its messages are skipped and counted.
    #[error("{}: {place}: topic {topic} has schema {schema:?} in {encoding:?}, not {TF_MESSAGE} in cdr; its messages are skipped", path.display())]
    WrongSchema {
        /// The file.
        path: PathBuf,
        /// Where its first message is.
        place: Place,
        /// The topic.
        topic: String,
        /// Its schema's name.
        schema: String,
        /// Its message encoding.
        encoding: String,
    },
    /// A message that does not decode, or holds a transform that is not rigid or has a bad
    /// frame name: nothing of it is used.
    #[error("{}: {place}: message on {topic} skipped: {detail}", path.display())]
    Message {
        /// The file.
        path: PathBuf,
        /// Where.
        place: Place,
        /// Its topic.
        topic: String,
        /// Why.
        detail: Box<MessageError>,
    },
}

impl ReadError {
    /// Whether reading ends with it (the rest of the file cannot be reached).
    pub fn is_fatal(&self) -> bool {
        matches!(
            self,
            ReadError::Io { .. }
                | ReadError::NotMcap { .. }
                | ReadError::Truncated { .. }
                | ReadError::Record { .. }
        )
    }
}

/// Why a message was skipped.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MessageError {
    /// Its bytes are not a `TFMessage`.
    #[error(transparent)]
    Cdr(#[from] CdrError),
    /// A transform in it is not rigid (NaN, infinite) or names a bad frame.
    #[error("transform {index}: {refusal}")]
    Transform {
        /// Its index in the message.
        index: usize,
        /// Why.
        refusal: Refusal,
    },
}

/// One `TFMessage` read.
#[derive(Clone, Debug, PartialEq)]
pub struct BagMessage {
    /// Its topic.
    pub topic: Arc<str>,
    /// Static (a `tf_static` topic) or dynamic.
    pub kind: LinkKind,
    /// When it was recorded (the pace of a replay).
    pub log_time: Stamp,
    /// Its planar links.
    pub links: Vec<StampedTransform>,
    /// Its transforms refused as tilted out of the plane (none with `planar.project`).
    pub tilted: Vec<Refusal>,
}

/// What a read went through, beyond the messages it yielded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReadStats {
    /// Messages yielded.
    pub messages: u64,
    /// Planar links in them.
    pub transforms: u64,
    /// Transforms refused as tilted.
    pub tilted: u64,
    /// Messages skipped: not decodable, broken transforms.
    pub failed: u64,
    /// Messages skipped on a chosen topic with the wrong schema.
    pub wrong_schema: u64,
    /// Chunks skipped.
    pub chunks_skipped: u64,
    /// Messages on other topics (not chosen).
    pub other_topics: u64,
}

/// The time span of a bag, from its summary.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BagInfo {
    /// Log time of the first message.
    pub start: Stamp,
    /// Log time of the last message.
    pub end: Stamp,
    /// Messages on every channel.
    pub messages: u64,
}

/// A channel as its record declares it: id, topic, schema name, message encoding.
type Declared = (u16, String, String, String);

/// An MCAP file held in memory.
#[derive(Clone, Debug)]
pub struct BagReader {
    path: PathBuf,
    data: Vec<u8>,
    /// The summary's time span, if the file has one.
    info: Option<BagInfo>,
    /// The summary's channels, so that a broken chunk that held a channel's record costs
    /// only its own messages.
    channels: Vec<Declared>,
}

impl BagReader {
    /// Reads the whole file.
    ///
    /// # Errors
    /// [`ReadError::Io`], [`ReadError::NotMcap`].
    pub fn open(path: &Path) -> Result<BagReader, ReadError> {
        let data = std::fs::read(path)
            .map_err(|e| ReadError::Io { path: path.to_owned(), detail: e.to_string() })?;
        BagReader::from_bytes(path, data)
    }

    /// A file's bytes; `path` names it in errors.
    ///
    /// # Errors
    /// [`ReadError::NotMcap`].
    pub fn from_bytes(path: &Path, data: Vec<u8>) -> Result<BagReader, ReadError> {
        if !data.starts_with(mcap::MAGIC) {
            return Err(ReadError::NotMcap { path: path.to_owned() });
        }
        let summary = mcap::Summary::read(&data).ok().flatten();
        let time = |ns: u64| Stamp::from_nanos(ns.min(i64::MAX as u64) as i64);
        let info = summary.as_ref().and_then(|s| s.stats.as_ref()).map(|stats| BagInfo {
            start: time(stats.message_start_time),
            end: time(stats.message_end_time),
            messages: stats.message_count,
        });
        let channels = summary.map_or_else(Vec::new, |s| {
            let schema = |c: &mcap::Channel<'_>| c.schema.as_ref().map_or(String::new(), |s| s.name.clone());
            s.channels
                .values()
                .map(|c| (c.id, c.topic.clone(), schema(c), c.message_encoding.clone()))
                .collect()
        });
        Ok(BagReader { path: path.to_owned(), data, info, channels })
    }

    /// The file's name.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The bag's time span from its summary; `None` for a file without one (not finished,
    /// or written without statistics).
    pub fn info(&self) -> Option<BagInfo> {
        self.info
    }

    /// The messages of the chosen topics, in file order; problems are items too (see
    /// [`ReadError::is_fatal`]), and [`Messages::stats`] counts what was skipped.
    pub fn messages(&self, options: &ReadOptions) -> Messages<'_> {
        let mut messages = Messages {
            reader: self,
            options: options.clone(),
            pos: mcap::MAGIC.len(),
            chunk: None,
            records: Vec::new(),
            zstd: None,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            done: false,
            stats: ReadStats::default(),
        };
        for (id, topic, schema, encoding) in &self.channels {
            messages.declare(*id, topic, schema, encoding);
        }
        messages
    }
}

/// A channel as far as reading goes.
struct ChannelState {
    topic: Arc<str>,
    kind: LinkKind,
    chosen: bool,
    /// Why it is not a TFMessage channel, if not.
    wrong: Option<(String, String)>,
    reported: bool,
}

/// Where in a chunk reading is: the chunk's offset, the next record's place in its records,
/// and that record's index.
struct ChunkAt {
    offset: u64,
    pos: usize,
    index: u32,
}

/// The iterator of [`BagReader::messages`].
pub struct Messages<'a> {
    reader: &'a BagReader,
    options: ReadOptions,
    /// Offset of the next top-level record.
    pos: usize,
    /// The chunk being read (its records are in `records`).
    chunk: Option<ChunkAt>,
    /// The current chunk's records, decompressed (the buffer is kept for the next chunk).
    records: Vec<u8>,
    zstd: Option<zstd::bulk::Decompressor<'static>>,
    schemas: HashMap<u16, (String, String)>,
    channels: HashMap<u16, ChannelState>,
    done: bool,
    stats: ReadStats,
}

impl<'a> Messages<'a> {
    /// What was read and skipped so far.
    pub fn stats(&self) -> ReadStats {
        self.stats
    }

    fn path(&self) -> PathBuf {
        self.reader.path.clone()
    }

    /// A record inside the current chunk, or `None` when it is done (or broke: an error).
    fn next_in_chunk(&mut self) -> Option<Result<Option<BagMessage>, ReadError>> {
        let at = self.chunk.as_mut()?;
        let (offset, pos, place) = (at.offset, at.pos, Place { offset: at.offset, in_chunk: Some(at.index) });
        at.index += 1;
        // Taken out while its record is used (the record borrows it), then put back for the
        // next chunk.
        let records = std::mem::take(&mut self.records);
        let broken = |this: &mut Self, detail: String| {
            this.chunk = None;
            this.stats.chunks_skipped += 1;
            Err(ReadError::Chunk { path: this.path(), offset, detail: format!("{place}: {detail}") })
        };
        let step = match chunk::record_at(&records, pos) {
            None => {
                self.chunk = None;
                Ok(None)
            }
            Some(Err(detail)) => broken(self, detail),
            Some(Ok((opcode, body, next))) => match mcap::read::parse_record(opcode, body) {
                Ok(record) => {
                    if let Some(at) = self.chunk.as_mut() {
                        at.pos = next;
                    }
                    self.on_record(record, place)
                }
                Err(e) => broken(self, e.to_string()),
            },
        };
        self.records = records;
        Some(step)
    }

    /// A channel as its record (or the summary) declares it; a channel declared again (the
    /// summary's, then the data's) keeps what was reported of it.
    fn declare(&mut self, id: u16, topic: &str, schema: &str, encoding: &str) {
        if self.channels.get(&id).is_some_and(|c| &*c.topic == topic) {
            return;
        }
        let tf = (schema == TF_MESSAGE || schema == "tf2_msgs/TFMessage") && encoding == CDR;
        let state = ChannelState {
            kind: if topic.ends_with("tf_static") { LinkKind::Static } else { LinkKind::Dynamic },
            chosen: self.options.topics.iter().any(|t| t == topic),
            wrong: (!tf).then(|| (schema.to_owned(), encoding.to_owned())),
            topic: topic.into(),
            reported: false,
        };
        self.channels.insert(id, state);
    }

    /// Schema and channel records are remembered; a message of a chosen topic is decoded.
    fn on_record(&mut self, record: Record<'_>, place: Place) -> Result<Option<BagMessage>, ReadError> {
        match record {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => {
                let schema = self.schemas.get(&c.schema_id).map_or(String::new(), |(name, _)| name.clone());
                self.declare(c.id, &c.topic, &schema, &c.message_encoding);
            }
            Record::Message { header, data } => return self.on_message(header, &data, place),
            _ => {}
        }
        Ok(None)
    }

    fn on_message(
        &mut self,
        header: mcap::records::MessageHeader,
        data: &[u8],
        place: Place,
    ) -> Result<Option<BagMessage>, ReadError> {
        // The path is copied only into an error (not per message).
        let path = &self.reader.path;
        let Some(channel) = self.channels.get_mut(&header.channel_id).filter(|c| c.chosen) else {
            self.stats.other_topics += 1;
            return Ok(None);
        };
        if let Some((schema, encoding)) = &channel.wrong {
            self.stats.wrong_schema += 1;
            if channel.reported {
                return Ok(None);
            }
            channel.reported = true;
            let (topic, schema, encoding) = (channel.topic.to_string(), schema.clone(), encoding.clone());
            return Err(ReadError::WrongSchema { path: path.clone(), place, topic, schema, encoding });
        }
        let failed = |detail: MessageError, topic: &str| ReadError::Message {
            path: path.clone(),
            place,
            topic: topic.to_owned(),
            detail: Box::new(detail),
        };
        let (mut links, mut tilted) = (Vec::with_capacity(in_place::count(data)), Vec::new());
        let planar = self.options.planar;
        let read = in_place::each_transform(data, |index, t| {
            match to_stamped(t.frame_id, t.child_frame_id, t.stamp, &t.transform, planar) {
                Ok(link) => links.push(link),
                Err(refusal) if refusal.is_tilt() => tilted.push(refusal),
                Err(refusal) => return Err(MessageError::Transform { index, refusal }),
            }
            Ok(())
        });
        if let Err(e) = read {
            self.stats.failed += 1;
            return Err(failed(e, &channel.topic));
        }
        self.stats.messages += 1;
        self.stats.transforms += links.len() as u64;
        self.stats.tilted += tilted.len() as u64;
        let log_time = Stamp::from_nanos(header.log_time.min(i64::MAX as u64) as i64);
        Ok(Some(BagMessage { topic: channel.topic.clone(), kind: channel.kind, log_time, links, tilted }))
    }

    /// The next top-level record: framing read here, the body parsed by the `mcap` crate.
    fn next_top(&mut self) -> Result<Option<BagMessage>, ReadError> {
        let reader: &'a BagReader = self.reader;
        let data: &'a [u8] = &reader.data;
        let offset = self.pos;
        let truncated = |detail: String| ReadError::Truncated {
            path: self.reader.path.clone(),
            offset: offset as u64,
            detail,
        };
        if offset >= data.len() {
            self.done = true;
            return Err(truncated("the file ends before its data-end record and footer".into()));
        }
        let Some(head) = data.get(offset..offset + 9) else {
            self.done = true;
            return Err(truncated(format!("{} bytes left, a record header needs 9", data.len() - offset)));
        };
        let opcode = head[0];
        let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        let start = offset + 9;
        let Some(body) = usize::try_from(len).ok().and_then(|len| data.get(start..start.checked_add(len)?))
        else {
            self.done = true;
            return Err(truncated(format!(
                "a record of {len} bytes (opcode {opcode:#04x}) but only {} bytes left",
                data.len() - start
            )));
        };
        self.pos = start + body.len();
        let place = Place { offset: offset as u64, in_chunk: None };
        match opcode {
            op::DATA_END | op::FOOTER => {
                // The summary that follows repeats schemas and channels: nothing more to read.
                self.done = true;
                return Ok(None);
            }
            op::SCHEMA | op::CHANNEL | op::MESSAGE | op::CHUNK => {}
            _ => return Ok(None),
        }
        let record = mcap::read::parse_record(opcode, body).map_err(|e| {
            self.done = true;
            ReadError::Record { path: self.reader.path.clone(), place, detail: e.to_string() }
        })?;
        match record {
            Record::Chunk { header, data } => {
                match chunk::decompress(&header, &data, &mut self.records, &mut self.zstd) {
                    Ok(()) => self.chunk = Some(ChunkAt { offset: offset as u64, pos: 0, index: 0 }),
                    Err(detail) => {
                        self.stats.chunks_skipped += 1;
                        return Err(ReadError::Chunk {
                            path: self.reader.path.clone(),
                            offset: offset as u64,
                            detail,
                        });
                    }
                }
                Ok(None)
            }
            other => self.on_record(other, place),
        }
    }
}

impl Iterator for Messages<'_> {
    type Item = Result<BagMessage, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let step = match self.next_in_chunk() {
                Some(step) => step,
                None if self.done => return None,
                None => self.next_top(),
            };
            match step {
                Ok(Some(msg)) => return Some(Ok(msg)),
                Ok(None) => {}
                Err(e) => return Some(Err(e)),
            }
        }
    }
}
