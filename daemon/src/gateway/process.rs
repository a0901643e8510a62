//! The gateway child's loop (`frametree __gateway`, started by the daemon, never by hand): it
//! holds every iceoryx2 port of the daemon, copies each update batch and request out of
//! shared memory into a message to the owner, and sends out what the owner answers
//! (responses, acknowledgements, stream samples, wake-ups).
//!
//! The requests that only read the tree (lookups, `can_lookup`, chains) it answers itself,
//! from the owner's mirror mapped read-only ([`reads`], the owner's own code):
//! one hop, as a one-process daemon had. It does so only when the owner has handled every
//! batch and request forwarded before ([`ToGateway::Caught`]), so a client still sees the
//! updates sent before its request; otherwise, and before the mirror is made, it forwards
//! them. What it answered it reports to the owner ([`ToOwner::Answered`]), whose counters
//! stay true.
//!
//! With a coalescing time (`serve --coalesce-ms`, [`Hold`]) it holds the batches that come
//! within it after a forward and stops listening to publishers' wake-ups (their own event,
//! apart from clients') until the hold ends.
//!
//! It keeps no state of the tree: when it dies (a damaged iceoryx2 file can make iceoryx2
//! panic or fault in here), the owner starts another and loses only what was in flight.
//! It ends when the owner's end of the channel closes, and ignores SIGINT and SIGTERM (the
//! owner decides when it stops; a dying owner takes it along with `PR_SET_PDEATHSIG`).

use std::collections::{HashMap, VecDeque};
use std::time::{Duration, Instant};

use frametree::ipc::domain;
use frametree::ipc::names::{Limits, Names};
use frametree::mirror::MirrorReader;
use frametree::wire::{self, Ack, Record, Reply, Status};
use iceoryx2::port::ReceiveError;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use tracing::{debug, info, warn};

use super::bundle;
use super::channel::{Channel, MAX_MESSAGE, Received};
use super::health;
use super::hold::Hold;
use super::message::{Before, FailKind, ToGateway, ToOwner};
use super::ports::{AckPort, Active, ClientWake, Io, StreamPorts, UpdateSample};
use super::spin::Spin;
use crate::handler::Answer;
use crate::reads;
use crate::server::{REQUESTS_PER_PASS, ServeError, UPDATES_PER_PASS};

/// The environment variable that carries the channel's descriptor to the child.
pub const FD_ENV: &str = "FRAMETREE_GATEWAY_FD";

/// The environment variable that carries the lazy channel's descriptor: the owner's messages
/// that nobody waits for (acknowledgements, the count of what it handled), which the gateway
/// reads on each pass without waking for them.
pub const LAZY_FD_ENV: &str = "FRAMETREE_GATEWAY_LAZY_FD";

/// The longest the gateway blocks while the owner may have left messages in the lazy channel
/// (it has not said yet that it handled everything forwarded): longer than a 100 Hz
/// publisher's period, so that its next batch, not this wait, wakes the gateway.
pub const LAZY_WAIT: Duration = Duration::from_millis(20);

/// The longest the gateway goes without housekeeping (and a tick to the owner).
const PERIOD: Duration = Duration::from_secs(1);

/// The longest housekeeping goes without looking for dead processes.
const CLEANUP_EVERY: Duration = Duration::from_secs(30);

/// Messages from the owner handled per pass at most (whole bundles: one at least).
const MESSAGES_PER_PASS: usize = 256;

/// A request whose answer is being received from the owner, chunk by chunk.
struct Pending {
    active: Active,
    chunks: Vec<(Reply, Vec<Record>)>,
}

/// The gateway's state.
pub(crate) struct Gate {
    pub(crate) io: Io,
    pub(crate) names: Names,
    pub(crate) limits: Limits,
    channel: Channel,
    /// The owner's messages that nobody waits for: read on each pass, never waited on.
    lazy: Channel,
    pub(crate) stream_ports: HashMap<u64, StreamPorts>,
    pub(crate) clients: HashMap<u64, Option<ClientWake>>,
    /// The acknowledgement port of each publisher (`None`: it has no feedback service).
    pub(crate) acks: HashMap<u64, Option<AckPort>>,
    /// Publishers heard from whose acknowledgement port could not be opened: when it was
    /// last tried, and the newest acknowledgement it could not be given.
    pub(crate) acks_missing: HashMap<u64, (Instant, Option<Ack>)>,
    pending: HashMap<u64, Pending>,
    next_token: u64,
    /// Update batches handed out by iceoryx2, not forwarded yet (see `take_turns`).
    taken: VecDeque<UpdateSample>,
    /// The runtime directory was found (nearly) full, as last logged.
    pub(crate) short_of_room: bool,
    dir_watch: domain::DirWatch,
    next_cleanup: Instant,
    /// Dead processes whose resources could not be removed, as last logged.
    cleanup_failures: u64,
    /// When the acknowledgement ports were last looked at for dead publishers.
    swept: Option<Instant>,
    /// Whether iceoryx2's dead-node cleanup may run: not in a gateway started to recover
    /// from damaged files, which that cleanup reads first.
    cleanup: bool,
    counts: Counts,
    buf: Vec<u8>,
    /// The owner's mirror, read-only, once the owner said it is made (`None` again when it
    /// cannot be read).
    mirror: Option<MirrorReader>,
    /// Batches and requests forwarded to the owner.
    forwarded: u64,
    /// Of them, handled by the owner (as it last said).
    caught: u64,
    /// When the last request was forwarded: the loop spins for the owner's answer until
    /// `await_limit` after it (a client waits for it; nobody waits for a batch's
    /// acknowledgement, which the owner's message wakes the loop for).
    asked_at: Instant,
    await_limit: Duration,
    /// Whether update batches wait for others now (`serve --coalesce-ms`).
    hold: Hold,
    /// A service of the daemon was found that new peers cannot open (see [`health`]): the
    /// loop ends, so that the owner starts a gateway that makes it anew.
    damaged: bool,
}

#[derive(Default)]
struct Counts {
    cleaned: u64,
    answers_refused: u64,
    dropped: u64,
    /// Requests answered from the mirror, not reported yet.
    requests: u64,
    /// Of them, malformed.
    bad_requests: u64,
}

/// Why the gateway ended.
#[derive(Debug, thiserror::Error)]
pub enum GatewayError {
    /// It was not started by the daemon (no channel descriptor).
    #[error("`frametree __gateway` is started by `frametree serve`, not by hand ({FD_ENV} is not set)")]
    NoChannel,
    /// Its ports could not be opened (the owner was told why).
    #[error(transparent)]
    Serve(#[from] ServeError),
}

/// How the gateway's loop paces itself.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Pace {
    /// How long it spins for more work before it blocks.
    pub spin: Duration,
    /// How long update batches wait after a forward, at most, so that those arriving
    /// meanwhile go together (zero: each goes as it comes). A request forwards every batch
    /// that came before it at once, so a client still sees them.
    pub coalesce: Duration,
}

/// Runs the gateway of `root` with `limits`, on the channel its owner handed down, until the
/// owner closes it.
///
/// # Errors
/// [`GatewayError`].
pub fn run(root: &str, limits: Limits, pace: Pace, recover: bool) -> Result<(), GatewayError> {
    let fd_of = |name: &str| -> Result<i32, GatewayError> {
        std::env::var(name).ok().and_then(|v| v.parse().ok()).ok_or(GatewayError::NoChannel)
    };
    let (fd, lazy_fd) = (fd_of(FD_ENV)?, fd_of(LAZY_FD_ENV)?);
    // SAFETY: the owner made these descriptors SEQPACKET sockets for us alone.
    let (channel, lazy) = unsafe { (Channel::from_raw(fd), Channel::from_raw(lazy_fd)) };
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: ignoring a signal has no preconditions.
        unsafe { libc::signal(signal, libc::SIG_IGN) };
    }
    let opened = Names::new(root)
        .map_err(ServeError::from)
        .and_then(|names| Ok((Io::create(&names, &limits, recover)?, names)));
    let (io, names) = match opened {
        Ok(opened) => opened,
        Err(e) => {
            let kind = match e {
                ServeError::AlreadyServed { .. } => FailKind::AlreadyServed,
                _ => FailKind::Other,
            };
            let failed = ToOwner::Failed { kind, text: e.to_string() };
            let _ = channel.send(&failed.encode().parts(), true);
            return Err(e.into());
        }
    };
    let _ = channel.send(&ToOwner::Ready.encode().parts(), true);
    let dir = domain::runtime_dir();
    let mut gate = Gate {
        io,
        names,
        limits,
        channel,
        lazy,
        stream_ports: HashMap::new(),
        clients: HashMap::new(),
        acks: HashMap::new(),
        acks_missing: HashMap::new(),
        pending: HashMap::new(),
        next_token: 1,
        taken: VecDeque::new(),
        short_of_room: false,
        dir_watch: domain::DirWatch::new(&dir),
        next_cleanup: Instant::now(),
        cleanup_failures: 0,
        swept: None,
        cleanup: !recover,
        counts: Counts::default(),
        buf: Vec::with_capacity(MAX_MESSAGE),
        mirror: None,
        forwarded: 0,
        caught: 0,
        asked_at: Instant::now(),
        await_limit: pace.spin,
        hold: Hold::new(pace.coalesce),
        damaged: false,
    };
    gate.serve(Spin::new(pace.spin));
    Ok(())
}

impl Gate {
    /// The loop: until the owner's end closes.
    fn serve(&mut self, mut spin: Spin) {
        let mut next_housekeeping = Instant::now();
        // Whether the last pass went on spinning: a pass with nothing to do spins only then,
        // so a housekeeping wake-up costs one pass.
        let mut spinning = false;
        loop {
            // The owner's messages first: a request that comes after a batch is answered from
            // the mirror once the owner's count (in the lazy channel) says the batch is in.
            // The lazy channel holds the owner's answers to what was forwarded (and change
            // notices nobody waits for): looked at while something forwarded is unanswered, and
            // at housekeeping; not in the passes of a client's lookups, which the gateway
            // answers itself.
            let lazy_due = self.forwarded != self.caught || Instant::now() >= next_housekeeping;
            let messages = match self.owner_messages(lazy_due) {
                Some(n) => n,
                None => {
                    spin.tally().log("gateway");
                    return;
                }
            };
            let holding = self.hold.holding(Instant::now());
            let mut work = if holding { 0 } else { self.forward_updates(UPDATES_PER_PASS) };
            let requests = self.forward_requests();
            work += requests + messages;
            // Nothing left that a budget kept for the next pass.
            let drained =
                self.taken.is_empty() && requests < REQUESTS_PER_PASS && messages < MESSAGES_PER_PASS;
            let now = Instant::now();
            if now >= next_housekeeping {
                self.housekeeping(now);
                next_housekeeping = now + PERIOD;
                if self.damaged {
                    spin.tally().log("gateway");
                    return;
                }
            }
            if self.awaiting() {
                // The owner's answer to a request comes within microseconds: caught spinning,
                // it costs the gateway no wake-up and the client no wait for one.
                if work == 0 {
                    std::thread::yield_now();
                }
                continue;
            }
            spinning = if work > 0 && drained {
                spin.after_drained()
            } else {
                (work > 0 || spinning) && spin.after_pass(work > 0)
            };
            if spinning {
                continue;
            }
            let now = Instant::now();
            let mut wait = next_housekeeping.saturating_duration_since(now);
            // While batches wait, publishers' wake-ups are not listened to: the hold's end is,
            // and the lazy channel is read then.
            let holding = self.hold.holding(now);
            if let Some(left) = self.hold.wait_limit(now) {
                wait = wait.min(left);
            } else if self.forwarded != self.caught {
                // The owner's acknowledgements may be waiting in the lazy channel.
                wait = wait.min(LAZY_WAIT);
            }
            // SAFETY: the listeners' descriptors, only polled while the listeners live.
            let (woken, updates_woken) = unsafe {
                (
                    self.io.woken.file_descriptor().native_handle(),
                    self.io.updates_woken.file_descriptor().native_handle(),
                )
            };
            let ready = self.channel.wait([Some(woken), (!holding).then_some(updates_woken)], false, wait);
            // Clients and publishers notify it: the notifications only say "look".
            if ready.others[0] {
                let _ = self.io.woken.try_wait(|_| {});
            }
            if ready.others[1] {
                let _ = self.io.updates_woken.try_wait(|_| {});
            }
            // Only publishers' and clients' news says whether a spin would have paid: the
            // owner's answer to a batch comes after every batch, and nobody waits for it.
            spin.woken(ready.others[0] || ready.others[1]);
        }
    }

    /// Whether the owner has not yet answered a request forwarded just now.
    fn awaiting(&self) -> bool {
        !self.pending.is_empty() && self.asked_at.elapsed() < self.await_limit
    }

    /// Sends a batch or a request to the owner, counted as forwarded.
    fn forward(&mut self, message: &ToOwner) {
        self.send(message);
        self.forwarded += 1;
    }

    fn send(&mut self, message: &ToOwner) {
        // Blocks while the owner's queue is full: publishers then wait, as they do for a
        // busy daemon. The owner never blocks on the gateway, so this cannot deadlock.
        if let Err(e) = self.channel.send(&message.encode().parts(), true) {
            debug!(error = %e, "the owner is gone");
        }
    }

    /// Forwards the batches that arrived while `budget` (updates) lasts; their number.
    fn forward_updates(&mut self, mut budget: usize) -> usize {
        let mut batches = 0;
        self.take_turns();
        while budget > 0 {
            let Some(sample) = self.taken.pop_front() else { break };
            budget = budget.saturating_sub(sample.payload().len().max(1));
            batches += 1;
            // Copied out of the publisher's memory first; the owner checks and uses the copy.
            let header = *sample.user_header();
            let records = sample.payload().to_vec();
            drop(sample);
            // The publisher's slot is free again: it queues behind the others.
            self.take_turns();
            let message = ToOwner::Batch { header, records };
            if message.encode().parts().iter().map(|p| p.len()).sum::<usize>() > MAX_MESSAGE {
                self.counts.dropped += 1;
                warn!(
                    publisher = format_args!("{:016x}", header.publisher_id),
                    "an update batch too large for the daemon dropped"
                );
                continue;
            }
            if !self.acks.contains_key(&header.publisher_id) {
                // A new publisher may take over the links of one that died: say first who did.
                self.sweep_publishers();
                self.open_acks(header.publisher_id);
            }
            self.forward(&message);
        }
        if batches > 0 {
            // `take_turns` ran after the last batch taken: none left means iceoryx2 had none.
            let now = Instant::now();
            self.hold.forwarded(now, self.taken.is_empty());
            if self.hold.holding(now) {
                // The hold's end looks at the queue: the wake-ups of those that came are spent.
                let _ = self.io.updates_woken.try_wait(|_| {});
            }
        }
        batches
    }

    /// Takes every batch iceoryx2 hands out now into the queue of batches to forward.
    ///
    /// Publishers in turn: iceoryx2 hands out the first publisher's batches first, but skips a
    /// publisher while the gateway holds as many of its batches as the subscriber may borrow;
    /// so holding what it handed out and forwarding it in arrival order serves every publisher
    /// in turn, however fast one of them sends.
    fn take_turns(&mut self) {
        loop {
            match self.io.updates.receive() {
                Ok(Some(sample)) => self.taken.push_back(sample),
                Ok(None) | Err(ReceiveError::ExceedsMaxBorrows) => return,
                Err(e) => {
                    warn!(error = ?e, "cannot receive updates");
                    return;
                }
            }
        }
    }

    /// Forwards the requests that arrived, at most [`REQUESTS_PER_PASS`], each after the
    /// updates that arrived before it (so a publisher in the same process sees its own
    /// updates); their number.
    fn forward_requests(&mut self) -> usize {
        let mut forwarded = 0;
        let mut budget = UPDATES_PER_PASS;
        while forwarded < REQUESTS_PER_PASS {
            let active = match self.io.server.receive() {
                Ok(Some(active)) => active,
                Ok(None) => break,
                Err(e) => {
                    warn!(error = ?e, "cannot receive requests");
                    break;
                }
            };
            forwarded += 1;
            let before = self.forward_updates(budget);
            budget = budget.saturating_sub(before);
            let request = *active.payload();
            let active = match self.answer_here(active, &request) {
                Some(active) => active,
                None => continue,
            };
            // Before a request the owner answers, the counts of those answered here: a
            // `Stats` request counts them all.
            self.report_answered();
            let token = self.next_token;
            self.next_token += 1;
            self.pending.insert(token, Pending { active, chunks: Vec::new() });
            self.forward(&ToOwner::Request { token, request });
            self.asked_at = Instant::now();
        }
        forwarded
    }

    /// Answers `request` from the mirror if it only reads the tree and the mirror holds
    /// everything forwarded before it; else hands `active` back, to be forwarded.
    fn answer_here(&mut self, active: Active, request: &wire::Request) -> Option<Active> {
        let Some(mirror) = self.mirror.as_mut().filter(|_| self.forwarded == self.caught) else {
            return Some(active);
        };
        let answer: Answer = match reads::answer(mirror, request) {
            None => return Some(active),
            Some(Ok(answer)) => answer,
            Some(Err(e)) => {
                // The owner stopped or died (or its mirror is broken): it answers, if it can.
                debug!(error = %e, "the mirror cannot be read: requests go to the owner");
                self.mirror = None;
                return Some(active);
            }
        };
        self.counts.requests += 1;
        if answer.reply.status == Status::BadRequest as u8 {
            self.counts.bad_requests += 1;
            debug!(kind = request.kind, detail = answer.reply.detail, "bad request");
        }
        let chunks =
            answer.reply.chunks(&answer.records).map(|(reply, part)| (reply, part.to_vec())).collect();
        self.respond(Pending { active, chunks }, Before::Nothing, request.client_id);
        None
    }

    /// Tells the owner how many requests were answered here since it was last told.
    fn report_answered(&mut self) {
        let (requests, bad_requests) = (self.counts.requests, self.counts.bad_requests);
        if requests > 0 {
            (self.counts.requests, self.counts.bad_requests) = (0, 0);
            self.send(&ToOwner::Answered { requests, bad_requests });
        }
    }

    /// Handles what the owner sent (bundles of messages, see [`bundle`]); their number, or
    /// `None` when the owner is gone.
    fn owner_messages(&mut self, lazy_due: bool) -> Option<usize> {
        let mut handled = 0;
        let mut buf = std::mem::take(&mut self.buf);
        // The lazy channel first: what is in it was sent before what the other holds now.
        let channels: &[bool] = if lazy_due { &[true, false] } else { &[false] };
        for &lazy in channels {
            while handled < MESSAGES_PER_PASS {
                let channel = if lazy { &self.lazy } else { &self.channel };
                match channel.recv(&mut buf) {
                    Received::Message(len) => {
                        for message in bundle::split(&buf[..len.min(buf.len())]) {
                            handled += 1;
                            match message.map(ToGateway::decode) {
                                Ok(Some(message)) => self.handle(message),
                                Ok(None) => warn!(len, "a message of the owner not understood"),
                                Err(left) => warn!(left, "the end of a bundle of the owner's messages cut"),
                            }
                        }
                    }
                    Received::Empty => break,
                    Received::Closed => {
                        self.buf = buf;
                        return None;
                    }
                }
            }
        }
        self.buf = buf;
        Some(handled)
    }

    fn handle(&mut self, message: ToGateway) {
        match message {
            ToGateway::Respond { token, client_id, before, last, reply, records } => {
                let Some(pending) = self.pending.get_mut(&token) else { return };
                pending.chunks.push((reply, records));
                if last && let Some(pending) = self.pending.remove(&token) {
                    self.respond(pending, before, client_id);
                }
            }
            ToGateway::Ack { publisher_id, ack } => match self.acks.get(&publisher_id) {
                Some(Some(port)) => {
                    let _ = port.publisher.send_copy(ack);
                }
                Some(None) => self.retry_acks(publisher_id, Some(ack)),
                None => {}
            },
            ToGateway::Stream { id, sample } => {
                if let Some(ports) = self.stream_ports.get(&id) {
                    if let Err(e) = ports.publisher.send_copy(sample) {
                        debug!(stream = id, error = ?e, "cannot publish a stream sample");
                    }
                    let _ = ports.wake.notify();
                }
            }
            ToGateway::Changed => {
                // Nobody waits for a transform most of the time: no notice to go through.
                if self.io.changed_service.dynamic_config().number_of_listeners() > 0 {
                    let _ = self.io.changed.notify();
                }
            }
            ToGateway::CheckPublisher(id) => {
                if self.publisher_gone(id) {
                    self.acks.remove(&id);
                    self.send(&ToOwner::PublisherGone(id));
                }
            }
            ToGateway::OpenStream(id) => {
                if !self.stream_ports.contains_key(&id) && !self.create_stream(id) {
                    self.send(&ToOwner::StreamClosed(id));
                }
            }
            // The two channels' bundles may be read out of their order: the count only grows.
            ToGateway::Caught(n) => self.caught = self.caught.max(n),
            ToGateway::Mirror => match MirrorReader::open(&self.names.mirror_path()) {
                Ok(mirror) => self.mirror = Some(mirror),
                Err(e) => warn!(error = %e, "cannot read the mirror: every request goes to the owner"),
            },
        }
    }

    /// Sends an answer whose chunks are all in. Every response is loaned before the first is
    /// sent, so an answer goes whole or not at all; when the answer memory (sized once, at
    /// start) is taken by other clients' unread answers, the client gets `Exhausted` instead.
    fn respond(&mut self, mut pending: Pending, before: Before, client_id: u64) {
        match before {
            Before::Nothing => {}
            Before::NewStream(id) => {
                if !self.create_stream(id) {
                    pending.chunks = vec![(Reply::status(Status::Exhausted), Vec::new())];
                    self.send(&ToOwner::StreamClosed(id));
                }
            }
            Before::JoinStream(id) => {
                // Deliver the stream's history (its current pose) to the new subscriber.
                if let Some(ports) = self.stream_ports.get(&id) {
                    let _ = ports.publisher.update_connections();
                    let _ = ports.wake.notify();
                }
            }
        }
        let active = pending.active;
        let records: usize = pending.chunks.iter().map(|c| c.1.len()).sum();
        let mut loans = Vec::with_capacity(pending.chunks.len());
        for (reply, part) in &pending.chunks {
            match active.loan_slice_uninit(part.len()) {
                Ok(mut response) => {
                    *response.user_header_mut() = *reply;
                    loans.push(response.write_from_fn(|i| part[i]));
                }
                Err(e) => {
                    loans.clear();
                    self.counts.answers_refused += 1;
                    warn!(client = client_id, records, error = ?e, "no answer memory left: the client is told Exhausted");
                    let refusal =
                        Reply { detail: wire::EXHAUSTED_ANSWER_MEMORY, ..Reply::status(Status::Exhausted) };
                    if let Ok(mut response) = active.loan_slice_uninit(0) {
                        *response.user_header_mut() = refusal;
                        let _ = response.write_from_fn(|_| Record::default()).send();
                    }
                    break;
                }
            }
        }
        for response in loans {
            if response.send().is_err() {
                debug!(client = client_id, "the answer could not be sent (client gone?)");
                break;
            }
        }
        drop(active);
        self.wake_client(client_id);
    }

    /// Tells the owner of every publisher whose acknowledgement service lost its subscriber
    /// (at most every 100 ms).
    fn sweep_publishers(&mut self) {
        let now = Instant::now();
        if self.swept.is_some_and(|at| now.duration_since(at) < Duration::from_millis(100)) {
            return;
        }
        self.swept = Some(now);
        let ids: Vec<u64> = self.acks.keys().copied().collect();
        for id in ids {
            if self.publisher_died(id) {
                self.acks.remove(&id);
                self.send(&ToOwner::PublisherGone(id));
            }
        }
    }

    fn housekeeping(&mut self, now: Instant) {
        // Acknowledgements that found no port: tried again (the publisher may have made its
        // service anew since).
        let missing: Vec<(u64, Option<Ack>)> = self
            .acks_missing
            .iter()
            .filter(|(_, (_, ack))| ack.is_some())
            .map(|(&id, &(_, ack))| (id, ack))
            .collect();
        for (id, ack) in missing {
            self.retry_acks(id, ack);
        }
        // What appeared or ended in the runtime directory since (see `domain::DirWatch`):
        // iceoryx2 makes its files 0666 (see `domain::tighten`), so what peers made is
        // tightened; a process that ends closes its node's lock file, so dead nodes are looked
        // for then, and once every CLEANUP_EVERY whatever the watch said.
        let seen = self.dir_watch.take();
        if seen.made || seen.closed {
            let damage = health::damaged_service(&self.io.node, &self.names)
                .map(|why| format!("a service of the daemon cannot be opened by new peers ({why})"))
                .or_else(|| {
                    health::no_new_node().map(|why| format!("no new iceoryx2 node can be made ({why})"))
                });
            if let Some(damage) = damage {
                warn!("{damage}: this gateway ends, the next makes the daemon's files anew");
                self.damaged = true;
                return;
            }
            // The check's own node made and removed files: not news for the next housekeeping.
            let _ = self.dir_watch.take();
        }
        let dir = domain::runtime_dir();
        if seen.made {
            domain::tighten(&dir);
        }
        if self.cleanup && (seen.made || seen.closed || now >= self.next_cleanup) {
            self.next_cleanup = now + CLEANUP_EVERY;
            // A daemon that ended closed its mirror: another root's, killed, left it behind.
            for (path, bytes) in domain::collect_mirrors(&dir) {
                info!(path = %path.display(), freed = %domain::mib(bytes), "the mirror of a dead daemon removed");
            }
            let cleaned = self.io.node.try_cleanup_dead_nodes();
            if cleaned.cleanups > 0 {
                info!(cleaned = cleaned.cleanups, "resources of dead processes removed");
                self.counts.cleaned += cleaned.cleanups;
            }
            // Leftovers that cannot be removed stay so: said once, with the cause, and again only
            // when their number changes.
            if cleaned.failed_cleanups != self.cleanup_failures {
                if cleaned.failed_cleanups > 0 {
                    info!(
                        failed = cleaned.failed_cleanups,
                        cause = %cleanup_failure_cause(&self.io.node),
                        "resources of dead processes cannot be removed (said again only when their number changes)"
                    );
                } else {
                    info!("the resources of dead processes that could not be removed are gone");
                }
                self.cleanup_failures = cleaned.failed_cleanups;
            }
        }
        // A publisher whose acknowledgement service lost its subscriber is gone.
        let gone: Vec<u64> = self
            .acks
            .iter()
            .filter(|(_, port)| {
                port.as_ref().is_some_and(|p| p.service.dynamic_config().number_of_subscribers() == 0)
            })
            .map(|(&id, _)| id)
            .collect();
        for id in gone {
            self.acks.remove(&id);
            self.send(&ToOwner::PublisherGone(id));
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
            debug!(stream = id, "idle stream closed");
            self.send(&ToOwner::StreamClosed(id));
        }
        self.report_answered();
        let counts = std::mem::take(&mut self.counts);
        self.send(&ToOwner::Tick {
            cleaned: counts.cleaned,
            answers_refused: counts.answers_refused,
            dropped: counts.dropped,
            watched: self.io.changed_service.dynamic_config().number_of_listeners() > 0,
        });
    }
}

/// Why the dead nodes' resources cannot be removed, as iceoryx2 says for the first one.
fn cleanup_failure_cause(node: &iceoryx2::node::Node<domain::Service>) -> String {
    use iceoryx2::node::{Node, NodeState};
    let mut cause = String::from("unknown (iceoryx2 gave no reason)");
    let _ = Node::<domain::Service>::list(node.config(), |state| match state {
        NodeState::Dead(dead) => match dead.try_remove_stale_resources() {
            Err(e) => {
                cause = format!("{e:?}");
                CallbackProgression::Stop
            }
            Ok(_) => CallbackProgression::Continue,
        },
        NodeState::Inaccessible(id) => {
            cause = format!("node {id} is inaccessible (another user's, or its files are unreadable)");
            CallbackProgression::Stop
        }
        NodeState::Undefined(id) => {
            cause = format!("node {id} is in an undefined state (its files are incomplete)");
            CallbackProgression::Stop
        }
        NodeState::Alive(_) => CallbackProgression::Continue,
    });
    cause
}
