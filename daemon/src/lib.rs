//! The frametree daemon and its tools, as a library so that tests and benchmarks can run them
//! in process: [`server`] (the owner of the tree), [`gateway`] (its iceoryx2 side, a supervised child), [`handler`] (pure request handling),
//! [`streams`], [`stats`], [`persist`] (the state file), [`mirror`] (the tree in read-only shared memory), [`feed`] (odometry sources), [`svg`]
//! (plots drawn without other programs), [`bench`](mod@bench) (the latency harness), [`child`] (child
//! processes that never outlive us), [`planar`] (3-D transforms made planar), [`realtime`] (SCHED_FIFO for the loop), [`static_links`]
//! (sets of statics from a URDF or a TOML list), [`frame_rows`] (the tree as rows, for `frames`,
//! `monitor` and the web view), `ros2` (the ROS 2 bridge, cargo feature
//! `ros2`), `web` (the live view in the browser and in Foxglove, cargo feature `web`; both on
//! by default), and [`cli`] (the subcommands of the `frametree` binary).

#![warn(missing_docs)]

pub mod bench;
pub mod child;
pub mod cli;
pub mod feed;
pub mod frame_rows;
pub mod gateway;
pub mod handler;
pub mod ingest;
pub mod logging;
pub mod mirror;
pub mod persist;
pub mod planar;
pub mod reads;
pub mod realtime;
#[cfg(feature = "ros2")]
pub mod ros2;
pub mod server;
pub mod static_links;
pub mod stats;
pub mod streams;
pub mod svg;
#[cfg(feature = "web")]
pub mod web;

pub use server::{ServeError, ServeOptions, Server};
