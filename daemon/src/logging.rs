//! Logging for the binaries: `tracing` with an env filter (`RUST_LOG` wins over `-v`/`-q`),
//! and iceoryx2's own logs routed into it at a matching level.
//!
//! Other crates' logs (RustDDS, ros2-client, zenoh...) show only their errors by default and
//! their warnings from `-v` on: at their own defaults they fill the bridge's log with discovery
//! chatter (every matched reader, "no locators", a `Broken pipe` per socket at shutdown, "ROS_DISTRO
//! is not set"), and what matters of it frametree reports itself. Once a binary is stopping
//! ([`quiet_dependencies`]) they are silenced altogether: RustDDS and ros2-client log ERRORs
//! while they tear down after a normal Ctrl-C.

use std::io::IsTerminal;
use std::sync::OnceLock;

use iceoryx2::prelude::{LogLevel, set_log_level};
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{EnvFilter, Registry, reload};

/// The crates whose logs are frametree's own (and iceoryx2's router, whose level iceoryx2
/// sets itself).
const OURS: [&str; 3] = ["frametree", "frametree_daemon", "iceoryx2_bb_loggers"];

/// The filter's handle and our level, when the filter is ours (not `RUST_LOG`'s).
static RELOAD: OnceLock<(reload::Handle<EnvFilter, Registry>, &'static str)> = OnceLock::new();

/// The filter: `ours` for frametree's crates (iceoryx2's router passes everything), `deps` for
/// every other crate.
fn filter(ours: &str, deps: &str) -> EnvFilter {
    let directives: Vec<String> = OURS
        .iter()
        .map(|c| match *c {
            "iceoryx2_bb_loggers" => format!("{c}=trace"),
            _ => format!("{c}={ours}"),
        })
        .collect();
    EnvFilter::new(format!("{deps},{}", directives.join(",")))
}

/// Installs the subscriber: `verbosity` 0 is info, 1 debug, 2+ trace, -1 warnings only,
/// -2 errors only (other crates: errors only, warnings from 1, debug from 2). Logs go to
/// stderr.
///
/// iceoryx2's own warnings show from `-v` on: at the default level they would include one about
/// a missing iceoryx2 config file, which it prints whenever it cleans up after a dead process
/// whose details are gone (frametree never uses a config file; it builds the same config in
/// code everywhere), and what frametree does about dead processes it logs itself.
pub fn init(verbosity: i8) {
    let (ours, deps, iceoryx) = match verbosity {
        i8::MIN..=-2 => ("error", "error", LogLevel::Fatal),
        -1 => ("warn", "error", LogLevel::Error),
        0 => ("info", "error", LogLevel::Error),
        1 => ("debug", "warn", LogLevel::Warn),
        _ => ("trace", "debug", LogLevel::Debug),
    };
    set_log_level(iceoryx);
    let from_env = EnvFilter::try_from_default_env().ok();
    let is_ours = from_env.is_none();
    let (layer, handle) = reload::Layer::new(from_env.unwrap_or_else(|| filter(ours, deps)));
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false);
    if tracing_subscriber::registry().with(layer).with(fmt).try_init().is_ok() && is_ours {
        let _ = RELOAD.set((handle, ours));
    }
}

/// From now on, only frametree's own logs: for a binary that is stopping, whose dependencies
/// log errors while they tear down. Nothing changes when `RUST_LOG` set the filter.
pub fn quiet_dependencies() {
    if let Some((handle, ours)) = RELOAD.get() {
        let _ = handle.reload(filter(ours, "off"));
    }
}
