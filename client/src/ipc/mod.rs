//! The iceoryx2 side of frametree: talk to the daemon that holds a robot host's frame tree.
//!
//! - [`Client`]: lookups with the same arguments and errors as the in-process
//!   [`Buffer`](crate::Buffer), introspection, acknowledged inserts, [`PoseStream`]s, and
//!   [`Client::wait_for`] as a future.
//! - [`Publisher`]: pushes updates (one or a batch per zero-copy sample), never waiting for
//!   an answer; the daemon's acknowledgements account for every update ([`Delivery`]).
//!
//! Everything is addressed by a service root (`FRAMETREE_SERVICE`, default `frametree`), so
//! several daemons and parallel tests never collide. Every file lives in the user's private
//! runtime directory ([`domain`]). The ports of iceoryx2 are bound to one thread: clients,
//! publishers and streams are `!Send`.

mod admin;
mod changes;
mod client;
mod connect;
pub mod domain;
mod error;
mod ledger;
pub mod names;
mod publisher;
mod stream;

pub use admin::{LinkOwner, Persistence};
pub use client::{Client, ClientBuilder, DEFAULT_SPIN, DEFAULT_TIMEOUT, LinkStats};
pub use error::{ClientError, PublisherError};
pub use ledger::Delivery;
pub use publisher::{DEFAULT_SEND_TIMEOUT, Publisher, PublisherBuilder};
pub use stream::PoseStream;

impl crate::source::TransformSource for Client {
    type Error = ClientError;

    fn lookup(
        &self,
        target: &str,
        source: &str,
        at: crate::At,
    ) -> Result<crate::StampedTransform, ClientError> {
        Client::lookup(self, target, source, at)
    }

    fn lookup_between(
        &self,
        target: &str,
        target_at: crate::At,
        source: &str,
        source_at: crate::At,
        fixed: &str,
    ) -> Result<crate::StampedTransform, ClientError> {
        Client::lookup_between(self, target, target_at, source, source_at, fixed)
    }

    fn can_lookup(&self, target: &str, source: &str, at: crate::At) -> Result<bool, ClientError> {
        Client::can_lookup(self, target, source, at)
    }

    fn latest_common_time(&self, target: &str, source: &str) -> Result<crate::Stamp, ClientError> {
        Client::latest_common_time(self, target, source)
    }

    fn chain(&self, target: &str, source: &str, at: crate::At) -> Result<Vec<String>, ClientError> {
        Client::chain(self, target, source, at)
    }

    fn frames(&self) -> Result<Vec<String>, ClientError> {
        Client::frames(self)
    }

    fn lookup_error(error: &ClientError) -> Option<&crate::LookupError> {
        match error {
            ClientError::Lookup(e) => Some(e),
            _ => None,
        }
    }

    fn changes(&self) -> Option<crate::filter::ChangeSignal> {
        Some(changes::watch(self.names()))
    }
}
