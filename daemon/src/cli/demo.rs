//! `frametree demo`: the whole system in one command. It starts a daemon on a private service
//! root (as a child process), stores the static links `map → odom` and `base_link → laser`,
//! drives a simulated robot along a figure eight through the odometry publisher, and follows a
//! pose stream of `laser` in `map` from a second client, printing a live line (pose, update
//! rate, p50/p99 of lookups on the shared-memory mirror), then a summary, and an SVG plot of the path and frames.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use clap::Args;
use frametree::ipc::{ClientBuilder, ClientError, PublisherBuilder};
use frametree::odometry::DiffDrive;
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};
use hdrhistogram::Histogram;

use super::odometry::simulate;
use super::publish_watch::Watch;
use crate::child::ChildProcess;
use crate::feed::{Profile, Simulation};
use crate::svg;

/// Arguments of `frametree demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// How long the robot drives (default 10 s; with --web, an hour).
    #[arg(long, value_name = "SECONDS")]
    seconds: Option<f64>,
    /// Where the plot of the driven path goes.
    #[arg(long, default_value = "frametree-demo.svg", value_name = "FILE")]
    svg: PathBuf,
    /// Also serve the live web view of the demo's daemon (see `frametree web`).
    #[cfg(feature = "web")]
    #[arg(long)]
    web: bool,
    #[cfg(feature = "web")]
    #[command(flatten)]
    web_flags: super::web::WebFlags,
}

const MAP_FROM_ODOM: (f64, f64, f64) = (1.0, 0.5, 0.3);
const BASE_FROM_LASER: (f64, f64, f64) = (0.25, 0.0, 0.0);

/// Runs the demo.
///
/// # Errors
/// When the daemon cannot start or the system misbehaves.
pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    #[cfg(feature = "web")]
    let seconds = args.seconds.unwrap_or(if args.web { 3600.0 } else { 10.0 });
    #[cfg(not(feature = "web"))]
    let seconds = args.seconds.unwrap_or(10.0);
    anyhow::ensure!(seconds.is_finite() && seconds > 0.0, "--seconds must be positive");
    let root = format!("frametree-demo-{}", std::process::id());
    let _daemon = ChildProcess::spawn_self(&["serve", "-q", "--no-state", "--service", &root])
        .context("cannot start the daemon")?;
    let client = ClientBuilder::new().service(&root).timeout(Duration::from_secs(1)).build()?;
    let started = Instant::now();
    while let Err(e) = client.hello() {
        anyhow::ensure!(started.elapsed() < Duration::from_secs(5), "the daemon did not come up: {e}");
        std::thread::sleep(Duration::from_millis(10));
    }
    println!("daemon up on service root {root:?}");
    #[cfg(feature = "web")]
    let _web = if args.web { Some(args.web_flags.start(&root)?) } else { None };
    let (x, y, t) = MAP_FROM_ODOM;
    client.insert_static(&StampedTransform::new("map", "odom", Stamp::now(), Se2::new(x, y, t)))?;
    let (x, y, t) = BASE_FROM_LASER;
    client.insert_static(&StampedTransform::new("base_link", "laser", Stamp::now(), Se2::new(x, y, t)))?;
    println!("static links stored: map -> odom, base_link -> laser");
    println!(
        "lookups below read the daemon's tree from shared memory in this process (no round trip);\n\
         one lookup per pose (every 20 ms) starts with cold caches: a few µs, not the 0.4 µs of\n\
         lookups back to back (see BENCHMARKS.md)"
    );

    // The robot: a figure eight of 0.9 m circles at 1.2 m/s, odometry at 50 Hz.
    let stop = Arc::new(AtomicBool::new(false));
    // SIGINT/SIGTERM end the drive early, with the summary, and the daemon child stopped.
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
    }
    let drive_for = Duration::from_secs_f64(seconds);
    let robot = {
        let (root, stop) = (root.clone(), Arc::clone(&stop));
        std::thread::spawn(move || -> anyhow::Result<Vec<(f64, f64)>> {
            let mut publisher = PublisherBuilder::new().service(&root).build()?;
            let drive = DiffDrive::new(0.1, 0.5)?;
            let sim = Simulation::new(drive, Profile::FigureEight { speed: 1.2, radius: 0.9 });
            let mut odom_path = Vec::new();
            let mut watch = Watch::new(&root);
            let frames = ("odom", "base_link");
            simulate(&mut publisher, &mut watch, sim, 50.0, frames, &stop, Some(drive_for), |_, p| {
                odom_path.push((p.x(), p.y()));
            })?;
            publisher.flush()?;
            Ok(odom_path)
        })
    };

    // The follower: a pose stream of the laser in the map, and a lookup (on the daemon's
    // shared-memory mirror, in this process) now and then.
    let mut stream = client.stream("map", "laser")?;
    let mut lookups = Histogram::<u64>::new(3)?;
    let mut laser_path: Vec<(f64, f64)> = Vec::new();
    let mut last_pose: Option<StampedTransform> = None;
    let (live, mut out) = (std::io::stdout().is_terminal(), std::io::stdout().lock());
    let begin = Instant::now();
    let (mut next_line, mut window_start, mut window_poses) = (begin, begin, 0u64);
    let mut rate = 0.0;
    while begin.elapsed() < drive_for + Duration::from_millis(200) && !stop.load(Ordering::Relaxed) {
        match stream.wait_next(Duration::from_millis(50)) {
            Ok(pose) => {
                laser_path.push((pose.transform.x(), pose.transform.y()));
                window_poses += 1;
                last_pose = Some(pose);
            }
            // Not driving yet (no odometry), or a pause: the stream says so; keep following.
            Err(ClientError::Timeout { .. } | ClientError::Lookup(_)) => {}
            // A signal interrupts the wait: the end of the drive, not a failure.
            Err(_) if stop.load(Ordering::Relaxed) => break,
            Err(e) => return Err(e).context("the pose stream failed"),
        }
        let t0 = Instant::now();
        if client.lookup("map", "laser", At::Latest).is_ok() {
            lookups.record(t0.elapsed().as_nanos() as u64)?;
        }
        if Instant::now() >= next_line {
            let elapsed = window_start.elapsed().as_secs_f64();
            if elapsed >= 0.5 {
                rate = window_poses as f64 / elapsed;
                (window_start, window_poses) = (Instant::now(), 0);
            }
            if let Some(p) = &last_pose {
                let line = status_line(begin.elapsed(), &p.transform, rate, &lookups);
                if live {
                    write!(out, "\r{line}  ")?;
                } else {
                    writeln!(out, "{line}")?;
                }
                out.flush()?;
            }
            next_line =
                Instant::now() + if live { Duration::from_millis(200) } else { Duration::from_secs(1) };
        }
    }
    if live {
        writeln!(out)?;
    }
    stop.store(true, Ordering::Relaxed);
    let odom_path = robot.join().map_err(|_| anyhow::anyhow!("the robot thread panicked"))??;

    let final_pose = last_pose.context("no pose of the laser arrived")?;
    let us = |q: f64| lookups.value_at_quantile(q) as f64 / 1000.0;
    writeln!(
        out,
        "summary: {} poses of laser in map over {:.1} s ({} skipped), robot published {} odometry updates",
        stream.received(),
        seconds,
        stream.skipped(),
        odom_path.len()
    )?;
    writeln!(
        out,
        "         final pose {:.3}; mirror lookup (in this process, no round trip) p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs ({} lookups)",
        final_pose.transform,
        us(0.5),
        us(0.99),
        lookups.max() as f64 / 1000.0,
        lookups.len()
    )?;

    let (x, y, t) = MAP_FROM_ODOM;
    let map_from_odom = Se2::new(x, y, t);
    let base_in_map: Vec<(f64, f64)> = odom_path
        .iter()
        .map(|&(x, y)| {
            let p = map_from_odom.transform_point(frametree::nalgebra::Point2::new(x, y));
            (p.x, p.y)
        })
        .collect();
    let (bx, by, bt) = BASE_FROM_LASER;
    let map_from_base = final_pose.transform * Se2::new(bx, by, bt).inverse();
    let document = svg::plot(
        "frametree demo: a figure eight, laser in map",
        &[
            svg::Path { label: "laser in map (pose stream)", color: "#1f77b4", points: &laser_path },
            svg::Path { label: "base_link in map (odometry)", color: "#bbb", points: &base_in_map },
        ],
        &[
            svg::Frame { name: "map", pose: Se2::identity() },
            svg::Frame { name: "odom", pose: map_from_odom },
            svg::Frame { name: "base_link", pose: map_from_base },
            svg::Frame { name: "laser", pose: final_pose.transform },
        ],
    );
    std::fs::write(&args.svg, document).with_context(|| format!("cannot write {}", args.svg.display()))?;
    writeln!(out, "plot of the path and frames: {}", args.svg.display())?;
    Ok(())
}

fn status_line(t: Duration, pose: &Se2, rate: f64, lookups: &Histogram<u64>) -> String {
    let us = |q: f64| lookups.value_at_quantile(q) as f64 / 1000.0;
    format!(
        "t={:5.1} s  laser in map x={:7.3} y={:7.3} θ={:7.3}  {:5.1} updates/s  mirror lookup p50 {:5.2} µs p99 {:6.2} µs",
        t.as_secs_f64(),
        pose.x(),
        pose.y(),
        pose.theta(),
        rate,
        us(0.5),
        us(0.99)
    )
}
