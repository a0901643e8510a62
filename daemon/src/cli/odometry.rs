//! `frametree odometry`: integrate wheel motion and publish `odom → base_link` to the daemon,
//! from CSV wheel positions (`stamp_s,left_rad,right_rad`, a file or stdin) or from a simulated
//! robot driving a commanded (v, ω) profile. It rides out a daemon restart and says what it
//! could not send, and says at once when the daemon refuses its updates, and why
//! ([`publish_watch`](super::publish_watch)).

use std::io::BufRead;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use clap::Args;
use frametree::ipc::{Delivery, Publisher, PublisherBuilder};
use frametree::odometry::DiffDrive;
use frametree::{Se2, Stamp, StampedTransform};

use super::Service;
use super::publish_watch::Watch;
use crate::feed::{self, Profile, Simulation, WheelFeed};

/// Arguments of `frametree odometry`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct OdometryArgs {
    #[command(flatten)]
    service: Service,
    /// The odometry frame.
    #[arg(long, default_value = "odom")]
    parent: String,
    /// The robot's frame.
    #[arg(long, default_value = "base_link")]
    child: String,
    /// Poses published per second, at most.
    #[arg(long, default_value_t = 50.0, value_name = "HZ")]
    rate: f64,
    /// Wheel radius, metres.
    #[arg(long, default_value_t = 0.1, value_name = "M")]
    wheel_radius: f64,
    /// Distance between the wheels, metres.
    #[arg(long, default_value_t = 0.5, value_name = "M")]
    wheel_base: f64,
    /// Read wheel positions `stamp_s,left_rad,right_rad` from FILE (`-`: stdin); stamps come
    /// from the file. Without it, a simulated robot drives, stamped by the system clock.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Simulated linear velocity, m/s.
    #[arg(long, default_value_t = 0.5, value_name = "M_S")]
    v: f64,
    /// Simulated angular velocity, rad/s.
    #[arg(long, default_value_t = 0.2, value_name = "RAD_S")]
    omega: f64,
    /// Simulate a figure eight of circles of --radius at --v instead of a constant twist.
    #[arg(long)]
    figure_eight: bool,
    /// Radius of the figure eight's circles, metres.
    #[arg(long, default_value_t = 1.0, value_name = "M")]
    radius: f64,
    /// Stop the simulation after this many seconds (default: at SIGINT/SIGTERM).
    #[arg(long, value_name = "SECONDS")]
    seconds: Option<f64>,
    /// Take the link over from the publisher that owns it now (a deliberate hand-over).
    #[arg(long)]
    takeover: bool,
    /// The name the daemon shows for this publisher.
    #[arg(long, default_value = "frametree-odometry")]
    name: String,
}

fn positive(what: &str, value: f64) -> anyhow::Result<f64> {
    anyhow::ensure!(value.is_finite() && value > 0.0, "{what} must be a positive number, not {value}");
    Ok(value)
}

fn finite(what: &str, value: f64) -> anyhow::Result<f64> {
    anyhow::ensure!(value.is_finite(), "{what} must be a finite number, not {value}");
    Ok(value)
}

/// Publishes until the input ends, the time is up, or a signal comes.
///
/// # Errors
/// Bad arguments or input, or a daemon that does not take the updates.
pub fn run(args: OdometryArgs) -> anyhow::Result<()> {
    let rate = positive("--rate", args.rate)?;
    let drive = DiffDrive::new(args.wheel_radius, args.wheel_base)?;
    let mut publisher = PublisherBuilder::new()
        .service(&args.service.root)
        .name(&args.name)
        .takeover(args.takeover)
        .build()?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
    }
    let frames = (args.parent.as_str(), args.child.as_str());
    let mut watch = Watch::new(&args.service.root);
    if let Some(path) = &args.csv {
        let reader: Box<dyn BufRead> = if path.as_os_str() == "-" {
            Box::new(std::io::stdin().lock())
        } else {
            Box::new(std::io::BufReader::new(
                std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?,
            ))
        };
        let mut wheel_feed = WheelFeed::new(drive, rate);
        for (i, line) in reader.lines().enumerate() {
            if stop.load(Ordering::Relaxed) {
                break;
            }
            let line = line.context("cannot read the input")?;
            let Some(sample) = feed::parse_line(i + 1, &line)? else { continue };
            if let Some((stamp, pose)) = wheel_feed.push(i + 1, sample)? {
                publish(&mut publisher, &mut watch, frames, stamp, pose)?;
            }
        }
    } else {
        let profile = if args.figure_eight {
            Profile::FigureEight {
                speed: positive("--v", args.v)?,
                radius: positive("--radius", args.radius)?,
            }
        } else {
            Profile::Constant { v: finite("--v", args.v)?, omega: finite("--omega", args.omega)? }
        };
        let until = args.seconds.map(|s| positive("--seconds", s)).transpose()?.map(Duration::from_secs_f64);
        let sim = Simulation::new(drive, profile);
        simulate(&mut publisher, &mut watch, sim, rate, frames, &stop, until, |_, _| {})?;
    }
    let flushed = publisher.flush();
    report(&publisher.delivery())?;
    flushed.context("the daemon did not confirm the last updates")?;
    Ok(())
}

/// Says what became of the updates; an error when some were sent and none was taken.
///
/// # Errors
/// When every update sent was refused or lost.
pub fn report(d: &Delivery) -> anyhow::Result<()> {
    if d.refused > 0 || d.lost > 0 || d.pending > 0 {
        let reason = d.last_refusal.as_ref().map_or_else(String::new, |r| format!(" (last refusal: {r})"));
        eprintln!(
            "{} updates sent: {} stored, {} refused, {} lost, {} unconfirmed{reason}",
            d.sent, d.stored, d.refused, d.lost, d.pending
        );
    }
    anyhow::ensure!(d.sent == 0 || d.stored > 0, "none of the {} updates sent was stored", d.sent);
    Ok(())
}

/// Sends one pose; says what `watch` finds worth saying (an outage, refusals) on stderr.
///
/// # Errors
/// An update no daemon could take (invalid, or forbidden to this user).
fn publish(
    publisher: &mut Publisher,
    watch: &mut Watch,
    (parent, child): (&str, &str),
    stamp: Stamp,
    pose: Se2,
) -> anyhow::Result<()> {
    let sent = publisher.send(&StampedTransform::new(parent, child, stamp, pose));
    let delivery = publisher.delivery();
    for line in watch.after_send(sent, &delivery, Instant::now()).context("update not delivered")? {
        eprintln!("{line}");
    }
    Ok(())
}

/// Drives the simulation in real time at `rate` Hz, stamping with the system clock and
/// publishing every pose (also handed to `on_pose`), until `stop` or `until` elapsed; the number
/// of poses published (sent or, during an outage, counted as not sent).
///
/// # Errors
/// A pose no daemon could take (see [`publish`]).
#[allow(clippy::too_many_arguments)]
pub fn simulate(
    publisher: &mut Publisher,
    watch: &mut Watch,
    mut sim: Simulation,
    rate: f64,
    frames: (&str, &str),
    stop: &AtomicBool,
    until: Option<Duration>,
    mut on_pose: impl FnMut(Stamp, Se2),
) -> anyhow::Result<u64> {
    let period = Duration::from_secs_f64(1.0 / rate);
    let started = Instant::now();
    let mut next = started;
    let mut published = 0;
    while !stop.load(Ordering::Relaxed) && until.is_none_or(|u| started.elapsed() < u) {
        let pose = sim.step(period.as_secs_f64())?;
        let stamp = Stamp::now();
        publish(publisher, watch, frames, stamp, pose)?;
        on_pose(stamp, pose);
        published += 1;
        next += period;
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    Ok(published)
}
