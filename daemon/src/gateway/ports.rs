//! The iceoryx2 side of the daemon, held by its gateway child: the services and ports it
//! creates at start (requests, updates, wake-ups, change announcements), those it opens on
//! demand (a client's wake-up, a publisher's acknowledgements, a pose stream), and the
//! liveness of peers seen through them.
//!
//! Every service the daemon owns admits exactly the ports it needs (see
//! [`frametree::ipc::names`]): the daemon is the only subscriber of the updates, the only
//! listener of its wake-up, the only server of the requests and the only publisher or
//! notifier of the answers it sends (changes, streams). Another process's port there is
//! refused by iceoryx2 when it is made, so no stranger can sit in the updates service
//! without reading and make every publisher's send wait. A service found made by someone
//! else with other limits, or a port of the daemon's already taken, stops the start with
//! [`ServeError::Admits`] or [`ServeError::Taken`].

use std::time::{Duration, Instant};

use frametree::ipc::domain;
use frametree::ipc::names::{self, Limits, Names, REQUESTS_IN_FLIGHT};
use frametree::wire::{self, Ack, Record, Reply, Request, StreamSample, UpdateHeader, WireTransform};
use iceoryx2::active_request::ActiveRequest;
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::notifier::NotifierCreateError;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server as RpcServer;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::builder::request_response::{
    RequestResponseOpenError, RequestResponseOpenOrCreateError,
};
use iceoryx2::service::messaging_pattern::MessagingPattern;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::service::port_factory::request_response::PortFactory as RpcFactory;
use iceoryx2::service::port_factory::server::ServerCreateError;
use tracing::{debug, warn};

use super::process::Gate;
use crate::server::{ServeError, ipc};

/// The room a new port's segments may need, at most.
const MIN_ROOM: u64 = 4 << 20;

type UpdatesFactory = PubSubFactory<domain::Service, [WireTransform], UpdateHeader>;

/// The ports the loop reads from (all used through `&self`).
pub(crate) struct Io {
    pub(crate) node: Node<domain::Service>,
    pub(crate) _rpc: RpcFactory<domain::Service, Request, (), [Record], Reply>,
    pub(crate) server: RpcServer<domain::Service, Request, (), [Record], Reply>,
    pub(crate) _updates: UpdatesFactory,
    pub(crate) updates: Subscriber<domain::Service, [WireTransform], UpdateHeader>,
    pub(crate) _wake: EventFactory<domain::Service>,
    /// Clients' wake-ups (and those of publishers of an older build).
    pub(crate) woken: Listener<domain::Service>,
    pub(crate) _updates_wake: EventFactory<domain::Service>,
    /// Publishers' wake-ups, after each batch.
    pub(crate) updates_woken: Listener<domain::Service>,
    pub(crate) changed_service: EventFactory<domain::Service>,
    pub(crate) changed: Notifier<domain::Service>,
}

/// The ports of one pose stream.
pub(crate) struct StreamPorts {
    pub(crate) service: PubSubFactory<domain::Service, StreamSample, ()>,
    pub(crate) publisher: Publisher<domain::Service, StreamSample, ()>,
    pub(crate) _wake_service: EventFactory<domain::Service>,
    pub(crate) wake: Notifier<domain::Service>,
    pub(crate) idle_since: Option<Instant>,
}

/// The port that acknowledges to one publisher.
pub(crate) struct AckPort {
    pub(crate) service: PubSubFactory<domain::Service, Ack, ()>,
    pub(crate) publisher: Publisher<domain::Service, Ack, ()>,
    /// When its liveness was last looked at outside housekeeping.
    pub(crate) checked: Option<Instant>,
}

/// A batch of updates handed out by the update subscriber.
pub(crate) type UpdateSample = iceoryx2::sample::Sample<domain::Service, [WireTransform], UpdateHeader>;

/// A request being answered.
pub(crate) type Active = ActiveRequest<domain::Service, Request, (), [Record], Reply>;

/// The notifier that wakes one client.
pub(crate) struct ClientWake {
    pub(crate) _service: EventFactory<domain::Service>,
    pub(crate) notifier: Notifier<domain::Service>,
}

impl Io {
    /// Opens the daemon's services and ports; with `recover`, after making them anew (see
    /// [`remove_daemon_services`]).
    pub(crate) fn create(names: &Names, limits: &Limits, recover: bool) -> Result<Io, ServeError> {
        let node = domain::node("frametree-daemon")?;
        if recover {
            remove_daemon_services(&node, names);
        } else {
            // The owner scrubbed a dead gateway's node and the daemon's services before this
            // one started (see `supervisor`); a daemon's first gateway, or one after a peer
            // died since, cleans up here what dead nodes still hold, before the ports are
            // opened, or the daemon's own ports could be refused as taken.
            let cleaned = node.blocking_cleanup_dead_nodes(Duration::from_millis(500));
            if cleaned.cleanups > 0 {
                debug!(cleaned = cleaned.cleanups, "dead nodes cleaned up before the ports are opened");
            }
        }
        let nodes = limits.nodes();
        // The request service allows one server: whoever holds it is the daemon of the root.
        let rpc = open_or_create(
            &node,
            names.rpc(),
            MessagingPattern::RequestResponse,
            "creating the request service",
            || {
                node.service_builder(&names.rpc())
                    .request_response::<Request, [Record]>()
                    .response_user_header::<Reply>()
                    .max_servers(names::DAEMON_ONLY)
                    .max_clients(limits.clients)
                    .max_nodes(nodes)
                    .max_active_requests_per_client(REQUESTS_IN_FLIGHT)
                    .max_response_buffer_size(limits.answer_chunks())
                    .max_loaned_requests(REQUESTS_IN_FLIGHT)
                    .enable_fire_and_forget_requests(false)
                    .open_or_create()
            },
        )?;
        admits(names.rpc(), "servers", rpc.static_config().max_servers())?;
        let server = match rpc
            .server_builder()
            // Sized once: a chunk of an answer each, as many as `answer_pool`; never grown.
            .initial_max_slice_len(wire::ANSWER_CHUNK)
            .allocation_strategy(AllocationStrategy::Static)
            .max_loaned_responses_per_request(limits.answer_chunks())
            .override_response_preallocation({
                let pool = limits.answer_pool();
                move |worst| worst.min(pool)
            })
            .create()
        {
            Ok(server) => server,
            Err(ServerCreateError::ExceedsMaxSupportedServers) => {
                return Err(ServeError::AlreadyServed { root: names.root().to_owned() });
            }
            Err(e) => return Err(ipc("creating the request server")(&e)),
        };
        let updates = open_or_create(
            &node,
            names.updates(),
            MessagingPattern::PublishSubscribe,
            "creating the update service",
            || {
                node.service_builder(&names.updates())
                    .publish_subscribe::<[WireTransform]>()
                    .user_header::<UpdateHeader>()
                    .max_publishers(limits.publishers)
                    .max_subscribers(names::DAEMON_ONLY)
                    .max_nodes(nodes)
                    .subscriber_max_buffer_size(limits.update_queue)
                    .subscriber_max_borrowed_samples(2)
                    .history_size(0)
                    .enable_safe_overflow(false)
                    .open_or_create()
            },
        )?;
        admits(names.updates(), "subscribers", updates.static_config().max_subscribers())?;
        let subscriber = match updates.subscriber_builder().buffer_size(limits.update_queue).create() {
            Ok(subscriber) => subscriber,
            Err(SubscriberCreateError::ExceedsMaxSupportedSubscribers) => {
                return Err(taken(names.updates(), "subscriber", &updates));
            }
            Err(e) => return Err(ipc("subscribing to updates")(&e)),
        };
        let (wake, woken) = wake_event(
            &node,
            names.daemon_wake(),
            limits.clients + limits.publishers,
            nodes,
            "listening for wake-ups",
        )?;
        let (updates_wake, updates_woken) = wake_event(
            &node,
            names.updates_wake(),
            limits.publishers,
            nodes,
            "listening for update wake-ups",
        )?;
        let changed_service = open_or_create(
            &node,
            names.changed(),
            MessagingPattern::Event,
            "creating the change event",
            || {
                node.service_builder(&names.changed())
                    .event()
                    .max_listeners(limits.clients)
                    .max_notifiers(names::DAEMON_ONLY)
                    .max_nodes(nodes)
                    .open_or_create()
            },
        )?;
        admits(names.changed(), "notifiers", changed_service.static_config().max_notifiers())?;
        let changed = match changed_service.notifier_builder().create() {
            Ok(notifier) => notifier,
            Err(NotifierCreateError::ExceedsMaxSupportedNotifiers) => {
                return Err(taken(names.changed(), "notifier", &changed_service));
            }
            Err(e) => return Err(ipc("notifying changes")(&e)),
        };
        Ok(Io {
            node,
            _rpc: rpc,
            server,
            _updates: updates,
            updates: subscriber,
            _wake: wake,
            woken,
            _updates_wake: updates_wake,
            updates_woken,
            changed_service,
            changed,
        })
    }
}

/// One of the daemon's wake-up events, for `notifiers` peers, and the daemon's listener on it:
/// the only one it admits (`listening` says what failed when it cannot be made).
fn wake_event(
    node: &Node<domain::Service>,
    name: ServiceName,
    notifiers: usize,
    nodes: usize,
    listening: &'static str,
) -> Result<(EventFactory<domain::Service>, Listener<domain::Service>), ServeError> {
    let event = open_or_create(node, name, MessagingPattern::Event, "creating a wake-up event", || {
        node.service_builder(&name)
            .event()
            .max_listeners(names::DAEMON_ONLY)
            .max_notifiers(notifiers)
            .max_nodes(nodes)
            .open_or_create()
    })?;
    admits(name, "listeners", event.static_config().max_listeners())?;
    match event.listener_builder().create() {
        Ok(listener) => Ok((event, listener)),
        Err(ListenerCreateError::ExceedsMaxSupportedListeners) => Err(taken(name, "listener", &event)),
        Err(e) => Err(ipc(listening)(&e)),
    }
}

/// Removes the daemon's own services (requests, updates, wake-ups, changes) by force, for a
/// gateway started after others died as they opened them: their files are damaged (iceoryx2
/// then fails, panics or faults on them, in its dead-node cleanup first of all), so they are
/// made anew. Processes attached to the old ones keep their mappings of removed files:
/// publishers reconnect when their sends fail (nothing reads the old queue), clients when
/// their requests go unanswered.
fn remove_daemon_services(node: &Node<domain::Service>, names: &Names) {
    for (name, pattern) in [
        (names.updates(), MessagingPattern::PublishSubscribe),
        (names.rpc(), MessagingPattern::RequestResponse),
        (names.daemon_wake(), MessagingPattern::Event),
        (names.updates_wake(), MessagingPattern::Event),
        (names.changed(), MessagingPattern::Event),
    ] {
        force_remove(node, &name, pattern, "a damaged service");
    }
}

/// Refuses a service that admits more ports of the daemon's kind than the daemon's one: it
/// was made by another process (or an older daemon) with other limits, so a stranger could
/// attach beside the daemon.
fn admits(service: ServiceName, ports: &'static str, found: usize) -> Result<(), ServeError> {
    if found == names::DAEMON_ONLY {
        return Ok(());
    }
    Err(ServeError::Admits { service: service.to_string(), ports, found })
}

/// The error of a port only the daemon may hold that another process holds already.
fn taken<F: PortFactory>(service: ServiceName, port: &'static str, factory: &F) -> ServeError {
    use iceoryx2::node::{NodeState, NodeView};
    let mut holders = Vec::new();
    let _ = factory.nodes(|state| {
        if let NodeState::Alive(view) = state
            && let Some(details) = view.details()
        {
            holders.push(format!("pid {} ({})", details.process_id(), details.name()));
        }
        CallbackProgression::Continue
    });
    let holders = if holders.is_empty() { "none alive".to_owned() } else { holders.join(", ") };
    ServeError::Taken { service: service.to_string(), port, holders }
}

impl Gate {
    /// Opens the acknowledgement port of a publisher heard from for the first time.
    pub(crate) fn open_acks(&mut self, publisher_id: u64) {
        if self.acks.contains_key(&publisher_id) {
            return;
        }
        if self.acks.len() >= self.limits.publishers * 4 {
            // Forget the ports of publishers that are gone (or never had one).
            self.acks.retain(|_, port| {
                port.as_ref().is_some_and(|p| p.service.dynamic_config().number_of_subscribers() > 0)
            });
        }
        if !self.room_for_ports() {
            return;
        }
        let port = (|| {
            let service = self
                .io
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
            let ack = self.acks_missing.get(&publisher_id).and_then(|&(_, ack)| ack);
            self.acks_missing.insert(publisher_id, (Instant::now(), ack));
        } else {
            self.acks_missing.remove(&publisher_id);
        }
        self.acks.insert(publisher_id, port);
        let acks = &self.acks;
        self.acks_missing.retain(|id, _| acks.contains_key(id));
    }

    /// Gives a publisher without an acknowledgement port its newest acknowledgement `ack`:
    /// opens the port again (at most every 100 ms; a publisher makes its service anew after a
    /// gateway died with a port in it, see `domain::scrub`) and sends it, or keeps it for the
    /// next try (the next acknowledgement, or housekeeping).
    pub(crate) fn retry_acks(&mut self, publisher_id: u64, ack: Option<Ack>) {
        let Some(entry) = self.acks_missing.get_mut(&publisher_id) else { return };
        entry.1 = ack.or(entry.1);
        if entry.0.elapsed() < Duration::from_millis(100) {
            return;
        }
        let ack = entry.1;
        self.acks.remove(&publisher_id);
        self.open_acks(publisher_id);
        if let (Some(Some(port)), Some(ack)) = (self.acks.get(&publisher_id), ack) {
            let _ = port.publisher.send_copy(ack);
        }
    }

    /// Whether a publisher's process is gone (its acknowledgement service lost its
    /// subscriber, after a cleanup of that service's dead nodes). Looked at most every 100 ms
    /// per publisher, so contention cannot make the loop scan on every update.
    pub(crate) fn publisher_died(&mut self, publisher_id: u64) -> bool {
        use iceoryx2::node::{NodeState, NodeView};
        let now = Instant::now();
        let own = *self.io.node.id();
        let Some(Some(port)) = self.acks.get_mut(&publisher_id) else { return false };
        if port.checked.is_some_and(|at| now.duration_since(at) < Duration::from_millis(100)) {
            return false;
        }
        port.checked = Some(now);
        port.service.try_cleanup_dead_nodes();
        if port.service.dynamic_config().number_of_subscribers() == 0 {
            return true;
        }
        // The subscriber left may be a dead process's that cannot be cleaned up (its files are
        // damaged): the publisher lives only while a live node other than ours is attached.
        let mut alive = false;
        let _ = port.service.nodes(|state| {
            if let NodeState::Alive(view) = state
                && *view.id() != own
            {
                alive = true;
            }
            CallbackProgression::Continue
        });
        !alive
    }

    /// Whether a publisher the owner asks about is gone: its acknowledgement service lost its
    /// subscriber, or no longer exists (a gateway started after the publisher's last batch
    /// opens its port first).
    pub(crate) fn publisher_gone(&mut self, publisher_id: u64) -> bool {
        if !self.acks.contains_key(&publisher_id) {
            self.open_acks(publisher_id);
        }
        match self.acks.get(&publisher_id) {
            Some(Some(_)) => self.publisher_died(publisher_id),
            Some(None) => {
                let name = self.names.publisher_acks(publisher_id);
                let exists = <domain::Service as iceoryx2::service::Service>::does_exist(
                    &name,
                    self.io.node.config(),
                    iceoryx2::service::messaging_pattern::MessagingPattern::PublishSubscribe,
                );
                // Forget the empty entry: the port is opened again if the publisher is heard from.
                self.acks.remove(&publisher_id);
                matches!(exists, Ok(false))
            }
            // No room for its port: say nothing.
            None => false,
        }
    }

    pub(crate) fn wake_client(&mut self, client_id: u64) {
        if !self.clients.contains_key(&client_id) && self.clients.len() >= self.limits.clients * 2 {
            // Ids from clients long gone (or made up): forget those that cannot be woken.
            self.clients.retain(|_, wake| wake.is_some());
        }
        let (io, names) = (&self.io, &self.names);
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

    /// Whether the runtime directory has room for the segments of new ports. iceoryx2 writes
    /// a new segment right after sizing it, and a write to a full tmpfs is a SIGBUS: a new
    /// stream or acknowledgement port is refused instead (said once per shortage).
    pub(crate) fn room_for_ports(&mut self) -> bool {
        let free = domain::free_bytes(&domain::runtime_dir()).unwrap_or(u64::MAX);
        let room = free >= MIN_ROOM;
        if !room && !self.short_of_room {
            warn!(free, needed = MIN_ROOM, dir = %domain::runtime_dir().display(), "the runtime directory is (nearly) full: new streams and publishers' acknowledgements are refused until it has room");
        }
        self.short_of_room = !room;
        room
    }

    /// Creates the ports of a new stream; whether it could.
    pub(crate) fn create_stream(&mut self, id: u64) -> bool {
        if !self.room_for_ports() {
            return false;
        }
        let made = (|| -> Result<StreamPorts, ServeError> {
            let service = self
                .io
                .node
                .service_builder(&self.names.stream(id))
                .publish_subscribe::<StreamSample>()
                .max_publishers(names::DAEMON_ONLY)
                .max_subscribers(self.limits.stream_subscribers)
                .max_nodes(self.limits.nodes())
                .history_size(1)
                .subscriber_max_buffer_size(4)
                .enable_safe_overflow(true)
                .open_or_create()
                .map_err(|e| ipc("creating a stream")(&e))?;
            admits(self.names.stream(id), "publishers", service.static_config().max_publishers())?;
            let publisher =
                service.publisher_builder().create().map_err(|e| ipc("publishing a stream")(&e))?;
            let wake_service = self
                .io
                .node
                .service_builder(&self.names.stream_wake(id))
                .event()
                .max_listeners(self.limits.stream_subscribers)
                .max_notifiers(names::DAEMON_ONLY)
                .max_nodes(self.limits.nodes())
                .open_or_create()
                .map_err(|e| ipc("creating a stream event")(&e))?;
            admits(self.names.stream_wake(id), "notifiers", wake_service.static_config().max_notifiers())?;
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
                false
            }
        }
    }
}

/// How long a service that another process is making or removing at this moment (iceoryx2's
/// "hangs in creation", "in flux": a client dropping its last handle of a service as the daemon
/// restarts) is tried again before the start fails.
const SERVICE_IN_FLUX: Duration = Duration::from_secs(2);

/// Opens or creates the daemon's service `name` with `open`, again while another process makes
/// or removes it.
///
/// A service that "hangs in creation" (found half-made for iceoryx2's whole creation timeout,
/// 1 s) was left half-removed: a process killed while it cleaned up a dead node's services
/// (another root's daemon, say) removed its dynamic config and not its static one, and nobody
/// ever finishes it. Only a gateway of this root makes the daemon's services, so it removes
/// that one, once, and makes it anew.
fn open_or_create<S, E: InFlux + std::fmt::Display>(
    node: &Node<domain::Service>,
    name: ServiceName,
    pattern: MessagingPattern,
    what: &'static str,
    mut open: impl FnMut() -> Result<S, E>,
) -> Result<S, ServeError> {
    let mut deadline = Instant::now() + SERVICE_IN_FLUX;
    let mut removed = false;
    loop {
        match open() {
            Ok(service) => return Ok(service),
            Err(e) if e.in_flux() && Instant::now() < deadline => {
                if e.hangs_in_creation() && !removed {
                    force_remove(node, &name, pattern, "a service left half-removed");
                    removed = true;
                    deadline = Instant::now() + SERVICE_IN_FLUX;
                }
                std::thread::sleep(Duration::from_millis(10))
            }
            Err(e) => return Err(ipc(what)(&e)),
        }
    }
}

/// Removes the daemon's service `name` (its static and dynamic configs and what its ports left),
/// to be made anew; `why` says what was wrong with it in the log.
fn force_remove(node: &Node<domain::Service>, name: &ServiceName, pattern: MessagingPattern, why: &str) {
    // SAFETY: the daemon's own services, whose only server, subscriber, listener and notifier
    // is the gateway; the peers' ports are left on the removed files.
    match unsafe { node.force_remove_service(name, pattern) } {
        Ok(true) => warn!(service = %name, "{why}: removed, to be made anew"),
        Ok(false) => {}
        Err(e) => warn!(service = %name, error = %e, "{why}: cannot be removed"),
    }
}

/// An error of iceoryx2's `open_or_create` that passes once another process is done making or
/// removing the service.
trait InFlux {
    fn in_flux(&self) -> bool;
    /// Whether the service's files were found half-made (or half-removed) for iceoryx2's whole
    /// creation timeout.
    fn hangs_in_creation(&self) -> bool;
}

impl InFlux for EventOpenOrCreateError {
    fn in_flux(&self) -> bool {
        matches!(self, Self::SystemInFlux | Self::EventOpenError(EventOpenError::HangsInCreation))
    }

    fn hangs_in_creation(&self) -> bool {
        matches!(self, Self::EventOpenError(EventOpenError::HangsInCreation))
    }
}

impl InFlux for PublishSubscribeOpenOrCreateError {
    fn in_flux(&self) -> bool {
        matches!(
            self,
            Self::SystemInFlux
                | Self::PublishSubscribeOpenError(
                    PublishSubscribeOpenError::HangsInCreation
                        | PublishSubscribeOpenError::IsMarkedForDestruction
                )
        )
    }

    fn hangs_in_creation(&self) -> bool {
        matches!(self, Self::PublishSubscribeOpenError(PublishSubscribeOpenError::HangsInCreation))
    }
}

impl InFlux for RequestResponseOpenOrCreateError {
    fn in_flux(&self) -> bool {
        matches!(
            self,
            Self::SystemInFlux | Self::RequestResponseOpenError(RequestResponseOpenError::HangsInCreation)
        )
    }

    fn hangs_in_creation(&self) -> bool {
        matches!(self, Self::RequestResponseOpenError(RequestResponseOpenError::HangsInCreation))
    }
}
