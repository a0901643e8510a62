//! The ROS side of the bridge: one thread with a small tokio runtime that holds the ROS 2
//! node, takes `/tf` and `/tf_static` in (converted and checked here, so the frametree side
//! only forwards), and publishes what the frametree side hands it.
//!
//! The bridge's own publications come back on its subscriptions (DDS delivers a participant's
//! samples to its own readers); they are recognised by the writer's GID and dropped, so
//! nothing echoes.

use std::collections::HashSet;
use std::pin::pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Sender, SyncSender, TrySendError};
use std::time::Duration;

use frametree::StampedTransform;
use futures::{Stream, StreamExt};
use ros2_client::{Gid, MessageInfo, ReadResult};
use tracing::{debug, warn};

use super::convert::{self, Refusal};
use super::counters::Counters;
use super::dds::{self, JoinError, TF_QOS, TF_STATIC_QOS};
use super::msgs::TfMessage;
use super::{Direction, RosOptions, Transport};
use crate::planar::{Planar, PlanarError};

/// Transforms from ROS, checked, for the frametree side to forward.
pub(super) enum ToTree {
    /// From `/tf`.
    Dynamic(Vec<StampedTransform>),
    /// From `/tf_static`.
    Static(Vec<StampedTransform>),
}

/// What the frametree side asks the ROS side to publish.
pub(super) enum ToRos {
    /// On `/tf`.
    Tf(TfMessage),
    /// On `/tf_static` (every static link, in one message).
    Static(TfMessage),
}

/// How many (link, refusal kind) pairs are reported one by one before the rest are only
/// counted: names come from other processes, so the set must not grow without bound.
const MAX_REPORTED: usize = 10_000;

/// The refusals already logged, once per link and kind.
struct Reported {
    seen: HashSet<(String, String, &'static str)>,
    full_said: bool,
}

impl Reported {
    fn report(&mut self, parent: &str, child: &str, refusal: &Refusal) {
        if self.seen.len() >= MAX_REPORTED {
            if !self.full_said {
                self.full_said = true;
                warn!("more than {MAX_REPORTED} links refused; further refusals are only counted");
            }
            return;
        }
        if self.seen.insert((parent.to_owned(), child.to_owned(), refusal.kind())) {
            warn!(link = %format!("{parent} -> {child}"), "refused from ROS: {refusal}");
        }
    }
}

/// Converts and checks one message; what passes.
fn take(
    msg: TfMessage,
    planar: Planar,
    prefix: &str,
    counters: &Counters,
    reported: &mut Reported,
) -> Vec<StampedTransform> {
    Counters::add(&counters.received, msg.transforms.len() as u64);
    let mut taken = Vec::with_capacity(msg.transforms.len());
    for t in &msg.transforms {
        match convert::from_ros(t, planar).and_then(|st| convert::with_prefix(st, prefix)) {
            Ok(st) => taken.push(st),
            Err(refusal) => {
                let counter = match refusal {
                    Refusal::Planar(PlanarError::Tilted { .. }) => &counters.refused_tilted,
                    Refusal::Planar(PlanarError::NotRigid { .. }) => &counters.refused_not_rigid,
                    Refusal::BadFrame { .. } => &counters.refused_bad_frame,
                };
                Counters::add(counter, 1);
                reported.report(&t.header.frame_id, &t.child_frame_id, &refusal);
            }
        }
    }
    taken
}

/// The `/tf` and `/tf_static` ports of a node, on either backend: the subscriptions (when
/// the bridge takes ROS in) and the two publishers, with tf2_ros' QoS. Inside a function that
/// returns `Result<_, JoinError>`.
macro_rules! tf_ports {
    ($node:ident, $tf:ident, $tf_static:ident, $takes_in:expr) => {{
        let subs = match $takes_in {
            true => Some((
                $node
                    .create_subscription::<TfMessage>(&$tf, Some(TF_QOS))
                    .map_err(dds::failed("/tf subscription"))?,
                $node
                    .create_subscription::<TfMessage>(&$tf_static, Some(TF_STATIC_QOS))
                    .map_err(dds::failed("/tf_static subscription"))?,
            )),
            false => None,
        };
        let pubs = (
            $node.create_publisher::<TfMessage>(&$tf, Some(TF_QOS)).map_err(dds::failed("/tf publisher"))?,
            $node
                .create_publisher::<TfMessage>(&$tf_static, Some(TF_STATIC_QOS))
                .map_err(dds::failed("/tf_static publisher"))?,
        );
        (subs, pubs)
    }};
}

/// Says on `ready` whether the graph was joined; what was made, if it was.
fn announce<T>(ready: &Sender<Result<(), JoinError>>, joined: Result<T, JoinError>) -> Option<T> {
    match joined {
        Ok(parts) => {
            let _ = ready.send(Ok(()));
            Some(parts)
        }
        Err(e) => {
            let _ = ready.send(Err(e));
            None
        }
    }
}

/// Runs [`RosThread::pump`] over one backend's ports: its (optional) `/tf` and `/tf_static`
/// subscriptions, its two publishers, and what keeps its node going. A macro rather than a
/// function because each backend has its own port types, with the same methods.
macro_rules! pump_ports {
    ($thread:ident, $subs:ident, $tf_pub:ident, $static_pub:ident, $spin:expr) => {{
        let own = [$tf_pub.gid(), $static_pub.gid()];
        let (tf_sub, static_sub) = match &$subs {
            Some((a, b)) => (Some(a), Some(b)),
            None => (None, None),
        };
        let tf_in = futures::stream::iter(tf_sub).flat_map(|s| s.async_stream());
        let static_in = futures::stream::iter(static_sub).flat_map(|s| s.async_stream());
        let publish = |out: ToRos| {
            let (tf_pub, static_pub) = (&$tf_pub, &$static_pub);
            async move {
                let sent = match out {
                    ToRos::Tf(msg) => tf_pub.async_publish(msg).await,
                    ToRos::Static(msg) => static_pub.async_publish(msg).await,
                };
                sent.map_err(|e| format!("{e:?}"))
            }
        };
        $thread.pump(tf_in, static_in, own, publish, $spin).await;
    }};
}

/// Everything the ROS thread needs.
pub(super) struct RosThread {
    pub(super) options: RosOptions,
    pub(super) direction: Direction,
    pub(super) to_tree: SyncSender<ToTree>,
    pub(super) from_tree: tokio::sync::mpsc::Receiver<ToRos>,
    pub(super) counters: Arc<Counters>,
    pub(super) stop: Arc<AtomicBool>,
}

impl RosThread {
    /// Joins the graph, says so on `ready`, then serves until `stop` is set or the frametree
    /// side hangs up.
    pub(super) fn run(self, ready: Sender<Result<(), JoinError>>) {
        let runtime = match self.options.transport {
            Transport::Dds => tokio::runtime::Builder::new_current_thread().enable_time().build(),
            // zenoh runs its own tasks on the runtime it finds, and refuses a current-thread one.
            #[cfg(feature = "ros2-zenoh")]
            Transport::Zenoh => {
                tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build()
            }
        };
        let runtime = match runtime {
            Ok(rt) => rt,
            Err(e) => {
                let _ = ready.send(Err(JoinError::Entity { what: "runtime", detail: e.to_string() }));
                return;
            }
        };
        runtime.block_on(self.serve(ready));
    }

    async fn serve(self, ready: Sender<Result<(), JoinError>>) {
        match self.options.transport {
            Transport::Dds => self.serve_dds(ready).await,
            #[cfg(feature = "ros2-zenoh")]
            Transport::Zenoh => self.serve_zenoh(ready).await,
        }
    }

    /// The DDS backend: the node, its topics and ports, then the loop.
    async fn serve_dds(mut self, ready: Sender<Result<(), JoinError>>) {
        let joined = (|| {
            let context = dds::context(self.options.domain, &dds::networks(&self.options.networks))?;
            let topics = &self.options.topics;
            let mut node = dds::node(&context, &topics.namespace, &self.options.node_name)?;
            let (tf, tf_static) = dds::tf_topics(&node, topics)?;
            let (subs, pubs) = tf_ports!(node, tf, tf_static, self.direction.takes_in());
            let spinner = node.spinner().map_err(dds::failed("node spinner"))?;
            Ok((context, node, subs, pubs, spinner))
        })();
        let Some((_context, _node, subs, (tf_pub, static_pub), spinner)) = announce(&ready, joined) else {
            return;
        };
        pump_ports!(self, subs, tf_pub, static_pub, spinner.spin());
    }

    /// The zenoh backend (rmw_zenoh's key expressions; the session's configuration comes from
    /// `ZENOH_SESSION_CONFIG_URI` / `ZENOH_CONFIG_OVERRIDE`, as rmw_zenoh reads it).
    #[cfg(feature = "ros2-zenoh")]
    async fn serve_zenoh(mut self, ready: Sender<Result<(), JoinError>>) {
        use ros2_client::zenoh::{Context, ContextOptions};
        let joined = (|| {
            let context =
                Context::with_options(ContextOptions::new().domain_id(self.options.domain)).map_err(|e| {
                    JoinError::Participant { domain: self.options.domain, detail: format!("{e:?}") }
                })?;
            let topics = &self.options.topics;
            let name = ros2_client::NodeName::new(&topics.namespace, &self.options.node_name)
                .map_err(dds::failed("node name"))?;
            let node =
                context.new_node(name, ros2_client::NodeOptions::new()).map_err(dds::failed("node"))?;
            let topic = |name: &str, qos: &ros2_client::QosProfile| {
                Ok::<_, JoinError>(node.create_topic(&topics.name(name)?, TfMessage::type_name(), qos))
            };
            let (tf, tf_static) = (topic(&topics.tf, &TF_QOS)?, topic(&topics.tf_static, &TF_STATIC_QOS)?);
            let (subs, pubs) = tf_ports!(node, tf, tf_static, self.direction.takes_in());
            Ok((context, node, subs, pubs))
        })();
        let Some((_context, _node, subs, (tf_pub, static_pub))) = announce(&ready, joined) else {
            return;
        };
        // A zenoh node needs no spinner: its session runs on zenoh's own threads.
        pump_ports!(self, subs, tf_pub, static_pub, std::future::pending::<()>());
    }

    /// The loop, whatever the backend: takes what came in on `/tf` and `/tf_static` (the
    /// bridge's own publications, `own`, excluded), publishes what the frametree side hands
    /// over, until `stop` is set, the frametree side hangs up, or `spin` (what keeps the node
    /// going) ends.
    async fn pump<A, B, P, F, S>(&mut self, tf_in: A, static_in: B, own: [Gid; 2], publish: P, spin: S)
    where
        A: Stream<Item = ReadResult<(TfMessage, MessageInfo)>>,
        B: Stream<Item = ReadResult<(TfMessage, MessageInfo)>>,
        P: Fn(ToRos) -> F,
        F: Future<Output = Result<(), String>>,
        S: Future,
        S::Output: std::fmt::Debug,
    {
        let mut reported = Reported { seen: HashSet::new(), full_said: false };
        let planar = self.options.planar;
        let (mut tf_in, mut static_in, mut spin) = (pin!(tf_in), pin!(static_in), pin!(spin));
        let mut tick = tokio::time::interval(Duration::from_millis(50));
        loop {
            let received: Option<(TfMessage, MessageInfo, bool)> = tokio::select! {
                ended = &mut spin => {
                    warn!(result = ?ended, "the ROS 2 node's spinner ended");
                    break;
                }
                Some(m) = tf_in.next() => match m {
                    Ok((msg, info)) => Some((msg, info, false)),
                    Err(e) => { debug!(error = ?e, "cannot read /tf"); None }
                },
                Some(m) = static_in.next() => match m {
                    Ok((msg, info)) => Some((msg, info, true)),
                    Err(e) => { debug!(error = ?e, "cannot read /tf_static"); None }
                },
                out = self.from_tree.recv() => {
                    let Some(out) = out else { break };
                    let topic = match out { ToRos::Tf(_) => "/tf", ToRos::Static(_) => "/tf_static" };
                    if let Err(e) = publish(out).await {
                        warn!(topic, error = %e, "cannot publish to ROS");
                    }
                    None
                }
                _ = tick.tick() => {
                    if self.stop.load(Ordering::Relaxed) {
                        // RustDDS and ros2-client log errors while they tear down.
                        crate::logging::quiet_dependencies();
                        break
                    }
                    None
                }
            };
            let Some((msg, info, is_static)) = received else { continue };
            if own.contains(&info.publisher_gid()) {
                continue;
            }
            let taken = take(msg, planar, &self.options.frame_prefix, &self.counters, &mut reported);
            if taken.is_empty() {
                continue;
            }
            let n = taken.len() as u64;
            let batch = if is_static { ToTree::Static(taken) } else { ToTree::Dynamic(taken) };
            match self.to_tree.try_send(batch) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => Counters::add(&self.counters.undelivered, n),
                Err(TrySendError::Disconnected(_)) => break,
            }
        }
    }
}
