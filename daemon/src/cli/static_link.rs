//! `frametree static PARENT CHILD X Y THETA`: store a static link and exit once it is stored.

use std::time::Duration;

use anyhow::Context as _;
use clap::Args;
use frametree::ipc::ClientBuilder;
use frametree::{Se2, Stamp, StampedTransform};

use super::Service;

/// Arguments of `frametree static`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct StaticArgs {
    /// The parent frame.
    parent: String,
    /// The child frame.
    child: String,
    /// x of the child's origin in the parent, metres.
    x: f64,
    /// y of the child's origin in the parent, metres.
    y: f64,
    /// Rotation of the child in the parent, radians.
    theta: f64,
    #[command(flatten)]
    service: Service,
    /// Seconds to wait for the daemon.
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS")]
    timeout: f64,
}

/// Sends the link and waits for the daemon's answer.
///
/// # Errors
/// When the daemon is absent, refuses the link, or does not answer in time.
pub fn run(args: StaticArgs) -> anyhow::Result<()> {
    let timeout = Duration::try_from_secs_f64(args.timeout).context("--timeout must be a positive number")?;
    let client = ClientBuilder::new().service(&args.service.root).timeout(timeout).build()?;
    let t =
        StampedTransform::new(&args.parent, &args.child, Stamp::now(), Se2::new(args.x, args.y, args.theta));
    client
        .insert_static(&t)
        .with_context(|| format!("static link {} -> {} not stored", args.parent, args.child))?;
    Ok(())
}
