//! [`Publisher`]: pushes transforms to the daemon without waiting for an answer, one by one or
//! in batches (a batch travels as one zero-copy sample).
//!
//! Nothing is lost silently: each batch carries the publisher's id and a sequence number, so
//! the daemon counts any batch that went missing; a batch the daemon cannot take (no daemon,
//! or its queue stayed full for the publisher's timeout) is an error here, never a drop.

use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as Port;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use super::client::{Client, ClientBuilder};
use super::error::{ClientError, PublisherError};
use super::names::{self, Names};
use crate::stamped::StampedTransform;
use crate::wire::{self, PROTOCOL_VERSION, UpdateHeader, WireTransform};

/// How long a send waits for room in the daemon's queue unless told otherwise.
pub const DEFAULT_SEND_TIMEOUT: Duration = Duration::from_millis(500);

/// Builds a [`Publisher`].
#[derive(Clone, Debug)]
pub struct PublisherBuilder {
    root: String,
    timeout: Duration,
}

impl Default for PublisherBuilder {
    fn default() -> PublisherBuilder {
        PublisherBuilder::new()
    }
}

impl PublisherBuilder {
    /// A builder for the root named by `FRAMETREE_SERVICE` (or `frametree`).
    pub fn new() -> PublisherBuilder {
        PublisherBuilder { root: names::root_from_env(), timeout: DEFAULT_SEND_TIMEOUT }
    }

    /// The service root of the daemon to publish to.
    pub fn service(mut self, root: &str) -> PublisherBuilder {
        self.root = root.to_owned();
        self
    }

    /// How long a send may wait for room in the daemon's queue before failing.
    pub fn timeout(mut self, timeout: Duration) -> PublisherBuilder {
        self.timeout = timeout;
        self
    }

    /// Makes the publisher; it connects on its first send, so no daemon is needed yet.
    ///
    /// # Errors
    /// [`PublisherError::Transport`] when the root is not a valid service name or iceoryx2
    /// cannot make a node.
    pub fn build(self) -> Result<Publisher, PublisherError> {
        let transport = |detail: String| PublisherError::Transport { root: self.root.clone(), detail };
        let names = Names::new(&self.root).map_err(|e| transport(e.to_string()))?;
        let node = names::node("frametree-publisher").map_err(transport)?;
        Ok(Publisher {
            names,
            node,
            timeout: self.timeout,
            id: names::random_id(),
            seq: 0,
            connection: None,
            unflushed: false,
            flusher: None,
        })
    }
}

struct Connection {
    _updates: PubSubFactory<ipc::Service, [WireTransform], UpdateHeader>,
    port: Port<ipc::Service, [WireTransform], UpdateHeader>,
    _daemon_wake: EventFactory<ipc::Service>,
    wake_daemon: Notifier<ipc::Service>,
}

/// Sends transform updates to the daemon of one service root.
///
/// ```no_run
/// use frametree::ipc::Publisher;
/// use frametree::{Se2, Stamp, StampedTransform};
/// let mut publisher = Publisher::new()?;
/// let odom_from_base = Se2::new(1.0, 0.0, 0.1);
/// publisher.send(&StampedTransform::new("odom", "base_link", Stamp::now(), odom_from_base))?;
/// # Ok::<(), frametree::ipc::PublisherError>(())
/// ```
pub struct Publisher {
    names: Names,
    node: Node<ipc::Service>,
    timeout: Duration,
    id: u64,
    seq: u64,
    connection: Option<Connection>,
    /// Batches were sent since the last flush.
    unflushed: bool,
    /// The client a flush makes its round trip with.
    flusher: Option<Client>,
}

impl Drop for Publisher {
    /// Waits (for at most the publisher's timeout) until the daemon has applied what was sent:
    /// iceoryx2 drops the samples a subscriber has not taken yet when their publisher goes.
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

impl std::fmt::Debug for Publisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Publisher")
            .field("root", &self.names.root())
            .field("id", &self.id)
            .field("seq", &self.seq)
            .finish()
    }
}

impl Publisher {
    /// A publisher with the defaults of [`PublisherBuilder::new`].
    ///
    /// # Errors
    /// As [`PublisherBuilder::build`].
    pub fn new() -> Result<Publisher, PublisherError> {
        PublisherBuilder::new().build()
    }

    /// A builder.
    pub fn builder() -> PublisherBuilder {
        PublisherBuilder::new()
    }

    /// This publisher's id, as the daemon reports it.
    pub fn id(&self) -> u64 {
        self.id
    }

    /// Batches sent so far.
    pub fn batches_sent(&self) -> u64 {
        self.seq
    }

    /// Sends one dynamic sample.
    ///
    /// # Errors
    /// See [`Publisher::send_batch`].
    pub fn send(&mut self, transform: &StampedTransform) -> Result<(), PublisherError> {
        self.send_batch(std::slice::from_ref(transform))
    }

    /// Sends dynamic samples as one batch (one zero-copy sample, one wake-up of the daemon).
    ///
    /// # Errors
    /// [`PublisherError::Invalid`] (nothing sent) when a transform would be refused by the
    /// buffer; [`PublisherError::DaemonUnavailable`] or [`PublisherError::Backpressure`] when
    /// the batch was not delivered.
    pub fn send_batch(&mut self, batch: &[StampedTransform]) -> Result<(), PublisherError> {
        self.send_kind(batch, wire::kind::DYNAMIC)
    }

    /// Sends static links as one batch. The daemon stores them without answering; use
    /// [`Client::insert_static`](super::Client::insert_static) to know when one is stored.
    ///
    /// # Errors
    /// As [`Publisher::send_batch`].
    pub fn send_static_batch(&mut self, batch: &[StampedTransform]) -> Result<(), PublisherError> {
        self.send_kind(batch, wire::kind::STATIC)
    }

    /// Waits until the daemon has applied every batch sent so far (one round trip; the daemon
    /// applies the updates sent before a request before it answers it). A publisher that is
    /// dropped flushes by itself; call this to know that it worked.
    ///
    /// # Errors
    /// [`PublisherError::DaemonUnavailable`] when the daemon is gone (what was not applied yet
    /// is lost), [`PublisherError::Transport`] otherwise.
    pub fn flush(&mut self) -> Result<(), PublisherError> {
        if !self.unflushed {
            return Ok(());
        }
        let root = self.names.root().to_owned();
        if self.flusher.is_none() {
            let client = ClientBuilder::new().service(&root).timeout(self.timeout).build();
            self.flusher = Some(
                client
                    .map_err(|e| PublisherError::Transport { root: root.clone(), detail: e.to_string() })?,
            );
        }
        let client = self.flusher.as_ref().expect("made above");
        client.hello().map_err(|e| match e {
            ClientError::DaemonUnavailable { .. } | ClientError::Timeout { .. } => {
                PublisherError::DaemonUnavailable { root }
            }
            other => PublisherError::Transport { root, detail: other.to_string() },
        })?;
        self.unflushed = false;
        Ok(())
    }

    fn send_kind(&mut self, batch: &[StampedTransform], kind: u8) -> Result<(), PublisherError> {
        if batch.is_empty() {
            return Ok(());
        }
        for (index, t) in batch.iter().enumerate() {
            t.check().map_err(|error| PublisherError::Invalid { index, error })?;
        }
        if self.connection.is_none() {
            self.connection = Some(self.connect()?);
        }
        let result = self.deliver(batch, kind);
        if result.is_err() {
            self.connection = None;
        }
        result
    }

    fn deliver(&mut self, batch: &[StampedTransform], kind: u8) -> Result<(), PublisherError> {
        let root = self.names.root().to_owned();
        let conn = self.connection.as_ref().expect("connected before");
        let transport = |what: &str, e: &dyn std::fmt::Debug| PublisherError::Transport {
            root: root.clone(),
            detail: format!("{what}: {e:?}"),
        };
        let mut sample =
            conn.port.loan_slice_uninit(batch.len()).map_err(|e| transport("cannot loan a sample", &e))?;
        *sample.user_header_mut() = UpdateHeader {
            version: PROTOCOL_VERSION,
            reserved: 0,
            publisher_id: self.id,
            seq: self.seq,
            sent_ns: names::monotonic_ns(),
        };
        let sample = sample.write_from_fn(|i| WireTransform::new(&batch[i], kind));
        let started = Instant::now();
        match sample.send() {
            Ok(0) => return Err(PublisherError::DaemonUnavailable { root }),
            Ok(_) => {}
            Err(iceoryx2::port::SendError::UnableToDeliver) => {
                return Err(PublisherError::Backpressure { root, after: started.elapsed() });
            }
            Err(e) => return Err(transport("cannot send", &e)),
        }
        self.seq += 1;
        self.unflushed = true;
        // A lost wake-up only costs latency: the daemon also wakes on its own interval.
        let _ = conn.wake_daemon.notify();
        Ok(())
    }

    fn connect(&self) -> Result<Connection, PublisherError> {
        let root = self.names.root();
        let transport = |what: &str, e: &dyn std::fmt::Debug| PublisherError::Transport {
            root: root.to_owned(),
            detail: format!("{what}: {e:?}"),
        };
        let updates = match self
            .node
            .service_builder(&self.names.updates())
            .publish_subscribe::<[WireTransform]>()
            .user_header::<UpdateHeader>()
            .open()
        {
            Ok(s) => s,
            Err(PublishSubscribeOpenError::DoesNotExist) => {
                return Err(PublisherError::DaemonUnavailable { root: root.to_owned() });
            }
            Err(e) => return Err(transport("cannot open the daemon's update service", &e)),
        };
        let timeout = self.timeout;
        let port = updates
            .publisher_builder()
            .initial_max_slice_len(64)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(move |info: &BackpressureInfo| {
                if info.elapsed_time > timeout {
                    BackpressureAction::DiscardDataAndFail
                } else {
                    BackpressureAction::Retry
                }
            })
            .create()
            .map_err(|e| transport("cannot create a publisher port (too many publishers?)", &e))?;
        let daemon_wake = self
            .node
            .service_builder(&self.names.daemon_wake())
            .event()
            .open()
            .map_err(|_| PublisherError::DaemonUnavailable { root: root.to_owned() })?;
        let wake_daemon =
            daemon_wake.notifier_builder().create().map_err(|e| transport("cannot notify the daemon", &e))?;
        Ok(Connection { _updates: updates, port, _daemon_wake: daemon_wake, wake_daemon })
    }
}
