//! The errors of the IPC side: what a [`Client`](super::Client) or a
//! [`Publisher`](super::Publisher) call can fail with besides the buffer's own errors.

use std::time::Duration;

use crate::error::{InsertError, LookupError};
use crate::wire::{Refusal, WireError};

/// Why a [`Client`](super::Client) call failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ClientError {
    /// The daemon answered with the buffer's own error: exactly what `Buffer::lookup` returns.
    #[error(transparent)]
    Lookup(#[from] LookupError),
    /// The daemon refused to store a transform: exactly what `Buffer::insert` returns.
    #[error(transparent)]
    Insert(#[from] InsertError),
    /// No daemon serves the root (none started, or it died and no other took over yet).
    #[error("no frametree daemon serves {root:?} (start one with `frametree serve --service {root}`)")]
    DaemonUnavailable {
        /// The service root.
        root: String,
    },
    /// The daemon did not answer in time. The client reconnects on its next call.
    #[error("the frametree daemon of {root:?} did not answer within {after:?}")]
    Timeout {
        /// The service root.
        root: String,
        /// The time waited.
        after: Duration,
    },
    /// The daemon speaks another protocol version, sent something this build cannot decode, or
    /// the shared-memory transport failed.
    #[error("protocol error with the daemon of {root:?}: {detail}")]
    Protocol {
        /// The service root.
        root: String,
        /// What went wrong.
        detail: String,
    },
    /// The daemon refused by one of its own rules (ownership, link kinds, its clock).
    #[error(transparent)]
    Refused(Refusal),
    /// The daemon stored the static link (or removed it) but could not write its state file:
    /// the change is lost at a restart.
    #[error(
        "the daemon of {root:?} stored {child:?} but could not save it to its state file (lost at a restart)"
    )]
    NotPersisted {
        /// The service root.
        root: String,
        /// The link's child.
        child: String,
    },
    /// This user may not do this: read a daemon's mirror that is not shared with it, or make
    /// requests to a daemon of another user (a member of its group may only read).
    #[error("{detail}")]
    Forbidden {
        /// The service root.
        root: String,
        /// What was refused.
        detail: String,
    },
    /// The daemon refused the request for lack of room (too many streams or clients).
    #[error("the daemon of {root:?} has no room for this {what}")]
    Exhausted {
        /// The service root.
        root: String,
        /// What it had no room for.
        what: &'static str,
    },
    /// `wait_for` gave up: the transform did not become available in time.
    #[error("{target_frame:?} <- {source_frame:?} was still not available after {after:?}: {last}")]
    NotAvailable {
        /// Target frame.
        target_frame: String,
        /// Source frame.
        source_frame: String,
        /// The time waited.
        after: Duration,
        /// The last reason it was not available.
        last: Box<ClientError>,
    },
}

impl ClientError {
    pub(crate) fn protocol(root: &str, detail: impl std::fmt::Display) -> ClientError {
        ClientError::Protocol { root: root.to_owned(), detail: detail.to_string() }
    }

    pub(crate) fn wire(root: &str, e: WireError) -> ClientError {
        ClientError::protocol(root, e)
    }

    /// Whether the error is about the daemon or the transport (worth retrying after a daemon
    /// restart) rather than about the frames asked for.
    pub fn is_transport(&self) -> bool {
        matches!(
            self,
            ClientError::DaemonUnavailable { .. }
                | ClientError::Timeout { .. }
                | ClientError::Protocol { .. }
        )
    }
}

/// Why a [`Publisher`](super::Publisher) could not send.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PublisherError {
    /// A transform of the batch would be refused by the buffer (checked before sending, so
    /// nothing of the batch was sent).
    #[error("transform {index} of the batch: {error}")]
    Invalid {
        /// Its index in the batch.
        index: usize,
        /// Why.
        error: InsertError,
    },
    /// No daemon serves the root (or it died): the batch was not delivered, and `lost`
    /// earlier updates that the dead daemon had queued are counted as lost.
    #[error("no frametree daemon serves {root:?}: the batch was not delivered ({lost} earlier updates lost)")]
    DaemonUnavailable {
        /// The service root.
        root: String,
        /// Earlier updates, accepted by `send`, that the daemon died with.
        lost: u64,
    },
    /// `flush` gave up: the daemon lives but did not acknowledge everything in time.
    #[error("the daemon of {root:?} did not acknowledge {pending} updates in time")]
    Unconfirmed {
        /// The service root.
        root: String,
        /// Updates still pending.
        pending: u64,
    },
    /// The daemon did not take the batch in time (its queue stayed full: stopped or
    /// overloaded): this batch was not delivered; what it has queued stays queued.
    #[error("the daemon of {root:?} did not take the batch within {after:?}: not delivered")]
    Backpressure {
        /// The service root.
        root: String,
        /// The time waited.
        after: Duration,
    },
    /// This user may not publish to the daemon (it is another user's, and shares its runtime
    /// directory with this user's group for reading only, or not at all).
    #[error("{detail}")]
    Forbidden {
        /// The service root.
        root: String,
        /// What was refused.
        detail: String,
    },
    /// The shared-memory transport failed.
    #[error("transport error towards the daemon of {root:?}: {detail}")]
    Transport {
        /// The service root.
        root: String,
        /// What went wrong.
        detail: String,
    },
}
