//! The messages: update batches and their acknowledgements, requests, answers and the records
//! they carry, stream samples, counters.

use super::*;

/// Flags of an update batch ([`UpdateHeader::flags`]).
pub mod update_flags {
    /// The publisher takes over the children of this batch from their current owner.
    pub const TAKEOVER: u32 = 1;
}

/// The user header of one batch of updates from a publisher.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::UpdateHeader.v2")]
pub struct UpdateHeader {
    /// [`PROTOCOL_VERSION`].
    pub version: u32,
    /// [`update_flags`].
    pub flags: u32,
    /// The publisher's random id, fixed for its lifetime.
    pub publisher_id: u64,
    /// 0, 1, 2, ... per publisher: a jump is a lost batch, counted by the daemon.
    pub seq: u64,
    /// Updates the publisher sent before this batch: the daemon counts lost updates exactly,
    /// and its acknowledgements say how far it has taken them.
    pub updates_before: u64,
    /// When the batch was sent (`CLOCK_MONOTONIC` nanoseconds), for latency measurements.
    pub sent_ns: i64,
    /// The publisher's name (what `frames`, `monitor` and the log show).
    pub name: WireName,
}

/// The daemon's acknowledgement to one publisher, on `<root>/publisher/<id>/acks`: cumulative
/// counters since this daemon first heard from the publisher, so only the newest one matters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::Ack.v2")]
pub struct Ack {
    /// [`PROTOCOL_VERSION`].
    pub version: u32,
    /// Zero.
    pub reserved: u32,
    /// A random id of the daemon process: a new one means the daemon was restarted.
    pub daemon_id: u64,
    /// `updates_before` of the first batch this daemon took from the publisher.
    pub first_updates_before: u64,
    /// `updates_before + len` of the newest batch taken: everything before it is settled.
    pub updates_through: u64,
    /// Updates this daemon received from the publisher (the rest before `updates_through`
    /// went missing on the way).
    pub received: u64,
    /// Updates stored.
    pub stored: u64,
    /// Updates refused.
    pub refused: u64,
    /// The newest refusal (status `Ok`: none yet).
    pub refusal: Reply,
}

/// What a request asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum RequestKind {
    /// Connect: check the protocol version ([`HelloAnswer`]), register the client's wake-up
    /// service.
    Hello = 1,
    /// `lookup(target, source, target_at)`.
    Lookup = 2,
    /// `lookup_between(target, target_at, source, source_at, fixed)`.
    LookupBetween = 3,
    /// `can_lookup(target, source, target_at)`: a [`CanLookupAnswer`].
    CanLookup = 4,
    /// Every link with its statistics (one record each).
    Links = 5,
    /// Store `transform` (static or dynamic) and answer once stored: an [`InsertAnswer`].
    Insert = 6,
    /// Open (or join) the pose stream of `target` ← `source`: an [`OpenStreamAnswer`].
    OpenStream = 7,
    /// The daemon's counters.
    Stats = 8,
    /// The frames of `lookup(target, source, target_at)`'s path (one record each, in
    /// `link.transform.child`), from the source to the target.
    Chain = 9,
    /// Drop every link (with [`request_flags::DYNAMIC_ONLY`]: every dynamic sample), as tf2's
    /// `clear()`: a [`ClearAnswer`].
    Clear = 10,
    /// Remove the link of `target` (static or dynamic): the frame becomes a root. A
    /// [`RemoveLinkAnswer`].
    RemoveLink = 11,
}

/// Flags of a request ([`Request::flags`]).
pub mod request_flags {
    /// `Clear`: keep static links.
    pub const DYNAMIC_ONLY: u8 = 1;
    /// `Insert`: re-parent or re-kind the link deliberately.
    pub const TAKEOVER: u8 = 2;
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
            10 => RequestKind::Clear,
            11 => RequestKind::RemoveLink,
            code => return Err(WireError::UnknownCode { what: "request kind", code }),
        })
    }
}

/// One request from a client.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::Request.v2")]
pub struct Request {
    /// [`PROTOCOL_VERSION`].
    pub version: u32,
    /// A [`RequestKind`] code.
    pub kind: u8,
    /// [`request_flags`].
    pub flags: u8,
    /// Zero.
    pub reserved: [u8; 2],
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

/// The header of every answer: a status and the data of its error.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::Reply.v3")]
pub struct Reply {
    /// [`PROTOCOL_VERSION`] of the daemon.
    pub version: u32,
    /// A [`Status`] code.
    pub status: u8,
    /// Detail of the status: the extrapolation kind, the frame-id error kind, the wire error.
    pub detail: u8,
    /// 1 when another response with more of the answer's records follows (an answer longer than
    /// [`ANSWER_CHUNK`] records comes in several responses, each with the same header), 0 on
    /// the last one.
    pub more: u8,
    /// A [`Persisted`] code: where the change of an `Insert`, `RemoveLink` or `Clear` stands
    /// with the state file ([`InsertAnswer`], [`RemoveLinkAnswer`], [`ClearAnswer`]); zero in
    /// every other answer.
    pub persisted: u8,
    /// Frames the error names (which ones depends on the status).
    pub names: [WireName; 4],
    /// Stamps the error names (requested, oldest, newest), or a byte offset.
    pub stamps: [i64; 3],
    /// The number an answer of its kind carries ([`answers`](super::answers)' typed answers
    /// say which: the protocol version, a flag, a count, a stream id); in an error, the data
    /// its status names.
    pub value: u64,
}

impl Reply {
    /// The responses that carry an answer of `records`: one per [`ANSWER_CHUNK`] records (one
    /// for none), each with this header and `more` set on all but the last.
    ///
    /// ```
    /// use frametree::wire::{ANSWER_CHUNK, Record, Reply};
    /// let records = vec![Record::default(); ANSWER_CHUNK + 1];
    /// let parts: Vec<_> = Reply::ok(7).chunks(&records).collect();
    /// assert_eq!(parts.len(), 2);
    /// assert_eq!((parts[0].0.more, parts[0].1.len()), (1, ANSWER_CHUNK));
    /// assert_eq!((parts[1].0.more, parts[1].1.len(), parts[1].0.value), (0, 1, 7));
    /// assert_eq!(Reply::ok(0).chunks(&[]).count(), 1);
    /// ```
    pub fn chunks<'a>(&self, records: &'a [Record]) -> impl Iterator<Item = (Reply, &'a [Record])> + 'a {
        let count = records.len().div_ceil(ANSWER_CHUNK).max(1);
        let header = *self;
        (0..count).map(move |i| {
            let part =
                &records[(i * ANSWER_CHUNK).min(records.len())..((i + 1) * ANSWER_CHUNK).min(records.len())];
            (Reply { more: u8::from(i + 1 < count), ..header }, part)
        })
    }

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
#[type_name("frametree::wire::Record.v4")]
pub struct Record {
    /// A link, or the transform a lookup answers.
    pub link: LinkRecord,
    /// A publisher's counters.
    pub publisher: PublisherRecord,
    /// The daemon's counters.
    pub stats: DaemonStats,
    /// Who owns the link (`Links`).
    pub owner: OwnerRecord,
}

/// One pose of a stream.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::StreamSample.v2")]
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
#[type_name("frametree::wire::DaemonStats.v4")]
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
    /// Updates refused because another publisher owns the child.
    pub not_owner: u64,
    /// Batches refused because the publisher table was full.
    pub untracked: u64,
    /// Backwards jumps of publishers' clocks (each cleared that publisher's history once).
    pub time_jumps: u64,
    /// Static saves that failed.
    pub save_failures: u64,
    /// Answers refused (`Exhausted`) because the answer memory was taken.
    pub answers_refused: u64,
    /// Gateways (the daemon's iceoryx2 child) that died or were ended, and were restarted.
    pub gateway_restarts: u64,
    /// Answers lost with a gateway that died while they waited (for a save).
    pub gateway_lost_answers: u64,
}

/// One publisher's counters, as the daemon reports them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::PublisherRecord.v2")]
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
    /// The publisher's name.
    pub name: WireName,
    /// 1 while its process lives, 0 once it is gone.
    pub alive: u8,
    /// Zero.
    pub reserved: [u8; 7],
    /// Since when it is alive (first heard from) or dead (found gone), `CLOCK_REALTIME` ns.
    pub since_ns: i64,
}

/// Who owns a link (`Links` answer, beside each link).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("frametree::wire::OwnerRecord.v1")]
pub struct OwnerRecord {
    /// The owning publisher (0: none, the link is static or stored by requests).
    pub owner_id: u64,
    /// Its name.
    pub owner_name: WireName,
    /// 1 while the owner lives.
    pub owner_alive: u8,
    /// Zero.
    pub reserved: [u8; 7],
    /// Since when the owner is alive (owns the link) or dead, `CLOCK_REALTIME` ns.
    pub owner_since_ns: i64,
    /// The last publisher refused for this link because another owns it (0: none).
    pub contender_id: u64,
    /// Its name.
    pub contender_name: WireName,
    /// Updates refused to contenders.
    pub contended: u64,
}
