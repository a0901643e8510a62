//! The frametree side of the bridge: forwards what came from ROS to the daemon through one
//! [`Publisher`], and reads the daemon's links at `--out-rate` to hand frametree's own links
//! (those not received from ROS) to the ROS side. It owns the iceoryx2 ports, so it is the
//! thread that called [`run`](super::run).

use std::collections::{BTreeMap, HashMap, HashSet};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use frametree::ipc::{Client, ClientBuilder, Publisher, PublisherBuilder, PublisherError};
use frametree::{FrameName, LinkKind, Se2, Stamp, StampedTransform};
use tracing::{info, warn};

use super::BridgeError;
use super::convert;
use super::counters::{Counters, Snapshot};
use super::msgs::TfMessage;
use super::ros_side::{ToRos, ToTree};

/// How often the bridge's counters are logged (when they changed).
const SUMMARY_EVERY: Duration = Duration::from_secs(5);

/// How many frames received from ROS are remembered (to keep them out of what goes back):
/// names come from other processes, so the set is bounded.
const MAX_FROM_ROS: usize = 100_000;

/// The frametree side's state.
pub(super) struct TreeSide {
    publisher: Publisher,
    client: Client,
    counters: Arc<Counters>,
    /// Children received from ROS: never sent back.
    from_ros: HashSet<FrameName>,
    /// Refusals by the daemon's checks before sending, reported once per link.
    invalid_reported: HashSet<(FrameName, FrameName)>,
    /// The daemon's newest refusal, as last logged.
    last_refusal: Option<frametree::wire::Refusal>,
    /// Whether the last delivery worked (logs say when it changes).
    delivering: bool,
    /// Whether the last read of the links worked.
    reading: bool,
    /// frametree's own static links as last sent: child -> (parent, value).
    statics_sent: BTreeMap<FrameName, (FrameName, Se2)>,
    /// Whether `/tf_static` must be sent again (it changed, or the last send did not go out).
    statics_dirty: bool,
    /// How often `/tf_static` is sent again though unchanged, for a middleware that does not
    /// keep it for late joiners (`None`: never, transient local does).
    pub(super) static_repeat: Option<Duration>,
    /// When `/tf_static` was last sent.
    statics_sent_at: Instant,
    /// frametree's own dynamic links as last sent: child -> (newest stamp, inserts then).
    dynamic_sent: HashMap<FrameName, (Stamp, u64)>,
    /// The `--frame-prefix`: only links whose child has it go out, without it.
    prefix: String,
}

impl TreeSide {
    /// Connects to the daemon of `root` (and checks that it answers).
    ///
    /// # Errors
    /// When no daemon serves `root`, or its services cannot be opened.
    pub(super) fn connect(
        root: &str,
        counters: Arc<Counters>,
        prefix: &str,
    ) -> Result<TreeSide, BridgeError> {
        let client = ClientBuilder::new().service(root).build()?;
        client.hello()?;
        let publisher = PublisherBuilder::new().service(root).name("frametree ros2").build()?;
        Ok(TreeSide {
            publisher,
            client,
            counters,
            from_ros: HashSet::new(),
            invalid_reported: HashSet::new(),
            last_refusal: None,
            delivering: true,
            reading: true,
            statics_sent: BTreeMap::new(),
            statics_dirty: false,
            static_repeat: None,
            statics_sent_at: Instant::now(),
            dynamic_sent: HashMap::new(),
            prefix: prefix.to_owned(),
        })
    }

    /// The id the daemon knows the bridge's publisher by.
    pub(super) fn publisher_id(&self) -> u64 {
        self.publisher.id()
    }

    /// Serves until `stop` is set or the ROS side ends.
    pub(super) fn run(
        &mut self,
        from_ros: &Receiver<ToTree>,
        to_ros: Option<&tokio::sync::mpsc::Sender<ToRos>>,
        out_period: Duration,
        stop: &AtomicBool,
    ) {
        let mut next_read = Instant::now();
        let mut next_summary = Instant::now() + SUMMARY_EVERY;
        let mut last_summary = Snapshot::default();
        while !stop.load(Ordering::Relaxed) {
            let now = Instant::now();
            let until = match to_ros {
                Some(_) => next_read.min(next_summary),
                None => next_summary,
            };
            let wait = until.saturating_duration_since(now).min(Duration::from_millis(100));
            match from_ros.recv_timeout(wait) {
                Ok(first) => {
                    self.forward(first);
                    // Whatever queued up meanwhile goes too, before the next read.
                    for _ in 0..256 {
                        match from_ros.try_recv() {
                            Ok(more) => self.forward(more),
                            Err(_) => break,
                        }
                    }
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
            let now = Instant::now();
            if let Some(to_ros) = to_ros
                && now >= next_read
            {
                self.send_own_links(to_ros);
                next_read = (next_read + out_period).max(now);
            }
            if now >= next_summary {
                self.refresh_daemon_refused();
                let snapshot = self.counters.snapshot();
                if snapshot != last_summary {
                    info!("bridge: {snapshot}");
                    last_summary = snapshot;
                }
                next_summary = now + SUMMARY_EVERY;
            }
        }
        if let Err(e) = self.publisher.flush() {
            warn!(error = %e, "the last updates may not have reached the daemon");
        }
        self.refresh_daemon_refused();
    }

    /// Sends one batch from ROS to the daemon; what cannot go is counted, never dropped silently.
    fn forward(&mut self, batch: ToTree) {
        let (mut batch, is_static) = match batch {
            ToTree::Dynamic(b) => (b, false),
            ToTree::Static(b) => (b, true),
        };
        while !batch.is_empty() {
            let sent = match is_static {
                true => self.publisher.send_static_batch(&batch),
                false => self.publisher.send_batch(&batch),
            };
            match sent {
                Ok(()) => {
                    Counters::add(&self.counters.forwarded, batch.len() as u64);
                    if !self.delivering {
                        info!("the daemon takes updates again");
                        self.delivering = true;
                    }
                    for t in batch {
                        if self.from_ros.len() < MAX_FROM_ROS || self.from_ros.contains(&t.child) {
                            self.from_ros.insert(t.child);
                        }
                    }
                    return;
                }
                // One transform the buffer would refuse (parent == child): nothing was sent;
                // drop that one, count it, and send the rest.
                Err(PublisherError::Invalid { index, error }) => {
                    let t = batch.remove(index);
                    Counters::add(&self.counters.refused_bad_frame, 1);
                    if self.invalid_reported.len() < MAX_FROM_ROS
                        && self.invalid_reported.insert((t.parent.clone(), t.child.clone()))
                    {
                        warn!(link = %format!("{} -> {}", t.parent, t.child), "refused from ROS: {error}");
                    }
                }
                Err(e) => {
                    Counters::add(&self.counters.undelivered, batch.len() as u64);
                    if self.delivering {
                        warn!(error = %e, "updates from ROS are not delivered (counted as undelivered)");
                        self.delivering = false;
                    }
                    return;
                }
            }
        }
    }

    /// What the daemon did with the forwarded updates, as its acknowledgements say.
    fn refresh_daemon_refused(&mut self) {
        let delivery = self.publisher.delivery();
        self.counters.daemon_refused.store(delivery.refused, Ordering::Relaxed);
        self.counters.lost.store(delivery.lost, Ordering::Relaxed);
        self.counters.stored.store(delivery.stored, Ordering::Relaxed);
        if let Some(refusal) = delivery.last_refusal
            && self.last_refusal.as_ref() != Some(&refusal)
        {
            warn!("refused by the daemon: {refusal}");
            self.last_refusal = Some(refusal);
        }
    }

    /// Reads the daemon's links and hands frametree's own to the ROS side: dynamic links whose
    /// newest sample is new on `/tf`, and every static link on `/tf_static` when that set changed.
    fn send_own_links(&mut self, to_ros: &tokio::sync::mpsc::Sender<ToRos>) {
        let links = match self.client.links() {
            Ok(links) => {
                if !self.reading {
                    info!("reading the daemon's links again");
                    self.reading = true;
                }
                links
            }
            Err(e) => {
                if self.reading {
                    warn!(error = %e, "cannot read the daemon's links; nothing goes to ROS meanwhile");
                    self.reading = false;
                }
                return;
            }
        };
        let mut statics = BTreeMap::new();
        let mut tf = TfMessage::default();
        for link in links {
            let info = link.info;
            if link.publisher_id == self.publisher.id() || self.from_ros.contains(&info.child) {
                continue;
            }
            if !self.prefix.is_empty() && !info.child.starts_with(self.prefix.as_str()) {
                continue;
            }
            match info.kind {
                LinkKind::Static => {
                    statics.insert(info.child, (info.parent, info.value));
                }
                LinkKind::Dynamic => {
                    let last = self.dynamic_sent.get(&info.child).copied();
                    if last.is_some_and(|(stamp, _)| info.newest <= stamp) {
                        continue;
                    }
                    if let Some((_, inserts)) = last {
                        let between = info.inserts.saturating_sub(inserts).saturating_sub(1);
                        Counters::add(&self.counters.out_skipped, between);
                    }
                    let t = StampedTransform {
                        parent: info.parent,
                        child: info.child.clone(),
                        stamp: info.newest,
                        transform: info.value,
                    };
                    if let Some(t) = convert::without_prefix(t, &self.prefix) {
                        tf.transforms.push(convert::to_ros(&t));
                    }
                    self.dynamic_sent.insert(info.child, (info.newest, info.inserts));
                }
            }
        }
        if !tf.transforms.is_empty() {
            let n = tf.transforms.len() as u64;
            match to_ros.try_send(ToRos::Tf(tf)) {
                Ok(()) => Counters::add(&self.counters.sent_tf, n),
                Err(_) => Counters::add(&self.counters.out_skipped, n),
            }
        }
        if statics != self.statics_sent {
            self.statics_sent = statics;
            self.statics_dirty = true;
        }
        if let Some(every) = self.static_repeat
            && !self.statics_sent.is_empty()
            && self.statics_sent_at.elapsed() >= every
        {
            self.statics_dirty = true;
        }
        if self.statics_dirty {
            let stamp = Stamp::now();
            let msg = TfMessage {
                transforms: self
                    .statics_sent
                    .iter()
                    .filter_map(|(child, (parent, value))| {
                        let t = StampedTransform {
                            parent: parent.clone(),
                            child: child.clone(),
                            stamp,
                            transform: *value,
                        };
                        convert::without_prefix(t, &self.prefix).map(|t| convert::to_ros(&t))
                    })
                    .collect(),
            };
            let n = msg.transforms.len() as u64;
            if to_ros.try_send(ToRos::Static(msg)).is_ok() {
                Counters::add(&self.counters.sent_static, n);
                self.statics_dirty = false;
                self.statics_sent_at = Instant::now();
            }
        }
    }
}
