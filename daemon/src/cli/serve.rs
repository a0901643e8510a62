//! `frametree serve`: the daemon in the foreground.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::Context as _;
use clap::Args;

use super::Service;
use crate::server::{ServeOptions, Server};

/// Arguments of `frametree serve`.
#[derive(Debug, Args)]
pub struct ServeArgs {
    #[command(flatten)]
    service: Service,
    /// Seconds of history kept per link.
    #[arg(long, default_value_t = 10.0, value_name = "SECONDS")]
    cache: f64,
    /// Save static links to this file whenever they change, and load them at start.
    #[arg(long, value_name = "FILE")]
    state: Option<PathBuf>,
    /// Microseconds the loop spins for more work before it blocks (0: block at once).
    #[arg(long, default_value_t = 200, value_name = "MICROS")]
    spin_us: u64,
    /// Most samples kept per link (each link of the shared-memory mirror holds this many).
    #[arg(long, default_value_t = crate::mirror::DEFAULT_MAX_SAMPLES, value_name = "N")]
    max_samples: usize,
    /// Most frames the tree holds (the shared-memory mirror is sized for them; a transform
    /// naming one more is refused).
    #[arg(long, default_value_t = crate::mirror::DEFAULT_MAX_FRAMES, value_name = "N")]
    max_frames: usize,
    /// Clients the services are made for.
    #[arg(long, default_value_t = 128, value_name = "N")]
    max_clients: usize,
    /// Publishers the services are made for.
    #[arg(long, default_value_t = 64, value_name = "N")]
    max_publishers: usize,
    /// Pose streams open at once.
    #[arg(long, default_value_t = 256, value_name = "N")]
    max_streams: usize,
}

/// Runs the daemon until SIGINT or SIGTERM.
///
/// # Errors
/// When the root is taken, the state file is unusable, or iceoryx2 fails.
pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    if !(args.cache.is_finite() && args.cache > 0.0) {
        anyhow::bail!("--cache must be a positive number of seconds, not {}", args.cache);
    }
    let mut opts = ServeOptions::new(&args.service.root);
    opts.buffer.cache_duration = Duration::from_secs_f64(args.cache);
    opts.buffer.max_samples_per_link = args.max_samples.max(1);
    opts.state = args.state;
    opts.spin = Duration::from_micros(args.spin_us);
    opts.limits.clients = args.max_clients.max(1);
    opts.limits.publishers = args.max_publishers.max(1);
    opts.limits.streams = args.max_streams.max(1);
    opts.max_frames = args.max_frames.max(1);
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
    }
    let mut server = Server::new(opts).with_context(|| format!("cannot serve {:?}", args.service.root))?;
    server.run(&stop)?;
    Ok(())
}
