//! `frametree static PARENT CHILD X Y THETA`: store a static link and exit once it is stored
//! (and saved, when the daemon has a state file); `frametree static --remove CHILD` removes one.

use std::time::Duration;

use anyhow::Context as _;
use clap::Args;
use frametree::ipc::{ClientBuilder, Persistence};
use frametree::{Se2, Stamp, StampedTransform};

use super::Service;

/// Arguments of `frametree static`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct StaticArgs {
    /// The parent frame.
    #[arg(required_unless_present = "remove")]
    parent: Option<String>,
    /// The child frame.
    #[arg(required_unless_present = "remove")]
    child: Option<String>,
    /// x of the child's origin in the parent, metres.
    #[arg(required_unless_present = "remove")]
    x: Option<f64>,
    /// y of the child's origin in the parent, metres.
    #[arg(required_unless_present = "remove")]
    y: Option<f64>,
    /// Rotation of the child in the parent, radians.
    #[arg(required_unless_present = "remove")]
    theta: Option<f64>,
    /// Remove the link of CHILD (static or dynamic) instead: the frame becomes a root.
    #[arg(long, value_name = "CHILD", conflicts_with_all = ["parent", "child", "x", "y", "theta"])]
    remove: Option<String>,
    /// Replace the link even if it has another parent or is dynamic (a deliberate change).
    #[arg(long)]
    replace: bool,
    #[command(flatten)]
    service: Service,
    /// Seconds to wait for the daemon.
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS")]
    timeout: f64,
}

/// Sends the link (or its removal) and waits for the daemon's answer.
///
/// # Errors
/// When the daemon is absent, refuses the link, cannot save it, or does not answer in time.
pub fn run(args: StaticArgs) -> anyhow::Result<()> {
    let timeout = Duration::try_from_secs_f64(args.timeout).context("--timeout must be a positive number")?;
    let client = ClientBuilder::new().service(&args.service.root).timeout(timeout).build()?;
    if let Some(child) = &args.remove {
        let removed = client.remove_link(child).with_context(|| format!("link of {child} not removed"))?;
        anyhow::ensure!(removed, "{child} has no link to remove");
        return Ok(());
    }
    let missing = || anyhow::anyhow!("PARENT CHILD X Y THETA are required");
    let (parent, child) = (args.parent.ok_or_else(missing)?, args.child.ok_or_else(missing)?);
    let pose =
        Se2::new(args.x.ok_or_else(missing)?, args.y.ok_or_else(missing)?, args.theta.ok_or_else(missing)?);
    let t = StampedTransform::new(&parent, &child, Stamp::now(), pose);
    let stored = if args.replace { client.replace_static(&t) } else { client.insert_static_persisted(&t) };
    match stored.with_context(|| format!("static link {parent} -> {child} not stored"))? {
        Persistence::Saved => {}
        Persistence::NoStateFile => {
            eprintln!("stored; the daemon has no --state file, so it is lost when the daemon stops")
        }
    }
    Ok(())
}
