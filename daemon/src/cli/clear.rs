//! `frametree clear [--dynamic-only]`: tf2's `clear()` over IPC: every link removed (or only
//! the dynamic samples, statics kept).

use std::time::Duration;

use anyhow::Context as _;
use clap::Args;
use frametree::ipc::ClientBuilder;

use super::Service;

/// Arguments of `frametree clear`.
#[derive(Debug, Args)]
pub struct ClearArgs {
    /// Drop only the dynamic samples: static links stay.
    #[arg(long)]
    dynamic_only: bool,
    #[command(flatten)]
    service: Service,
    /// Seconds to wait for the daemon.
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS")]
    timeout: f64,
}

/// Clears the daemon's tree.
///
/// # Errors
/// When the daemon is absent, does not answer, or cannot save the (now empty) statics.
pub fn run(args: ClearArgs) -> anyhow::Result<()> {
    let timeout = Duration::try_from_secs_f64(args.timeout).context("--timeout must be a positive number")?;
    let client = ClientBuilder::new().service(&args.service.root).timeout(timeout).build()?;
    let changed = client.clear(args.dynamic_only).context("the tree was not cleared")?;
    println!("{changed} links cleared");
    Ok(())
}
