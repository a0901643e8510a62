//! Status codes, and the one place where statuses meet error enums: the buffer's errors and the
//! daemon's refusals to and from the wire.

use super::*;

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
    /// The daemon cannot take more of something (streams, clients, publishers, links).
    Exhausted = 12,
    /// [`Refusal::NotOwner`].
    NotOwner = 13,
    /// [`Refusal::StaticLink`].
    StaticLink = 14,
    /// [`Refusal::Reparent`].
    Reparent = 15,
    /// [`Refusal::FutureStamp`].
    FutureStamp = 16,
    /// [`Refusal::DynamicLink`].
    DynamicLink = 17,
}

/// The `detail` of an [`Status::Exhausted`] answer when the daemon's answer memory is taken
/// (by other clients' unread answers); 0 is a full table of streams.
pub const EXHAUSTED_ANSWER_MEMORY: u8 = 1;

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
            13 => Status::NotOwner,
            14 => Status::StaticLink,
            15 => Status::Reparent,
            16 => Status::FutureStamp,
            17 => Status::DynamicLink,
            code => return Err(WireError::UnknownCode { what: "status", code }),
        })
    }
}

/// Why the daemon refused an update: the buffer's own refusal, or one of the daemon's rules
/// (ownership, kinds, the clock). Publishers read it from their acknowledgements.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// The buffer refused it.
    #[error(transparent)]
    Insert(#[from] InsertError),
    /// Another live publisher owns the child (see `--takeover`).
    #[error("{child:?} is owned by publisher {owner:?} ({owner_id:016x}); updates from others are refused")]
    NotOwner {
        /// The child.
        child: String,
        /// The owner's name.
        owner: String,
        /// The owner's id.
        owner_id: u64,
    },
    /// A dynamic update of a static link (remove it first: `frametree static --remove`).
    #[error("{child:?} is a static link from {parent:?}: dynamic updates are refused (remove it first)")]
    StaticLink {
        /// The child.
        child: String,
        /// Its static parent.
        parent: String,
    },
    /// A static link for a child that is fed dynamically (clear or remove it first).
    #[error("{child:?} is a dynamic link from {parent:?}: a static one is refused (remove it first)")]
    DynamicLink {
        /// The child.
        child: String,
        /// Its current parent.
        parent: String,
    },
    /// A static link re-parented (remove it first).
    #[error(
        "{child:?} is a static link from {parent:?}: re-parenting it to {requested:?} is refused (remove it first)"
    )]
    Reparent {
        /// The child.
        child: String,
        /// Its current parent.
        parent: String,
        /// The parent asked for.
        requested: String,
    },
    /// The stamp is further ahead of the daemon's clock than it allows (`serve --max-ahead`).
    #[error(
        "the stamp of {parent:?} -> {child:?} is {ahead_ns} ns ahead of the daemon's clock (at most {limit_ns} allowed)"
    )]
    FutureStamp {
        /// The parent.
        parent: String,
        /// The child.
        child: String,
        /// How far ahead, ns.
        ahead_ns: i64,
        /// The limit, ns.
        limit_ns: i64,
    },
    /// A table of the daemon is full (too many publishers or links).
    #[error("the daemon has no room for more {what}")]
    Exhausted {
        /// What is full.
        what: String,
    },
    /// The update could not be decoded.
    #[error("malformed update: {0}")]
    Malformed(WireError),
}

/// The answer that carries `refusal`.
pub fn encode_refusal(refusal: &Refusal) -> Reply {
    let base = Reply::status(Status::Ok);
    match refusal {
        Refusal::Insert(e) => encode_insert_error(e),
        Refusal::NotOwner { child, owner, owner_id } => {
            Reply { status: Status::NotOwner as u8, names: names(&[child, owner]), value: *owner_id, ..base }
        }
        Refusal::StaticLink { child, parent } => {
            Reply { status: Status::StaticLink as u8, names: names(&[child, parent]), ..base }
        }
        Refusal::DynamicLink { child, parent } => {
            Reply { status: Status::DynamicLink as u8, names: names(&[child, parent]), ..base }
        }
        Refusal::Reparent { child, parent, requested } => {
            Reply { status: Status::Reparent as u8, names: names(&[child, parent, requested]), ..base }
        }
        Refusal::FutureStamp { parent, child, ahead_ns, limit_ns } => Reply {
            status: Status::FutureStamp as u8,
            names: names(&[parent, child]),
            stamps: [*ahead_ns, *limit_ns, 0],
            ..base
        },
        Refusal::Exhausted { what } => {
            Reply { status: Status::Exhausted as u8, names: names(&[what]), ..base }
        }
        Refusal::Malformed(e) => Reply::bad_request(e),
    }
}

/// The refusal an answer carries (`Decoded::Other` for statuses that are not refusals).
pub fn refusal(reply: &Reply) -> Result<Decoded<Refusal>, WireError> {
    if let Decoded::Failed(e) = insert_error(reply)? {
        return Ok(Decoded::Failed(Refusal::Insert(e)));
    }
    let n = |i| name(reply, i);
    Ok(Decoded::Failed(match Status::decode(reply.status)? {
        Status::Ok => return Ok(Decoded::Ok),
        Status::NotOwner => Refusal::NotOwner { child: n(0)?, owner: n(1)?, owner_id: reply.value },
        Status::StaticLink => Refusal::StaticLink { child: n(0)?, parent: n(1)? },
        Status::DynamicLink => Refusal::DynamicLink { child: n(0)?, parent: n(1)? },
        Status::Reparent => Refusal::Reparent { child: n(0)?, parent: n(1)?, requested: n(2)? },
        Status::FutureStamp => Refusal::FutureStamp {
            parent: n(0)?,
            child: n(1)?,
            ahead_ns: reply.stamps[0],
            limit_ns: reply.stamps[1],
        },
        Status::Exhausted => Refusal::Exhausted { what: n(0)? },
        Status::BadRequest => Refusal::Malformed(match reply.detail {
            1 => WireError::Unterminated,
            2 => WireError::NotUtf8,
            3 => WireError::BadNumber,
            _ => WireError::UnknownCode { what: "update", code: reply.detail },
        }),
        other => return Ok(Decoded::Other(other)),
    }))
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
