//! The server: the one thread that owns every iceoryx2 port of the daemon.
//!
//! Its loop drains update batches into the buffer, answers requests through the pure
//! [`handler`], publishes the pose streams that changed, and does its
//! housekeeping (dead-node cleanup, rates, idle streams, log of refusals and gaps) once a
//! second. When idle it spins for a bounded budget, then blocks on its wake-up event
//! (publishers and clients notify it) with a timeout, so an idle daemon costs about nothing and
//! a busy one answers in microseconds.
//!
//! No one peer holds the loop: every pass takes at most [`UPDATES_PER_PASS`] updates
//! and [`REQUESTS_PER_PASS`] requests, so a publisher sending flat out cannot delay answers,
//! housekeeping or a SIGTERM by more than one pass. Each pass ends by acknowledging to every
//! publisher what it took (see `Publisher`'s delivery contract). Static links are saved by a
//! saver thread ([`crate::saver`]); a static insert is answered once its generation is on disk.
//!
//! One daemon per root: the request service allows a single server, so a second daemon on the
//! same root is refused with [`ServeError::AlreadyServed`].

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use frametree::ipc::names::{self, Limits, Names, REQUESTS_IN_FLIGHT};
use frametree::wire::{
    self, Ack, PROTOCOL_VERSION, Record, Reply, Request, Status, StreamSample, UpdateHeader, WireTransform,
    persisted, update_flags,
};
use frametree::{Buffer, BufferConfig};
use iceoryx2::active_request::ActiveRequest;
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

use crate::handler::{self, Answer, Context, Effect};
use crate::ingest::{Event, Ingest, Rules, Sender};
use crate::persist::{self, StateError};
use crate::saver::Saver;
use crate::stats::Stats;
use crate::streams::Streams;

/// Updates one pass of the loop takes at most (whole batches: a pass takes at least one).
pub const UPDATES_PER_PASS: usize = 256;
/// Requests one pass of the loop answers at most.
pub const REQUESTS_PER_PASS: usize = 32;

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
    /// The rules of what goes into the tree (ownership, clock check, bounds).
    pub rules: Rules,
}

impl ServeOptions {
    /// The defaults for `root`: 10 s cache, no state file, 200 µs spin, default limits, 1 s
    /// housekeeping.
    pub fn new(root: &str) -> ServeOptions {
        ServeOptions {
            root: root.to_owned(),
            buffer: BufferConfig::default(),
            state: None,
            spin: Duration::from_micros(200),
            limits: Limits::default(),
            housekeeping: Duration::from_secs(1),
            rules: Rules::default(),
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

/// The port that acknowledges to one publisher.
struct AckPort {
    service: PubSubFactory<ipc::Service, Ack, ()>,
    publisher: Publisher<ipc::Service, Ack, ()>,
    /// When its liveness was last looked at outside housekeeping.
    checked: Option<Instant>,
}

type Active = ActiveRequest<ipc::Service, Request, (), [Record], Reply>;

/// An answer waiting until the statics of its generation are saved.
struct Waiting {
    generation: u64,
    active: Active,
    answer: Answer,
    client_id: u64,
    /// Where the persistence code goes: `reply.value` (insert) or `reply.stamps[0]`.
    in_value: bool,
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
    ingest: Ingest,
    /// The acknowledgement port of each publisher (`None`: it has no feedback service).
    acks: HashMap<u64, Option<AckPort>>,
    saver: Option<Saver>,
    /// The generation of the statics last handed to the saver.
    asked: u64,
    waiting: Vec<Waiting>,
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
        let buffer = Buffer::with_config(opts.buffer);
        let daemon_id = names::random_id();
        let mut ingest = Ingest::new(opts.rules, opts.buffer.cache_duration, daemon_id);
        if let Some(path) = &opts.state {
            let statics = persist::load(path)?;
            for (index, t) in statics.iter().enumerate() {
                buffer.insert_static(t.clone()).map_err(|error| StateError::Refused {
                    path: path.clone(),
                    index,
                    error,
                })?;
            }
            ingest.load_statics(&statics);
            // Refuse to start with a state file that cannot be written: every static stored
            // later would be lost at the next restart.
            persist::save(path, &statics)?;
            info!(count = statics.len(), path = %path.display(), "static links loaded");
        }
        let io = Io::create(&names, &limits)?;
        let core = Core {
            streams: Streams::new(limits.streams, daemon_id << 16),
            names,
            limits,
            buffer,
            stats: Stats::default(),
            stream_ports: HashMap::new(),
            clients: HashMap::new(),
            ingest,
            acks: HashMap::new(),
            saver: opts.state.map(Saver::spawn),
            asked: 0,
            waiting: Vec::new(),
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
            let mut budget = UPDATES_PER_PASS;
            let work =
                self.core.drain_updates(&self.io, &mut budget) + self.core.answer_requests(&self.io, budget);
            self.core.after_pass(&self.io);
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
        self.core.finish_saving(&self.io);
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
    /// Applies the batches that arrived while `budget` (updates) lasts, taken from it; the
    /// number of batches.
    fn drain_updates(&mut self, io: &Io, budget: &mut usize) -> usize {
        let (mut batches, mut stored) = (0, false);
        while *budget > 0 {
            let sample = match io.updates.receive() {
                Ok(Some(sample)) => sample,
                Ok(None) => break,
                Err(e) => {
                    warn!(error = ?e, "cannot receive updates");
                    break;
                }
            };
            *budget = budget.saturating_sub(sample.payload().len().max(1));
            batches += 1;
            // Copied out of the publisher's memory first, then checked, then used.
            let header: UpdateHeader = *sample.user_header();
            let records: Vec<WireTransform> = sample.payload().to_vec();
            drop(sample);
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
            let (now, wall) = (Instant::now(), frametree::Stamp::now().as_nanos());
            if !self.ingest.admit(&header, records.len(), wall) {
                if self.ingest.untracked == 1 || self.ingest.untracked.is_power_of_two() {
                    warn!(
                        publisher = format_args!("{:016x}", header.publisher_id),
                        refused = self.ingest.untracked,
                        "update batches refused: the publisher table is full"
                    );
                }
                continue;
            }
            self.open_acks(io, header.publisher_id);
            let gap = self.stats.on_batch(&header, records.len());
            if gap > 0 {
                debug!(publisher = header.publisher_id, lost = gap, "update batches lost");
            }
            let from =
                Sender { id: header.publisher_id, takeover: header.flags & update_flags::TAKEOVER != 0 };
            for record in &records {
                let outcome = self.store(from, record, wall);
                match &outcome {
                    Ok(child) => {
                        stored = true;
                        self.stats.on_stored(child, header.publisher_id, record.stamp_ns, now, wall);
                        self.streams.changed(child, header.sent_ns);
                    }
                    Err(why) => self.stats.on_refused(header.publisher_id, why),
                }
                self.ingest.settle(header.publisher_id, &outcome.map(|_| ()));
            }
        }
        if stored {
            // Whoever waits for a transform (`wait_for`) looks again.
            let _ = io.changed.notify();
        }
        batches
    }

    /// Stores one update record under the rules; its child, or why it was refused.
    fn store(&mut self, from: Sender, record: &WireTransform, wall: i64) -> Result<String, wire::Refusal> {
        let t = record.decode().map_err(wire::Refusal::Malformed)?;
        let child = t.child.to_string();
        let is_static = record.is_static().map_err(wire::Refusal::Malformed)?;
        let mut retried = false;
        loop {
            let stored = if is_static {
                self.ingest.static_link(&self.buffer, from, t.clone()).map(|_| ())
            } else {
                self.ingest.dynamic(&self.buffer, from, t.clone(), wall)
            };
            match stored {
                // The owner may have died since housekeeping last looked: look now, once.
                Err(wire::Refusal::NotOwner { owner_id, .. })
                    if !retried && self.publisher_died(owner_id) =>
                {
                    self.ingest.publisher_gone(owner_id, wall);
                    retried = true;
                }
                other => return other.map(|()| child),
            }
        }
    }

    /// Whether a publisher's process is gone (its acknowledgement service lost its
    /// subscriber, after a cleanup of that service's dead nodes). Looked at most every 100 ms
    /// per publisher, so contention cannot make the loop scan on every update.
    fn publisher_died(&mut self, publisher_id: u64) -> bool {
        let now = Instant::now();
        let Some(Some(port)) = self.acks.get_mut(&publisher_id) else { return false };
        if port.checked.is_some_and(|at| now.duration_since(at) < Duration::from_millis(100)) {
            return false;
        }
        port.checked = Some(now);
        port.service.try_cleanup_dead_nodes();
        port.service.dynamic_config().number_of_subscribers() == 0
    }

    /// Opens the acknowledgement port of a publisher heard from for the first time.
    fn open_acks(&mut self, io: &Io, publisher_id: u64) {
        if self.acks.contains_key(&publisher_id) {
            return;
        }
        if self.acks.len() >= self.limits.publishers * 4 {
            // Forget the ports of publishers no longer tracked.
            let ingest = &self.ingest;
            self.acks.retain(|id, _| ingest.knows(*id));
        }
        let port = (|| {
            let service = io
                .node
                .service_builder(&self.names.publisher_acks(publisher_id))
                .publish_subscribe::<Ack>()
                .open()
                .ok()?;
            let publisher = service.publisher_builder().create().ok()?;
            Some(AckPort { service, publisher, checked: None })
        })();
        if port.is_none() {
            debug!(publisher = format_args!("{publisher_id:016x}"), "a publisher without acknowledgements");
        }
        self.acks.insert(publisher_id, port);
    }

    /// The end of a pass: acknowledgements, saves, finished saves' answers, the log.
    fn after_pass(&mut self, io: &Io) {
        for (id, ack) in self.ingest.take_acks() {
            if let Some(Some(port)) = self.acks.get(&id) {
                let _ = port.publisher.send_copy(ack);
            }
        }
        if let Some(saver) = &self.saver {
            let generation = self.ingest.generation();
            if generation != self.asked {
                saver.save(generation, self.ingest.statics());
                self.asked = generation;
            }
            let finished = saver.finished();
            for (generation, result) in finished {
                self.saved(io, generation, &result);
            }
        }
        for event in self.ingest.take_events() {
            log_event(&event);
        }
    }

    /// A save finished: answer every request waiting for a generation it covers.
    fn saved(&mut self, io: &Io, generation: u64, result: &Result<(), String>) {
        match result {
            Ok(()) => debug!(generation, "static links saved"),
            Err(e) => {
                self.stats.totals.save_failures += 1;
                warn!(error = %e, "static links not saved");
            }
        }
        let code = if result.is_ok() { persisted::SAVED } else { persisted::FAILED };
        let (ready, still): (Vec<Waiting>, Vec<Waiting>) =
            std::mem::take(&mut self.waiting).into_iter().partition(|w| w.generation <= generation);
        self.waiting = still;
        for mut w in ready {
            if w.in_value {
                w.answer.reply.value = code;
            } else {
                w.answer.reply.stamps[0] = code as i64;
            }
            self.respond(io, w.active, &w.answer, w.client_id);
        }
    }

    /// Saves what is left and answers everyone still waiting (at shutdown).
    fn finish_saving(&mut self, io: &Io) {
        let Some(saver) = self.saver.take() else { return };
        let generation = self.ingest.generation();
        if generation != self.asked {
            saver.save(generation, self.ingest.statics());
        }
        for (generation, result) in saver.finish() {
            self.saved(io, generation, &result);
        }
    }

    /// Answers the requests that arrived, at most [`REQUESTS_PER_PASS`]; their number. Updates
    /// sent before a request are applied before it is answered while the pass's batch budget
    /// lasts, so a publisher in the same process usually sees its own updates (`flush` makes
    /// sure).
    fn answer_requests(&mut self, io: &Io, mut budget: usize) -> usize {
        let mut answered = 0;
        while answered < REQUESTS_PER_PASS {
            let active = match io.server.receive() {
                Ok(Some(active)) => active,
                Ok(None) => break,
                Err(e) => {
                    warn!(error = ?e, "cannot receive requests");
                    break;
                }
            };
            answered += 1;
            self.drain_updates(io, &mut budget);
            let req = *active.payload();
            let wall_ns = frametree::Stamp::now().as_nanos();
            let mut ctx = Context {
                buffer: &self.buffer,
                stats: &self.stats,
                streams: &mut self.streams,
                ingest: &mut self.ingest,
                wall_ns,
            };
            let mut answer = handler::handle(&mut ctx, &req);
            self.stats.totals.requests += 1;
            if answer.reply.status == Status::BadRequest as u8
                || answer.reply.status == Status::VersionMismatch as u8
            {
                self.stats.totals.bad_requests += 1;
                debug!(kind = req.kind, version = req.version, detail = answer.reply.detail, "bad request");
            }
            // Effects first: a client told of a new stream opens its ports at once.
            let mut wait_for_save = None;
            match &answer.effect {
                Effect::None => {}
                Effect::Stored { child, statics_changed } => {
                    self.streams.changed(child, 0);
                    let _ = io.changed.notify();
                    if *statics_changed {
                        wait_for_save = Some(true);
                    }
                }
                Effect::Removed { statics_changed } => {
                    self.streams.all_changed();
                    let _ = io.changed.notify();
                    if *statics_changed {
                        wait_for_save = Some(false);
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
            match wait_for_save {
                Some(in_value) if self.saver.is_some() => {
                    let generation = self.ingest.generation();
                    self.waiting.push(Waiting {
                        generation,
                        active,
                        answer,
                        client_id: req.client_id,
                        in_value,
                    });
                }
                _ => self.respond(io, active, &answer, req.client_id),
            }
        }
        answered
    }

    fn respond(&mut self, io: &Io, active: Active, answer: &Answer, client_id: u64) {
        let sent = active.loan_slice_uninit(answer.records.len()).map(|mut response| {
            *response.user_header_mut() = answer.reply;
            response.write_from_fn(|i| answer.records[i]).send()
        });
        if !matches!(sent, Ok(Ok(()))) {
            debug!(client = client_id, "the answer could not be sent (client gone?)");
        }
        drop(active);
        self.wake_client(io, client_id);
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
        // A publisher whose acknowledgement service lost its subscriber is gone: its links
        // are released (and shown as fed by a dead publisher).
        let wall = frametree::Stamp::now().as_nanos();
        let gone: Vec<u64> = self
            .ingest
            .publisher_ids()
            .into_iter()
            .filter(|id| match self.acks.get(id) {
                Some(Some(port)) => port.service.dynamic_config().number_of_subscribers() == 0,
                _ => false,
            })
            .collect();
        for id in gone {
            self.ingest.publisher_gone(id, wall);
            self.acks.remove(&id);
        }
        for event in self.ingest.take_events() {
            log_event(&event);
        }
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
}

/// Says once what changed in the tree's ownership and kinds.
fn log_event(event: &Event) {
    match event {
        Event::Owned { child, owner, from: None } => debug!(child, owner, "link owned"),
        Event::Owned { child, owner, from: Some(from) } => info!(child, owner, from, "link handed over"),
        Event::Contended { child, owner, contender } => {
            warn!(child, owner, contender, "updates refused: another publisher owns the link")
        }
        Event::Released { publisher, links } => {
            info!(publisher, links, "publisher gone: its links are released")
        }
        Event::Changed { child, what } => info!(child, what, "link changed"),
        Event::TimeJump { publisher, from, to, cleared } => warn!(
            publisher,
            from = %from,
            to = %to,
            cleared,
            "the publisher's clock jumped back: its dynamic history was cleared"
        ),
    }
}
