//! The administrative calls of a [`Client`]: inserts that say whether they were persisted,
//! removing a link, clearing the tree (tf2's `clear()`), and who owns each link.

use super::client::Client;
use super::error::ClientError;
use crate::frame;
use crate::stamped::StampedTransform;
use crate::time::Stamp;
use crate::wire::{
    self, ClearAnswer, Decoded, InsertAnswer, OwnerRecord, Persisted, RemoveLinkAnswer, Reply, Request,
    RequestKind, Status, TypedAnswer, WireError, WireName, WireTransform, request_flags,
};

/// Where a static link stored by the daemon lives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Persistence {
    /// Written and synced to the daemon's state file: it survives a restart.
    Saved,
    /// The daemon has no state file (`serve` without `--state`): it lives as long as the daemon.
    NoStateFile,
}

/// Who owns a link, as the daemon reports it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LinkOwner {
    /// The child of the link.
    pub child: String,
    /// The owning publisher: (id, name); `None` for statics and links stored by requests.
    pub owner: Option<(u64, String)>,
    /// Whether the owner's process lives.
    pub alive: bool,
    /// Since when the owner is alive (owns the link) or dead.
    pub since: Option<Stamp>,
    /// The last publisher refused because another owns the link: (id, name).
    pub contender: Option<(u64, String)>,
    /// Updates refused to contenders.
    pub contended: u64,
}

impl Client {
    /// Stores a static link and says where it lives: `Ok` only when it is stored and, if the
    /// daemon has a state file, saved there.
    ///
    /// # Errors
    /// [`ClientError::NotPersisted`] when the daemon stored it but could not save it (it is
    /// lost at a restart); [`ClientError::Refused`] / [`ClientError::Insert`] when refused.
    pub fn insert_static_persisted(&self, transform: &StampedTransform) -> Result<Persistence, ClientError> {
        let stored = self.insert_checked(transform, wire::kind::STATIC, false)?;
        self.persistence(stored.persisted, &transform.child)
    }

    /// Stores a static link even over a dynamic one or another parent (a deliberate change of
    /// kind or parent, logged by the daemon).
    ///
    /// # Errors
    /// As [`Client::insert_static_persisted`].
    pub fn replace_static(&self, transform: &StampedTransform) -> Result<Persistence, ClientError> {
        let stored = self.insert_checked(transform, wire::kind::STATIC, true)?;
        self.persistence(stored.persisted, &transform.child)
    }

    /// What the persistence of an answer means for `child`.
    fn persistence(&self, persisted: Persisted, child: &str) -> Result<Persistence, ClientError> {
        match persisted {
            Persisted::Saved => Ok(Persistence::Saved),
            Persisted::NoStateFile => Ok(Persistence::NoStateFile),
            Persisted::Failed => {
                Err(ClientError::NotPersisted { root: self.root().to_owned(), child: child.to_owned() })
            }
        }
    }

    /// An insert request; its answer.
    pub(crate) fn insert_checked(
        &self,
        transform: &StampedTransform,
        kind: u8,
        takeover: bool,
    ) -> Result<InsertAnswer, ClientError> {
        transform.check()?;
        let mut req = Request::new(RequestKind::Insert, 0);
        req.transform = WireTransform::new(transform, kind);
        req.flags = if takeover { request_flags::TAKEOVER } else { 0 };
        self.call(req, |reply, _| match wire::refusal(reply).map_err(|e| self.wire(e))? {
            Decoded::Ok => InsertAnswer::decode(reply).map_err(|e| self.wire(e)),
            Decoded::Failed(wire::Refusal::Insert(e)) => Err(ClientError::Insert(e)),
            Decoded::Failed(r) => Err(ClientError::Refused(r)),
            Decoded::Other(status) => Err(self.status(status, "insert")),
        })
    }

    /// Removes the link of `child`, static or dynamic: it becomes a root (and a static one is
    /// removed from the state file). Whether there was a link.
    ///
    /// # Errors
    /// [`ClientError::NotPersisted`] when a static was removed but the state file could not be
    /// written (it comes back at a restart); transport errors.
    pub fn remove_link(&self, child: &str) -> Result<bool, ClientError> {
        frame::validate(child).map_err(|reason| {
            ClientError::Lookup(crate::LookupError::InvalidFrame { frame: child.to_owned(), reason })
        })?;
        let mut req = Request::new(RequestKind::RemoveLink, 0);
        req.target = WireName::new(child);
        self.call(req, |reply, _| {
            let answer: RemoveLinkAnswer = self.typed(reply, "remove")?;
            self.persistence(answer.persisted, child)?;
            Ok(answer.removed)
        })
    }

    /// As tf2's `clear()`: drops every link (with `dynamic_only`, only the dynamic samples:
    /// statics stay). The number of links changed.
    ///
    /// # Errors
    /// [`ClientError::NotPersisted`] when statics were removed but the state file could not be
    /// written; transport errors.
    pub fn clear(&self, dynamic_only: bool) -> Result<u64, ClientError> {
        let mut req = Request::new(RequestKind::Clear, 0);
        req.flags = if dynamic_only { request_flags::DYNAMIC_ONLY } else { 0 };
        self.call(req, |reply, _| {
            let answer: ClearAnswer = self.typed(reply, "clear")?;
            self.persistence(answer.persisted, "*")?;
            Ok(answer.changed)
        })
    }

    /// Who owns each link, sorted by child.
    ///
    /// # Errors
    /// Transport errors.
    pub fn owners(&self) -> Result<Vec<LinkOwner>, ClientError> {
        let req = Request::new(RequestKind::Links, 0);
        self.call(req, |reply, records| {
            self.ok(reply, "links")?;
            records
                .iter()
                .map(|r| {
                    let owner: OwnerRecord = r.owner;
                    let child = r.link.transform.child.decode().map_err(|e| self.wire(e))?.to_owned();
                    let named = |id: u64, name: &WireName| -> Result<Option<(u64, String)>, ClientError> {
                        Ok((id != 0)
                            .then(|| name.decode().map(str::to_owned))
                            .transpose()
                            .map_err(|e| self.wire(e))?
                            .map(|n| (id, n)))
                    };
                    Ok(LinkOwner {
                        child,
                        owner: named(owner.owner_id, &owner.owner_name)?,
                        alive: owner.owner_alive != 0,
                        since: (owner.owner_since_ns != 0).then(|| Stamp::from_nanos(owner.owner_since_ns)),
                        contender: named(owner.contender_id, &owner.contender_name)?,
                        contended: owner.contended,
                    })
                })
                .collect()
        })
    }

    fn wire(&self, e: WireError) -> ClientError {
        ClientError::wire(self.root(), e)
    }

    fn status(&self, status: Status, what: &str) -> ClientError {
        ClientError::protocol(self.root(), format!("unexpected status {status:?} for {what}"))
    }

    fn ok(&self, reply: &Reply, what: &str) -> Result<(), ClientError> {
        match Status::decode(reply.status).map_err(|e| self.wire(e))? {
            Status::Ok => Ok(()),
            other => Err(self.status(other, what)),
        }
    }

    /// The typed answer of an `Ok` reply to a `what` request.
    fn typed<A: TypedAnswer>(&self, reply: &Reply, what: &str) -> Result<A, ClientError> {
        self.ok(reply, what)?;
        A::decode(reply).map_err(|e| self.wire(e))
    }
}
