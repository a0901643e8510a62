//! One pass of the serving loop, with budgets so that no peer holds it: at most
//! [`UPDATES_PER_PASS`] updates and [`REQUESTS_PER_PASS`] requests a pass from the gateway,
//! then the acknowledgements to publishers, the saves, the streams that changed, and (once a
//! period) housekeeping. A publisher sending flat out delays an answer, a housekeeping run or
//! a SIGTERM by one pass at most.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use frametree::wire::{
    self, PROTOCOL_VERSION, Reply, Request, Status, UpdateHeader, WireTransform, update_flags,
};
use tracing::{debug, info, warn};

use super::statics::Waiting;
use super::{Core, ServeError, Server};
use crate::gateway::message::{Before, ToGateway, ToOwner};
use crate::gateway::spin::Spin;
use crate::gateway::{Gateway, Heard};
use crate::handler::{self, Answer, Context, Effect};
use crate::ingest::{Event, Sender};

/// Updates one pass of the loop takes at most (whole batches: a pass takes at least one).
pub const UPDATES_PER_PASS: usize = 48;
/// Requests one pass of the loop answers at most.
pub const REQUESTS_PER_PASS: usize = 32;

/// How often the loop looks whether the saver finished, while an answer waits for it.
const SAVE_POLL: Duration = Duration::from_millis(1);

/// Housekeeping periods without a tick of the gateway after which the loop does its
/// housekeeping on its own.
const IDLE_TICKS: u32 = 2;

/// How often the gateway is asked at most whether one publisher is gone.
const CHECK_EVERY: Duration = Duration::from_millis(100);

impl Server {
    /// Serves until `stop` is set (checked at least every housekeeping period).
    ///
    /// # Errors
    /// None today: a gateway that fails is restarted, not reported.
    pub fn run(&mut self, stop: &AtomicBool) -> Result<(), ServeError> {
        info!(
            root = self.core.names.root(),
            version = PROTOCOL_VERSION,
            gateway = self.gateway.pid().unwrap_or(0),
            "serving"
        );
        // Housekeeping runs when the gateway's tick comes (each of its housekeeping periods),
        // so an idle daemon wakes once a period, not twice; without ticks (no gateway, or a
        // silent one) it runs every `IDLE_TICKS` periods on its own, to see to the gateway.
        let fallback = self.housekeeping * IDLE_TICKS;
        let mut next_housekeeping = Instant::now() + fallback;
        let mut spin = Spin::new(self.spin);
        let mut spinning = false;
        while !stop.load(Ordering::Relaxed) {
            let (work, drained) = self.core.pass(&mut self.gateway);
            // The streams' new samples first: they are what a reader waits for, while
            // acknowledgements and change notices are not.
            self.core.publish_streams(&mut self.gateway);
            self.core.after_pass(&mut self.gateway);
            self.core.tell_caught(&mut self.gateway);
            self.gateway.flush();
            let now = Instant::now();
            if now >= next_housekeeping || std::mem::take(&mut self.core.ticked) {
                self.core.housekeeping(now);
                self.gateway.tick(now);
                self.core.stats.totals.gateway_restarts = self.gateway.restarts;
                next_housekeeping = now + fallback;
            }
            // Batches and requests come in bursts: spin for more after them (while it pays),
            // not after a tick or other news; a pass cut by its budgets goes on at once.
            spinning = if work > 0 && drained {
                spin.after_drained()
            } else {
                (work > 0 || spinning) && spin.after_pass(work > 0)
            };
            if spinning {
                continue;
            }
            // Until housekeeping is due: SIGINT/SIGTERM interrupt the wait, and the gateway's
            // messages end it. A static insert is answered once its save is on disk, which
            // the saver thread does not announce: while one waits, look again every
            // SAVE_POLL. A gateway to restart is started by the next housekeeping.
            let mut until = next_housekeeping;
            if let Some(due) = self.gateway.restart_due() {
                until = until.min(due);
                next_housekeeping = next_housekeeping.min(due);
            }
            let wait = until.saturating_duration_since(now);
            let wait = if self.core.waiting.is_empty() { wait } else { wait.min(SAVE_POLL) };
            let woken = self.gateway.wait(wait);
            spin.woken(woken);
        }
        self.core.finish_saving(&mut self.gateway);
        self.gateway.flush();
        spin.tally().log("owner");
        info!(root = self.core.names.root(), "stopped");
        Ok(())
    }
}

impl Core {
    /// Handles what the gateway sent while the pass's budgets last; the number of batches and
    /// requests among them, and whether nothing is left to hear.
    fn pass(&mut self, gateway: &mut Gateway) -> (usize, bool) {
        let (mut updates, mut requests, mut handled) = (UPDATES_PER_PASS, REQUESTS_PER_PASS, 0);
        while updates > 0 && requests > 0 {
            let Some(heard) = gateway.hear() else { return (handled, true) };
            match heard {
                Heard::Message(ToOwner::Batch { header, records }) => {
                    handled += 1;
                    self.heard += 1;
                    updates = updates.saturating_sub(records.len().max(1));
                    self.apply_batch(&header, &records);
                }
                Heard::Message(ToOwner::Request { token, request }) => {
                    handled += 1;
                    self.heard += 1;
                    requests -= 1;
                    self.answer(gateway, token, &request);
                }
                Heard::Message(ToOwner::PublisherGone(id)) => {
                    self.ingest.publisher_gone(id, frametree::Stamp::now().as_nanos());
                    self.checked.remove(&id);
                }
                Heard::Message(ToOwner::StreamClosed(id)) => self.streams.close(id),
                Heard::Message(ToOwner::Tick { cleaned, answers_refused, dropped, watched }) => {
                    self.ticked = true;
                    gateway.watched = watched;
                    let totals = &mut self.stats.totals;
                    totals.dead_nodes_cleaned = totals.dead_nodes_cleaned.saturating_add(cleaned);
                    if cleaned > 0 {
                        // Some of them may be nodes iceoryx2 counts cleaned and leaves: the owner
                        // removes those by path (it holds no node lock that looking could drop).
                        let dir = frametree::ipc::domain::runtime_dir();
                        let removed = frametree::ipc::domain::remove_half_made_nodes(&dir);
                        if removed > 0 {
                            info!(
                                nodes = removed,
                                "nodes killed as they were made removed (iceoryx2 leaves them)"
                            );
                        }
                    }
                    totals.answers_refused = totals.answers_refused.saturating_add(answers_refused);
                    totals.bad_batches = totals.bad_batches.saturating_add(dropped);
                }
                Heard::Message(ToOwner::Answered { requests, bad_requests }) => {
                    let totals = &mut self.stats.totals;
                    totals.requests = totals.requests.saturating_add(requests);
                    totals.bad_requests = totals.bad_requests.saturating_add(bad_requests);
                }
                // Only the supervisor reads these.
                Heard::Message(ToOwner::Ready | ToOwner::Failed { .. }) => {}
                Heard::Lost => self.gateway_lost(),
                Heard::Up => {
                    // A new gateway has forwarded nothing yet, and reads the mirror too. Who
                    // waits for changes it says with its first tick: until then, change
                    // notices are prompt.
                    (self.heard, self.told) = (0, 0);
                    gateway.watched = true;
                    gateway.send(&ToGateway::Mirror);
                    // The new gateway holds no stream ports: it makes those of every open
                    // stream, and each gets its current pose.
                    for id in self.streams.ids() {
                        gateway.send(&ToGateway::OpenStream(id));
                    }
                    self.streams.all_changed();
                    // Nor acknowledgement ports: it opens them (acknowledgements go on, each
                    // publisher's in a new series), and says which publishers went while no
                    // gateway looked.
                    self.ingest.new_ack_series();
                    for id in self.ingest.publisher_ids() {
                        gateway.send(&ToGateway::CheckPublisher(id));
                    }
                }
            }
        }
        (handled, false)
    }

    /// The gateway died: the answers waiting for a save can no longer be sent.
    fn gateway_lost(&mut self) {
        (self.heard, self.told) = (0, 0);
        let lost = self.waiting.len() as u64;
        self.waiting.clear();
        self.checked.clear();
        self.stats.totals.gateway_lost_answers = self.stats.totals.gateway_lost_answers.saturating_add(lost);
        if lost > 0 {
            warn!(lost, "answers waiting for a save lost with the gateway (the saves go on)");
        }
    }

    /// Applies one batch of updates (a copy the gateway made; checked here as a publisher's
    /// bytes are).
    fn apply_batch(&mut self, header: &UpdateHeader, records: &[WireTransform]) {
        if header.version != PROTOCOL_VERSION {
            self.stats.totals.bad_batches += 1;
            if self.stats.totals.bad_batches == 1 || self.stats.totals.bad_batches.is_power_of_two() {
                warn!(
                    publisher = header.publisher_id,
                    version = header.version,
                    "update batches of another protocol version dropped"
                );
            }
            return;
        }
        let (now, wall) = (Instant::now(), frametree::Stamp::now().as_nanos());
        if !self.ingest.admit(header, records.len(), wall) {
            if self.ingest.untracked == 1 || self.ingest.untracked.is_power_of_two() {
                warn!(
                    publisher = format_args!("{:016x}", header.publisher_id),
                    refused = self.ingest.untracked,
                    "update batches refused: the publisher table is full"
                );
            }
            return;
        }
        let gap = self.stats.on_batch(header, records.len());
        if gap > 0 {
            debug!(publisher = header.publisher_id, lost = gap, "update batches lost");
        }
        let from = Sender { id: header.publisher_id, takeover: header.flags & update_flags::TAKEOVER != 0 };
        for record in records {
            let outcome = self.store(from, record, wall);
            match &outcome {
                Ok(child) => {
                    self.changed = true;
                    self.stats.on_stored(child, header.publisher_id, record.stamp_ns, now, wall);
                    self.streams.changed(child, header.sent_ns);
                }
                Err(why) => self.stats.on_refused(header.publisher_id, why),
            }
            self.ingest.settle(header.publisher_id, &outcome.map(|_| ()));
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
        let child = t.child.as_str().to_owned();
        let is_static = record.is_static().map_err(wire::Refusal::Malformed)?;
        let stored = if is_static {
            self.ingest.static_link(&self.buffer, from, t).map(|_| ())
        } else {
            self.ingest.dynamic(&self.buffer, from, t, wall)
        };
        if let Err(wire::Refusal::NotOwner { owner_id, .. }) = &stored {
            // The owner may have died since the gateway last looked: it is asked now (it
            // says `PublisherGone` if so, and the link is free for the next update).
            let now = Instant::now();
            let due = self.checked.get(owner_id).is_none_or(|at| now.duration_since(*at) >= CHECK_EVERY);
            if due {
                self.checked.insert(*owner_id, now);
                self.to_check.push(*owner_id);
            }
        }
        stored.map(|()| child)
    }

    /// The end of a pass: acknowledgements, saves, finished saves' answers, the log.
    pub(super) fn after_pass(&mut self, gateway: &mut Gateway) {
        if std::mem::take(&mut self.changed) {
            // Whoever waits for a transform (`wait_for`) looks again.
            gateway.send(&ToGateway::Changed);
        }
        for id in std::mem::take(&mut self.to_check) {
            gateway.send(&ToGateway::CheckPublisher(id));
        }
        for (publisher_id, ack) in self.ingest.take_acks() {
            gateway.send(&ToGateway::Ack { publisher_id, ack });
        }
        self.save_statics(gateway);
        for event in self.ingest.take_events() {
            log_event(&event);
        }
    }

    /// Answers one request the gateway forwarded (updates sent before it were forwarded, and
    /// applied, before it).
    fn answer(&mut self, gateway: &mut Gateway, token: u64, req: &Request) {
        let wall_ns = frametree::Stamp::now().as_nanos();
        let mut ctx = Context {
            buffer: &self.buffer,
            stats: &self.stats,
            streams: &mut self.streams,
            ingest: &mut self.ingest,
            wall_ns,
        };
        let answer = handler::handle(&mut ctx, req);
        self.stats.totals.requests += 1;
        if answer.reply.status == Status::BadRequest as u8
            || answer.reply.status == Status::VersionMismatch as u8
        {
            self.stats.totals.bad_requests += 1;
            debug!(kind = req.kind, version = req.version, detail = answer.reply.detail, "bad request");
        }
        let mut wait_for_save = false;
        let mut before = Before::Nothing;
        match &answer.effect {
            Effect::None => {}
            Effect::Stored { child, statics_changed } => {
                self.streams.changed(child, 0);
                self.changed = true;
                // A static stored again unchanged is in the state file once the save of the
                // current generation is: its answer says so, as a changed one's does.
                wait_for_save = *statics_changed || req.transform.kind == wire::kind::STATIC;
            }
            Effect::Removed { statics_changed } => {
                let held: std::collections::HashSet<String> =
                    self.buffer.links().into_iter().map(|l| l.child.to_string()).collect();
                self.stats.retain_feeds(|child| held.contains(child));
                self.streams.all_changed();
                self.changed = true;
                wait_for_save = *statics_changed;
            }
            // The gateway makes the stream's ports before it answers (and says `Exhausted`
            // and `StreamClosed` if it cannot).
            Effect::NewStream(id) => before = Before::NewStream(*id),
            Effect::JoinStream(id) => before = Before::JoinStream(*id),
        }
        if wait_for_save && self.saver.is_some() {
            let generation = self.ingest.generation();
            let waiting = Waiting { generation, token, answer, client_id: req.client_id };
            match self.last_save {
                Some((saved, code)) if generation <= saved => waiting.answer_with(gateway, code),
                _ => self.waiting.push(waiting),
            }
        } else {
            respond(gateway, token, &answer, req.client_id, before);
        }
    }

    /// Tells the gateway how many of its batches and requests were handled, once all they
    /// caused is sent (acknowledgements, stream samples, answers but those waiting for a save): it answers read-only
    /// requests from the mirror only when nothing it forwarded is still in flight.
    pub(super) fn tell_caught(&mut self, gateway: &mut Gateway) {
        if self.heard != self.told {
            self.told = self.heard;
            gateway.send(&ToGateway::Caught(self.heard));
        }
    }

    pub(super) fn publish_streams(&mut self, gateway: &mut Gateway) {
        if self.streams.is_empty() {
            return;
        }
        for (id, sample) in self.streams.refresh(&self.buffer) {
            gateway.send(&ToGateway::Stream { id, sample });
        }
    }

    pub(super) fn housekeeping(&mut self, now: Instant) {
        self.stats.tick(now);
        // The rules' publisher table is bounded (dead ones forgotten first): so is this one.
        let ingest = &self.ingest;
        self.stats.retain_publishers(|id| ingest.knows(id));
        self.checked.retain(|id, _| ingest.knows(*id));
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
    }
}

/// Hands `answer` to the gateway in chunks of at most [`wire::ANSWER_CHUNK`] records; the
/// gateway sends it whole once the last is in (or `Exhausted` when its answer memory is
/// taken).
pub(super) fn respond(gateway: &mut Gateway, token: u64, answer: &Answer, client_id: u64, before: Before) {
    let chunks: Vec<(Reply, &[wire::Record])> = answer.reply.chunks(&answer.records).collect();
    let count = chunks.len();
    for (i, (reply, part)) in chunks.into_iter().enumerate() {
        gateway.send(&ToGateway::Respond {
            token,
            client_id,
            before,
            last: i + 1 == count,
            reply,
            records: part.to_vec(),
        });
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
