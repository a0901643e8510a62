//! [`Publisher`]: pushes transforms to the daemon without waiting for an answer, one by one or
//! in batches (a batch travels as one zero-copy sample).
//!
//! # The delivery contract
//! - `send` returning `Ok` means the batch is in a live daemon's queue; `Err` means none of
//!   it was accepted (nothing of it will arrive).
//! - Every accepted update then ends as exactly one of: **stored**, **refused** (with the
//!   reason), or **lost** (the daemon died with it queued). The daemon acknowledges what it
//!   took on the publisher's own feedback service (`<root>/publisher/<id>/acks`), with
//!   cumulative counts keyed by the update numbers every batch carries, so [`Publisher::delivery`]
//!   accounts for every update without a round trip; a daemon found dead turns everything
//!   still pending into `lost`, a restarted one settles what its predecessor never took.
//! - A stopped daemon (SIGSTOP) keeps its queue: sends fail with `Backpressure` once it is
//!   full, and what is queued is delivered when it resumes (never discarded by a reconnect).
//! - [`Publisher::flush`] waits until nothing is pending.
//!
//! Acknowledgements rather than a round trip per send: a publisher never waits for the daemon
//! on its hot path, and one cumulative sample per daemon pass costs the daemon one send per
//! active publisher, whatever the rate.

use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher as Port;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use iceoryx2::port::subscriber::Subscriber;

use super::client::{Client, ClientBuilder};
use super::connect::{self, ConnectError, DaemonWake};
use super::domain;
use super::error::{ClientError, PublisherError};
use super::ledger::{Delivery, Ledger};
use super::names::{self, Names};
use crate::stamped::StampedTransform;
use crate::wire::{self, Ack, PROTOCOL_VERSION, UpdateHeader, WireName, WireTransform, update_flags};

/// How long without an acknowledgement, with updates pending, before a publisher checks that
/// its daemon still lives.
const LIVENESS_CHECK: Duration = Duration::from_millis(200);

/// How recent the last acknowledgement with news must be for a flush to wait for the next
/// one rather than make a round trip: a daemon that acknowledges is awake and working through
/// what was sent, and the round trip's client (a node of its own) costs more than the wait.
const ACK_GRACE: Duration = Duration::from_millis(20);

/// The batch a publisher's shared memory is first made for unless told otherwise.
const DEFAULT_BATCH: usize = 64;

/// How long a send waits for room in the daemon's queue unless told otherwise.
pub const DEFAULT_SEND_TIMEOUT: Duration = Duration::from_millis(500);

/// Builds a [`Publisher`].
#[derive(Clone, Debug)]
pub struct PublisherBuilder {
    root: String,
    timeout: Duration,
    name: Option<String>,
    takeover: bool,
    batch: usize,
}

impl Default for PublisherBuilder {
    fn default() -> PublisherBuilder {
        PublisherBuilder::new()
    }
}

impl PublisherBuilder {
    /// A builder for the root named by `FRAMETREE_SERVICE` (or `frametree`).
    pub fn new() -> PublisherBuilder {
        PublisherBuilder {
            root: names::root_from_env(),
            timeout: DEFAULT_SEND_TIMEOUT,
            name: None,
            takeover: false,
            batch: DEFAULT_BATCH,
        }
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

    /// The name `frames`, `monitor` and the daemon's log show for this publisher (default: the
    /// program's name and pid).
    pub fn name(mut self, name: &str) -> PublisherBuilder {
        self.name = Some(name.to_owned());
        self
    }

    /// Take over the children this publisher sends from whoever owns them now (a deliberate
    /// hand-over); without it, updates of a child another live publisher owns are refused.
    pub fn takeover(mut self, takeover: bool) -> PublisherBuilder {
        self.takeover = takeover;
        self
    }

    /// The largest batch expected (default 64): the shared-memory segment is made for it when
    /// the publisher connects. A larger batch still goes; the segment grows to it first (a new
    /// segment the daemon maps, at each doubling), which a publisher of large batches pays on
    /// its first sends.
    pub fn batch(mut self, updates: usize) -> PublisherBuilder {
        self.batch = updates.max(1);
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
        let node = domain::node("frametree-publisher").map_err(|e| match e.is_forbidden() {
            true => PublisherError::Forbidden {
                root: self.root.clone(),
                detail: format!(
                    "{e}; publishing needs the daemon's own user, or a group it shares with \
                     `serve --group NAME --group-write`"
                ),
            },
            false => transport(e.to_string()),
        })?;
        let id = names::random_id();
        let acks = acks_of(&node, &names, id, Make::Create).map_err(transport)?;
        let name = self.name.unwrap_or_else(default_name);
        Ok(Publisher {
            batch: self.batch,
            names,
            node,
            timeout: self.timeout,
            id,
            name: WireName::new(&name),
            takeover: self.takeover,
            seq: 0,
            connection: None,
            flusher: None,
            acks: Some(acks),
            acks_stale: false,
            ledger: Ledger::default(),
            last_news: Instant::now(),
            last_check: Instant::now(),
        })
    }
}

/// Whether [`acks_of`] must make the service or may open one that exists.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Make {
    Create,
    OpenOrCreate,
}

/// A publisher's acknowledgement service (`<root>/publisher/<id>/acks`: the daemon its only
/// publisher, this publisher its only subscriber) and its subscriber port.
struct Acks {
    /// Held so that the service lives as long as the publisher.
    _service: PubSubFactory<domain::Service, Ack, ()>,
    subscriber: Subscriber<domain::Service, Ack, ()>,
}

/// Makes (or, with [`Make::OpenOrCreate`], opens) the acknowledgement service of publisher `id`.
fn acks_of(node: &Node<domain::Service>, names: &Names, id: u64, make: Make) -> Result<Acks, String> {
    let builder = node
        .service_builder(&names.publisher_acks(id))
        .publish_subscribe::<Ack>()
        .max_publishers(1)
        .max_subscribers(1)
        .max_nodes(4)
        .history_size(1)
        .subscriber_max_buffer_size(2)
        .enable_safe_overflow(true);
    let service = match make {
        Make::Create => builder.create().map_err(|e| e.to_string()),
        Make::OpenOrCreate => builder.open_or_create().map_err(|e| e.to_string()),
    }
    .map_err(|e| format!("cannot create the acknowledgement service: {e}"))?;
    let subscriber = service
        .subscriber_builder()
        .create()
        .map_err(|e| format!("cannot subscribe to acknowledgements: {e}"))?;
    Ok(Acks { _service: service, subscriber })
}

/// The program's file name and pid.
fn default_name() -> String {
    let exe = std::env::current_exe().ok();
    let program = exe.as_ref().and_then(|p| p.file_name()).and_then(|n| n.to_str()).unwrap_or("publisher");
    format!("{program}:{}", std::process::id())
}

struct Connection {
    updates: PubSubFactory<domain::Service, [WireTransform], UpdateHeader>,
    port: Port<domain::Service, [WireTransform], UpdateHeader>,
    daemon: DaemonWake,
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
    /// Updates the shared-memory segment is first made for.
    batch: usize,
    names: Names,
    node: Node<domain::Service>,
    timeout: Duration,
    id: u64,
    name: WireName,
    takeover: bool,
    seq: u64,
    connection: Option<Connection>,
    /// The client a flush makes its round trip with.
    flusher: Option<Client>,
    /// Its acknowledgement service; `None` only if it could not be made again.
    acks: Option<Acks>,
    /// The daemon was found gone: make the acknowledgement service again on connecting.
    acks_stale: bool,
    ledger: Ledger,
    /// When the last acknowledgement with news arrived.
    last_news: Instant,
    /// When the daemon's liveness was last checked.
    last_check: Instant,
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
            .field("delivery", &self.ledger.delivery())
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

    /// The name the daemon shows for this publisher.
    pub fn name(&self) -> &str {
        self.name.decode().unwrap_or("?")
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

    /// Sends static links as one batch. The daemon stores them without answering (refusals
    /// and losses show in [`Publisher::delivery`]); use
    /// [`Client::insert_static`](super::Client::insert_static) to know that one is saved.
    ///
    /// # Errors
    /// As [`Publisher::send_batch`].
    pub fn send_static_batch(&mut self, batch: &[StampedTransform]) -> Result<(), PublisherError> {
        self.send_kind(batch, wire::kind::STATIC)
    }

    /// What became of every update sent so far (reads the daemon's newest acknowledgement
    /// first; no round trip).
    pub fn delivery(&mut self) -> Delivery {
        self.read_acks();
        self.ledger.delivery()
    }

    /// Waits (at most the publisher's timeout) until the daemon has acknowledged every update
    /// sent so far; then [`Publisher::delivery`] says how many were stored and refused. A
    /// publisher that is dropped flushes by itself; call this to know that it worked.
    ///
    /// # Errors
    /// [`PublisherError::DaemonUnavailable`] when the daemon is gone (what it had not taken is
    /// counted as lost), [`PublisherError::Unconfirmed`] when it did not acknowledge in time,
    /// [`PublisherError::Transport`] otherwise.
    pub fn flush(&mut self) -> Result<(), PublisherError> {
        let deadline = Instant::now() + self.timeout;
        let root = self.names.root().to_owned();
        loop {
            self.read_acks();
            let pending = self.ledger.delivery().pending;
            if pending == 0 {
                return Ok(());
            }
            if self.last_news.elapsed() < ACK_GRACE && Instant::now() < deadline {
                std::thread::sleep(Duration::from_micros(200));
                continue;
            }
            if self.flusher.is_none() {
                let client = ClientBuilder::new().service(&root).timeout(self.timeout).build();
                self.flusher =
                    Some(client.map_err(|e| PublisherError::Transport {
                        root: root.clone(),
                        detail: e.to_string(),
                    })?);
            }
            // The round trip wakes the daemon, which applies what was sent before answering
            // when its budget allows; the acknowledgement follows.
            match self.flusher.as_ref().expect("made above").hello() {
                Ok(()) => {}
                Err(ClientError::DaemonUnavailable { .. }) => {
                    let lost = self.gone();
                    return Err(PublisherError::DaemonUnavailable { root, lost });
                }
                Err(ClientError::Timeout { .. }) => {}
                Err(other) => return Err(PublisherError::Transport { root, detail: other.to_string() }),
            }
            self.read_acks();
            if self.ledger.delivery().pending == 0 {
                return Ok(());
            }
            if self.daemon_died() {
                let lost = self.gone();
                return Err(PublisherError::DaemonUnavailable { root, lost });
            }
            if Instant::now() >= deadline {
                return Err(PublisherError::Unconfirmed { root, pending: self.ledger.delivery().pending });
            }
            std::thread::sleep(Duration::from_micros(500));
        }
    }

    /// Takes the daemon's acknowledgements (copied out of shared memory before use).
    fn read_acks(&mut self) {
        let Some(acks) = &self.acks else { return };
        while let Ok(Some(sample)) = acks.subscriber.receive() {
            let ack: Ack = *sample.payload();
            drop(sample);
            if ack.version == PROTOCOL_VERSION && self.ledger.on_ack(&ack) {
                self.last_news = Instant::now();
            }
        }
    }

    /// Whether the daemon this publisher sends to is dead (no live node holds the update
    /// service's subscriber; the dead one's files are never read: see `domain::scrub`).
    fn daemon_died(&mut self) -> bool {
        self.last_check = Instant::now();
        let Some(conn) = &self.connection else { return false };
        !domain::subscriber_alive(&conn.updates)
    }

    /// Makes the acknowledgement service again, once connected to the daemon that follows a
    /// dead one: a gateway that died had its port in it, and `domain::scrub` removed its files
    /// before the next gateway started, so the next one finds it only if it is made anew (a
    /// service still there, as after a daemon's restart, is opened instead).
    fn renew_acks(&mut self) {
        // The old ports go first: dropped after the new service is made, they could remove its
        // files, which have the same names.
        self.acks = None;
        self.acks = acks_of(&self.node, &self.names, self.id, Make::OpenOrCreate)
            .map_err(
                |e| tracing::warn!(error = %e, "no acknowledgements from the daemon: updates stay pending"),
            )
            .ok();
    }

    /// The daemon is gone: forget the connection; what it had not taken is lost. The number lost.
    fn gone(&mut self) -> u64 {
        self.connection = None;
        self.acks_stale = true;
        self.ledger.daemon_gone()
    }

    fn send_kind(&mut self, batch: &[StampedTransform], kind: u8) -> Result<(), PublisherError> {
        if batch.is_empty() {
            return Ok(());
        }
        for (index, t) in batch.iter().enumerate() {
            t.check().map_err(|error| PublisherError::Invalid { index, error })?;
        }
        self.read_acks();
        let now = Instant::now();
        if self.ledger.delivery().pending > 0
            && now.duration_since(self.last_news) > LIVENESS_CHECK
            && now.duration_since(self.last_check) > LIVENESS_CHECK
            && self.daemon_died()
        {
            self.gone();
        }
        if self.connection.is_none() {
            self.connection = Some(self.connect()?);
            if std::mem::take(&mut self.acks_stale) {
                self.renew_acks();
            }
        }
        self.deliver(batch, kind)
    }

    fn deliver(&mut self, batch: &[StampedTransform], kind: u8) -> Result<(), PublisherError> {
        let root = self.names.root().to_owned();
        let conn = self.connection.as_ref().expect("connected before");
        let transport = |what: &str, e: &dyn std::fmt::Display| PublisherError::Transport {
            root: root.clone(),
            detail: format!("{what}: {e}"),
        };
        let mut sample =
            conn.port.loan_slice_uninit(batch.len()).map_err(|e| transport("cannot loan a sample", &e))?;
        // Until the daemon acknowledged a batch, every batch asks for the hand-over.
        let takeover = self.takeover && !self.ledger.acknowledged();
        *sample.user_header_mut() = UpdateHeader {
            version: PROTOCOL_VERSION,
            flags: if takeover { update_flags::TAKEOVER } else { 0 },
            publisher_id: self.id,
            seq: self.seq,
            updates_before: self.ledger.sent(),
            sent_ns: names::monotonic_ns(),
            name: self.name,
        };
        let sample = sample.write_from_fn(|i| WireTransform::new(&batch[i], kind));
        let started = Instant::now();
        match sample.send() {
            Ok(0) => {
                let lost = self.gone();
                return Err(PublisherError::DaemonUnavailable { root, lost });
            }
            Ok(_) => {}
            Err(iceoryx2::port::SendError::UnableToDeliver) => {
                // Dead, or only stopped? A stopped daemon keeps its queue: stay connected.
                if self.daemon_died() {
                    let lost = self.gone();
                    return Err(PublisherError::DaemonUnavailable { root, lost });
                }
                return Err(PublisherError::Backpressure { root, after: started.elapsed() });
            }
            Err(e) => {
                let error = transport("cannot send", &e);
                self.gone();
                return Err(error);
            }
        }
        self.seq += 1;
        self.ledger.on_sent(batch.len() as u64);
        conn.daemon.wake();
        Ok(())
    }

    fn connect(&self) -> Result<Connection, PublisherError> {
        let root = self.names.root();
        let connecting = |e: ConnectError| match e {
            ConnectError::NoDaemon => PublisherError::DaemonUnavailable { root: root.to_owned(), lost: 0 },
            other => PublisherError::Transport { root: root.to_owned(), detail: other.to_string() },
        };
        let transport = |what: &str, e: &dyn std::fmt::Display| connecting(ConnectError::transport(what, e));
        let opened = self
            .node
            .service_builder(&self.names.updates())
            .publish_subscribe::<[WireTransform]>()
            .user_header::<UpdateHeader>()
            .open();
        let updates = connect::open_service("update", opened).map_err(connecting)?;
        // The service of a daemon that died (its files stay until the next daemon or gateway
        // scrubs them): no daemon serves; the caller hears so.
        if !domain::subscriber_alive(&updates) {
            return Err(connecting(ConnectError::NoDaemon));
        }
        let timeout = self.timeout;
        let port = updates
            .publisher_builder()
            .initial_max_slice_len(self.batch)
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
        let daemon = DaemonWake::open_for_updates(&self.node, &self.names).map_err(connecting)?;
        // The daemon's loop connects a new port on its next pass: let that be now.
        daemon.wake();
        Ok(Connection { updates, port, daemon })
    }
}
