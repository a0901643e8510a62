//! The frametree daemon and its tools, as a library so that tests and benchmarks can run them
//! in process: [`server`] (the one iceoryx2 thread), [`handler`] (pure request handling),
//! [`streams`], [`stats`], [`persist`] (the state file), [`feed`] (odometry sources), [`svg`]
//! (plots drawn without other programs), [`bench`](mod@bench) (the latency harness), [`child`] (child
//! processes that never outlive us), `web` (the live view in the browser and in Foxglove, with
//! the default feature `web`), and [`cli`] (the subcommands of the `frametree` binary).

pub mod bench;
pub mod child;
pub mod cli;
pub mod feed;
pub mod handler;
pub mod logging;
pub mod persist;
pub mod server;
pub mod stats;
pub mod streams;
pub mod svg;
#[cfg(feature = "web")]
pub mod web;

pub use server::{ServeError, ServeOptions, Server};
