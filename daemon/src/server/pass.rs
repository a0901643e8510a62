//! One pass of the serving loop, with budgets so that no peer holds it: at most
//! [`UPDATES_PER_PASS`] updates and [`REQUESTS_PER_PASS`] requests a pass, then the
//! acknowledgements to publishers, the saves, the streams that changed, and (once a period)
//! housekeeping. A publisher sending flat out delays an answer, a housekeeping run or a
//! SIGTERM by one pass at most.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use frametree::wire::{
    self, PROTOCOL_VERSION, Record, Reply, Status, UpdateHeader, WireTransform, update_flags,
};
use iceoryx2::port::ReceiveError;
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use tracing::{debug, info, warn};

use super::ports::{Active, Io};
use super::statics::Waiting;
use super::{Core, ServeError, Server, ipc};
use crate::handler::{self, Answer, Context, Effect};
use crate::ingest::{Event, Sender};

/// Updates one pass of the loop takes at most (whole batches: a pass takes at least one).
pub const UPDATES_PER_PASS: usize = 48;
/// Requests one pass of the loop answers at most.
pub const REQUESTS_PER_PASS: usize = 32;

/// How often the loop looks whether the saver finished, while an answer waits for it.
const SAVE_POLL: Duration = Duration::from_millis(1);

/// The longest housekeeping goes without looking for dead processes.
const CLEANUP_EVERY: Duration = Duration::from_secs(30);

impl Server {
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
            // Until housekeeping is due: SIGINT/SIGTERM interrupt the wait, and peers wake it (a
            // new publisher as it connects, so that the loop's pass connects its port).
            // A static insert is answered once its save is on disk, which the saver thread does
            // not announce: while one waits, look again every SAVE_POLL.
            let wait = next_housekeeping.saturating_duration_since(now);
            let wait = if self.core.waiting.is_empty() { wait } else { wait.min(SAVE_POLL) };
            match self.io.woken.timed_wait(|_| {}, wait) {
                // Woken by a peer: spin again for what follows.
                Ok(woken) if woken > 0 => idle_since = None,
                // Housekeeping is due: done, then block again at once (no spin for nobody).
                Ok(_) => {}
                // A signal interrupted the wait: the loop condition decides.
                Err(ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(ipc("waiting for work")(&e)),
            }
        }
        self.core.finish_saving(&self.io);
        info!(root = self.core.names.root(), "stopped");
        Ok(())
    }
}

impl Core {
    /// Applies the batches that arrived while `budget` (updates) lasts, taken from it; the
    /// number of batches.
    pub(super) fn drain_updates(&mut self, io: &Io, budget: &mut usize) -> usize {
        let (mut batches, mut stored) = (0, false);
        self.take_turns(io);
        while *budget > 0 {
            let Some(sample) = self.taken.pop_front() else { break };
            *budget = budget.saturating_sub(sample.payload().len().max(1));
            batches += 1;
            // Copied out of the publisher's memory first, then checked, then used.
            let header: UpdateHeader = *sample.user_header();
            let records: Vec<WireTransform> = sample.payload().to_vec();
            drop(sample);
            // The publisher's slot is free again: it queues behind the others.
            self.take_turns(io);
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

    /// Takes every batch iceoryx2 hands out now into the queue of batches to apply.
    ///
    /// Publishers in turn: iceoryx2 hands out the first publisher's batches first, but skips a
    /// publisher while the daemon holds as many of its batches as the subscriber may borrow;
    /// so holding what it handed out and applying it in arrival order serves every publisher
    /// in turn, however fast one of them sends. The queue holds at most that borrow limit per
    /// publisher.
    pub(super) fn take_turns(&mut self, io: &Io) {
        loop {
            match io.updates.receive() {
                Ok(Some(sample)) => self.taken.push_back(sample),
                Ok(None) | Err(ReceiveError::ExceedsMaxBorrows) => return,
                Err(e) => {
                    warn!(error = ?e, "cannot receive updates");
                    return;
                }
            }
        }
    }

    /// Stores one update record under the rules; its child, or why it was refused.
    pub(super) fn store(
        &mut self,
        from: Sender,
        record: &WireTransform,
        wall: i64,
    ) -> Result<String, wire::Refusal> {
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

    /// The end of a pass: acknowledgements, saves, finished saves' answers, the log.
    pub(super) fn after_pass(&mut self, io: &Io) {
        for (id, ack) in self.ingest.take_acks() {
            if let Some(Some(port)) = self.acks.get(&id) {
                let _ = port.publisher.send_copy(ack);
            }
        }
        self.save_statics(io);
        for event in self.ingest.take_events() {
            log_event(&event);
        }
    }

    /// Answers the requests that arrived, at most [`REQUESTS_PER_PASS`]; their number. Updates
    /// sent before a request are applied before it is answered while the pass's batch budget
    /// lasts, so a publisher in the same process usually sees its own updates (`flush` makes
    /// sure).
    pub(super) fn answer_requests(&mut self, io: &Io, mut budget: usize) -> usize {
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
                    let held: std::collections::HashSet<String> =
                        self.buffer.links().into_iter().map(|l| l.child.to_string()).collect();
                    self.stats.retain_feeds(|child| held.contains(child));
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

    /// Sends `answer` in responses of at most [`wire::ANSWER_CHUNK`] records. Every response is
    /// loaned before the first is sent, so an answer goes whole or not at all; when the answer
    /// memory (sized once, at start) is taken by other clients' unread answers, the client gets
    /// `Exhausted` instead, and the daemon says so.
    pub(super) fn respond(&mut self, io: &Io, active: Active, answer: &Answer, client_id: u64) {
        let mut loans = Vec::with_capacity(answer.records.len().div_ceil(wire::ANSWER_CHUNK).max(1));
        for (reply, part) in answer.reply.chunks(&answer.records) {
            match active.loan_slice_uninit(part.len()) {
                Ok(mut response) => {
                    *response.user_header_mut() = reply;
                    loans.push(response.write_from_fn(|i| part[i]));
                }
                Err(e) => {
                    loans.clear();
                    self.stats.totals.answers_refused += 1;
                    warn!(client = client_id, records = answer.records.len(), error = ?e, "no answer memory left: the client is told Exhausted");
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
        self.wake_client(io, client_id);
    }

    pub(super) fn publish_streams(&mut self) {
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

    pub(super) fn housekeeping(&mut self, io: &Io, now: Instant) {
        // What appeared or ended in the runtime directory since (see `domain::DirWatch`):
        // iceoryx2 makes its files 0666 (see `domain::tighten`), so what peers made is
        // tightened; a process that ends closes its node's lock file, so dead nodes are looked
        // for then, and once every CLEANUP_EVERY whatever the watch said.
        let seen = self.dir_watch.take();
        if seen.made {
            frametree::ipc::domain::tighten(&frametree::ipc::domain::runtime_dir());
        }
        if seen.made || seen.closed || now >= self.next_cleanup {
            self.next_cleanup = now + CLEANUP_EVERY;
            // A daemon that ended closed its mirror: another root's, killed, left it behind.
            for (path, bytes) in
                frametree::ipc::domain::collect_mirrors(&frametree::ipc::domain::runtime_dir())
            {
                info!(path = %path.display(), freed = %frametree::ipc::domain::mib(bytes), "the mirror of a dead daemon removed");
            }
            let cleaned = io.node.try_cleanup_dead_nodes();
            if cleaned.cleanups > 0 {
                info!(cleaned = cleaned.cleanups, "resources of dead processes removed");
                self.stats.totals.dead_nodes_cleaned += cleaned.cleanups;
            }
            // Leftovers that cannot be removed stay so: said once, with the cause, and again only
            // when their number changes.
            if cleaned.failed_cleanups != self.cleanup_failures {
                if cleaned.failed_cleanups > 0 {
                    info!(
                        failed = cleaned.failed_cleanups,
                        cause = %cleanup_failure_cause(&io.node),
                        "resources of dead processes cannot be removed (said again only when their number changes)"
                    );
                } else {
                    info!("the resources of dead processes that could not be removed are gone");
                }
                self.cleanup_failures = cleaned.failed_cleanups;
            }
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
        // The rules' publisher table is bounded (dead ones forgotten first): so is this one.
        let ingest = &self.ingest;
        self.stats.retain_publishers(|id| ingest.knows(id));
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
/// Why the dead nodes' resources cannot be removed, as iceoryx2 says for the first one.
fn cleanup_failure_cause(node: &iceoryx2::node::Node<frametree::ipc::domain::Service>) -> String {
    use iceoryx2::node::{Node, NodeState};
    use iceoryx2::prelude::CallbackProgression;
    let mut cause = String::from("unknown (iceoryx2 gave no reason)");
    let _ = Node::<frametree::ipc::domain::Service>::list(node.config(), |state| match state {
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
