//! [`Client`]: lookups with the same arguments and the same errors as the in-process
//! [`Buffer`](crate::Buffer), plus transport errors.
//!
//! Reads (the [`TransformSource`] calls: `lookup`, `lookup_between`, `can_lookup`,
//! `latest_common_time`, `chain`, `frames`) run in the caller's thread on the daemon's
//! read-only shared-memory [mirror](crate::mirror), with the buffer's own query code: no
//! message, no wake-up, nothing the daemon's loop can delay. A killed daemon is noticed within
//! [`LIVENESS_PERIOD`](crate::mirror::LIVENESS_PERIOD) (those calls then fail with
//! [`ClientError::DaemonUnavailable`]), and a restarted daemon's new mirror is picked up by the
//! next call. Everything else (inserts, statistics, links, streams) is a request to the daemon:
//!
//! A client connects lazily and reconnects by itself: when the daemon is absent a call fails
//! with [`ClientError::DaemonUnavailable`] at once; when it dies mid-call the call fails with
//! [`ClientError::Timeout`] within the client's timeout; the next call after a daemon is back
//! works again, with no user code. A request is answered through iceoryx2 request/response;
//! the client spins for a short budget, then blocks on its own wake-up event until the
//! daemon's answer arrives or the timeout passes.
//!
//! The iceoryx2 ports a client holds are bound to one thread, so `Client` is `!Send`: make one
//! per thread that needs one (they are cheap).

use std::cell::RefCell;
use std::rc::Rc;
use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::client::Client as RpcPort;
use iceoryx2::port::listener::Listener;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::request_response::PortFactory as RpcFactory;

use super::connect::{self, ConnectError, DaemonWake};
use super::domain;
use super::error::ClientError;
use super::names::{self, Names, REQUESTS_IN_FLIGHT};
use crate::buffer::{LinkInfo, LinkKind};
use crate::error::LookupError;
use crate::filter::ChangeSignal;
use crate::frame::{self, FrameName};
use crate::mirror::{MirrorError, MirrorReader, ReadError};
use crate::source::TransformSource;
use crate::stamped::StampedTransform;
use crate::time::{At, Stamp};
use crate::wire::{
    self, DaemonStats, Decoded, PROTOCOL_VERSION, PublisherRecord, Record, Reply, Request, RequestKind,
    Status, TypedAnswer, WireName,
};

/// How long a client waits for an answer unless told otherwise.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(1);

/// How late an answer may be before the client checks that its daemon's server still lives.
const SERVER_CHECK: Duration = Duration::from_millis(100);

/// How long a client spins for an answer before it blocks, unless told otherwise.
pub const DEFAULT_SPIN: Duration = Duration::from_micros(50);

/// Builds a [`Client`].
///
/// ```no_run
/// use frametree::ipc::ClientBuilder;
/// use frametree::{At, TransformSource};
/// use std::time::Duration;
/// let client = ClientBuilder::new().service("frametree").timeout(Duration::from_millis(200)).build()?;
/// let map_from_base = client.lookup("map", "base_link", At::Latest)?;
/// # Ok::<(), frametree::ipc::ClientError>(())
/// ```
#[derive(Clone, Debug)]
pub struct ClientBuilder {
    root: String,
    timeout: Duration,
    spin: Duration,
}

impl Default for ClientBuilder {
    fn default() -> ClientBuilder {
        ClientBuilder::new()
    }
}

impl ClientBuilder {
    /// A builder for the root named by `FRAMETREE_SERVICE` (or `frametree`), a 1 s timeout and
    /// a 50 µs spin budget.
    pub fn new() -> ClientBuilder {
        ClientBuilder { root: names::root_from_env(), timeout: DEFAULT_TIMEOUT, spin: DEFAULT_SPIN }
    }

    /// The service root of the daemon to talk to.
    pub fn service(mut self, root: &str) -> ClientBuilder {
        self.root = root.to_owned();
        self
    }

    /// How long one call may wait for the daemon.
    pub fn timeout(mut self, timeout: Duration) -> ClientBuilder {
        self.timeout = timeout;
        self
    }

    /// How long a call spins for its answer before blocking (zero: block at once).
    pub fn spin(mut self, spin: Duration) -> ClientBuilder {
        self.spin = spin;
        self
    }

    /// Makes the client; it connects on its first call, so no daemon is needed yet (its
    /// iceoryx2 node too is made on the first request: reads from the mirror need none).
    ///
    /// # Errors
    /// [`ClientError::Protocol`] when the root is not a valid service name.
    pub fn build(self) -> Result<Client, ClientError> {
        let names = Names::new(&self.root).map_err(|e| ClientError::protocol(&self.root, e))?;
        let inner = Inner {
            names,
            timeout: self.timeout,
            spin: self.spin,
            id: names::random_id(),
            node: std::cell::OnceCell::new(),
            connection: RefCell::new(None),
            mirror: RefCell::new(None),
        };
        Ok(Client { inner: Rc::new(inner) })
    }

    /// Makes the client and connects now: fails at once when no daemon serves the root.
    ///
    /// # Errors
    /// As [`ClientBuilder::build`], and [`ClientError::DaemonUnavailable`], [`ClientError::Timeout`]
    /// or [`ClientError::Protocol`] (another protocol version) from the first exchange.
    pub fn connect(self) -> Result<Client, ClientError> {
        let client = self.build()?;
        client.hello()?;
        Ok(client)
    }
}

/// The ports of one connection to the daemon.
struct Connection {
    rpc: RpcFactory<domain::Service, Request, (), [Record], Reply>,
    port: RpcPort<domain::Service, Request, (), [Record], Reply>,
    daemon: DaemonWake,
    _my_wake: EventFactory<domain::Service>,
    woken: Listener<domain::Service>,
}

pub(crate) struct Inner {
    names: Names,
    timeout: Duration,
    spin: Duration,
    id: u64,
    /// Made on the first request: reads from the mirror need none (a member of the daemon's
    /// group may read the mirror but not make a node in the daemon's runtime directory).
    node: std::cell::OnceCell<Node<domain::Service>>,
    connection: RefCell<Option<Connection>>,
    mirror: RefCell<Option<MirrorReader>>,
}

/// A connection to the frametree daemon of one service root.
///
/// ```no_run
/// use frametree::ipc::Client;
/// use frametree::{At, TransformSource};
/// let client = Client::new()?; // FRAMETREE_SERVICE or "frametree"
/// match client.lookup("map", "laser", At::Latest) {
///     Ok(t) => println!("laser in map: {}", t.transform),
///     Err(e) => eprintln!("{e}"),
/// }
/// # Ok::<(), frametree::ipc::ClientError>(())
/// ```
#[derive(Clone)]
pub struct Client {
    inner: Rc<Inner>,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client").field("root", &self.root()).field("id", &self.inner.id).finish()
    }
}

impl Client {
    /// A client with the defaults of [`ClientBuilder::new`].
    ///
    /// # Errors
    /// As [`ClientBuilder::build`].
    pub fn new() -> Result<Client, ClientError> {
        ClientBuilder::new().build()
    }

    /// A builder.
    pub fn builder() -> ClientBuilder {
        ClientBuilder::new()
    }

    /// The service root this client talks to.
    pub fn root(&self) -> &str {
        self.inner.names.root()
    }

    /// The timeout of one call.
    pub fn timeout(&self) -> Duration {
        self.inner.timeout
    }

    pub(crate) fn node(&self) -> Result<&Node<domain::Service>, ClientError> {
        if let Some(node) = self.inner.node.get() {
            return Ok(node);
        }
        let root = self.root();
        let node = domain::node("frametree-client").map_err(|e| match e.is_forbidden() {
            true => ClientError::Forbidden {
                root: root.to_owned(),
                detail: format!(
                    "{e}; requests, inserts and streams need the daemon's own user, or a group it \
                     shares with `serve --group NAME --group-write` (with `--group` alone its \
                     members may only read)"
                ),
            },
            false => ClientError::protocol(root, e),
        })?;
        Ok(self.inner.node.get_or_init(|| node))
    }

    pub(crate) fn names(&self) -> &Names {
        &self.inner.names
    }

    /// Checks that a daemon serves the root and speaks this protocol version.
    ///
    /// # Errors
    /// [`ClientError::DaemonUnavailable`], [`ClientError::Timeout`], [`ClientError::Protocol`].
    pub fn hello(&self) -> Result<(), ClientError> {
        self.call(Request::new(RequestKind::Hello, self.inner.id), |reply, _| {
            self.check_reply(reply, "hello")?;
            match wire::HelloAnswer::decode(reply).map_err(|e| self.wire_error(e))? {
                wire::HelloAnswer { version: PROTOCOL_VERSION } => Ok(()),
                _ => Err(ClientError::protocol(self.root(), ConnectError::OtherProtocol)),
            }
        })
    }

    /// The same lookup answered by the daemon through a request: a round trip over iceoryx2
    /// request/response to the daemon's gateway, which answers it from its own read-only
    /// mirror (or forwards it to the owner while it cannot). A [`Client`]'s
    /// [`TransformSource::lookup`] never needs it.
    ///
    /// It stays for those who measure or check that path: `frametree bench` (the "daemon
    /// request" path of the `sporadic` scenario and the spin / blocking lookup latencies, the
    /// round trip the mirror lookups are compared with in BENCHMARKS.md) and the
    /// `gateway_reads` tests of the gateway's answers; and for diagnosis, since it tells a
    /// broken mirror mapping in this process from a daemon that does not answer.
    ///
    /// # Errors
    /// [`ClientError::Lookup`] with the buffer's error, or a transport error.
    pub fn lookup_through_daemon(
        &self,
        target: &str,
        source: &str,
        at: At,
    ) -> Result<StampedTransform, ClientError> {
        validate_lookup(&[target, source])?;
        let mut req = Request::new(RequestKind::Lookup, self.inner.id);
        (req.target, req.source, req.target_at) = (WireName::new(target), WireName::new(source), at.into());
        self.call(req, |reply, records| self.transform_answer(reply, records, target, source))
    }

    /// Every link in the daemon's tree with its statistics, sorted by child.
    ///
    /// # Errors
    /// Transport errors.
    pub fn links(&self) -> Result<Vec<LinkStats>, ClientError> {
        let req = Request::new(RequestKind::Links, self.inner.id);
        self.call(req, |reply, records| {
            self.check_reply(reply, "links")?;
            records.iter().map(|r| self.link_stats(r)).collect()
        })
    }

    /// The daemon's counters, and each publisher's.
    ///
    /// # Errors
    /// Transport errors.
    pub fn stats(&self) -> Result<(DaemonStats, Vec<PublisherRecord>), ClientError> {
        let req = Request::new(RequestKind::Stats, self.inner.id);
        self.call(req, |reply, records| {
            self.check_reply(reply, "stats")?;
            let stats = records.first().map(|r| r.stats).unwrap_or_default();
            Ok((stats, records.iter().map(|r| r.publisher).filter(|p| p.publisher_id != 0).collect()))
        })
    }

    /// Stores a dynamic sample in the daemon's buffer and waits until it is stored. For a
    /// stream of updates use a [`Publisher`](super::Publisher), which does not wait.
    ///
    /// # Errors
    /// [`ClientError::Insert`] with the buffer's error, or a transport error.
    pub fn insert(&self, transform: &StampedTransform) -> Result<(), ClientError> {
        self.insert_kind(transform, wire::kind::DYNAMIC)
    }

    /// Stores a static link in the daemon (which also saves it to its state file, if it has
    /// one) and waits until it is stored and saved.
    ///
    /// # Errors
    /// As [`Client::insert_static_persisted`].
    pub fn insert_static(&self, transform: &StampedTransform) -> Result<(), ClientError> {
        self.insert_kind(transform, wire::kind::STATIC)
    }

    fn insert_kind(&self, transform: &StampedTransform, kind: u8) -> Result<(), ClientError> {
        match kind {
            wire::kind::STATIC => self.insert_static_persisted(transform).map(|_| ()),
            _ => self.insert_checked(transform, kind, false).map(|_| ()),
        }
    }

    /// Asks the daemon to open (or join) the stream of `target` ← `source`; its id.
    pub(crate) fn open_stream(&self, target: &str, source: &str) -> Result<u64, ClientError> {
        let mut req = Request::new(RequestKind::OpenStream, self.inner.id);
        (req.target, req.source) = (WireName::new(target), WireName::new(source));
        self.call(req, |reply, _| {
            self.check_reply(reply, "stream")?;
            Ok(wire::OpenStreamAnswer::decode(reply).map_err(|e| self.wire_error(e))?.stream)
        })
    }

    /// Waits until `target` ← `source` can be looked up at `at`, for at most `timeout`: the
    /// future resolves with the transform as soon as it is available (tf2's
    /// `waitForTransform`, as a future).
    ///
    /// It looks again whenever the daemon announces a change of the tree (its `changed`
    /// event, listened to by a helper thread while the future waits), and every 0.5–10 ms
    /// besides, so a lost announcement costs at most that.
    ///
    /// The client is `!Send`, so the future is too: run it on a current-thread runtime or in
    /// a `LocalSet`. Any tokio runtime with its timer enabled will do.
    ///
    /// # Errors
    /// [`ClientError::NotAvailable`] with the last reason when the time is up; transport errors
    /// other than a timeout end the wait at once.
    pub async fn wait_for(
        &self,
        target: &str,
        source: &str,
        at: At,
        timeout: Duration,
    ) -> Result<StampedTransform, ClientError> {
        let deadline = Instant::now() + timeout;
        let mut watcher: Option<ChangeWatcher> = None;
        let mut pause = Duration::from_micros(500);
        loop {
            let last = match self.lookup(target, source, at) {
                Ok(t) => return Ok(t),
                Err(e @ ClientError::Lookup(LookupError::InvalidFrame { .. })) => return Err(e),
                Err(
                    e @ (ClientError::Lookup(_)
                    | ClientError::Timeout { .. }
                    | ClientError::DaemonUnavailable { .. }),
                ) => e,
                Err(e) => return Err(e),
            };
            let now = Instant::now();
            if now >= deadline {
                return Err(ClientError::NotAvailable {
                    target_frame: target.to_owned(),
                    source_frame: source.to_owned(),
                    after: timeout,
                    last: Box::new(last),
                });
            }
            // Not there yet: from now on, hear about changes.
            let changed =
                watcher.get_or_insert_with(|| ChangeWatcher::start(&self.inner.names)).notify.clone();
            let _ = tokio::time::timeout(pause.min(deadline - now), changed.notified()).await;
            pause = (pause * 2).min(Duration::from_millis(10));
        }
    }

    // ---- the mirror ----

    /// Runs `read` on the daemon's mirror, opening it first if needed; a mirror whose daemon
    /// is gone is dropped, and the current one (a restarted daemon's) tried at once.
    ///
    /// The read on an open mirror is the only part inlined into the caller: a lookup after a
    /// pause runs on cold caches and TLBs, and each code page it crosses costs (BENCHMARKS.md,
    /// "sporadic").
    #[inline]
    fn on_mirror<R>(&self, read: impl Fn(&MirrorReader) -> Result<R, ReadError>) -> Result<R, ClientError> {
        let mut slot = self.inner.mirror.borrow_mut();
        let Some(reader) = slot.as_mut() else { return self.on_new_mirror(&mut slot, &read, 2) };
        match read(reader) {
            Err(ReadError::Unavailable(e)) if e.is_unavailable() => {
                *slot = None;
                self.on_new_mirror(&mut slot, &read, 1)
            }
            other => self.mirror_answer(&mut slot, other),
        }
    }

    /// [`Client::on_mirror`] on mirrors opened now, in up to `attempts` tries (none was open,
    /// or its daemon is gone): one whose daemon is gone too is dropped and the next tried.
    #[cold]
    #[inline(never)]
    fn on_new_mirror<R>(
        &self,
        slot: &mut Option<MirrorReader>,
        read: &dyn Fn(&MirrorReader) -> Result<R, ReadError>,
        mut attempts: u32,
    ) -> Result<R, ClientError> {
        loop {
            let path = self.inner.names.mirror_path();
            let reader = slot.insert(MirrorReader::open(&path).map_err(|e| self.mirror_error(e))?);
            attempts = attempts.saturating_sub(1);
            match read(reader) {
                Err(ReadError::Unavailable(e)) if e.is_unavailable() && attempts > 0 => *slot = None,
                other => return self.mirror_answer(slot, other),
            }
        }
    }

    /// A read of the mirror as the client answers it; a mirror that cannot be read is dropped.
    #[inline]
    fn mirror_answer<R>(
        &self,
        slot: &mut Option<MirrorReader>,
        read: Result<R, ReadError>,
    ) -> Result<R, ClientError> {
        match read {
            Ok(r) => Ok(r),
            Err(ReadError::Lookup(e)) => Err(ClientError::Lookup(e)),
            Err(ReadError::Unavailable(e)) => {
                *slot = None;
                Err(self.mirror_error(e))
            }
        }
    }

    fn mirror_error(&self, e: MirrorError) -> ClientError {
        if let MirrorError::Forbidden { path } = &e {
            return ClientError::Forbidden {
                root: self.root().to_owned(),
                detail: format!(
                    "this user may not read the mirror {}: only the daemon's user may, and the members of \
                     its group when it serves with `--group`",
                    path.display()
                ),
            };
        }
        match e.is_unavailable() {
            true => ClientError::DaemonUnavailable { root: self.root().to_owned() },
            false => ClientError::protocol(self.root(), e),
        }
    }

    // ---- the exchange ----

    fn connect(&self) -> Result<Connection, ClientError> {
        let (names, node, root) = (&self.inner.names, self.node()?, self.root());
        let connecting = |e: ConnectError| match e {
            ConnectError::NoDaemon => ClientError::DaemonUnavailable { root: root.to_owned() },
            other => ClientError::protocol(root, other),
        };
        let transport = |what: &str, e: &dyn std::fmt::Display| connecting(ConnectError::transport(what, e));
        let opened = node
            .service_builder(&names.rpc())
            .request_response::<Request, [Record]>()
            .response_user_header::<Reply>()
            .open();
        let rpc = connect::open_service("request", opened).map_err(connecting)?;
        let port = rpc
            .client_builder()
            .max_active_requests(REQUESTS_IN_FLIGHT)
            .create()
            .map_err(|e| transport("cannot create a request port (too many clients?)", &e))?;
        let daemon = DaemonWake::open(node, names).map_err(connecting)?;
        let my_wake = node
            .service_builder(&names.client_wake(self.inner.id))
            .event()
            .max_listeners(1)
            .max_notifiers(2)
            .max_nodes(3)
            .open_or_create()
            .map_err(|e| transport("cannot create the client's wake-up event", &e))?;
        let woken =
            my_wake.listener_builder().create().map_err(|e| transport("cannot listen for answers", &e))?;
        Ok(Connection { rpc, port, daemon, _my_wake: my_wake, woken })
    }

    /// Sends `req` and hands the answer to `read`; reconnects on the next call after any
    /// transport failure.
    pub(crate) fn call<R>(
        &self,
        mut req: Request,
        read: impl FnOnce(&Reply, &[Record]) -> Result<R, ClientError>,
    ) -> Result<R, ClientError> {
        let deadline = Instant::now() + self.inner.timeout;
        let mut slot = self.inner.connection.borrow_mut();
        if slot.is_none() {
            *slot = Some(self.connect()?);
        }
        let conn = slot.as_ref().expect("connected above");
        req.client_id = self.inner.id;
        let result = self.exchange(conn, req, deadline, read);
        if matches!(&result, Err(e) if e.is_transport()) {
            *slot = None;
        }
        result
    }

    fn exchange<R>(
        &self,
        conn: &Connection,
        req: Request,
        deadline: Instant,
        read: impl FnOnce(&Reply, &[Record]) -> Result<R, ClientError>,
    ) -> Result<R, ClientError> {
        let root = self.root();
        let pending = conn
            .port
            .send_copy(req)
            .map_err(|e| ClientError::protocol(root, format!("cannot send a request: {e}")))?;
        if pending.number_of_server_connections() == 0 {
            return Err(ClientError::DaemonUnavailable { root: root.to_owned() });
        }
        conn.daemon.wake();
        let spin_until = Instant::now() + self.inner.spin;
        // A server whose process died (a gateway killed by garbage in iceoryx2's files) stays
        // listed as connected: its node's liveness is looked at while the answer is late.
        let mut next_liveness_check = Instant::now() + SERVER_CHECK;
        // An answer longer than `wire::ANSWER_CHUNK` records comes in several responses; they
        // are gathered until the one without `more`.
        let mut first: Option<Reply> = None;
        let mut records: smallvec::SmallVec<[Record; 1]> = smallvec::SmallVec::new();
        loop {
            let receive =
                || pending.receive().map_err(|e| ClientError::protocol(root, format!("cannot receive: {e}")));
            // Read before draining: a daemon that let go of the request sent all of it first.
            let connected = pending.is_connected();
            while let Some(answer) = receive()? {
                // Copied out of the daemon's memory first, then checked, then used.
                let reply = *answer.user_header();
                records.extend(answer.payload().iter().copied());
                drop(answer);
                if reply.version != PROTOCOL_VERSION {
                    return Err(self.wire_error(wire::WireError::Version { theirs: reply.version }));
                }
                if first.is_none() {
                    first = Some(reply);
                }
                if reply.more == 0 {
                    let reply = first.expect("set above");
                    if reply.status == Status::Exhausted as u8
                        && reply.detail == wire::EXHAUSTED_ANSWER_MEMORY
                    {
                        return Err(ClientError::Exhausted {
                            root: root.to_owned(),
                            what: "answer (its memory is taken by unread answers)",
                        });
                    }
                    return read(&reply, &records);
                }
            }
            if !connected {
                // The daemon let go of the request without (all of) an answer: it is gone.
                return Err(ClientError::DaemonUnavailable { root: root.to_owned() });
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(ClientError::Timeout { root: root.to_owned(), after: self.inner.timeout });
            }
            if now < spin_until {
                // Yield rather than burn the core: on a busy host the daemon may need this one.
                std::thread::yield_now();
                continue;
            }
            if now >= next_liveness_check {
                if !domain::server_alive(&conn.rpc) {
                    return Err(ClientError::DaemonUnavailable { root: root.to_owned() });
                }
                next_liveness_check = now + SERVER_CHECK;
            }
            let wait = (deadline - now).min(Duration::from_millis(20));
            conn.woken
                .timed_wait(|_| {}, wait)
                .map_err(|e| ClientError::protocol(root, format!("cannot wait for the answer: {e}")))?;
        }
    }

    // ---- reading answers ----

    fn wire_error(&self, e: wire::WireError) -> ClientError {
        ClientError::wire(self.root(), e)
    }

    fn unexpected(&self, status: Status, what: &str) -> ClientError {
        match status {
            Status::Exhausted => ClientError::Exhausted { root: self.root().to_owned(), what: "stream" },
            Status::VersionMismatch => {
                ClientError::protocol(self.root(), "the daemon speaks another protocol version")
            }
            other => ClientError::protocol(self.root(), format!("unexpected status {other:?} for {what}")),
        }
    }

    /// Whether the answer `reply` to a `what` request (hello, links, stats, stream, lookup) says
    /// ok; else the lookup error or protocol error it carries.
    pub(crate) fn check_reply(&self, reply: &Reply, what: &str) -> Result<(), ClientError> {
        match wire::lookup_error(reply).map_err(|e| self.wire_error(e))? {
            Decoded::Ok => Ok(()),
            Decoded::Failed(e) => Err(ClientError::Lookup(e)),
            Decoded::Other(status) => Err(self.unexpected(status, what)),
        }
    }

    fn transform_answer(
        &self,
        reply: &Reply,
        records: &[Record],
        target: &str,
        source: &str,
    ) -> Result<StampedTransform, ClientError> {
        self.check_reply(reply, "lookup")?;
        let record = records
            .first()
            .ok_or_else(|| ClientError::protocol(self.root(), "an answer without its transform"))?;
        let pose = record.link.transform.pose.decode().map_err(|e| self.wire_error(e))?;
        Ok(StampedTransform {
            parent: FrameName::new(target),
            child: FrameName::new(source),
            stamp: Stamp::from_nanos(record.link.transform.stamp_ns),
            transform: pose,
        })
    }

    fn link_stats(&self, r: &Record) -> Result<LinkStats, ClientError> {
        let l = &r.link;
        let t = l.transform.decode().map_err(|e| self.wire_error(e))?;
        let kind = if l.transform.is_static().map_err(|e| self.wire_error(e))? {
            LinkKind::Static
        } else {
            LinkKind::Dynamic
        };
        let info = LinkInfo {
            child: t.child,
            parent: t.parent,
            kind,
            samples: l.samples as usize,
            oldest: (l.oldest_ns != i64::MIN).then(|| Stamp::from_nanos(l.oldest_ns)),
            newest: t.stamp,
            value: t.transform,
            inserts: l.inserts,
            pruned: l.pruned,
        };
        Ok(LinkStats {
            info,
            publisher_id: l.publisher_id,
            rate_hz: l.rate_hz,
            received: (l.received_ns != 0).then(|| Stamp::from_nanos(l.received_ns)),
            delay_avg_ns: l.delay_avg_ns,
            delay_max_ns: l.delay_max_ns,
        })
    }
}

/// Lookups with the same arguments and answers as a [`Buffer`](crate::Buffer)'s, computed in
/// this process on the daemon's mirror; a call fails with [`ClientError::Lookup`] with the
/// buffer's error, or with [`ClientError::DaemonUnavailable`] or [`ClientError::Protocol`] (a
/// mirror of another layout version). Each checks its frame names first.
impl TransformSource for Client {
    type Error = ClientError;

    #[inline]
    fn lookup(&self, target: &str, source: &str, at: At) -> Result<StampedTransform, ClientError> {
        validate_lookup(&[target, source])?;
        self.on_mirror(|m| m.lookup(target, source, at))
    }

    fn lookup_between(
        &self,
        target: &str,
        target_at: At,
        source: &str,
        source_at: At,
        fixed: &str,
    ) -> Result<StampedTransform, ClientError> {
        validate_lookup(&[target, source, fixed])?;
        self.on_mirror(|m| m.lookup_between(target, target_at, source, source_at, fixed))
    }

    fn latest_common_time(&self, target: &str, source: &str) -> Result<Stamp, ClientError> {
        validate_lookup(&[target, source])?;
        self.on_mirror(|m| m.latest_common_time(target, source))
    }

    fn chain(&self, target: &str, source: &str, at: At) -> Result<Vec<String>, ClientError> {
        validate_lookup(&[target, source])?;
        self.on_mirror(|m| m.chain(target, source, at))
    }

    /// The frames in the daemon's tree, sorted; only transport errors.
    fn frames(&self) -> Result<Vec<String>, ClientError> {
        self.on_mirror(|m| m.frames())
    }

    fn lookup_error(error: &ClientError) -> Option<&LookupError> {
        match error {
            ClientError::Lookup(e) => Some(e),
            _ => None,
        }
    }

    /// The daemon's change announcements.
    fn changes(&self) -> Option<ChangeSignal> {
        Some(super::changes::watch(self.names()))
    }
}

/// A thread that listens to the daemon's change announcements for a waiting future (iceoryx2
/// listeners are bound to a thread, and block) and wakes it through a tokio `Notify`. It
/// stops by itself within 50 ms once dropped.
struct ChangeWatcher {
    notify: std::sync::Arc<tokio::sync::Notify>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl ChangeWatcher {
    fn start(names: &Names) -> ChangeWatcher {
        use std::sync::Arc;
        use std::sync::atomic::{AtomicBool, Ordering};
        let (notify, stop) = (Arc::new(tokio::sync::Notify::new()), Arc::new(AtomicBool::new(false)));
        let (n, s, names) = (Arc::clone(&notify), Arc::clone(&stop), names.clone());
        let spawned = std::thread::Builder::new().name("frametree-wait-for".into()).spawn(move || {
            let Ok(node) = domain::node("frametree-wait-for") else { return };
            let Ok(service) = node.service_builder(&names.changed()).event().open() else { return };
            let Ok(listener) = service.listener_builder().create() else { return };
            while !s.load(Ordering::Relaxed) {
                let mut heard = false;
                if listener.timed_wait(|_| heard = true, Duration::from_millis(50)).is_err() {
                    return;
                }
                if heard {
                    n.notify_one();
                }
            }
        });
        // Without the thread, the waiting future still looks again every few milliseconds.
        drop(spawned);
        ChangeWatcher { notify, stop }
    }
}

impl Drop for ChangeWatcher {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
    }
}

/// A link as the daemon reports it: what the buffer holds, and how it is fed.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkStats {
    /// What the buffer holds.
    pub info: LinkInfo,
    /// The publisher of the newest update (0: stored by a request or from the state file).
    pub publisher_id: u64,
    /// Updates per second over the daemon's last measuring window.
    pub rate_hz: f64,
    /// When the daemon last received an update of it (system clock).
    pub received: Option<Stamp>,
    /// Mean delay (arrival − stamp) of its updates over the daemon's last window, ns.
    pub delay_avg_ns: i64,
    /// Largest delay over that window, ns.
    pub delay_max_ns: i64,
}

/// The same checks `Buffer::lookup` makes first, so bad ids never cost a round trip.
#[inline]
pub(super) fn validate_lookup(frames: &[&str]) -> Result<(), LookupError> {
    for frame in frames {
        frame::validate(frame)
            .map_err(|reason| LookupError::InvalidFrame { frame: (*frame).to_owned(), reason })?;
    }
    Ok(())
}
