//! `frametree play --loop`: each jump back to the bag's start is the daemon's "time jumped
//! back" (the play's history cleared once, logged), and the play goes on: every stamp of the
//! next passes is stored, none refused as too old.

mod common;

use std::process::{Command, Stdio};

use common::{Daemon, TempDir, binary, unique_root};
use frametree::bag::BagWriter;
use frametree::{Se2, Stamp, StampedTransform};

#[test]
fn a_loop_jumps_back_as_the_daemons_time_jump_and_plays_on() {
    let dir = TempDir::new("mcap-loop");
    let path = dir.0.join("loop.mcap");
    // 30 samples whose stamps span 11.6 s (more than the daemon's 10 s cache, so a jump back
    // to the start is a jump in time), logged 10 ms apart (a pass plays in 0.3 s).
    let (log0, stamp0) = (Stamp::now().as_nanos() - 60_000_000_000, Stamp::now().as_nanos() - 30_000_000_000);
    let mut writer = BagWriter::create(&path).expect("create");
    for i in 0..30 {
        let t = Stamp::from_nanos(stamp0 + i * 400_000_000);
        let link = StampedTransform::new("odom", "base_link", t, Se2::new(i as f64, 0.0, 0.0));
        writer.write_dynamic(Stamp::from_nanos(log0 + i * 10_000_000), &[link]).expect("tf");
    }
    writer.finish().expect("finish");

    let d = Daemon::start_logged(&unique_root("mcap-loop"), &[]);
    let player = Command::new(binary())
        .args(["play", path.to_str().expect("UTF-8"), "--service", &d.root, "--loop"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn play");
    // Two jumps back: the loop went round twice, each time cleared once and logged.
    for _ in 0..2 {
        let lines = d.log_until(&["clock jumped back", "frametree-play"]);
        let line = lines.last().expect("the jump");
        assert!(line.contains("cleared=1"), "{line}");
    }
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(player.id() as i32, libc::SIGINT) };
    let out = player.wait_with_output().expect("play ends");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stdout}{stderr}");
    // Every transform of every pass stored: the passes after a jump were not refused as old.
    let sent: u64 = field(&stdout, " dynamic and");
    let passes: u64 = field(&stdout, " pass(es)");
    assert!(passes >= 3 && sent > 60, "{stdout}");
    assert!(stdout.contains(&format!("daemon stored {sent}, refused 0, lost 0")), "{stdout}");
}

/// The number just before `suffix` in `line`.
fn field(line: &str, suffix: &str) -> u64 {
    let before = &line[..line.find(suffix).unwrap_or_else(|| panic!("no {suffix:?} in {line}"))];
    before.rsplit(' ').next().and_then(|n| n.parse().ok()).unwrap_or_else(|| panic!("{line}"))
}
