//! The one-command demo and the odometry publisher, run as a user would run them.

mod common;

use std::io::Write;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::Receiver;

use common::{Daemon, HANG_GUARD, TempDir, binary, client, eventually, lines_of, unique_root};
use frametree::{At, Se2, TransformSource};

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
    let links = eventually(HANG_GUARD, || c.links().ok().filter(|l| !l.is_empty())).unwrap();
    let robot = links.iter().find(|l| l.info.child == "robot").unwrap();
    // At most 50 Hz for 0.5 s, however fast the machine (a slow one publishes fewer); each
    // pose is one step of 20 ms at 1 m/s along x.
    let samples = robot.info.samples;
    assert!((1..=26).contains(&samples), "{samples} samples");
    let pose = c.lookup("odom", "robot", At::Latest).unwrap().transform;
    assert!(pose.approx_eq(&Se2::new(samples as f64 * 0.02, 0.0, 0.0), 1e-9), "{samples} samples: {pose:?}");
}

/// `frametree odometry` simulating a robot on `root`, its stderr lines as they come.
fn odometry(root: &str) -> (Child, Receiver<String>) {
    let mut child = Command::new(binary())
        .args(["odometry", "--service", root, "--v", "1", "--omega", "0"])
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let said = lines_of(child.stderr.take().unwrap());
    (child, said)
}

/// The first line `said` that contains `what` (the lines before it go to `all`).
fn said_line(said: &Receiver<String>, what: &str, all: &mut Vec<String>) -> String {
    loop {
        let line = said.recv_timeout(HANG_GUARD).unwrap_or_else(|_| panic!("no {what:?} in {all:#?}"));
        all.push(line.clone());
        if line.contains(what) {
            return line;
        }
    }
}

fn interrupt(child: &mut Child) -> std::process::ExitStatus {
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    child.wait().unwrap()
}

#[test]
fn odometry_rides_out_a_daemon_restart_and_says_what_it_could_not_send() {
    let mut daemon = Daemon::start(&unique_root("odom-restart"), &[]);
    let (mut odometry, said) = odometry(&daemon.root);
    let c = client(&daemon.root);
    eventually(HANG_GUARD, || c.lookup("odom", "base_link", At::Latest).ok()).expect("publishing");

    daemon.restart();
    let mut all = Vec::new();
    let gone = said_line(&said, "going on", &mut all);
    assert!(gone.contains("no frametree daemon serves"), "{gone}");
    let back = said_line(&said, "takes updates again after", &mut all);
    assert!(back.contains("updates could not be sent meanwhile"), "{back}");
    // The same process publishes to the new daemon.
    let restarted = frametree::Stamp::now();
    let fresh = eventually(HANG_GUARD, || {
        c.lookup("odom", "base_link", At::Latest).ok().filter(|t| t.stamp > restarted)
    });
    assert!(fresh.is_some(), "publishing to the restarted daemon: {all:#?}");
    assert!(odometry.try_wait().unwrap().is_none(), "still running: {all:#?}");
    let status = interrupt(&mut odometry);
    assert!(status.success(), "{status:?}: {all:#?}");
}

#[test]
fn odometry_says_at_once_that_its_updates_are_refused_and_why_then_counts_them() {
    let daemon = Daemon::start(&unique_root("odom-refused-live"), &[]);
    // base_link is static (as after the README's `static odom base_link ...`): every dynamic
    // update of it is refused.
    let c = client(&daemon.root);
    c.insert_static(&frametree::StampedTransform::new(
        "odom",
        "base_link",
        frametree::Stamp::ZERO,
        Se2::identity(),
    ))
    .unwrap();
    let (mut odometry, said) = odometry(&daemon.root);
    let mut all = Vec::new();
    let first = said_line(&said, "refused", &mut all);
    assert!(first.contains("static link"), "the reason: {first}");
    assert!(odometry.try_wait().unwrap().is_none(), "said while it runs, not at the end: {all:#?}");
    let count = said_line(&said, "more updates refused", &mut all);
    assert!(count.contains("in all") && count.contains("static link"), "{count}");
    let status = interrupt(&mut odometry);
    assert!(!status.success(), "none of its updates was stored: {status:?}");
}
