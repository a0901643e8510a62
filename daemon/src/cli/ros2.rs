//! `frametree ros2`: bridge a ROS 2 graph and a frametree daemon (see [`crate::ros2`]).

use std::net::IpAddr;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::Context as _;
use clap::Args;

use super::Service;
use crate::ros2::dds::TfTopics;
use crate::ros2::{BridgeOptions, Direction, Planar, RosOptions, Transport};

/// Arguments of `frametree ros2`.
#[derive(Debug, Args)]
pub struct Ros2Args {
    #[command(flatten)]
    service: Service,
    /// The middleware: dds, or zenoh (as rmw_zenoh; built with the cargo feature `ros2-zenoh`).
    #[arg(long, value_enum, default_value_t = Transport::Dds)]
    transport: Transport,
    /// The domain of the ROS 2 graph.
    #[arg(long, env = "ROS_DOMAIN_ID", default_value_t = 0, value_name = "ID")]
    domain: u16,
    /// Which way transforms cross: in (ROS -> frametree), out (frametree -> ROS), or both.
    #[arg(long, value_enum, default_value_t = Direction::Both)]
    direction: Direction,
    /// Largest roll or pitch (radians) of a transform from ROS still taken as planar.
    #[arg(long, default_value_t = 1e-3, value_name = "RAD")]
    tilt_tolerance: f64,
    /// Keep the yaw of transforms tilted beyond the tolerance instead of refusing them.
    #[arg(long)]
    project: bool,
    /// How often frametree's own links are read and sent to /tf, per second.
    #[arg(long, default_value_t = 100.0, value_name = "HZ")]
    out_rate: f64,
    /// Use only the network interface with this address (repeatable; default: all, or
    /// loopback alone when ROS_LOCALHOST_ONLY=1 or ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
    #[arg(long = "interface", value_name = "IP")]
    interfaces: Vec<IpAddr>,
    /// The ROS 2 node's name.
    #[arg(long, default_value = "frametree_bridge", value_name = "NAME")]
    node_name: String,
    /// The node's namespace; relative topic names resolve in it (`/robot1`: `/robot1/tf`).
    #[arg(long, default_value = "/", value_name = "NS")]
    namespace: String,
    /// The dynamic tf topic (absolute, or relative to --namespace).
    #[arg(long, default_value = "/tf", value_name = "TOPIC")]
    tf_topic: String,
    /// The static tf topic (absolute, or relative to --namespace).
    #[arg(long, default_value = "/tf_static", value_name = "TOPIC")]
    tf_static_topic: String,
    /// Prepended to every frame from ROS (`robot1/`: `odom` is `robot1/odom` in frametree);
    /// only frametree links whose child has it go to ROS, without it.
    #[arg(long, default_value = "", value_name = "PREFIX")]
    frame_prefix: String,
}

/// Runs the bridge until SIGINT or SIGTERM.
///
/// # Errors
/// Bad arguments, no daemon at the root, or a ROS 2 graph that cannot be joined.
pub fn run(args: Ros2Args) -> anyhow::Result<()> {
    if !(args.tilt_tolerance.is_finite() && args.tilt_tolerance >= 0.0) {
        anyhow::bail!(
            "--tilt-tolerance must be a non-negative number of radians, not {}",
            args.tilt_tolerance
        );
    }
    if !(args.out_rate.is_finite() && args.out_rate > 0.0) {
        anyhow::bail!("--out-rate must be a positive number per second, not {}", args.out_rate);
    }
    let topics = TfTopics {
        namespace: args.namespace.clone(),
        tf: args.tf_topic.clone(),
        tf_static: args.tf_static_topic.clone(),
    };
    for topic in [&topics.tf, &topics.tf_static] {
        topics.name(topic).with_context(|| {
            format!("{topic:?} (in namespace {:?}) is not a ROS 2 topic name", topics.namespace)
        })?;
    }
    if !args.frame_prefix.is_empty() {
        frametree::frame::validate(&args.frame_prefix)
            .with_context(|| format!("--frame-prefix {:?} cannot start a frame id", args.frame_prefix))?;
    }
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
    }
    let options = BridgeOptions {
        root: args.service.root.clone(),
        direction: args.direction,
        out_period: Duration::from_secs_f64(1.0 / args.out_rate),
        ros: RosOptions {
            transport: args.transport,
            domain: args.domain,
            networks: args.interfaces,
            node_name: args.node_name,
            planar: Planar { tolerance: args.tilt_tolerance, project: args.project },
            topics: TfTopics {
                namespace: args.namespace,
                tf: args.tf_topic,
                tf_static: args.tf_static_topic,
            },
            frame_prefix: args.frame_prefix,
        },
    };
    let counters = crate::ros2::run(options, stop)
        .with_context(|| format!("cannot bridge ROS 2 and {:?}", args.service.root))?;
    tracing::info!("bridge stopped: {counters}");
    Ok(())
}
