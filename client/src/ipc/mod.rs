//! The iceoryx2 side of frametree: talk to the daemon that holds a robot host's frame tree.
//!
//! - [`Client`]: lookups ([`TransformSource`](crate::TransformSource)) with the same arguments
//!   and errors as the in-process [`Buffer`](crate::Buffer), introspection, acknowledged
//!   inserts, [`PoseStream`]s, and [`Client::wait_for`] as a future.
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
