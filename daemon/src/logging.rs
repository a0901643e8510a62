//! Logging for the binaries: `tracing` with an env filter (`RUST_LOG` wins over `-v`/`-q`),
//! and iceoryx2's own logs routed into it at a matching level.

use std::io::IsTerminal;

use iceoryx2::prelude::{LogLevel, set_log_level};
use tracing_subscriber::EnvFilter;

/// Installs the subscriber: `verbosity` 0 is info, 1 debug, 2+ trace, -1 warnings only,
/// -2 errors only. Logs go to stderr.
///
/// iceoryx2's own warnings show from `-v` on: at the default level they would include one about
/// a missing iceoryx2 config file, which it prints whenever it cleans up after a dead process
/// whose details are gone (frametree never uses a config file; it builds the same config in
/// code everywhere), and what frametree does about dead processes it logs itself.
pub fn init(verbosity: i8) {
    let (ours, iceoryx) = match verbosity {
        i8::MIN..=-2 => ("error", LogLevel::Fatal),
        -1 => ("warn", LogLevel::Error),
        0 => ("info", LogLevel::Error),
        1 => ("debug", LogLevel::Warn),
        _ => ("trace", LogLevel::Debug),
    };
    set_log_level(iceoryx);
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(ours));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .try_init();
}
