//! The daemon's rules for what goes into the tree, pure (no shared memory): who owns a link,
//! when a link may change kind or parent, stamps too far ahead of the daemon's clock, and
//! publishers whose clock jumped back. It keeps the static links (what the state file holds)
//! and each publisher's acknowledgement counters. Every table here is fed by other processes
//! and is bounded; past a bound the update is refused and counted.
//!
//! The rules, in order, for a dynamic update of `child`:
//! 1. a static `child` refuses it ([`Refusal::StaticLink`]): kinds change only by request;
//! 2. a stamp further ahead of the daemon's clock than `max_ahead` is refused;
//! 3. the first live publisher of a child owns it; another's updates are refused
//!    ([`Refusal::NotOwner`]) until the owner dies or is taken over from (`takeover`);
//! 4. a publisher whose stamps go back by more than the cache keeps (a bag loop, a simulator
//!    reset, the one far-future sample before) has its dynamic history cleared once, as tf2
//!    does on a jump back in time, and goes on.

use std::collections::BTreeMap;
use std::time::Duration;

use frametree::Storage;
use frametree::wire::{self, Ack, OwnerRecord, PROTOCOL_VERSION, PublisherRecord, Refusal, Reply, WireName};
use frametree::{Buffer, FrameName, InsertError, Stamp, StampedTransform};

/// The tables here are looked up for every update: foldhash, much cheaper than std's SipHash
/// for these short keys. Its seed is random per process, so a publisher cannot precompute
/// colliding frame names, and the tables are bounded anyway.
type HashMap<K, V> = std::collections::HashMap<K, V, foldhash::fast::RandomState>;
type HashSet<K> = std::collections::HashSet<K, foldhash::fast::RandomState>;

/// The limits of the rules.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rules {
    /// Refuse stamps further ahead of the daemon's clock than this (`None`: no check, for
    /// simulated time).
    pub max_ahead: Option<Duration>,
    /// Publishers tracked at once (dead ones are forgotten first).
    pub max_publishers: usize,
    /// Links (children) at once.
    pub max_links: usize,
}

impl Default for Rules {
    fn default() -> Rules {
        Rules { max_ahead: Some(Duration::from_secs(60)), max_publishers: 256, max_links: 1 << 20 }
    }
}

/// Something the log should say, once.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Event {
    /// A publisher took a child (first, after the owner died, or by takeover).
    Owned {
        /// The child.
        child: String,
        /// The new owner.
        owner: String,
        /// The previous owner, if any.
        from: Option<String>,
    },
    /// A publisher's updates of a child are refused: another owns it (said once per pair).
    Contended {
        /// The child.
        child: String,
        /// The owner.
        owner: String,
        /// The refused publisher.
        contender: String,
    },
    /// A publisher died: its links are released.
    Released {
        /// The publisher.
        publisher: String,
        /// Links it owned.
        links: usize,
    },
    /// A link changed kind or parent, or was removed, by request.
    Changed {
        /// The child.
        child: String,
        /// What happened, in words.
        what: String,
    },
    /// A publisher's clock went back: its dynamic history was cleared.
    TimeJump {
        /// The publisher.
        publisher: String,
        /// Its newest stamp before.
        from: Stamp,
        /// The stamp that went back.
        to: Stamp,
        /// Links cleared.
        cleared: usize,
    },
}

#[derive(Clone, Debug)]
struct Owner {
    /// 0: stored by requests, nobody owns it.
    id: u64,
    parent: FrameName,
    since_ns: i64,
    contender: u64,
    contended: u64,
}

#[derive(Clone, Debug)]
struct Publisher {
    name: WireName,
    alive: bool,
    since_ns: i64,
    newest: Option<Stamp>,
    owns: HashSet<FrameName>,
    contending: HashSet<FrameName>,
    ack: Ack,
    dirty: bool,
    /// Its next batch starts a new acknowledgement series (a gateway died with what it had
    /// not forwarded: the publisher counts that lost and takes the new series as a new start).
    new_series: bool,
}

/// The acknowledgement of a series that starts with a batch after `updates_before`.
fn first_ack(daemon_id: u64, updates_before: u64) -> Ack {
    Ack {
        version: PROTOCOL_VERSION,
        daemon_id,
        first_updates_before: updates_before,
        updates_through: updates_before,
        ..Ack::default()
    }
}

/// The rules' state.
#[derive(Debug)]
pub struct Ingest {
    rules: Rules,
    cache: Duration,
    daemon_id: u64,
    owners: HashMap<FrameName, Owner>,
    publishers: HashMap<u64, Publisher>,
    statics: BTreeMap<FrameName, StampedTransform>,
    generation: u64,
    events: Vec<Event>,
    /// Updates refused because another owns the child.
    pub not_owner: u64,
    /// Batches refused because the publisher table was full.
    pub untracked: u64,
    /// Publishers' clock jumps handled.
    pub time_jumps: u64,
}

/// Where an update comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sender {
    /// The publisher (0: a request).
    pub id: u64,
    /// A deliberate hand-over or change of kind.
    pub takeover: bool,
}

impl Ingest {
    /// Rules for a buffer keeping `cache` of history; `daemon_id` marks acknowledgements.
    pub fn new(rules: Rules, cache: Duration, daemon_id: u64) -> Ingest {
        Ingest {
            rules,
            cache,
            daemon_id,
            owners: HashMap::default(),
            publishers: HashMap::default(),
            statics: BTreeMap::new(),
            generation: 0,
            events: Vec::new(),
            not_owner: 0,
            untracked: 0,
            time_jumps: 0,
        }
    }

    /// What happened since the last call, for the log.
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// Bumped whenever the static links change.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// The static links, as the state file holds them.
    pub fn statics(&self) -> Vec<StampedTransform> {
        self.statics.values().cloned().collect()
    }

    /// Takes the links of the state file (the buffer has them already).
    pub fn load_statics(&mut self, statics: &[StampedTransform]) {
        for t in statics {
            self.statics.insert(t.child.clone(), t.clone());
        }
    }

    fn name_of(&self, id: u64) -> String {
        match self.publishers.get(&id) {
            Some(p) => p.name.decode().unwrap_or("?").to_owned(),
            None if id == 0 => "requests".to_owned(),
            None => format!("{id:016x}"),
        }
    }

    /// Admits a batch of `len` updates from a publisher (tracking it if new); `false` when the
    /// publisher table is full (the batch is refused and counted).
    pub fn admit(&mut self, header: &wire::UpdateHeader, len: usize, wall_ns: i64) -> bool {
        if !self.publishers.contains_key(&header.publisher_id) {
            if self.publishers.len() >= self.rules.max_publishers {
                let dead = self.publishers.iter().filter(|(_, p)| !p.alive).min_by_key(|(_, p)| p.since_ns);
                match dead.map(|(&id, _)| id) {
                    Some(id) => {
                        self.publishers.remove(&id);
                    }
                    None => {
                        self.untracked += 1;
                        return false;
                    }
                }
            }
            let ack = first_ack(self.daemon_id, header.updates_before);
            let p = Publisher {
                name: header.name,
                alive: true,
                since_ns: wall_ns,
                newest: None,
                owns: HashSet::default(),
                contending: HashSet::default(),
                ack,
                dirty: false,
                new_series: false,
            };
            self.publishers.insert(header.publisher_id, p);
        }
        let p = self.publishers.get_mut(&header.publisher_id).expect("tracked above");
        if std::mem::take(&mut p.new_series) {
            p.ack = first_ack(self.daemon_id, header.updates_before);
        }
        if header.name != p.name && header.name.decode().is_ok() {
            p.name = header.name;
        }
        p.ack.received = p.ack.received.saturating_add(len as u64);
        p.ack.updates_through = p.ack.updates_through.max(header.updates_before.saturating_add(len as u64));
        p.dirty = true;
        true
    }

    /// Counts the outcome of one update of a tracked publisher in its acknowledgement.
    pub fn settle(&mut self, publisher_id: u64, outcome: &Result<(), Refusal>) {
        let Some(p) = self.publishers.get_mut(&publisher_id) else { return };
        match outcome {
            Ok(()) => p.ack.stored += 1,
            Err(r) => {
                p.ack.refused += 1;
                p.ack.refusal = wire::encode_refusal(r);
            }
        }
        p.dirty = true;
    }

    /// A new gateway serves: every publisher's next batch starts a new acknowledgement series,
    /// since its updates the dead gateway held never arrived (the publisher, having found its
    /// daemon gone, counted them lost and settles the new series from its first batch).
    pub fn new_ack_series(&mut self) {
        for p in self.publishers.values_mut() {
            p.new_series = true;
        }
    }

    /// The acknowledgements that changed since the last call.
    pub fn take_acks(&mut self) -> Vec<(u64, Ack)> {
        let mut out = Vec::new();
        for (&id, p) in &mut self.publishers {
            if std::mem::take(&mut p.dirty) {
                out.push((id, p.ack));
            }
        }
        out
    }

    /// Stores a dynamic update under the rules.
    ///
    /// # Errors
    /// [`Refusal`]: see the module's rules, or the buffer's own refusal.
    pub fn dynamic<S: Storage>(
        &mut self,
        buffer: &Buffer<S>,
        from: Sender,
        t: StampedTransform,
        wall_ns: i64,
    ) -> Result<(), Refusal> {
        if let Some(s) = self.statics.get(&t.child) {
            return Err(Refusal::StaticLink { child: t.child.to_string(), parent: s.parent.to_string() });
        }
        if let Some(limit) = self.rules.max_ahead {
            let ahead = t.stamp.as_nanos().saturating_sub(wall_ns);
            let limit_ns = i64::try_from(limit.as_nanos()).unwrap_or(i64::MAX);
            if ahead > limit_ns {
                return Err(Refusal::FutureStamp {
                    parent: t.parent.to_string(),
                    child: t.child.to_string(),
                    ahead_ns: ahead,
                    limit_ns,
                });
            }
        }
        t.check()?;
        self.own(from, &t, wall_ns)?;
        if from.id != 0 {
            self.watch_clock(buffer, from.id, t.stamp);
        }
        let cache_ns = i64::try_from(self.cache.as_nanos()).unwrap_or(i64::MAX);
        let future = |s: Stamp| s.as_nanos() > wall_ns.saturating_add(cache_ns);
        match buffer.insert(t.clone()) {
            Err(InsertError::TooOld { oldest_allowed, .. })
                if future(oldest_allowed.saturating_add(self.cache)) && !future(t.stamp) =>
            {
                // The link's newest is far ahead of the daemon's clock and this stamp is not:
                // one bad sample must not wedge the link. Start it again from this sample.
                buffer.clear_link(&t.child);
                self.time_jumps += 1;
                self.events.push(Event::TimeJump {
                    publisher: self.name_of(from.id),
                    from: Stamp::MAX,
                    to: t.stamp,
                    cleared: 1,
                });
                buffer.insert(t).map_err(Refusal::Insert)
            }
            other => other.map_err(Refusal::Insert),
        }
    }

    fn alive(&self, id: u64) -> bool {
        self.publishers.get(&id).is_some_and(|p| p.alive)
    }

    /// Applies the ownership rule; the sender owns `t.child` afterwards when it is a publisher.
    fn own(&mut self, from: Sender, t: &StampedTransform, wall_ns: i64) -> Result<(), Refusal> {
        // The common case, a publisher updating its own link, with one lookup.
        if let Some(o) = self.owners.get_mut(&t.child)
            && o.id == from.id
        {
            if o.parent != t.parent {
                o.parent = t.parent.clone();
            }
            return Ok(());
        }
        let current = self.owners.get(&t.child).map(|o| o.id);
        let previous = match current {
            Some(id) if id != 0 && self.alive(id) && !from.takeover => {
                let (owner, contender) = (self.name_of(id), self.name_of(from.id));
                let o = self.owners.get_mut(&t.child).expect("present");
                o.contender = from.id;
                o.contended += 1;
                self.not_owner += 1;
                if let Some(p) = self.publishers.get_mut(&from.id)
                    && p.contending.insert(t.child.clone())
                {
                    self.events.push(Event::Contended {
                        child: t.child.to_string(),
                        owner: owner.clone(),
                        contender,
                    });
                }
                return Err(Refusal::NotOwner { child: t.child.to_string(), owner, owner_id: id });
            }
            other => other,
        };
        if previous.is_none() && self.owners.len() + self.statics.len() >= self.rules.max_links {
            return Err(Refusal::Exhausted { what: "links".to_owned() });
        }
        if from.id == 0 && previous.is_some() {
            // A request changes a link that a dead publisher (or requests) fed: nobody owns it.
            let o = self.owners.get_mut(&t.child).expect("present");
            o.parent = t.parent.clone();
            return Ok(());
        }
        if let Some(old) = previous
            && let Some(p) = self.publishers.get_mut(&old)
        {
            p.owns.remove(&t.child);
        }
        let from_name = previous.filter(|&id| id != 0).map(|id| self.name_of(id));
        if from.id != 0 {
            self.events.push(Event::Owned {
                child: t.child.to_string(),
                owner: self.name_of(from.id),
                from: from_name,
            });
            if let Some(p) = self.publishers.get_mut(&from.id) {
                p.owns.insert(t.child.clone());
                p.contending.remove(&t.child);
            }
        }
        let owner =
            Owner { id: from.id, parent: t.parent.clone(), since_ns: wall_ns, contender: 0, contended: 0 };
        self.owners.insert(t.child.clone(), owner);
        Ok(())
    }

    /// Clears the publisher's dynamic history when its stamps jump back further than the cache
    /// keeps.
    fn watch_clock<S: Storage>(&mut self, buffer: &Buffer<S>, id: u64, stamp: Stamp) {
        let cache = self.cache;
        let Some(p) = self.publishers.get_mut(&id) else { return };
        let jumped = p.newest.is_some_and(|newest| stamp < newest.saturating_sub(cache));
        if !jumped {
            p.newest = Some(p.newest.map_or(stamp, |n| n.max(stamp)));
            return;
        }
        let from = p.newest.unwrap_or(stamp);
        p.newest = Some(stamp);
        let mut cleared = 0;
        for child in &p.owns {
            cleared += usize::from(buffer.clear_link(child));
        }
        self.time_jumps += 1;
        let publisher = self.name_of(id);
        self.events.push(Event::TimeJump { publisher, from, to: stamp, cleared });
    }

    /// Stores a static link under the rules; whether the statics changed.
    ///
    /// # Errors
    /// [`Refusal::Reparent`] / [`Refusal::DynamicLink`] without `takeover`; a live owner's
    /// [`Refusal::NotOwner`]; the buffer's refusal.
    pub fn static_link<S: Storage>(
        &mut self,
        buffer: &Buffer<S>,
        from: Sender,
        t: StampedTransform,
    ) -> Result<bool, Refusal> {
        t.check()?;
        let child = t.child.to_string();
        if let Some(s) = self.statics.get(&t.child) {
            if s.parent == t.parent && s.transform == t.transform {
                return Ok(false);
            }
            if s.parent != t.parent && !from.takeover {
                return Err(Refusal::Reparent {
                    child,
                    parent: s.parent.to_string(),
                    requested: t.parent.to_string(),
                });
            }
        } else if let Some(o) = self.owners.get(&t.child) {
            if o.id != 0 && self.alive(o.id) && o.id != from.id && !from.takeover {
                return Err(Refusal::NotOwner { child, owner: self.name_of(o.id), owner_id: o.id });
            }
            if !from.takeover {
                return Err(Refusal::DynamicLink { child, parent: o.parent.to_string() });
            }
        } else if self.owners.len() + self.statics.len() >= self.rules.max_links {
            return Err(Refusal::Exhausted { what: "links".to_owned() });
        }
        buffer.insert_static(t.clone())?;
        let what = match self.statics.get(&t.child) {
            Some(s) if s.parent != t.parent => {
                format!("static, re-parented from {} to {}", s.parent, t.parent)
            }
            Some(_) => format!("static from {}, new value", t.parent),
            None if self.owners.contains_key(&t.child) => format!("dynamic made static from {}", t.parent),
            None => format!("static from {}", t.parent),
        };
        self.release(&t.child);
        self.statics.insert(t.child.clone(), t);
        self.generation += 1;
        self.events.push(Event::Changed { child, what });
        Ok(true)
    }

    fn release(&mut self, child: &FrameName) {
        if let Some(o) = self.owners.remove(child)
            && let Some(p) = self.publishers.get_mut(&o.id)
        {
            p.owns.remove(child);
        }
    }

    /// Removes the link of `child` (static or dynamic); whether there was one.
    pub fn remove<S: Storage>(&mut self, buffer: &Buffer<S>, child: &str) -> bool {
        let name = FrameName::new(child);
        let was_static = self.statics.remove(&name).is_some();
        if was_static {
            self.generation += 1;
        }
        self.release(&name);
        let held = buffer.remove_link(child);
        if held || was_static {
            self.events
                .push(Event::Changed { child: child.to_owned(), what: "removed by request".to_owned() });
        }
        held || was_static
    }

    /// tf2's `clear()`: every link emptied (`dynamic_only`: statics stay); links changed.
    pub fn clear<S: Storage>(&mut self, buffer: &Buffer<S>, dynamic_only: bool) -> u64 {
        let mut changed = 0;
        for child in self.owners.keys() {
            changed += u64::from(buffer.clear_link(child));
        }
        if !dynamic_only {
            changed += self.statics.len() as u64;
            if !self.statics.is_empty() {
                self.generation += 1;
            }
            self.statics.clear();
            for p in self.publishers.values_mut() {
                p.owns.clear();
            }
            self.owners.clear();
            buffer.remove_all();
        }
        let what = if dynamic_only { "dynamic history cleared" } else { "every link removed" };
        self.events.push(Event::Changed {
            child: "*".to_owned(),
            what: format!("{what} by request ({changed} links)"),
        });
        changed
    }

    /// The publishers tracked.
    pub fn publisher_ids(&self) -> Vec<u64> {
        self.publishers.iter().filter(|(_, p)| p.alive).map(|(&id, _)| id).collect()
    }

    /// A publisher's process is gone: its links are released (a new publisher may take them).
    pub fn publisher_gone(&mut self, id: u64, wall_ns: i64) {
        let Some(p) = self.publishers.get_mut(&id) else { return };
        if !p.alive {
            return;
        }
        p.alive = false;
        p.since_ns = wall_ns;
        let links = p.owns.len();
        for child in &p.owns {
            if let Some(o) = self.owners.get_mut(child) {
                o.since_ns = wall_ns;
            }
        }
        let publisher = self.name_of(id);
        self.events.push(Event::Released { publisher, links });
    }

    /// Who owns `child`, for `Links` answers.
    pub fn owner_record(&self, child: &str) -> OwnerRecord {
        let Some(o) = self.owners.get(child) else { return OwnerRecord::default() };
        let name = |id: u64| self.publishers.get(&id).map_or_else(WireName::default, |p| p.name);
        OwnerRecord {
            owner_id: o.id,
            owner_name: name(o.id),
            owner_alive: u8::from(self.alive(o.id)),
            reserved: [0; 7],
            owner_since_ns: o.since_ns,
            contender_id: o.contender,
            contender_name: name(o.contender),
            contended: o.contended,
        }
    }

    /// Fills a publisher record's name and liveness.
    pub fn describe(&self, record: &mut PublisherRecord) {
        if let Some(p) = self.publishers.get(&record.publisher_id) {
            record.name = p.name;
            record.alive = u8::from(p.alive);
            record.since_ns = p.since_ns;
        }
    }

    /// Whether the publisher is tracked.
    pub fn knows(&self, id: u64) -> bool {
        self.publishers.contains_key(&id)
    }
}

/// A `Reply` for a request whose update was refused.
pub fn refusal_reply(r: &Refusal) -> Reply {
    wire::encode_refusal(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::wire::UpdateHeader;
    use frametree::{At, Se2, TransformSource};

    const SEC: i64 = 1_000_000_000;

    fn header(id: u64, name: &str) -> UpdateHeader {
        UpdateHeader { publisher_id: id, name: WireName::new(name), ..UpdateHeader::default() }
    }

    fn t(parent: &str, child: &str, s: i64) -> StampedTransform {
        StampedTransform::new(parent, child, Stamp::from_nanos(s * SEC), Se2::new(s as f64, 0.0, 0.0))
    }

    fn setup() -> (Buffer, Ingest) {
        let rules = Rules { max_ahead: None, ..Rules::default() };
        (Buffer::new(), Ingest::new(rules, Duration::from_secs(10), 9))
    }

    fn from(id: u64) -> Sender {
        Sender { id, takeover: false }
    }

    #[test]
    fn the_first_live_publisher_owns_a_child_until_it_dies_or_is_taken_over() {
        let (b, mut i) = setup();
        for (id, name) in [(1, "wheels"), (2, "slam")] {
            assert!(i.admit(&header(id, name), 1, 0));
        }
        i.dynamic(&b, from(1), t("odom", "base", 1), 0).unwrap();
        let refused = i.dynamic(&b, from(2), t("map", "base", 2), 0).unwrap_err();
        assert!(matches!(&refused, Refusal::NotOwner { owner, owner_id: 1, .. } if owner == "wheels"));
        assert_eq!(b.lookup("odom", "base", At::Latest).unwrap().stamp, Stamp::from_nanos(SEC), "unchanged");
        let o = i.owner_record("base");
        assert_eq!((o.owner_id, o.contender_id, o.contended), (1, 2, 1));
        i.dynamic(&b, Sender { id: 2, takeover: true }, t("map", "base", 3), 0).unwrap();
        assert_eq!(i.owner_record("base").owner_id, 2, "taken over");
        assert!(i.dynamic(&b, from(1), t("odom", "base", 4), 0).is_err());
        i.publisher_gone(2, 5);
        assert_eq!(i.owner_record("base").owner_alive, 0);
        i.dynamic(&b, from(1), t("odom", "base", 5), 0).unwrap();
        assert_eq!(i.owner_record("base").owner_id, 1, "released when the owner died");
        let events = i.take_events();
        assert_eq!(events.iter().filter(|e| matches!(e, Event::Contended { .. })).count(), 2);
    }

    #[test]
    fn statics_change_kind_or_parent_only_by_request() {
        let (b, mut i) = setup();
        assert!(i.static_link(&b, from(0), t("base", "laser", 0)).unwrap());
        assert!(!i.static_link(&b, from(0), t("base", "laser", 0)).unwrap(), "no change");
        let e = i.dynamic(&b, from(0), t("base", "laser", 1), 0).unwrap_err();
        assert!(matches!(e, Refusal::StaticLink { ref parent, .. } if parent == "base"));
        let e = i.static_link(&b, from(0), t("mast", "laser", 0)).unwrap_err();
        assert!(
            matches!(e, Refusal::Reparent { ref parent, ref requested, .. } if parent == "base" && requested == "mast")
        );
        assert!(e.to_string().contains("\"base\""), "names the current parent: {e}");
        i.dynamic(&b, from(0), t("odom", "base", 1), 0).unwrap();
        assert!(matches!(i.static_link(&b, from(0), t("odom", "base", 0)), Err(Refusal::DynamicLink { .. })));
        let g = i.generation();
        assert!(i.remove(&b, "laser"));
        assert!(i.generation() > g && i.statics().is_empty());
        assert!(!i.remove(&b, "laser"), "gone");
        i.dynamic(&b, from(0), t("base", "laser", 2), 0).unwrap();
    }

    #[test]
    fn one_far_future_sample_does_not_wedge_a_link_and_a_jump_back_clears_once() {
        let (b, mut i) = setup();
        i.admit(&header(1, "odo"), 1, 0);
        i.dynamic(&b, from(1), t("odom", "base", 100), 0).unwrap();
        i.dynamic(&b, from(1), t("odom", "base", 7_000_000_000), 0).unwrap(); // year 2200
        i.dynamic(&b, from(1), t("odom", "base", 101), 0).unwrap();
        i.dynamic(&b, from(1), t("odom", "base", 102), 0).unwrap();
        let held = b.links();
        assert_eq!((held[0].samples, held[0].newest), (2, Stamp::from_nanos(102 * SEC)));
        assert_eq!(i.time_jumps, 1, "once");
    }

    #[test]
    fn stamps_too_far_ahead_are_refused_when_checked() {
        let b = Buffer::new();
        let mut i = Ingest::new(Rules::default(), Duration::from_secs(10), 1);
        let e = i.dynamic(&b, from(0), t("odom", "base", 1_000), 0).unwrap_err();
        assert!(matches!(e, Refusal::FutureStamp { .. }));
        i.dynamic(&b, from(0), t("odom", "base", 10), 0).unwrap();
    }

    #[test]
    fn the_publisher_table_is_bounded() {
        let b = Buffer::new();
        let rules = Rules { max_publishers: 2, max_links: 3, max_ahead: None };
        let mut i = Ingest::new(rules, Duration::from_secs(10), 1);
        assert!(i.admit(&header(1, "a"), 1, 0) && i.admit(&header(2, "b"), 1, 0));
        assert!(!i.admit(&header(3, "c"), 1, 0));
        assert_eq!(i.untracked, 1);
        i.publisher_gone(1, 1);
        assert!(i.admit(&header(3, "c"), 1, 0), "a dead one makes room");
        for (n, child) in ["a", "b", "c"].iter().enumerate() {
            i.dynamic(&b, from(0), t("w", child, n as i64), 0).unwrap();
        }
        assert!(matches!(i.dynamic(&b, from(0), t("w", "d", 1), 0), Err(Refusal::Exhausted { .. })));
    }
}
