//! `frametree echo TARGET SOURCE`: print the pose of SOURCE in TARGET, as tf2_echo does.

use std::io::Write;
use std::time::Duration;

use anyhow::Context as _;
use clap::Args;
use frametree::ipc::{ClientBuilder, ClientError};
use frametree::{At, Stamp, StampedTransform};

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
    /// One JSON object per line: {"target", "source", "stamp_ns", "x", "y", "theta"}.
    #[arg(long)]
    json: bool,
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
    loop {
        match client.lookup(&args.target, &args.source, at) {
            Ok(t) => {
                write!(out, "{}", render(&t, args.json))?;
                out.flush()?;
            }
            Err(e) if args.once => {
                return Err(e).context(format!("no pose of {:?} in {:?}", args.source, args.target));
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

fn report(e: &ClientError) {
    eprintln!("frametree echo: {e}");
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

/// The text `echo` prints for one pose.
pub fn render(t: &StampedTransform, json: bool) -> String {
    let p = &t.transform;
    if json {
        let line = EchoLine {
            target: &t.parent,
            source: &t.child,
            stamp_ns: t.stamp.as_nanos(),
            x: p.x(),
            y: p.y(),
            theta: p.theta(),
        };
        return format!("{}\n", serde_json::to_string(&line).unwrap_or_default());
    }
    let m = p.to_matrix();
    // `+ 0.0` prints -0 as 0.
    let row = |i: usize| format!("{:9.3} {:9.3} {:9.3}", m[(i, 0)] + 0.0, m[(i, 1)] + 0.0, m[(i, 2)] + 0.0);
    format!(
        "At time {}\n- Translation: [{:.3}, {:.3}]\n- Rotation: {:.3} rad ({:.3} deg)\n- Matrix:\n{}\n{}\n{}\n",
        t.stamp,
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
    use frametree::Se2;

    #[test]
    fn json_is_one_line_with_the_contract_fields() {
        let t = StampedTransform::new("map", "base", Stamp::from_nanos(5), Se2::new(1.0, -2.0, 0.5));
        let line = render(&t, true);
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
        assert_eq!(render(&t, false), expected);
        let turned = render(
            &StampedTransform::new("a", "b", Stamp::ZERO, Se2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2)),
            false,
        );
        assert!(
            turned.contains("1.571 rad (90.000 deg)") && turned.contains("    0.000    -1.000     0.000\n"),
            "{turned}"
        );
    }
}
