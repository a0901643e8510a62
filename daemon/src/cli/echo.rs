//! `frametree echo TARGET SOURCE`: print the pose of SOURCE in TARGET, as tf2_echo does, or
//! with `--velocity` the velocity of SOURCE seen from TARGET (tf2's `lookupVelocity`).

use std::io::Write;
use std::time::Duration;

use anyhow::Context as _;
use clap::Args;
use frametree::ipc::{Client, ClientBuilder};
use frametree::{At, LinkKind, Stamp, StampedTransform, StampedVelocity, TransformSource};

use super::Service;

/// Arguments of `frametree echo`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct EchoArgs {
    /// The frame to express the pose in.
    target: String,
    /// The frame whose pose is printed.
    source: String,
    /// The time to look up, in seconds (default: the latest common time).
    #[arg(long, value_name = "SECONDS")]
    at: Option<f64>,
    /// Print once and exit (non-zero if the pose is not available).
    #[arg(long)]
    once: bool,
    /// One JSON object per line: {"target", "source", "stamp_ns", "x", "y", "theta"}
    /// (with --velocity: "vx", "vy", "omega" instead of "x", "y", "theta").
    #[arg(long)]
    json: bool,
    /// Print the velocity of SOURCE seen from TARGET (in TARGET's axes): the finite difference
    /// over a window of --interval around the time.
    #[arg(long)]
    velocity: bool,
    /// The velocity's averaging window, in seconds.
    #[arg(long, default_value_t = 0.1, value_name = "SECONDS", requires = "velocity")]
    interval: f64,
    #[command(flatten)]
    service: Service,
    /// Seconds to wait for the daemon.
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS")]
    timeout: f64,
    /// Poses printed per second (without --once).
    #[arg(long, default_value_t = 1.0, value_name = "HZ")]
    rate: f64,
}

/// Prints the pose once, or once per second until interrupted.
///
/// # Errors
/// With `--once`, when the pose is not available or the daemon does not answer.
pub fn run(args: EchoArgs) -> anyhow::Result<()> {
    let timeout = Duration::try_from_secs_f64(args.timeout).context("--timeout must be a positive number")?;
    let at = match args.at {
        None => At::Latest,
        Some(s) => At::Stamp(Stamp::try_from_secs_f64(s).context("--at must be a time in seconds")?),
    };
    anyhow::ensure!(args.rate.is_finite() && args.rate > 0.0, "--rate must be a positive number of Hz");
    let period = Duration::from_secs_f64(1.0 / args.rate);
    let client = ClientBuilder::new().service(&args.service.root).timeout(timeout).build()?;
    let mut out = std::io::stdout().lock();
    let mut next = std::time::Instant::now();
    let interval = match args.velocity {
        true => Some(
            Duration::try_from_secs_f64(args.interval)
                .ok()
                .filter(|d| !d.is_zero())
                .context("--interval must be a positive number of seconds")?,
        ),
        false => None,
    };
    loop {
        let text = match interval {
            Some(interval) => client
                .lookup_velocity(&args.source, &args.target, at, interval)
                .map(|v| render_velocity(&v, args.json))
                .map_err(|e| e.to_string()),
            None => client.lookup(&args.target, &args.source, at).map_err(|e| e.to_string()).map(|t| {
                let is_static = at == At::Latest && t.stamp == Stamp::ZERO && static_path(&client, &t);
                render_pose(&t, is_static, args.json)
            }),
        };
        match text {
            Ok(text) => {
                write!(out, "{text}")?;
                out.flush()?;
            }
            Err(e) if args.once => {
                let what = if args.velocity { "velocity" } else { "pose" };
                anyhow::bail!("no {what} of {:?} in {:?}: {e}", args.source, args.target);
            }
            Err(e) => report(&e),
        }
        if args.once {
            return Ok(());
        }
        // On schedule, without bursts to catch up after a slow answer.
        next = (next + period).max(std::time::Instant::now());
        if let Some(wait) = next.checked_duration_since(std::time::Instant::now()) {
            std::thread::sleep(wait);
        }
    }
}

/// Whether every link between the two frames of `t` is static (the latest common time of
/// such a path is 0, which is no time at all).
fn static_path(client: &Client, t: &StampedTransform) -> bool {
    let (Ok(chain), Ok(links)) = (client.chain(&t.parent, &t.child, At::Latest), client.links()) else {
        return false;
    };
    let on_chain = |f: &str| chain.iter().any(|c| c == f);
    links
        .iter()
        .filter(|l| on_chain(&l.info.child) && on_chain(&l.info.parent))
        .all(|l| l.info.kind == LinkKind::Static)
}

fn report(e: &str) {
    eprintln!("frametree echo: {e}");
}

/// `v` rounded to 1e-9 (a nanometre, a nanoradian): what the numbers mean, without the
/// last bits of floating-point noise (`1.5708000000000002`).
fn meaningful(v: f64) -> f64 {
    let r = (v * 1e9).round() / 1e9;
    if r.is_finite() { r + 0.0 } else { v }
}

/// One `--json` line, fields in this order.
#[derive(serde::Serialize)]
struct EchoLine<'a> {
    target: &'a str,
    source: &'a str,
    stamp_ns: i64,
    x: f64,
    y: f64,
    theta: f64,
}

/// One `--velocity --json` line, fields in this order.
#[derive(serde::Serialize)]
struct VelocityLine<'a> {
    target: &'a str,
    source: &'a str,
    stamp_ns: i64,
    vx: f64,
    vy: f64,
    omega: f64,
}

/// The text `echo --velocity` prints for one velocity.
pub fn render_velocity(v: &StampedVelocity, json: bool) -> String {
    let w = &v.velocity;
    if json {
        let line = VelocityLine {
            target: &v.observation,
            source: &v.tracking,
            stamp_ns: v.stamp.as_nanos(),
            vx: meaningful(w.vx),
            vy: meaningful(w.vy),
            omega: meaningful(w.omega),
        };
        return format!("{}\n", serde_json::to_string(&line).unwrap_or_default());
    }
    format!(
        "At time {} (over {} to {})\n- Linear: [{:.3}, {:.3}] m/s in {}\n- Angular: {:.3} rad/s ({:.3} deg/s)\n",
        v.stamp,
        v.start,
        v.end,
        w.vx + 0.0,
        w.vy + 0.0,
        v.reference,
        w.omega + 0.0,
        w.omega.to_degrees() + 0.0
    )
}

/// The text `echo` prints for one pose (`is_static`: the path has static links only, so the
/// pose holds at any time).
pub fn render_pose(t: &StampedTransform, is_static: bool, json: bool) -> String {
    let p = &t.transform;
    if json {
        let line = EchoLine {
            target: &t.parent,
            source: &t.child,
            stamp_ns: t.stamp.as_nanos(),
            x: meaningful(p.x()),
            y: meaningful(p.y()),
            theta: meaningful(p.theta()),
        };
        return format!("{}\n", serde_json::to_string(&line).unwrap_or_default());
    }
    let when = match is_static {
        true => "At any time (static)".to_owned(),
        false => format!("At time {}", t.stamp),
    };
    let m = p.to_matrix();
    // `+ 0.0` prints -0 as 0.
    let row = |i: usize| format!("{:9.3} {:9.3} {:9.3}", m[(i, 0)] + 0.0, m[(i, 1)] + 0.0, m[(i, 2)] + 0.0);
    format!(
        "{when}\n- Translation: [{:.3}, {:.3}]\n- Rotation: {:.3} rad ({:.3} deg)\n- Matrix:\n{}\n{}\n{}\n",
        p.x(),
        p.y(),
        p.theta(),
        p.theta().to_degrees(),
        row(0),
        row(1),
        row(2)
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::{FrameName, Se2, Velocity};

    #[test]
    fn json_numbers_have_no_floating_point_noise() {
        let t =
            StampedTransform::new("map", "base", Stamp::ZERO, Se2::new(0.1 + 0.2, 0.0, 1.5708000000000002));
        let line = render_pose(&t, true, true);
        assert!(line.contains(r#""x":0.3,"#) && line.contains(r#""theta":1.5708}"#), "{line}");
    }

    #[test]
    fn velocity_text_and_json() {
        let v = StampedVelocity {
            tracking: FrameName::new("base"),
            observation: FrameName::new("odom"),
            reference: FrameName::new("odom"),
            stamp: Stamp::from_nanos(5_000_000_000),
            start: Stamp::from_nanos(4_950_000_000),
            end: Stamp::from_nanos(5_050_000_000),
            velocity: Velocity { vx: 0.5, vy: -0.0, omega: 0.3 },
        };
        assert_eq!(
            render_velocity(&v, false),
            "At time 5.000000000 (over 4.950000000 to 5.050000000)\n- Linear: [0.500, 0.000] m/s in odom\n\
             - Angular: 0.300 rad/s (17.189 deg/s)\n"
        );
        assert_eq!(
            render_velocity(&v, true),
            "{\"target\":\"odom\",\"source\":\"base\",\"stamp_ns\":5000000000,\"vx\":0.5,\"vy\":0.0,\"omega\":0.3}\n"
        );
    }

    #[test]
    fn json_is_one_line_with_the_contract_fields() {
        let t = StampedTransform::new("map", "base", Stamp::from_nanos(5), Se2::new(1.0, -2.0, 0.5));
        let line = render_pose(&t, false, true);
        assert!(line.ends_with('\n') && line.lines().count() == 1);
        let v: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(v["target"], "map");
        assert_eq!(v["source"], "base");
        assert_eq!(v["stamp_ns"], 5);
        assert_eq!((v["x"].as_f64(), v["y"].as_f64()), (Some(1.0), Some(-2.0)));
        assert!((v["theta"].as_f64().unwrap() - 0.5).abs() < 1e-15);
        assert_eq!(v.as_object().unwrap().len(), 6);
        assert!(
            line.starts_with(r#"{"target":"map","source":"base","stamp_ns":5,"x":1.0,"y":-2.0,"theta":"#)
        );
    }

    #[test]
    fn text_reads_like_tf2_echo() {
        let t =
            StampedTransform::new("map", "base", Stamp::from_nanos(1_500_000_000), Se2::new(1.0, 2.0, 0.0));
        let expected = "At time 1.500000000\n- Translation: [1.000, 2.000]\n- Rotation: 0.000 rad (0.000 deg)\n\
                        - Matrix:\n    1.000     0.000     1.000\n    0.000     1.000     2.000\n    0.000     0.000     1.000\n";
        assert_eq!(render_pose(&t, false, false), expected);
        let turned = render_pose(
            &StampedTransform::new("a", "b", Stamp::ZERO, Se2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2)),
            true,
            false,
        );
        assert!(turned.starts_with("At any time (static)\n"), "{turned}");
        assert!(
            turned.contains("1.571 rad (90.000 deg)") && turned.contains("    0.000    -1.000     0.000\n"),
            "{turned}"
        );
    }
}
