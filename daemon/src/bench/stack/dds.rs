//! tf2's model as ROS 2 runs it, without a ROS install: ros2-client nodes on RustDDS over
//! loopback, on a DDS domain of the run's own, with tf2_ros' QoS on `/tf` and `/tf_static`
//! (the bridge's [`crate::ros2::dds`]). The publisher is a node publishing one `TFMessage`
//! of 21 transforms per tick and its statics once (transient local); each listener is a node
//! whose callbacks store every message into its own `Buffer` as it arrives (what a tf2_ros
//! `TransformListener` does), and which looks up at 30 Hz on the same thread.

use std::net::{IpAddr, Ipv4Addr};
use std::pin::pin;
use std::sync::atomic::{AtomicBool, Ordering};

use frametree::{Buffer, StampedTransform};
use futures::StreamExt as _;
use ros2_client::dds::Publisher;

use super::listeners::DdsProbe;
use super::workload::{Arrivals, LOOKUP_PERIOD};
use crate::planar::Planar;
use crate::ros2::convert;
use crate::ros2::dds::{self, TF_QOS, TF_STATIC_QOS, TfTopics};
use crate::ros2::msgs::TfMessage;

const LOOPBACK: [IpAddr; 1] = [IpAddr::V4(Ipv4Addr::LOCALHOST)];

fn failed<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> String {
    move |e| format!("{what}: {e:?}")
}

/// The publisher's node: its two publishers, the node kept going on a thread of its own.
pub struct DdsPublisher {
    tf: Publisher<TfMessage>,
    tf_static: Publisher<TfMessage>,
    _spinner: std::thread::JoinHandle<()>,
    _node: ros2_client::dds::Node,
    _context: ros2_client::dds::Context,
}

impl DdsPublisher {
    /// Joins `domain` as the `tf_publisher` node.
    ///
    /// # Errors
    /// ros2-client's, in words.
    pub fn new(domain: u16) -> Result<DdsPublisher, String> {
        let context = dds::context(domain, &LOOPBACK).map_err(|e| e.to_string())?;
        let mut node = dds::node(&context, "/", "tf_publisher").map_err(|e| e.to_string())?;
        let (tf, tf_static) = dds::tf_topics(&node, &TfTopics::default()).map_err(|e| e.to_string())?;
        let tf = node.create_publisher::<TfMessage>(&tf, Some(TF_QOS)).map_err(failed("/tf publisher"))?;
        let tf_static = node
            .create_publisher::<TfMessage>(&tf_static, Some(TF_STATIC_QOS))
            .map_err(failed("/tf_static publisher"))?;
        let spinner = node.spinner().map_err(failed("spinner"))?;
        let thread = std::thread::spawn(move || {
            if let Ok(rt) = tokio::runtime::Builder::new_current_thread().enable_time().build() {
                let _ = rt.block_on(spinner.spin());
            }
        });
        Ok(DdsPublisher { tf, tf_static, _spinner: thread, _node: node, _context: context })
    }
}

impl Drop for DdsPublisher {
    fn drop(&mut self) {
        // RustDDS logs errors as it leaves the multicast groups of loopback.
        crate::logging::quiet_dependencies();
    }
}

impl super::publishers::Sender for DdsPublisher {
    fn send(&mut self, batch: &[StampedTransform], kind: u8) -> Result<(), String> {
        let msg = TfMessage { transforms: batch.iter().map(convert::to_ros).collect() };
        match kind {
            frametree::wire::kind::STATIC => self.tf_static.publish(msg),
            _ => self.tf.publish(msg),
        }
        .map_err(failed("publish"))
    }
}

/// Runs one listener node on `domain` until `stop`; writes its result to `out`. `ready` is
/// called once its subscriptions exist.
///
/// # Errors
/// ros2-client's, in words, or `out` not writable.
pub(super) fn listener(
    domain: u16,
    mut probe: DdsProbe,
    out: &std::path::Path,
    stop: &AtomicBool,
    ready: impl FnOnce() -> Result<(), String>,
) -> Result<(), String> {
    let rt =
        tokio::runtime::Builder::new_current_thread().enable_time().build().map_err(|e| e.to_string())?;
    let context = dds::context(domain, &LOOPBACK).map_err(|e| e.to_string())?;
    let name = format!("tf_listener_{}", std::process::id());
    let mut node = dds::node(&context, "/", &name).map_err(|e| e.to_string())?;
    let (tf, tf_static) = dds::tf_topics(&node, &TfTopics::default()).map_err(|e| e.to_string())?;
    let tf_sub =
        node.create_subscription::<TfMessage>(&tf, Some(TF_QOS)).map_err(failed("/tf subscription"))?;
    let static_sub = node
        .create_subscription::<TfMessage>(&tf_static, Some(TF_STATIC_QOS))
        .map_err(failed("/tf_static subscription"))?;
    let spinner = node.spinner().map_err(failed("spinner"))?;
    ready()?;
    let buffer = Buffer::new();
    let mut arrivals = Arrivals::default();
    let take = |msg: TfMessage| -> Vec<StampedTransform> {
        msg.transforms.iter().filter_map(|t| convert::from_ros(t, Planar::default()).ok()).collect()
    };
    rt.block_on(async {
        let mut spin = pin!(spinner.spin());
        let mut tf_in = pin!(tf_sub.async_stream());
        let mut static_in = pin!(static_sub.async_stream());
        let mut tick = tokio::time::interval(LOOKUP_PERIOD);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tokio::select! {
                _ = &mut spin => break,
                Some(Ok((msg, _))) = tf_in.next() => probe.store(&buffer, &mut arrivals, take(msg), false),
                Some(Ok((msg, _))) = static_in.next() => probe.store(&buffer, &mut arrivals, take(msg), true),
                _ = tick.tick() => {
                    if stop.load(Ordering::Relaxed) {
                        break;
                    }
                    probe.round(&buffer);
                }
            }
        }
    });
    // RustDDS logs errors as it leaves the multicast groups of loopback.
    crate::logging::quiet_dependencies();
    drop(node);
    probe.finish(arrivals, out)
}
