//! The wire format between clients, publishers and the daemon: `#[repr(C)]` plain-data
//! messages that travel through iceoryx2 shared memory without serialisation.
//!
//! Every field is an integer, a float or a byte array, so any bit pattern another process
//! writes is a valid value: decoding checks the content (terminated UTF-8 names, finite
//! numbers, known codes) and turns anything else into a [`WireError`], never a panic. Statuses
//! are compact `u8` codes ([`Status`]); [`lookup_error`] and [`insert_error`] map them back to
//! the very errors the in-process [`Buffer`](crate::Buffer) returns, and [`encode_lookup_error`]
//! / [`encode_insert_error`] are their inverses on the daemon side.
//!
//! The protocol version is checked on connect (a `Hello` request) and carried by every
//! message; the type names carry it too, so incompatible builds do not even open each other's
//! services.

use iceoryx2::prelude::ZeroCopySend;

use crate::error::{Extrapolation, InsertError, LookupError};
use crate::frame::{FrameIdError, MAX_FRAME_LEN};
use crate::se2::Se2;
use crate::stamped::StampedTransform;
use crate::time::{At, Stamp};

/// The protocol version this build speaks.
pub const PROTOCOL_VERSION: u32 = 1;

/// Why a wire message could not be decoded.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// A name has no NUL terminator within its 64 bytes.
    #[error("a frame name has no terminator")]
    Unterminated,
    /// A name is not valid UTF-8.
    #[error("a frame name is not valid UTF-8")]
    NotUtf8,
    /// A number is NaN or infinite, or the rotation is not a unit complex number.
    #[error("a transform holds a NaN, an infinite number or a non-unit rotation")]
    BadNumber,
    /// A code (request kind, status, time kind, link kind) is not one this build knows.
    #[error("unknown {what} code {code}")]
    UnknownCode {
        /// What the code is for.
        what: &'static str,
        /// The code received.
        code: u8,
    },
    /// The peer speaks another protocol version.
    #[error("protocol version {theirs}, this build speaks {PROTOCOL_VERSION}")]
    Version {
        /// The peer's version.
        theirs: u32,
    },
}

/// A frame name: UTF-8 bytes terminated by a NUL within 64 bytes (so at most 63 bytes long).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::Name.v1")]
pub struct WireName {
    /// The bytes, then a NUL, then anything.
    pub bytes: [u8; MAX_FRAME_LEN + 1],
}

impl Default for WireName {
    fn default() -> WireName {
        WireName { bytes: [0; MAX_FRAME_LEN + 1] }
    }
}

impl WireName {
    /// Encodes `name`; a longer name is cut to 63 bytes (on a char boundary) and so arrives
    /// as another, and invalid ids are refused by the daemon. Clients validate before sending.
    pub fn new(name: &str) -> WireName {
        let mut end = name.len().min(MAX_FRAME_LEN);
        while !name.is_char_boundary(end) {
            end -= 1;
        }
        let mut bytes = [0; MAX_FRAME_LEN + 1];
        bytes[..end].copy_from_slice(&name.as_bytes()[..end]);
        WireName { bytes }
    }

    /// The name, if it is terminated and UTF-8.
    ///
    /// ```
    /// use frametree::wire::{WireName, WireError};
    /// assert_eq!(WireName::new("base_link").decode(), Ok("base_link"));
    /// assert_eq!(WireName { bytes: [b'a'; 64] }.decode(), Err(WireError::Unterminated));
    /// ```
    pub fn decode(&self) -> Result<&str, WireError> {
        let len = self.bytes.iter().position(|&b| b == 0).ok_or(WireError::Unterminated)?;
        std::str::from_utf8(&self.bytes[..len]).map_err(|_| WireError::NotUtf8)
    }
}

/// A transform as `x, y, cos θ, sin θ, θ`: exactly the bits of an [`Se2`].
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::Pose.v1")]
pub struct WirePose {
    /// Translation x.
    pub x: f64,
    /// Translation y.
    pub y: f64,
    /// cos θ.
    pub cos: f64,
    /// sin θ.
    pub sin: f64,
    /// θ in (-π, π].
    pub theta: f64,
}

impl From<&Se2> for WirePose {
    fn from(t: &Se2) -> WirePose {
        WirePose { x: t.x(), y: t.y(), cos: t.cos(), sin: t.sin(), theta: t.theta() }
    }
}

impl WirePose {
    /// The transform, if its numbers are finite, `(cos, sin)` is a unit vector (to 1e-6) and
    /// θ is its angle (to 1e-9).
    pub fn decode(&self) -> Result<Se2, WireError> {
        let finite = [self.x, self.y, self.cos, self.sin, self.theta].iter().all(|v| v.is_finite());
        let norm = self.cos.hypot(self.sin);
        if !finite
            || (norm - 1.0).abs() > 1e-6
            || self.theta <= -std::f64::consts::PI
            || self.theta > std::f64::consts::PI
        {
            return Err(WireError::BadNumber);
        }
        let t = Se2::from_cos_sin(self.x, self.y, self.cos, self.sin);
        let off = (t.theta() - self.theta).abs();
        if off > 1e-9 && (std::f64::consts::TAU - off) > 1e-9 {
            return Err(WireError::BadNumber);
        }
        if (norm - 1.0).abs() <= 1e-12 {
            // Unit to rounding: keep the exact bits the sender had.
            return Ok(Se2::from_parts_unchecked(self.x, self.y, self.cos, self.sin, self.theta));
        }
        Ok(t)
    }
}

/// Link kinds on the wire.
pub mod kind {
    /// A dynamic sample.
    pub const DYNAMIC: u8 = 0;
    /// A static link.
    pub const STATIC: u8 = 1;
}

/// One transform: an update from a publisher, or the answer of a lookup.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::Transform.v1")]
pub struct WireTransform {
    /// Parent (for an answer: the target).
    pub parent: WireName,
    /// Child (for an answer: the source).
    pub child: WireName,
    /// The stamp in nanoseconds.
    pub stamp_ns: i64,
    /// `parent_from_child`.
    pub pose: WirePose,
    /// [`kind::DYNAMIC`] or [`kind::STATIC`].
    pub kind: u8,
    /// Zero.
    pub reserved: [u8; 7],
}

impl WireTransform {
    /// Encodes a transform of the given kind.
    pub fn new(t: &StampedTransform, kind: u8) -> WireTransform {
        WireTransform {
            parent: WireName::new(&t.parent),
            child: WireName::new(&t.child),
            stamp_ns: t.stamp.as_nanos(),
            pose: (&t.transform).into(),
            kind,
            reserved: [0; 7],
        }
    }

    /// Decodes the names, stamp and pose (frame ids are validated by the buffer on insert).
    pub fn decode(&self) -> Result<StampedTransform, WireError> {
        let (parent, child) = (self.parent.decode()?, self.child.decode()?);
        Ok(StampedTransform::new(parent, child, Stamp::from_nanos(self.stamp_ns), self.pose.decode()?))
    }

    /// Whether the link is static, or a wire error for an unknown kind.
    pub fn is_static(&self) -> Result<bool, WireError> {
        match self.kind {
            kind::DYNAMIC => Ok(false),
            kind::STATIC => Ok(true),
            code => Err(WireError::UnknownCode { what: "link kind", code }),
        }
    }
}

/// The user header of one batch of updates from a publisher.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::UpdateHeader.v1")]
pub struct UpdateHeader {
    /// [`PROTOCOL_VERSION`].
    pub version: u32,
    /// Zero.
    pub reserved: u32,
    /// The publisher's random id, fixed for its lifetime.
    pub publisher_id: u64,
    /// 0, 1, 2, ... per publisher: a jump is a lost batch, counted by the daemon.
    pub seq: u64,
    /// When the batch was sent (`CLOCK_MONOTONIC` nanoseconds), for latency measurements.
    pub sent_ns: i64,
}

/// A time in a request: latest, or a stamp.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::At.v1")]
pub struct WireAt {
    /// 0: latest, 1: the stamp.
    pub kind: u8,
    /// Zero.
    pub reserved: [u8; 7],
    /// The stamp when `kind` is 1.
    pub stamp_ns: i64,
}

impl From<At> for WireAt {
    fn from(at: At) -> WireAt {
        match at {
            At::Latest => WireAt { kind: 0, reserved: [0; 7], stamp_ns: 0 },
            At::Stamp(s) => WireAt { kind: 1, reserved: [0; 7], stamp_ns: s.as_nanos() },
        }
    }
}

impl WireAt {
    /// The time, or a wire error for an unknown kind.
    pub fn decode(&self) -> Result<At, WireError> {
        match self.kind {
            0 => Ok(At::Latest),
            1 => Ok(At::Stamp(Stamp::from_nanos(self.stamp_ns))),
            code => Err(WireError::UnknownCode { what: "time kind", code }),
        }
    }
}

/// What a request asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum RequestKind {
    /// Connect: check the protocol version, register the client's wake-up service.
    Hello = 1,
    /// `lookup(target, source, target_at)`.
    Lookup = 2,
    /// `lookup_between(target, target_at, source, source_at, fixed)`.
    LookupBetween = 3,
    /// `can_lookup(target, source, target_at)`.
    CanLookup = 4,
    /// Every link with its statistics (one record each).
    Links = 5,
    /// Store `transform` (static or dynamic) and answer once stored.
    Insert = 6,
    /// Open (or join) the pose stream of `target` ← `source`; the answer's `value` is its id.
    OpenStream = 7,
    /// The daemon's counters.
    Stats = 8,
    /// The frames of `lookup(target, source, target_at)`'s path (one record each, in
    /// `link.transform.child`), from the source to the target.
    Chain = 9,
}

impl RequestKind {
    /// Decodes a request kind.
    pub fn decode(code: u8) -> Result<RequestKind, WireError> {
        Ok(match code {
            1 => RequestKind::Hello,
            2 => RequestKind::Lookup,
            3 => RequestKind::LookupBetween,
            4 => RequestKind::CanLookup,
            5 => RequestKind::Links,
            6 => RequestKind::Insert,
            7 => RequestKind::OpenStream,
            8 => RequestKind::Stats,
            9 => RequestKind::Chain,
            code => return Err(WireError::UnknownCode { what: "request kind", code }),
        })
    }
}

/// One request from a client.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::Request.v1")]
pub struct Request {
    /// [`PROTOCOL_VERSION`].
    pub version: u32,
    /// A [`RequestKind`] code.
    pub kind: u8,
    /// Zero.
    pub reserved: [u8; 3],
    /// The client's id: the daemon wakes `<root>/client/<id>` when the answer is ready.
    pub client_id: u64,
    /// Target frame.
    pub target: WireName,
    /// Source frame.
    pub source: WireName,
    /// Fixed frame (time travel).
    pub fixed: WireName,
    /// Time of the target (or of the lookup).
    pub target_at: WireAt,
    /// Time of the source (time travel).
    pub source_at: WireAt,
    /// The transform to store (`Insert`).
    pub transform: WireTransform,
}

impl Request {
    /// A request of `kind` from `client_id`, everything else empty.
    pub fn new(kind: RequestKind, client_id: u64) -> Request {
        Request { version: PROTOCOL_VERSION, kind: kind as u8, client_id, ..Request::default() }
    }
}

/// Status codes of answers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Status {
    /// Success.
    Ok = 0,
    /// [`LookupError::InvalidFrame`] / [`InsertError::InvalidFrame`].
    InvalidFrame = 1,
    /// [`LookupError::UnknownFrame`].
    UnknownFrame = 2,
    /// [`LookupError::NotConnected`].
    NotConnected = 3,
    /// [`LookupError::Extrapolation`].
    Extrapolation = 4,
    /// [`LookupError::Loop`].
    LookupLoop = 5,
    /// [`InsertError::SelfTransform`].
    SelfTransform = 6,
    /// [`InsertError::NonFinite`].
    NonFinite = 7,
    /// [`InsertError::TooOld`].
    TooOld = 8,
    /// [`InsertError::Loop`].
    InsertLoop = 9,
    /// The request could not be decoded (see `detail` for the [`WireError`] code).
    BadRequest = 10,
    /// The request's protocol version is not the daemon's.
    VersionMismatch = 11,
    /// The daemon cannot take more of something (streams, clients).
    Exhausted = 12,
}

impl Status {
    /// Decodes a status code.
    pub fn decode(code: u8) -> Result<Status, WireError> {
        Ok(match code {
            0 => Status::Ok,
            1 => Status::InvalidFrame,
            2 => Status::UnknownFrame,
            3 => Status::NotConnected,
            4 => Status::Extrapolation,
            5 => Status::LookupLoop,
            6 => Status::SelfTransform,
            7 => Status::NonFinite,
            8 => Status::TooOld,
            9 => Status::InsertLoop,
            10 => Status::BadRequest,
            11 => Status::VersionMismatch,
            12 => Status::Exhausted,
            code => return Err(WireError::UnknownCode { what: "status", code }),
        })
    }
}

/// The header of every answer: a status and the data of its error.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::Reply.v1")]
pub struct Reply {
    /// [`PROTOCOL_VERSION`] of the daemon.
    pub version: u32,
    /// A [`Status`] code.
    pub status: u8,
    /// Detail of the status: the extrapolation kind, the frame-id error kind, the wire error.
    pub detail: u8,
    /// Zero.
    pub reserved: [u8; 2],
    /// Frames the error names (which ones depends on the status).
    pub names: [WireName; 4],
    /// Stamps the error names (requested, oldest, newest), or a byte offset.
    pub stamps: [i64; 3],
    /// A value: the stream id for `OpenStream`, the count of records that follow, a flag.
    pub value: u64,
}

impl Reply {
    /// A successful answer carrying `value`.
    pub fn ok(value: u64) -> Reply {
        Reply { version: PROTOCOL_VERSION, value, ..Reply::default() }
    }

    /// An answer with `status` and nothing else.
    pub fn status(status: Status) -> Reply {
        Reply { version: PROTOCOL_VERSION, status: status as u8, ..Reply::default() }
    }

    /// A `BadRequest` answer for a wire error.
    pub fn bad_request(error: &WireError) -> Reply {
        let (status, detail) = match error {
            WireError::Version { .. } => (Status::VersionMismatch, 0),
            WireError::Unterminated => (Status::BadRequest, 1),
            WireError::NotUtf8 => (Status::BadRequest, 2),
            WireError::BadNumber => (Status::BadRequest, 3),
            WireError::UnknownCode { .. } => (Status::BadRequest, 4),
        };
        Reply { detail, ..Reply::status(status) }
    }
}

/// One link in a `Links` answer, with the daemon's statistics of it.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::LinkRecord.v1")]
pub struct LinkRecord {
    /// Parent, child, newest stamp, newest value and kind.
    pub transform: WireTransform,
    /// Samples held.
    pub samples: u64,
    /// Oldest stamp held (`i64::MIN` for none).
    pub oldest_ns: i64,
    /// Inserts accepted.
    pub inserts: u64,
    /// Samples pruned.
    pub pruned: u64,
    /// The publisher of the newest update (0: inserted by a request).
    pub publisher_id: u64,
    /// Updates per second over the daemon's last measuring window.
    pub rate_hz: f64,
    /// When the daemon last received an update of this link (`CLOCK_REALTIME` ns), 0 never.
    pub received_ns: i64,
    /// Mean delay (arrival − stamp) of its updates over the last window, ns.
    pub delay_avg_ns: i64,
    /// Largest delay over the last window, ns.
    pub delay_max_ns: i64,
}

/// One element of an answer: which parts are filled depends on the request (`Lookup`: the
/// link's transform; `Links`: the link; `Stats`: the first element's stats and every
/// element's publisher).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::Record.v1")]
pub struct Record {
    /// A link, or the transform a lookup answers.
    pub link: LinkRecord,
    /// A publisher's counters.
    pub publisher: PublisherRecord,
    /// The daemon's counters.
    pub stats: DaemonStats,
}

/// One pose of a stream.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::StreamSample.v1")]
pub struct StreamSample {
    /// The status of the lookup at this change (an error too is news).
    pub reply: Reply,
    /// The pose, when the status is `Ok`.
    pub transform: WireTransform,
    /// 1, 2, 3, ... per stream: a jump means the reader missed poses.
    pub seq: u64,
    /// `sent_ns` of the update batch that caused it (`CLOCK_MONOTONIC`), for latency.
    pub cause_sent_ns: i64,
}

/// The daemon's counters (`Stats` answer, one record).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::DaemonStats.v1")]
pub struct DaemonStats {
    /// Update batches received.
    pub batches: u64,
    /// Updates (transforms) received.
    pub updates: u64,
    /// Updates the buffer refused.
    pub refused: u64,
    /// Batches lost (gaps in publishers' sequence numbers).
    pub gaps: u64,
    /// Batches that could not be decoded at all (wrong version).
    pub bad_batches: u64,
    /// Requests answered.
    pub requests: u64,
    /// Requests that could not be decoded.
    pub bad_requests: u64,
    /// Publishers seen.
    pub publishers: u64,
    /// Pose streams open.
    pub streams: u64,
    /// Dead iceoryx2 nodes cleaned up.
    pub dead_nodes_cleaned: u64,
}

/// One publisher's counters, as the daemon reports them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::PublisherRecord.v1")]
pub struct PublisherRecord {
    /// The publisher's id.
    pub publisher_id: u64,
    /// Batches received.
    pub batches: u64,
    /// Updates received.
    pub updates: u64,
    /// Updates refused by the buffer.
    pub refused: u64,
    /// Batches lost (sequence gaps).
    pub gaps: u64,
}

// ---- errors to and from the wire: the one place where statuses meet error enums ----

fn frame_id_error_code(e: &FrameIdError) -> (u8, i64) {
    match *e {
        FrameIdError::Empty => (0, 0),
        FrameIdError::TooLong { len } => (1, len as i64),
        FrameIdError::LeadingSlash => (2, 0),
        FrameIdError::Whitespace { at } => (3, at as i64),
        FrameIdError::Control { at } => (4, at as i64),
    }
}

fn frame_id_error(code: u8, n: i64) -> Result<FrameIdError, WireError> {
    let n = usize::try_from(n).unwrap_or(0);
    Ok(match code {
        0 => FrameIdError::Empty,
        1 => FrameIdError::TooLong { len: n },
        2 => FrameIdError::LeadingSlash,
        3 => FrameIdError::Whitespace { at: n },
        4 => FrameIdError::Control { at: n },
        code => return Err(WireError::UnknownCode { what: "frame id error", code }),
    })
}

fn extrapolation_code(kind: Extrapolation) -> u8 {
    match kind {
        Extrapolation::Past => 0,
        Extrapolation::Future => 1,
        Extrapolation::SingleSample => 2,
    }
}

fn names(list: &[&str]) -> [WireName; 4] {
    let mut out = [WireName::default(); 4];
    for (slot, name) in out.iter_mut().zip(list) {
        *slot = WireName::new(name);
    }
    out
}

/// The answer for an invalid frame id (a lookup's or an insert's).
fn invalid_frame(frame: &str, reason: &FrameIdError) -> Reply {
    let (detail, n) = frame_id_error_code(reason);
    Reply { detail, names: names(&[frame]), stamps: [n, 0, 0], ..Reply::status(Status::InvalidFrame) }
}

/// The answer that carries `error`.
pub fn encode_lookup_error(error: &LookupError) -> Reply {
    let base = Reply::status(Status::Ok);
    match error {
        LookupError::InvalidFrame { frame, reason } => invalid_frame(frame, reason),
        LookupError::UnknownFrame { frame } => {
            Reply { status: Status::UnknownFrame as u8, names: names(&[frame]), ..base }
        }
        LookupError::NotConnected { target, source, target_root, source_root } => Reply {
            status: Status::NotConnected as u8,
            names: names(&[target, source, target_root, source_root]),
            ..base
        },
        LookupError::Extrapolation { child, parent, kind, requested, oldest, newest } => Reply {
            status: Status::Extrapolation as u8,
            detail: extrapolation_code(*kind),
            names: names(&[child, parent]),
            stamps: [requested.as_nanos(), oldest.as_nanos(), newest.as_nanos()],
            ..base
        },
        LookupError::Loop { frame, at } => Reply {
            status: Status::LookupLoop as u8,
            names: names(&[frame]),
            stamps: [at.as_nanos(), 0, 0],
            ..base
        },
    }
}

/// The answer that carries `error`.
pub fn encode_insert_error(error: &InsertError) -> Reply {
    let base = Reply::status(Status::Ok);
    match error {
        InsertError::InvalidFrame { frame, reason } => invalid_frame(frame, reason),
        InsertError::SelfTransform { frame } => {
            Reply { status: Status::SelfTransform as u8, names: names(&[frame]), ..base }
        }
        InsertError::NonFinite { parent, child } => {
            Reply { status: Status::NonFinite as u8, names: names(&[parent, child]), ..base }
        }
        InsertError::TooOld { parent, child, stamp, oldest_allowed } => Reply {
            status: Status::TooOld as u8,
            names: names(&[parent, child]),
            stamps: [stamp.as_nanos(), oldest_allowed.as_nanos(), 0],
            ..base
        },
        InsertError::Loop { parent, child } => {
            Reply { status: Status::InsertLoop as u8, names: names(&[parent, child]), ..base }
        }
        InsertError::TooManyFrames { frame, limit } => Reply {
            status: Status::Exhausted as u8,
            names: names(&[frame]),
            stamps: [*limit as i64, 0, 0],
            ..base
        },
    }
}

/// What an answer's status means for a client.
#[derive(Clone, Debug, PartialEq)]
pub enum Decoded<E> {
    /// Success.
    Ok,
    /// The operation's own error, exactly as the in-process buffer gives it.
    Failed(E),
    /// A status that does not belong to this operation, or a transport-level status.
    Other(Status),
}

fn name(reply: &Reply, i: usize) -> Result<String, WireError> {
    reply.names[i].decode().map(str::to_owned)
}

/// The lookup outcome an answer carries.
pub fn lookup_error(reply: &Reply) -> Result<Decoded<LookupError>, WireError> {
    let stamp = |i: usize| Stamp::from_nanos(reply.stamps[i]);
    Ok(Decoded::Failed(match Status::decode(reply.status)? {
        Status::Ok => return Ok(Decoded::Ok),
        Status::InvalidFrame => LookupError::InvalidFrame {
            frame: name(reply, 0)?,
            reason: frame_id_error(reply.detail, reply.stamps[0])?,
        },
        Status::UnknownFrame => LookupError::UnknownFrame { frame: name(reply, 0)? },
        Status::NotConnected => LookupError::NotConnected {
            target: name(reply, 0)?,
            source: name(reply, 1)?,
            target_root: name(reply, 2)?,
            source_root: name(reply, 3)?,
        },
        Status::Extrapolation => LookupError::Extrapolation {
            child: name(reply, 0)?,
            parent: name(reply, 1)?,
            kind: match reply.detail {
                0 => Extrapolation::Past,
                1 => Extrapolation::Future,
                2 => Extrapolation::SingleSample,
                code => return Err(WireError::UnknownCode { what: "extrapolation kind", code }),
            },
            requested: stamp(0),
            oldest: stamp(1),
            newest: stamp(2),
        },
        Status::LookupLoop => LookupError::Loop { frame: name(reply, 0)?, at: stamp(0) },
        other => return Ok(Decoded::Other(other)),
    }))
}

/// The insert outcome an answer carries.
pub fn insert_error(reply: &Reply) -> Result<Decoded<InsertError>, WireError> {
    Ok(Decoded::Failed(match Status::decode(reply.status)? {
        Status::Ok => return Ok(Decoded::Ok),
        Status::InvalidFrame => InsertError::InvalidFrame {
            frame: name(reply, 0)?,
            reason: frame_id_error(reply.detail, reply.stamps[0])?,
        },
        Status::SelfTransform => InsertError::SelfTransform { frame: name(reply, 0)? },
        Status::NonFinite => InsertError::NonFinite { parent: name(reply, 0)?, child: name(reply, 1)? },
        Status::TooOld => InsertError::TooOld {
            parent: name(reply, 0)?,
            child: name(reply, 1)?,
            stamp: Stamp::from_nanos(reply.stamps[0]),
            oldest_allowed: Stamp::from_nanos(reply.stamps[1]),
        },
        Status::InsertLoop => InsertError::Loop { parent: name(reply, 0)?, child: name(reply, 1)? },
        Status::Exhausted if reply.stamps[0] > 0 => {
            InsertError::TooManyFrames { frame: name(reply, 0)?, limit: reply.stamps[0] as usize }
        }
        other => return Ok(Decoded::Other(other)),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lookup_errors() -> Vec<LookupError> {
        vec![
            LookupError::InvalidFrame { frame: "a b".into(), reason: FrameIdError::Whitespace { at: 1 } },
            LookupError::InvalidFrame { frame: "".into(), reason: FrameIdError::Empty },
            LookupError::UnknownFrame { frame: "gripper".into() },
            LookupError::NotConnected {
                target: "a".into(),
                source: "b".into(),
                target_root: "ra".into(),
                source_root: "rb".into(),
            },
            LookupError::Extrapolation {
                child: "base".into(),
                parent: "odom".into(),
                kind: Extrapolation::SingleSample,
                requested: Stamp::from_nanos(-5),
                oldest: Stamp::from_nanos(7),
                newest: Stamp::from_nanos(7),
            },
            LookupError::Loop { frame: "x".into(), at: Stamp::from_nanos(3) },
        ]
    }

    #[test]
    fn every_lookup_error_survives_the_wire() {
        for e in lookup_errors() {
            assert_eq!(lookup_error(&encode_lookup_error(&e)), Ok(Decoded::Failed(e)));
        }
        assert_eq!(lookup_error(&Reply::ok(0)), Ok(Decoded::Ok));
        assert_eq!(lookup_error(&Reply::status(Status::Exhausted)), Ok(Decoded::Other(Status::Exhausted)));
    }

    #[test]
    fn every_insert_error_survives_the_wire() {
        let errors = [
            InsertError::InvalidFrame { frame: "/map".into(), reason: FrameIdError::LeadingSlash },
            InsertError::InvalidFrame { frame: "x".repeat(63), reason: FrameIdError::TooLong { len: 80 } },
            InsertError::SelfTransform { frame: "a".into() },
            InsertError::NonFinite { parent: "a".into(), child: "b".into() },
            InsertError::TooOld {
                parent: "a".into(),
                child: "b".into(),
                stamp: Stamp::from_nanos(1),
                oldest_allowed: Stamp::from_nanos(2),
            },
            InsertError::Loop { parent: "c".into(), child: "a".into() },
            InsertError::TooManyFrames { frame: "f9".into(), limit: 8 },
        ];
        for e in errors {
            assert_eq!(insert_error(&encode_insert_error(&e)), Ok(Decoded::Failed(e)));
        }
    }

    #[test]
    fn garbage_decodes_to_errors_not_panics() {
        let mut reply = Reply::status(Status::Extrapolation);
        reply.detail = 9;
        assert!(matches!(lookup_error(&reply), Err(WireError::Unterminated | WireError::UnknownCode { .. })));
        reply.names = [WireName { bytes: [0xff; 64] }; 4];
        assert_eq!(lookup_error(&reply), Err(WireError::Unterminated));
        reply.names[0].bytes[1] = 0;
        assert_eq!(lookup_error(&reply), Err(WireError::NotUtf8));
        reply.status = 200;
        assert!(matches!(lookup_error(&reply), Err(WireError::UnknownCode { what: "status", code: 200 })));
        let pose = WirePose { x: f64::NAN, y: 0.0, cos: 1.0, sin: 0.0, theta: 0.0 };
        assert_eq!(pose.decode(), Err(WireError::BadNumber));
        let pose = WirePose { x: 0.0, y: 0.0, cos: 3.0, sin: 0.0, theta: 0.0 };
        assert_eq!(pose.decode(), Err(WireError::BadNumber));
        let pose = WirePose { x: 0.0, y: 0.0, cos: 1.0, sin: 0.0, theta: 0.5 };
        assert_eq!(pose.decode(), Err(WireError::BadNumber), "an angle that is not the rotation's");
        assert!(RequestKind::decode(0).is_err() && RequestKind::decode(99).is_err());
        assert!(WireAt { kind: 2, reserved: [0; 7], stamp_ns: 0 }.decode().is_err());
    }

    #[test]
    fn the_layout_is_pinned() {
        // Every process maps these bytes: a change here must come with a new PROTOCOL_VERSION
        // (and new `.vN` type names).
        use std::mem::size_of;
        assert_eq!(
            [size_of::<WireName>(), size_of::<WirePose>(), size_of::<WireTransform>(), size_of::<Request>()],
            [64, 40, 184, 424]
        );
        assert_eq!(
            [size_of::<Reply>(), size_of::<LinkRecord>(), size_of::<Record>(), size_of::<StreamSample>()],
            [296, 256, 376, 496]
        );
        assert_eq!(PROTOCOL_VERSION, 1);
    }

    #[test]
    fn transforms_keep_their_bits() {
        let t = StampedTransform::new("odom", "base_link", Stamp::from_nanos(42), Se2::new(1.5, -2.0, 3.0));
        let back = WireTransform::new(&t, kind::DYNAMIC).decode().unwrap();
        assert_eq!(back, t);
        let long = WireName::new(&"é".repeat(40)); // 80 bytes: cut on a char boundary
        assert_eq!(long.decode().unwrap().len(), 62);
    }
}
