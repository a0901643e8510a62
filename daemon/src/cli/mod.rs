//! The subcommands of the `frametree` binary: their arguments (clap) and what each does.

mod bench;
mod clear;
mod demo;
mod echo;
pub(crate) mod frames;
mod gateway;
mod gc;
mod monitor;
mod odometry;
#[cfg(feature = "mcap")]
mod play;
mod publish_watch;
#[cfg(feature = "mcap")]
mod record;
#[cfg(feature = "ros2")]
mod ros2;
mod serve;
mod static_link;
#[cfg(feature = "web")]
mod web;

use clap::{Args, Parser, Subcommand};

/// The `--help` heading of the options every subcommand takes.
const GLOBAL: &str = "Global options";

/// frametree: a frame tree for planar robots, served over zero-copy shared memory.
#[derive(Debug, Parser)]
#[command(name = "frametree", version, about, propagate_version = true)]
pub struct Cli {
    /// More log output (-v debug, -vv trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true, help_heading = GLOBAL)]
    pub verbose: u8,
    /// Less log output (-q warnings only, -qq errors only).
    #[arg(short, long, action = clap::ArgAction::Count, global = true, help_heading = GLOBAL)]
    pub quiet: u8,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

impl Cli {
    /// The log verbosity: -2 (errors) ..= 2 (trace).
    pub fn verbosity(&self) -> i8 {
        (self.verbose.min(2) as i8) - (self.quiet.min(2) as i8)
    }
}

/// Which daemon to talk to.
#[derive(Debug, Clone, Args)]
pub struct Service {
    /// The service root of the daemon.
    #[arg(
        long = "service",
        env = "FRAMETREE_SERVICE",
        default_value = "frametree",
        value_name = "ROOT",
        help_heading = GLOBAL
    )]
    pub root: String,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the daemon in the foreground (SIGINT/SIGTERM stop it).
    Serve(serve::ServeArgs),
    /// Store a static transform PARENT -> CHILD in the daemon, and exit once it is stored and
    /// saved (or remove one with --remove CHILD).
    Static(static_link::StaticArgs),
    /// Remove every link (tf2's clear), or with --dynamic-only every dynamic sample.
    Clear(clear::ClearArgs),
    /// Remove what dead processes left in the runtime directory (killed daemons' mirrors, dead nodes' files).
    Gc(gc::GcArgs),
    /// Print the pose of SOURCE in TARGET (tf2_echo's argument order).
    Echo(echo::EchoArgs),
    /// Show the frame tree: text, --json, --dot, or --svg FILE.
    Frames(frames::FramesArgs),
    /// A live view of every link (rate, delay, publisher, losses); with TARGET SOURCE, their chain.
    Monitor(monitor::MonitorArgs),
    /// Integrate wheel motion (CSV or a simulated robot) and publish odom -> base_link.
    Odometry(odometry::OdometryArgs),
    /// Record the tree as a ROS 2 bag (MCAP: /tf, /tf_static; --foxglove for Foxglove).
    #[cfg(feature = "mcap")]
    Record(record::RecordArgs),
    /// Play a bag's /tf and /tf_static (an MCAP file, ROS 2's or ours) into the daemon.
    #[cfg(feature = "mcap")]
    Play(play::PlayArgs),
    /// Bridge a ROS 2 graph (/tf, /tf_static) and the daemon, with no ROS installation.
    #[cfg(feature = "ros2")]
    Ros2(ros2::Ros2Args),
    /// Latency and throughput, side by side with raw iceoryx2 and a Unix socket.
    Bench(bench::BenchArgs),
    /// The server side of a benchmark baseline (used by `bench`).
    #[command(hide = true)]
    BenchPeer(bench::PeerArgs),
    /// The daemon's iceoryx2 side (started by `serve`).
    #[command(hide = true, name = "__gateway")]
    Gateway(gateway::GatewayArgs),
    /// The whole system in one command: daemon, statics, a simulated robot, a pose stream.
    Demo(demo::DemoArgs),
    /// A live view of the frame tree in the browser (and in Foxglove with --foxglove).
    #[cfg(feature = "web")]
    Web(web::WebArgs),
}

impl Command {
    /// Whether it is a server: a process that runs until stopped and whose output is a log.
    /// The other commands print for a reader, and end quietly when the reader goes away.
    pub fn is_server(&self) -> bool {
        match self {
            Command::Serve(_) | Command::BenchPeer(_) | Command::Gateway(_) => true,
            #[cfg(feature = "ros2")]
            Command::Ros2(_) => true,
            #[cfg(feature = "web")]
            Command::Web(_) => true,
            _ => false,
        }
    }
}

/// Runs a subcommand.
///
/// # Errors
/// Whatever the subcommand failed with, to be printed with `{:#}`.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    let quiet = cli.verbosity() < 0;
    match cli.command {
        Command::Serve(args) => serve::run(args),
        Command::Static(args) => static_link::run(args, quiet),
        Command::Clear(args) => clear::run(args),
        Command::Gc(args) => gc::run(args),
        Command::Echo(args) => echo::run(args),
        Command::Odometry(args) => odometry::run(args),
        Command::Frames(args) => frames::run(args),
        Command::Monitor(args) => monitor::run(args),
        Command::Demo(args) => demo::run(args),
        #[cfg(feature = "mcap")]
        Command::Record(args) => record::run(args),
        #[cfg(feature = "mcap")]
        Command::Play(args) => play::run(args),
        #[cfg(feature = "ros2")]
        Command::Ros2(args) => ros2::run(args),
        Command::Bench(args) => bench::run(args),
        Command::BenchPeer(args) => bench::peer(args),
        Command::Gateway(args) => gateway::run(args),
        #[cfg(feature = "web")]
        Command::Web(args) => web::run(args),
    }
}
