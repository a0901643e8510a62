//! `frametree ros2`: a bridge between a ROS 2 graph and a frametree daemon, with no ROS
//! installation (ros2-client on RustDDS, pure Rust).
//!
//! - **Topics**: `/tf` and `/tf_static` by default; `--tf-topic`, `--tf-static-topic` and
//!   `--namespace` name them as ROS 2 resolves names (`--namespace /robot1` makes them
//!   `/robot1/tf`...), and `--frame-prefix robot1/` keeps one robot's frames apart in a shared
//!   tree ([`convert::with_prefix`]).
//! - **In**: `/tf` and `/tf_static` (`tf2_msgs/msg/TFMessage`, with tf2_ros' QoS) become
//!   frametree updates through one [`Publisher`](frametree::ipc::Publisher): parent =
//!   `header.frame_id`, child = `child_frame_id` (leading `/` stripped, as tf2 does), stamp,
//!   x, y and the yaw of the quaternion. z is dropped; a rotation rolled or pitched beyond the
//!   tolerance is refused for that link, counted and reported once ([`frametree::planar`]).
//! - **Out**: frametree's own links (not received from ROS, so nothing echoes) go to `/tf`
//!   (dynamic: each newest sample, read at `--out-rate`) and `/tf_static` (every static link in
//!   one message, transient local, as tf2's static broadcaster does).
//! - **Counters** ([`counters`]): received, accepted, refused by reason, undelivered, sent;
//!   logged every few seconds when they change, and at exit. The daemon shows the bridge as
//!   one more publisher in `frametree frames` and `monitor`.
//!
//! Two threads: the caller's owns the iceoryx2 ports (`tree_side`), another runs the ROS 2
//! node on a small tokio runtime (`ros_side`); channels join them.

pub mod convert;
pub mod counters;
pub mod dds;
pub mod msgs;
mod ros_side;
mod tree_side;

use std::net::IpAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use frametree::ipc::{ClientError, PublisherError};

pub use self::counters::{Counters, Snapshot};
pub use self::dds::JoinError;
use self::ros_side::RosThread;
use self::tree_side::TreeSide;
pub use crate::planar::Planar;

/// Which way transforms cross the bridge.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Direction {
    /// ROS to frametree only.
    In,
    /// frametree to ROS only.
    Out,
    /// Both ways.
    Both,
}

impl Direction {
    fn takes_in(self) -> bool {
        matches!(self, Direction::In | Direction::Both)
    }

    fn sends_out(self) -> bool {
        matches!(self, Direction::Out | Direction::Both)
    }
}

/// Which middleware the bridge speaks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// DDS (RustDDS), as the default ROS 2 middlewares.
    #[default]
    Dds,
    /// Zenoh, as `rmw_zenoh` (cargo feature `ros2-zenoh`): the session's configuration comes
    /// from `ZENOH_SESSION_CONFIG_URI` and `ZENOH_CONFIG_OVERRIDE`, as rmw_zenoh reads it.
    #[cfg(feature = "ros2-zenoh")]
    Zenoh,
}

/// The ROS 2 side's settings.
#[derive(Clone, Debug)]
pub struct RosOptions {
    /// The middleware.
    pub transport: Transport,
    /// The domain (`ROS_DOMAIN_ID`).
    pub domain: u16,
    /// Only the interfaces with these addresses (all when empty; see [`dds::networks`]).
    pub networks: Vec<IpAddr>,
    /// The ROS 2 node's name.
    pub node_name: String,
    /// The planar check.
    pub planar: Planar,
    /// The node's namespace and the tf topics' names.
    pub topics: dds::TfTopics,
    /// Prepended to every frame name from ROS; frametree's links go out only when their child
    /// has it, without it (`robot1/`: ROS' `odom` is frametree's `robot1/odom`).
    pub frame_prefix: String,
}

/// Everything `frametree ros2` is asked to do.
#[derive(Clone, Debug)]
pub struct BridgeOptions {
    /// The frametree service root.
    pub root: String,
    /// Which way.
    pub direction: Direction,
    /// How often frametree's links are read to go out.
    pub out_period: Duration,
    /// The ROS side.
    pub ros: RosOptions,
}

/// Why the bridge could not run.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// The frametree daemon cannot be reached.
    #[error(transparent)]
    Daemon(#[from] ClientError),
    /// The bridge's publisher cannot be set up.
    #[error(transparent)]
    Publisher(#[from] PublisherError),
    /// The ROS 2 graph cannot be joined.
    #[error(transparent)]
    Join(#[from] JoinError),
    /// The ROS 2 thread ended before it said whether it joined.
    #[error("the ROS 2 thread ended before joining the graph")]
    RosThread,
}

/// How many checked batches from ROS wait for the frametree side before more are counted as
/// undelivered.
const QUEUE: usize = 4096;

/// Runs the bridge until `stop` is set; its counters at the end.
///
/// # Errors
/// [`BridgeError`]: no daemon at the root, or the ROS 2 graph cannot be joined.
pub fn run(options: BridgeOptions, stop: Arc<AtomicBool>) -> Result<Snapshot, BridgeError> {
    let counters = Arc::new(Counters::default());
    // The daemon first: without it there is nothing to bridge.
    let mut tree = TreeSide::connect(&options.root, counters.clone(), &options.ros.frame_prefix)?;
    let (to_tree, from_ros) = std::sync::mpsc::sync_channel(QUEUE);
    let (to_ros, from_tree) = tokio::sync::mpsc::channel(64);
    let (ready_tx, ready) = std::sync::mpsc::channel();
    let ros = RosThread {
        options: options.ros.clone(),
        direction: options.direction,
        to_tree,
        from_tree,
        counters: counters.clone(),
        stop: stop.clone(),
    };
    let ros_thread = std::thread::Builder::new()
        .name("ros2".into())
        .spawn(move || ros.run(ready_tx))
        .map_err(|_| BridgeError::RosThread)?;
    match ready.recv() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => {
            let _ = ros_thread.join();
            return Err(e.into());
        }
        Err(_) => return Err(BridgeError::RosThread),
    }
    let (tf, tf_static) = options.ros.topics.full_names();
    tracing::info!(
        root = %options.root,
        domain = options.ros.domain,
        direction = ?options.direction,
        tf,
        tf_static,
        frame_prefix = options.ros.frame_prefix,
        publisher = format!("{:#x}", tree.publisher_id()),
        "bridging ROS 2 and frametree"
    );
    let to_ros = options.direction.sends_out().then_some(&to_ros);
    // ros2-client's zenoh backend keeps no history for late joiners (no transient local):
    // there, `/tf_static` is sent again every second.
    #[cfg(feature = "ros2-zenoh")]
    if options.ros.transport == Transport::Zenoh {
        tree.static_repeat = Some(Duration::from_secs(1));
    }
    tree.run(&from_ros, to_ros, options.out_period, &stop);
    // Stopping: RustDDS and ros2-client log errors while they tear down.
    crate::logging::quiet_dependencies();
    stop.store(true, Ordering::Relaxed);
    let _ = ros_thread.join();
    Ok(counters.snapshot())
}
