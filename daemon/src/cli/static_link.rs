//! `frametree static PARENT CHILD X Y THETA`: store a static link and exit once it is stored
//! (and saved, when the daemon has a state file); `--remove CHILD` removes one; `--urdf FILE` /
//! `--file FILE` store a whole set, checked whole first (all stored or none, every problem
//! listed). It says what it did; `-q` silences that.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context as _;
use clap::Args;
use frametree::ipc::{Client, ClientBuilder, Persistence};
use frametree::{FrameName, LinkKind, Se2, Stamp, StampedTransform};

use super::Service;
use crate::planar::Planar;
use crate::static_links::StaticSet;

/// Arguments of `frametree static`.
#[derive(Debug, Args)]
pub struct StaticArgs {
    /// The parent frame.
    #[arg(required_unless_present_any = ["remove", "urdf", "file"])]
    parent: Option<String>,
    /// The child frame.
    #[arg(required_unless_present_any = ["remove", "urdf", "file"])]
    child: Option<String>,
    /// x of the child's origin in the parent, metres.
    #[arg(required_unless_present_any = ["remove", "urdf", "file"], allow_hyphen_values = true)]
    x: Option<f64>,
    /// y of the child's origin in the parent, metres.
    #[arg(required_unless_present_any = ["remove", "urdf", "file"], allow_hyphen_values = true)]
    y: Option<f64>,
    /// Rotation of the child in the parent, radians.
    #[arg(required_unless_present_any = ["remove", "urdf", "file"], allow_hyphen_values = true)]
    theta: Option<f64>,
    /// Remove the link of CHILD (static or dynamic) instead: the frame becomes a root.
    #[arg(long, value_name = "CHILD", conflicts_with_all = ["parent", "urdf", "file"])]
    remove: Option<String>,
    /// Replace the link even if it has another parent or is dynamic (a deliberate change).
    #[arg(long, conflicts_with_all = ["urdf", "file"])]
    replace: bool,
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
    /// With --urdf or --file: check the set against the daemon's tree and say what would be
    /// stored; store nothing.
    #[arg(long)]
    check: bool,
    #[command(flatten)]
    service: Service,
    /// Seconds to wait for the daemon.
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS")]
    timeout: f64,
}

/// Sends the link, its removal, or a set, and waits for the daemon's answer; says what it did
/// unless `quiet`.
///
/// # Errors
/// When the daemon is absent, refuses a link, cannot save it, or does not answer in time; for
/// a set, every problem found before anything was sent.
pub fn run(args: StaticArgs, quiet: bool) -> anyhow::Result<()> {
    let say = |line: String| {
        if !quiet {
            println!("{line}");
        }
    };
    let timeout = Duration::try_from_secs_f64(args.timeout).context("--timeout must be a positive number")?;
    let client = ClientBuilder::new().service(&args.service.root).timeout(timeout).build()?;
    if let Some(child) = &args.remove {
        let removed = client.remove_link(child).with_context(|| format!("link of {child} not removed"))?;
        anyhow::ensure!(removed, "{child} has no link to remove");
        say(format!("removed the link of {child}: it is a root now"));
        return Ok(());
    }
    if let Some(path) = args.urdf.as_ref().or(args.file.as_ref()) {
        anyhow::ensure!(
            args.tilt_tolerance.is_finite() && args.tilt_tolerance >= 0.0,
            "--tilt-tolerance must be a non-negative number of radians, not {}",
            args.tilt_tolerance
        );
        let planar = Planar { tolerance: args.tilt_tolerance, project: args.project };
        return store_set(&client, path, planar, args.check, &say);
    }
    let missing =
        || anyhow::anyhow!("give PARENT CHILD X Y THETA, --remove CHILD, --urdf FILE or --file FILE");
    let (parent, child) = (args.parent.ok_or_else(missing)?, args.child.ok_or_else(missing)?);
    let pose =
        Se2::new(args.x.ok_or_else(missing)?, args.y.ok_or_else(missing)?, args.theta.ok_or_else(missing)?);
    let t = StampedTransform::new(&parent, &child, Stamp::now(), pose);
    let held = held_as_it_is(&client.links()?.into_iter().map(|l| l.info).collect::<Vec<_>>(), &t);
    let stored = if args.replace { client.replace_static(&t) } else { client.insert_static_persisted(&t) };
    let persistence = stored.with_context(|| format!("static link {parent} -> {child} not stored"))?;
    say(format!("stored {}", described(&t, persistence, held)));
    Ok(())
}

/// Whether the daemon holds `t` already: a static link of the same child, parent and value.
/// Storing it again changes nothing and saves nothing new (the daemon's answer still says
/// whether its state file holds it).
fn held_as_it_is(current: &[frametree::LinkInfo], t: &StampedTransform) -> bool {
    current.iter().any(|l| {
        l.child == t.child && l.parent == t.parent && l.kind == LinkKind::Static && l.value == t.transform
    })
}

/// `parent -> child: x, y, θ (saved or not)`; `held`: the daemon held it as it is already.
fn described(t: &StampedTransform, persistence: Persistence, held: bool) -> String {
    let saved = match persistence {
        _ if held => "unchanged: the daemon held this link as it is, so nothing new was saved",
        Persistence::Saved => "saved in the daemon's state file",
        Persistence::NoStateFile => "not saved: the daemon has no --state file, so it is lost when it stops",
    };
    format!(
        "{} -> {}: x {} m, y {} m, θ {} rad ({saved})",
        t.parent,
        t.child,
        t.transform.x(),
        t.transform.y(),
        t.transform.theta()
    )
}

/// Loads, checks (alone and against the daemon's tree), then stores a set: all of it, or,
/// when the daemon refuses a link after the check (the tree changed meanwhile), none of it:
/// what was stored is put back as it was.
fn store_set(
    client: &Client,
    path: &Path,
    planar: Planar,
    check_only: bool,
    say: &dyn Fn(String),
) -> anyhow::Result<()> {
    let set = StaticSet::load(path, planar).map_err(|p| anyhow::anyhow!("{}: {p}", path.display()))?;
    for joint in &set.moving {
        say(format!("skipped {joint}"));
    }
    let current: Vec<_> = client.links()?.into_iter().map(|l| l.info).collect();
    set.check_against(&current).map_err(|p| anyhow::anyhow!("{}: {p}", path.display()))?;
    let now = Stamp::now();
    let links: Vec<StampedTransform> =
        set.links.iter().map(|t| StampedTransform { stamp: now, ..t.clone() }).collect();
    if check_only {
        for (t, source) in links.iter().zip(&set.sources) {
            say(format!("would store {} -> {} ({source})", t.parent, t.child));
        }
        return Ok(());
    }
    let mut done: Vec<(&StampedTransform, Persistence, bool)> = Vec::new();
    for (t, source) in links.iter().zip(&set.sources) {
        match client.insert_static_persisted(t) {
            Ok(p) => done.push((t, p, held_as_it_is(&current, t))),
            Err(e) => {
                let undone = undo(client, &current, done.iter().map(|(t, _, _)| &t.child));
                return Err(anyhow::anyhow!(e).context(format!(
                    "{} -> {} ({source}) refused by the daemon; {undone}; nothing of {} is stored",
                    t.parent,
                    t.child,
                    path.display()
                )));
            }
        }
    }
    for (t, persistence, held) in done {
        say(format!("stored {}", described(t, persistence, held)));
    }
    Ok(())
}

/// Puts the links of `children` back as `before` had them (removed if they were new); says
/// what it did.
fn undo<'a>(
    client: &Client,
    before: &[frametree::LinkInfo],
    children: impl Iterator<Item = &'a FrameName>,
) -> String {
    let (mut restored, mut failed) = (0, Vec::new());
    for child in children {
        let put_back = match before.iter().find(|l| l.child == *child) {
            Some(l) => client
                .replace_static(&StampedTransform::new(&l.parent, &l.child, l.newest, l.value))
                .map(|_| ()),
            None => client.remove_link(child).map(|_| ()),
        };
        match put_back {
            Ok(()) => restored += 1,
            Err(e) => failed.push(format!("{child} ({e})")),
        }
    }
    match failed.is_empty() {
        true => format!("the {restored} links already stored were put back as they were"),
        false => format!("could not put back: {}", failed.join(", ")),
    }
}
