//! One typed answer per request kind whose answer says more than its status: what the
//! [`Reply`]'s `value` and `persisted` hold for that kind, encoded by the daemon and decoded by
//! the client with the same code. (Lookups, chains, links and statistics answer in records.)
//!
//! ```
//! use frametree::wire::{Persisted, RemoveLinkAnswer, TypedAnswer};
//! let answer = RemoveLinkAnswer { removed: true, persisted: Persisted::Saved };
//! assert_eq!(RemoveLinkAnswer::decode(&answer.encode()), Ok(answer));
//! ```

use super::*;

/// Where a change of the static links stands with the daemon's state file ([`Reply::persisted`]
/// of an `Insert`, `RemoveLink` or `Clear` answer).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Persisted {
    /// The daemon has no state file (or the change touched no static link): it lives as long
    /// as the daemon.
    NoStateFile = 0,
    /// Written and synced to the state file.
    Saved = 1,
    /// The state file could not be written: a stored static is lost at a restart, a removed
    /// one comes back.
    Failed = 2,
}

impl Persisted {
    /// Decodes a persistence code.
    ///
    /// # Errors
    /// [`WireError::UnknownCode`] for anything but 0, 1, 2.
    pub fn decode(code: u8) -> Result<Persisted, WireError> {
        Ok(match code {
            0 => Persisted::NoStateFile,
            1 => Persisted::Saved,
            2 => Persisted::Failed,
            code => return Err(WireError::UnknownCode { what: "persistence", code }),
        })
    }
}

/// The answer to one request kind, carried in the header of an `Ok` reply.
pub trait TypedAnswer: Sized {
    /// The kind of request it answers.
    const KIND: RequestKind;

    /// The `Ok` reply that carries it.
    fn encode(&self) -> Reply;

    /// It, read from an `Ok` reply to a request of [`TypedAnswer::KIND`].
    ///
    /// # Errors
    /// [`WireError`] when the reply holds what no such answer encodes.
    fn decode(reply: &Reply) -> Result<Self, WireError>;
}

/// `Hello`: the protocol version the daemon speaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HelloAnswer {
    /// [`PROTOCOL_VERSION`] of the daemon.
    pub version: u32,
}

/// `CanLookup`: whether the lookup would succeed now.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CanLookupAnswer {
    /// `lookup` would succeed.
    pub possible: bool,
}

/// `Insert`: stored; where a static went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InsertAnswer {
    /// For a static link, whether it is in the state file.
    pub persisted: Persisted,
}

/// `RemoveLink`: whether there was a link, and where its removal stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RemoveLinkAnswer {
    /// The child had a link.
    pub removed: bool,
    /// For a static link, whether its removal is in the state file.
    pub persisted: Persisted,
}

/// `Clear`: how many links changed, and where the removal of statics stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClearAnswer {
    /// Links changed.
    pub changed: u64,
    /// When statics were removed, whether that is in the state file.
    pub persisted: Persisted,
}

/// `OpenStream`: the stream opened or joined.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OpenStreamAnswer {
    /// The stream's id (its services are named after it).
    pub stream: u64,
}

/// A 0 or 1 of a reply, as a flag.
fn flag(value: u64) -> Result<bool, WireError> {
    match value {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err(WireError::BadNumber),
    }
}

impl TypedAnswer for HelloAnswer {
    const KIND: RequestKind = RequestKind::Hello;

    fn encode(&self) -> Reply {
        Reply::ok(u64::from(self.version))
    }

    fn decode(reply: &Reply) -> Result<HelloAnswer, WireError> {
        Ok(HelloAnswer { version: u32::try_from(reply.value).map_err(|_| WireError::BadNumber)? })
    }
}

impl TypedAnswer for CanLookupAnswer {
    const KIND: RequestKind = RequestKind::CanLookup;

    fn encode(&self) -> Reply {
        Reply::ok(u64::from(self.possible))
    }

    fn decode(reply: &Reply) -> Result<CanLookupAnswer, WireError> {
        Ok(CanLookupAnswer { possible: flag(reply.value)? })
    }
}

impl TypedAnswer for InsertAnswer {
    const KIND: RequestKind = RequestKind::Insert;

    fn encode(&self) -> Reply {
        Reply { persisted: self.persisted as u8, ..Reply::ok(0) }
    }

    fn decode(reply: &Reply) -> Result<InsertAnswer, WireError> {
        Ok(InsertAnswer { persisted: Persisted::decode(reply.persisted)? })
    }
}

impl TypedAnswer for RemoveLinkAnswer {
    const KIND: RequestKind = RequestKind::RemoveLink;

    fn encode(&self) -> Reply {
        Reply { persisted: self.persisted as u8, ..Reply::ok(u64::from(self.removed)) }
    }

    fn decode(reply: &Reply) -> Result<RemoveLinkAnswer, WireError> {
        Ok(RemoveLinkAnswer { removed: flag(reply.value)?, persisted: Persisted::decode(reply.persisted)? })
    }
}

impl TypedAnswer for ClearAnswer {
    const KIND: RequestKind = RequestKind::Clear;

    fn encode(&self) -> Reply {
        Reply { persisted: self.persisted as u8, ..Reply::ok(self.changed) }
    }

    fn decode(reply: &Reply) -> Result<ClearAnswer, WireError> {
        Ok(ClearAnswer { changed: reply.value, persisted: Persisted::decode(reply.persisted)? })
    }
}

impl TypedAnswer for OpenStreamAnswer {
    const KIND: RequestKind = RequestKind::OpenStream;

    fn encode(&self) -> Reply {
        Reply::ok(self.stream)
    }

    fn decode(reply: &Reply) -> Result<OpenStreamAnswer, WireError> {
        Ok(OpenStreamAnswer { stream: reply.value })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip<A: TypedAnswer + PartialEq + std::fmt::Debug>(answer: A) {
        let reply = answer.encode();
        assert_eq!((reply.status, reply.version), (Status::Ok as u8, PROTOCOL_VERSION), "{answer:?}");
        assert_eq!(A::decode(&reply), Ok(answer));
    }

    #[test]
    fn every_typed_answer_survives_the_wire() {
        round_trip(HelloAnswer { version: PROTOCOL_VERSION });
        for possible in [false, true] {
            round_trip(CanLookupAnswer { possible });
        }
        for persisted in [Persisted::NoStateFile, Persisted::Saved, Persisted::Failed] {
            round_trip(InsertAnswer { persisted });
            round_trip(RemoveLinkAnswer { removed: true, persisted });
            round_trip(RemoveLinkAnswer { removed: false, persisted });
            round_trip(ClearAnswer { changed: 7, persisted });
        }
        round_trip(OpenStreamAnswer { stream: u64::MAX });
    }

    #[test]
    fn an_answer_no_daemon_encodes_is_an_error() {
        let bad = Reply { persisted: 3, value: 2, ..Reply::ok(0) };
        assert!(matches!(
            InsertAnswer::decode(&bad),
            Err(WireError::UnknownCode { what: "persistence", code: 3 })
        ));
        assert_eq!(CanLookupAnswer::decode(&bad), Err(WireError::BadNumber));
        let bad = Reply { value: u64::MAX, ..Reply::ok(0) };
        assert_eq!(HelloAnswer::decode(&bad), Err(WireError::BadNumber));
        assert_eq!(RemoveLinkAnswer::decode(&bad), Err(WireError::BadNumber));
    }
}
