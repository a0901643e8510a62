//! The one-command demo and the odometry publisher, run as a user would run them.

mod common;

use std::io::Write;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{Daemon, TempDir, binary, client, eventually, unique_root};
use frametree::{At, Se2};

#[test]
fn the_demo_runs_for_a_second_prints_poses_and_draws_the_path() {
    let dir = TempDir::new("demo");
    let svg = dir.0.join("demo.svg");
    let out = Command::new(binary())
        .args(["demo", "--seconds", "1", "--svg", svg.to_str().unwrap()])
        .env_remove("FRAMETREE_SERVICE")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.lines().any(|l| l.contains("laser in map x=")), "a live pose line: {stdout}");
    assert!(
        stdout.contains("summary:") && stdout.contains("mirror lookup (in this process, no round trip) p50"),
        "{stdout}"
    );
    let doc = std::fs::read_to_string(&svg).unwrap();
    assert!(doc.starts_with("<?xml") && doc.contains("<polyline"));
    for frame in [">map<", ">odom<", ">base_link<", ">laser<"] {
        assert!(doc.contains(frame), "{frame} drawn");
    }
    // A plot a reader can read: metres on both axes, where the robot started, which way it went.
    for part in [">x (m)<", ">y (m)<", r#"class="start""#, r#"class="arrow""#, ">direction of travel<"] {
        assert!(doc.contains(part), "{part} drawn");
    }
}

#[test]
fn odometry_from_csv_wheel_positions_reaches_the_daemon() {
    let daemon = Daemon::start(&unique_root("odom-csv"), &[]);
    let mut child = Command::new(binary())
        .args(["odometry", "--service", &daemon.root, "--csv", "-", "--rate", "1000"])
        .args(["--wheel-radius", "0.1", "--wheel-base", "0.5"])
        .stdin(Stdio::piped())
        .spawn()
        .unwrap();
    {
        let stdin = child.stdin.as_mut().unwrap();
        writeln!(stdin, "stamp_s,left_rad,right_rad").unwrap();
        // both wheels at 10 rad/s for 1 s: 1 m straight ahead
        for i in 0..=100 {
            writeln!(stdin, "{},{},{}", i as f64 * 0.01, i as f64 * 0.1, i as f64 * 0.1).unwrap();
        }
    }
    let status = child.wait().unwrap();
    assert!(status.success());
    let pose = client(&daemon.root).lookup("odom", "base_link", At::Latest).unwrap();
    assert!(pose.transform.approx_eq(&Se2::new(1.0, 0.0, 0.0), 1e-9), "{pose:?}");
    assert_eq!(pose.stamp, frametree::Stamp::from_secs_f64(1.0));

    // bad input: a clear message and a non-zero exit
    let mut bad = Command::new(binary())
        .args(["odometry", "--service", &daemon.root, "--csv", "-"])
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    writeln!(bad.stdin.as_mut().unwrap(), "0.0,1,1\n0.1,oops,2").unwrap();
    let out = bad.wait_with_output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("line 2: expected `stamp_s,left_rad,right_rad`"));
}

#[test]
fn the_simulated_robot_publishes_at_its_rate() {
    let daemon = Daemon::start(&unique_root("odom-sim"), &[]);
    let out = Command::new(binary())
        .args(["odometry", "--service", &daemon.root, "--v", "1", "--omega", "0", "--seconds", "0.5"])
        .args(["--child", "robot"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let c = client(&daemon.root);
    let links = eventually(Duration::from_secs(2), || c.links().ok().filter(|l| !l.is_empty())).unwrap();
    let robot = links.iter().find(|l| l.info.child == "robot").unwrap();
    // 50 Hz for 0.5 s: 25, give or take what a loaded machine costs
    assert!((18..=30).contains(&robot.info.samples), "{} samples", robot.info.samples);
    let pose = c.lookup("odom", "robot", At::Latest).unwrap().transform;
    assert!((pose.x() - 0.5).abs() < 0.05 && pose.y().abs() < 1e-9, "{pose:?}");
}
