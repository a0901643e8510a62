//! `frametree static PARENT CHILD X Y THETA`: store a static link and exit once it is stored;
//! or `--urdf FILE` / `--file FILE`: a whole set of them, checked whole first (all stored or
//! none, every problem listed).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;
use clap::Args;
use frametree::ipc::{Client, ClientBuilder};
use frametree::{Se2, Stamp, StampedTransform};

use super::Service;
use crate::planar::Planar;
use crate::static_links::StaticSet;

/// Arguments of `frametree static`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct StaticArgs {
    /// The parent frame.
    #[arg(required_unless_present_any = ["urdf", "file"])]
    parent: Option<String>,
    /// The child frame.
    #[arg(required_unless_present_any = ["urdf", "file"])]
    child: Option<String>,
    /// x of the child's origin in the parent, metres.
    #[arg(required_unless_present_any = ["urdf", "file"])]
    x: Option<f64>,
    /// y of the child's origin in the parent, metres.
    #[arg(required_unless_present_any = ["urdf", "file"])]
    y: Option<f64>,
    /// Rotation of the child in the parent, radians.
    #[arg(required_unless_present_any = ["urdf", "file"])]
    theta: Option<f64>,
    /// Every fixed joint of this robot description (URDF) becomes a static link.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["file", "parent"])]
    urdf: Option<PathBuf>,
    /// Every `[[link]]` of this TOML list (parent, child, x, y, theta) becomes a static link.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["urdf", "parent"])]
    file: Option<PathBuf>,
    /// Largest roll or pitch (radians) of a URDF joint still taken as planar.
    #[arg(long, default_value_t = 1e-3, value_name = "RAD")]
    tilt_tolerance: f64,
    /// Keep the yaw of URDF joints tilted beyond the tolerance instead of refusing them.
    #[arg(long)]
    project: bool,
    /// Check the set against the daemon's tree and say what would be stored; store nothing.
    #[arg(long)]
    check: bool,
    #[command(flatten)]
    service: Service,
    /// Seconds to wait for the daemon.
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS")]
    timeout: f64,
}

/// Sends the link (or the set) and waits for the daemon's answer.
///
/// # Errors
/// When the daemon is absent, refuses a link, or does not answer in time; for a set, every
/// problem found before anything was sent.
pub fn run(args: StaticArgs) -> anyhow::Result<()> {
    let timeout = Duration::try_from_secs_f64(args.timeout).context("--timeout must be a positive number")?;
    let client = ClientBuilder::new().service(&args.service.root).timeout(timeout).build()?;
    if let Some(path) = args.urdf.as_ref().or(args.file.as_ref()) {
        if !(args.tilt_tolerance.is_finite() && args.tilt_tolerance >= 0.0) {
            anyhow::bail!(
                "--tilt-tolerance must be a non-negative number of radians, not {}",
                args.tilt_tolerance
            );
        }
        let planar = Planar { tolerance: args.tilt_tolerance, project: args.project };
        return store_set(&client, path, planar, args.check);
    }
    let (Some(parent), Some(child), Some(x), Some(y), Some(theta)) =
        (args.parent, args.child, args.x, args.y, args.theta)
    else {
        anyhow::bail!("give PARENT CHILD X Y THETA, or --urdf FILE, or --file FILE");
    };
    let t = StampedTransform::new(&parent, &child, Stamp::now(), Se2::new(x, y, theta));
    client.insert_static(&t).with_context(|| format!("static link {parent} -> {child} not stored"))?;
    Ok(())
}

/// Loads, checks (alone and against the daemon's tree), then stores a set.
fn store_set(
    client: &Client,
    path: &std::path::Path,
    planar: Planar,
    check_only: bool,
) -> anyhow::Result<()> {
    let set = StaticSet::load(path, planar).map_err(|p| anyhow::anyhow!("{}: {p}", path.display()))?;
    for joint in &set.moving {
        println!("skipped {joint}");
    }
    let current: Vec<_> = client.links()?.into_iter().map(|l| l.info).collect();
    set.check_against(&current).map_err(|p| anyhow::anyhow!("{}: {p}", path.display()))?;
    let now = Stamp::now();
    for (i, t) in set.links.iter().enumerate() {
        let t = StampedTransform { stamp: now, ..t.clone() };
        let verb = if check_only { "would store" } else { "stored" };
        if !check_only {
            client.insert_static(&t).with_context(|| {
                let rest: Vec<String> = set.links[i..].iter().map(|l| format!("{} -> {}", l.parent, l.child)).collect();
                format!(
                    "{} ({}) refused by the daemon after the check; {} of {} links were stored, not stored: {}",
                    set.sources[i],
                    path.display(),
                    i,
                    set.links.len(),
                    rest.join(", ")
                )
            })?;
        }
        println!(
            "{verb} {} -> {}: x {} m, y {} m, θ {} rad ({})",
            t.parent,
            t.child,
            t.transform.x(),
            t.transform.y(),
            t.transform.theta(),
            set.sources[i]
        );
    }
    Ok(())
}
