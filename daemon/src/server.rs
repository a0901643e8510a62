//! The server: the one thread that owns every iceoryx2 port of the daemon.
//!
//! Its loop drains update batches into the buffer, answers requests through the pure
//! [`handler`], publishes the pose streams that changed, and does its
//! housekeeping (dead-node cleanup, rates, idle streams, log of refusals and gaps) once a
//! second. When idle it spins for a bounded budget, then blocks on its wake-up event
//! (publishers and clients notify it) with a timeout, so an idle daemon costs about nothing and
//! a busy one answers in microseconds.
//!
//! One daemon per root: the request service allows a single server, so a second daemon on the
//! same root is refused with [`ServeError::AlreadyServed`].

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use frametree::ipc::names::{self, Limits, Names, REQUESTS_IN_FLIGHT};
use frametree::wire::{
    PROTOCOL_VERSION, Record, Reply, Request, Status, StreamSample, UpdateHeader, WireTransform,
};
use frametree::{Buffer, BufferConfig, FrameName, LinkKind, Se2, StampedTransform};
use iceoryx2::node::Node;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server as RpcServer;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::service::port_factory::request_response::PortFactory as RpcFactory;
use iceoryx2::service::port_factory::server::ServerCreateError;
use tracing::{debug, info, warn};

use crate::handler::{self, Context, Effect};
use crate::persist::{self, StateError};
use crate::stats::Stats;
use crate::streams::Streams;

/// How the daemon runs.
#[derive(Clone, Debug)]
pub struct ServeOptions {
    /// The service root.
    pub root: String,
    /// The buffer's limits.
    pub buffer: BufferConfig,
    /// Where static links are saved, if anywhere.
    pub state: Option<PathBuf>,
    /// How long the loop spins for more work before it blocks.
    pub spin: Duration,
    /// How many peers the services are made for.
    pub limits: Limits,
    /// How often housekeeping runs (and the longest the loop blocks).
    pub housekeeping: Duration,
    /// The most frames the tree (and its shared-memory mirror) holds.
    pub max_frames: usize,
}

impl ServeOptions {
    /// The defaults for `root`: 10 s cache, no state file, 200 µs spin, default limits, 1 s
    /// housekeeping.
    pub fn new(root: &str) -> ServeOptions {
        ServeOptions {
            root: root.to_owned(),
            buffer: BufferConfig {
                max_samples_per_link: crate::mirror::DEFAULT_MAX_SAMPLES,
                ..BufferConfig::default()
            },
            state: None,
            spin: Duration::from_micros(200),
            limits: Limits::default(),
            housekeeping: Duration::from_secs(1),
            max_frames: crate::mirror::DEFAULT_MAX_FRAMES,
        }
    }
}

/// Why the daemon could not start or had to stop.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The root is not a valid service name.
    #[error(transparent)]
    BadRoot(#[from] names::BadServiceName),
    /// Another daemon serves the root.
    #[error("another frametree daemon already serves {root:?}")]
    AlreadyServed {
        /// The root.
        root: String,
    },
    /// iceoryx2 failed.
    #[error("iceoryx2: {what}: {detail}")]
    Ipc {
        /// What the daemon was doing.
        what: &'static str,
        /// iceoryx2's error.
        detail: String,
    },
    /// The state file cannot be used.
    #[error(transparent)]
    State(#[from] StateError),
    /// The shared-memory mirror cannot be made.
    #[error(transparent)]
    Mirror(#[from] frametree::mirror::MirrorError),
}

fn ipc(what: &'static str) -> impl Fn(&dyn std::fmt::Debug) -> ServeError {
    move |e| ServeError::Ipc { what, detail: format!("{e:?}") }
}

type UpdatesFactory = PubSubFactory<ipc::Service, [WireTransform], UpdateHeader>;

/// The ports the loop reads from (all used through `&self`).
struct Io {
    node: Node<ipc::Service>,
    _rpc: RpcFactory<ipc::Service, Request, (), [Record], Reply>,
    server: RpcServer<ipc::Service, Request, (), [Record], Reply>,
    _updates: UpdatesFactory,
    updates: Subscriber<ipc::Service, [WireTransform], UpdateHeader>,
    _wake: EventFactory<ipc::Service>,
    woken: Listener<ipc::Service>,
    _changed: EventFactory<ipc::Service>,
    changed: Notifier<ipc::Service>,
}

/// The ports of one pose stream.
struct StreamPorts {
    service: PubSubFactory<ipc::Service, StreamSample, ()>,
    publisher: Publisher<ipc::Service, StreamSample, ()>,
    _wake_service: EventFactory<ipc::Service>,
    wake: Notifier<ipc::Service>,
    idle_since: Option<Instant>,
}

/// The notifier that wakes one client.
struct ClientWake {
    _service: EventFactory<ipc::Service>,
    notifier: Notifier<ipc::Service>,
}

/// Everything the loop changes.
struct Core {
    names: Names,
    limits: Limits,
    buffer: Buffer,
    stats: Stats,
    streams: Streams,
    stream_ports: HashMap<u64, StreamPorts>,
    clients: HashMap<u64, Option<ClientWake>>,
    state: Option<PathBuf>,
    statics_dirty: bool,
    /// The static links as last saved: (parent, value) by child.
    saved_statics: HashMap<FrameName, (FrameName, Se2)>,
}

/// A running daemon: [`Server::new`] claims the root, [`Server::run`] serves it.
pub struct Server {
    io: Io,
    core: Core,
    spin: Duration,
    housekeeping: Duration,
}

impl Server {
    /// Claims the root (refused if another daemon serves it), creates the services, and loads
    /// the state file.
    ///
    /// # Errors
    /// [`ServeError`].
    pub fn new(opts: ServeOptions) -> Result<Server, ServeError> {
        let names = Names::new(&opts.root)?;
        let limits = opts.limits;
        // Claim the root first: the mirror path is then ours to replace.
        let io = Io::create(&names, &limits)?;
        let buffer = crate::mirror::mirrored_buffer(&names, opts.buffer, opts.max_frames)?;
        if let Some(path) = &opts.state {
            let statics = persist::load(path)?;
            for t in &statics {
                buffer.insert_static(t.clone()).map_err(|error| StateError::Refused {
                    path: path.clone(),
                    index: 0,
                    error,
                })?;
            }
            info!(count = statics.len(), path = %path.display(), "static links loaded");
        }
        let core = Core {
            streams: Streams::new(limits.streams, names::random_id() << 16),
            names,
            limits,
            buffer,
            stats: Stats::default(),
            stream_ports: HashMap::new(),
            clients: HashMap::new(),
            state: opts.state,
            statics_dirty: false,
            saved_statics: HashMap::new(),
        };
        Ok(Server { io, core, spin: opts.spin, housekeeping: opts.housekeeping })
    }

    /// The buffer the daemon serves.
    pub fn buffer(&self) -> &Buffer {
        &self.core.buffer
    }

    /// Serves until `stop` is set (checked at least every housekeeping period).
    ///
    /// # Errors
    /// [`ServeError::Ipc`] when the wake-up event fails for good.
    pub fn run(&mut self, stop: &AtomicBool) -> Result<(), ServeError> {
        info!(root = self.core.names.root(), version = PROTOCOL_VERSION, "serving");
        let mut next_housekeeping = Instant::now() + self.housekeeping;
        let mut idle_since: Option<Instant> = None;
        while !stop.load(Ordering::Relaxed) {
            let work = self.core.drain_updates(&self.io) + self.core.answer_requests(&self.io);
            self.core.publish_streams();
            let now = Instant::now();
            if now >= next_housekeeping {
                self.core.housekeeping(&self.io, now);
                next_housekeeping = now + self.housekeeping;
            }
            if work > 0 {
                idle_since = None;
                continue;
            }
            let idle = *idle_since.get_or_insert(now);
            if now.duration_since(idle) < self.spin {
                // Yield rather than burn the core: a client on this core may be the one to serve.
                std::thread::yield_now();
                continue;
            }
            let wait = next_housekeeping.saturating_duration_since(now).min(Duration::from_millis(100));
            match self.io.woken.timed_wait(|_| {}, wait) {
                Ok(_) => {}
                // A signal interrupted the wait: the loop condition decides.
                Err(ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(ipc("waiting for work")(&e)),
            }
            idle_since = None;
        }
        self.core.save_statics();
        info!(root = self.core.names.root(), "stopped");
        Ok(())
    }
}

impl Io {
    fn create(names: &Names, limits: &Limits) -> Result<Io, ServeError> {
        let node = names::node("frametree-daemon").map_err(|e| ipc("creating the node")(&e))?;
        let nodes = limits.nodes();
        // The request service allows one server: whoever holds it is the daemon of the root.
        let rpc = node
            .service_builder(&names.rpc())
            .request_response::<Request, [Record]>()
            .response_user_header::<Reply>()
            .max_servers(1)
            .max_clients(limits.clients)
            .max_nodes(nodes)
            .max_active_requests_per_client(REQUESTS_IN_FLIGHT)
            .max_response_buffer_size(REQUESTS_IN_FLIGHT)
            .max_loaned_requests(REQUESTS_IN_FLIGHT)
            .enable_fire_and_forget_requests(false)
            .open_or_create()
            .map_err(|e| ipc("creating the request service")(&e))?;
        let server = match rpc
            .server_builder()
            .initial_max_slice_len(1)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
        {
            Ok(server) => server,
            Err(ServerCreateError::ExceedsMaxSupportedServers) => {
                return Err(ServeError::AlreadyServed { root: names.root().to_owned() });
            }
            Err(e) => return Err(ipc("creating the request server")(&e)),
        };
        let updates = node
            .service_builder(&names.updates())
            .publish_subscribe::<[WireTransform]>()
            .user_header::<UpdateHeader>()
            .max_publishers(limits.publishers)
            .max_subscribers(2)
            .max_nodes(nodes)
            .subscriber_max_buffer_size(limits.update_queue)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            .enable_safe_overflow(false)
            .open_or_create()
            .map_err(|e| ipc("creating the update service")(&e))?;
        let subscriber = updates
            .subscriber_builder()
            .buffer_size(limits.update_queue)
            .create()
            .map_err(|e| ipc("subscribing to updates")(&e))?;
        let wake = node
            .service_builder(&names.daemon_wake())
            .event()
            .max_listeners(2)
            .max_notifiers(limits.clients + limits.publishers)
            .max_nodes(nodes)
            .open_or_create()
            .map_err(|e| ipc("creating the wake-up event")(&e))?;
        let woken = wake.listener_builder().create().map_err(|e| ipc("listening for wake-ups")(&e))?;
        let changed_service = node
            .service_builder(&names.changed())
            .event()
            .max_listeners(limits.clients)
            .max_notifiers(1)
            .max_nodes(nodes)
            .open_or_create()
            .map_err(|e| ipc("creating the change event")(&e))?;
        let changed =
            changed_service.notifier_builder().create().map_err(|e| ipc("notifying changes")(&e))?;
        Ok(Io {
            node,
            _rpc: rpc,
            server,
            _updates: updates,
            updates: subscriber,
            _wake: wake,
            woken,
            _changed: changed_service,
            changed,
        })
    }
}

impl Core {
    /// Applies every batch that arrived; the number of batches.
    fn drain_updates(&mut self, io: &Io) -> usize {
        let (mut batches, mut stored) = (0, false);
        loop {
            let sample = match io.updates.receive() {
                Ok(Some(sample)) => sample,
                Ok(None) => break,
                Err(e) => {
                    warn!(error = ?e, "cannot receive updates");
                    break;
                }
            };
            batches += 1;
            let header = *sample.user_header();
            if header.version != PROTOCOL_VERSION {
                self.stats.totals.bad_batches += 1;
                if self.stats.totals.bad_batches == 1 || self.stats.totals.bad_batches.is_power_of_two() {
                    warn!(
                        publisher = header.publisher_id,
                        version = header.version,
                        "update batches of another protocol version dropped"
                    );
                }
                continue;
            }
            let batch = sample.payload();
            let gap = self.stats.on_batch(&header, batch.len());
            if gap > 0 {
                debug!(publisher = header.publisher_id, lost = gap, "update batches lost");
            }
            let (now, wall) = (Instant::now(), frametree::Stamp::now().as_nanos());
            for record in batch {
                match store(&self.buffer, record) {
                    Ok((child, static_link)) => {
                        stored = true;
                        self.stats.on_stored(&child, header.publisher_id, record.stamp_ns, now, wall);
                        self.streams.changed(&child, header.sent_ns);
                        // Static publishers repeat themselves: save only what changed.
                        if let Some(link) = static_link {
                            self.statics_dirty |= self.saved_statics.get(&child) != Some(&link);
                        }
                    }
                    Err(why) => self.stats.on_refused(header.publisher_id, &why),
                }
            }
        }
        if self.statics_dirty {
            self.save_statics();
        }
        if stored {
            // Whoever waits for a transform (`wait_for`) looks again.
            let _ = io.changed.notify();
        }
        batches
    }

    /// Answers every request that arrived; their number.
    fn answer_requests(&mut self, io: &Io) -> usize {
        let mut answered = 0;
        loop {
            let active = match io.server.receive() {
                Ok(Some(active)) => active,
                Ok(None) => break,
                Err(e) => {
                    warn!(error = ?e, "cannot receive requests");
                    break;
                }
            };
            answered += 1;
            // Updates sent before this request are applied before it is answered, so a
            // publisher's flush (or a client in the same process) sees its own updates.
            self.drain_updates(io);
            let req = *active.payload();
            let mut ctx = Context { buffer: &self.buffer, stats: &self.stats, streams: &mut self.streams };
            let mut answer = handler::handle(&mut ctx, &req);
            self.stats.totals.requests += 1;
            if answer.reply.status == Status::BadRequest as u8
                || answer.reply.status == Status::VersionMismatch as u8
            {
                self.stats.totals.bad_requests += 1;
                debug!(kind = req.kind, version = req.version, detail = answer.reply.detail, "bad request");
            }
            // Effects first: a client told of a new stream opens its ports at once.
            match &answer.effect {
                Effect::None => {}
                Effect::Stored { child, is_static } => {
                    self.streams.changed(child, 0);
                    let _ = io.changed.notify();
                    if *is_static {
                        self.save_statics();
                    }
                }
                Effect::NewStream(id) => {
                    if !self.create_stream(io, *id) {
                        answer.reply = Reply::status(Status::Exhausted);
                    }
                }
                Effect::JoinStream(id) => {
                    // Deliver the stream's history (its current pose) to the new subscriber.
                    if let Some(ports) = self.stream_ports.get(id) {
                        let _ = ports.publisher.update_connections();
                        let _ = ports.wake.notify();
                    }
                }
            }
            let sent = active.loan_slice_uninit(answer.records.len()).map(|mut response| {
                *response.user_header_mut() = answer.reply;
                response.write_from_fn(|i| answer.records[i]).send()
            });
            if !matches!(sent, Ok(Ok(()))) {
                debug!(client = req.client_id, "the answer could not be sent (client gone?)");
            }
            drop(active);
            self.wake_client(io, req.client_id);
        }
        answered
    }

    fn wake_client(&mut self, io: &Io, client_id: u64) {
        if !self.clients.contains_key(&client_id) && self.clients.len() >= self.limits.clients * 2 {
            // Ids from clients long gone (or made up): forget those that cannot be woken.
            self.clients.retain(|_, wake| wake.is_some());
        }
        let names = &self.names;
        let entry = self.clients.entry(client_id).or_insert_with(|| {
            let service = io.node.service_builder(&names.client_wake(client_id)).event().open().ok()?;
            let notifier = service.notifier_builder().create().ok()?;
            Some(ClientWake { _service: service, notifier })
        });
        if let Some(wake) = entry
            && !matches!(wake.notifier.notify(), Ok(n) if n > 0)
        {
            // The client's listener is gone: it will open a new one if it comes back.
            self.clients.remove(&client_id);
        }
    }

    /// Creates the ports of a new stream; whether it could (if not, the stream is closed).
    fn create_stream(&mut self, io: &Io, id: u64) -> bool {
        let made = (|| -> Result<StreamPorts, ServeError> {
            let service = io
                .node
                .service_builder(&self.names.stream(id))
                .publish_subscribe::<StreamSample>()
                .max_publishers(1)
                .max_subscribers(self.limits.stream_subscribers)
                .max_nodes(self.limits.nodes())
                .history_size(1)
                .subscriber_max_buffer_size(4)
                .enable_safe_overflow(true)
                .open_or_create()
                .map_err(|e| ipc("creating a stream")(&e))?;
            let publisher =
                service.publisher_builder().create().map_err(|e| ipc("publishing a stream")(&e))?;
            let wake_service = io
                .node
                .service_builder(&self.names.stream_wake(id))
                .event()
                .max_listeners(self.limits.stream_subscribers)
                .max_notifiers(1)
                .max_nodes(self.limits.nodes())
                .open_or_create()
                .map_err(|e| ipc("creating a stream event")(&e))?;
            let wake = wake_service.notifier_builder().create().map_err(|e| ipc("notifying a stream")(&e))?;
            Ok(StreamPorts { service, publisher, _wake_service: wake_service, wake, idle_since: None })
        })();
        match made {
            Ok(ports) => {
                self.stream_ports.insert(id, ports);
                true
            }
            Err(e) => {
                warn!(error = %e, "cannot create a stream");
                self.streams.close(id);
                false
            }
        }
    }

    fn publish_streams(&mut self) {
        if self.streams.is_empty() {
            return;
        }
        for (id, sample) in self.streams.refresh(&self.buffer) {
            if let Some(ports) = self.stream_ports.get(&id) {
                if let Err(e) = ports.publisher.send_copy(sample) {
                    debug!(stream = id, error = ?e, "cannot publish a stream sample");
                }
                let _ = ports.wake.notify();
            }
        }
    }

    fn housekeeping(&mut self, io: &Io, now: Instant) {
        let cleaned = io.node.try_cleanup_dead_nodes();
        if cleaned.cleanups > 0 || cleaned.failed_cleanups > 0 {
            info!(
                cleaned = cleaned.cleanups,
                failed = cleaned.failed_cleanups,
                "resources of dead processes removed"
            );
            self.stats.totals.dead_nodes_cleaned += cleaned.cleanups;
        }
        self.stats.tick(now);
        for trouble in self.stats.take_trouble() {
            warn!(
                publisher = format_args!("{:016x}", trouble.publisher_id),
                refused = trouble.refused,
                lost_batches = trouble.gaps,
                last_refusal = trouble.last_refusal.as_deref().unwrap_or("-"),
                "updates refused or lost"
            );
        }
        // Streams nobody reads for 10 s are closed.
        let mut idle = Vec::new();
        for (&id, ports) in &mut self.stream_ports {
            if ports.service.dynamic_config().number_of_subscribers() > 0 {
                ports.idle_since = None;
            } else if now.duration_since(*ports.idle_since.get_or_insert(now)) > Duration::from_secs(10) {
                idle.push(id);
            }
        }
        for id in idle {
            self.stream_ports.remove(&id);
            self.streams.close(id);
            debug!(stream = id, "idle stream closed");
        }
    }

    fn save_statics(&mut self) {
        self.statics_dirty = false;
        let Some(path) = &self.state else { return };
        let statics: Vec<StampedTransform> = self
            .buffer
            .links()
            .into_iter()
            .filter(|l| l.kind == LinkKind::Static)
            .map(|l| StampedTransform {
                parent: l.parent,
                child: l.child,
                stamp: l.newest,
                transform: l.value,
            })
            .collect();
        match persist::save(path, &statics) {
            Ok(()) => {
                debug!(count = statics.len(), "static links saved");
                self.saved_statics =
                    statics.into_iter().map(|t| (t.child, (t.parent, t.transform))).collect();
            }
            Err(e) => warn!(error = %e, "static links not saved"),
        }
    }
}

/// Stores one update record; its child and, for a static link, its (parent, value); or why it
/// was refused.
fn store(buffer: &Buffer, record: &WireTransform) -> Result<(FrameName, Option<(FrameName, Se2)>), String> {
    let t = record.decode().map_err(|e| e.to_string())?;
    let child = t.child.clone();
    let stored = if record.is_static().map_err(|e| e.to_string())? {
        let link = (t.parent.clone(), t.transform);
        buffer.insert_static(t).map(|()| Some(link))
    } else {
        buffer.insert(t).map(|()| None)
    };
    stored.map(|link| (child, link)).map_err(|e| e.to_string())
}
