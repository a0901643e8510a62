//! Nothing lost without a word: every update a `Publisher` accepted ends stored, refused (with
//! the reason, on the publisher's side) or lost (counted), whether the daemon is killed,
//! stopped or refuses; CLI publishers and `static` exit non-zero when nothing they sent was
//! taken or saved; `serve` refuses a state file it cannot write.

mod common;

use std::time::{Duration, Instant};

use common::{Daemon, HANG_GUARD, TempDir, client, eventually, run, unique_root};
use frametree::ipc::{ClientError, PublisherBuilder, PublisherError};
use frametree::wire::Refusal;
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};

fn odom(stamp: Stamp, x: f64) -> StampedTransform {
    StampedTransform::new("odom", "base_link", stamp, Se2::new(x, 0.0, 0.0))
}

#[test]
fn every_update_sent_into_a_killed_daemon_is_counted_lost() {
    let mut daemon = Daemon::start(&unique_root("kill-count"), &[]);
    let mut publisher =
        PublisherBuilder::new().service(&daemon.root).timeout(Duration::from_millis(300)).build().unwrap();
    for i in 0..50 {
        publisher.send(&odom(Stamp::now(), i as f64)).unwrap();
    }
    assert!(eventually(HANG_GUARD, || publisher.flush().ok()).is_some());
    assert_eq!(publisher.delivery().stored, 50);
    daemon.kill9();
    // Send at 1 kHz until the publisher notices: everything it accepted meanwhile is lost.
    let started = Instant::now();
    let mut accepted = 0u64;
    let error = loop {
        match publisher.send(&odom(Stamp::now(), 0.0)) {
            Ok(()) => accepted += 1,
            Err(e) => break e,
        }
        assert!(started.elapsed() < HANG_GUARD, "the publisher notices the dead daemon");
        std::thread::sleep(Duration::from_millis(1));
    };
    assert!(matches!(error, PublisherError::DaemonUnavailable { .. }), "{error}");
    let d = publisher.delivery();
    assert_eq!(d.sent, 50 + accepted);
    assert_eq!((d.stored, d.lost, d.pending), (50, accepted, 0), "every accepted update accounted: {d:?}");
}

#[test]
fn a_stopped_daemon_discards_nothing_it_queued() {
    let daemon = Daemon::start(&unique_root("stop-queue"), &[]);
    let mut publisher =
        PublisherBuilder::new().service(&daemon.root).timeout(Duration::from_millis(100)).build().unwrap();
    publisher.send(&odom(Stamp::now(), 0.0)).unwrap();
    assert!(eventually(HANG_GUARD, || publisher.flush().ok()).is_some());
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(daemon.pid(), libc::SIGSTOP) };
    // Send until its queue is full (the first send refused for backpressure).
    let started = Instant::now();
    loop {
        match publisher.send(&odom(Stamp::now(), 1.0)) {
            Ok(()) => {}
            Err(PublisherError::Backpressure { .. }) => break,
            Err(e) => panic!("a stopped daemon is not a dead one: {e}"),
        }
        assert!(started.elapsed() < HANG_GUARD, "its queue fills up");
        std::thread::sleep(Duration::from_micros(500));
    }
    // SAFETY: as above.
    unsafe { libc::kill(daemon.pid(), libc::SIGCONT) };
    let flushed = eventually(HANG_GUARD, || publisher.flush().ok());
    assert!(flushed.is_some(), "the resumed daemon acknowledges");
    let d = publisher.delivery();
    assert_eq!((d.lost, d.refused, d.pending), (0, 0, 0), "{d:?}");
    assert_eq!(d.stored, d.sent, "everything accepted was stored");
}

#[test]
fn refusals_reach_the_publisher_with_their_reason() {
    let daemon = Daemon::start(&unique_root("refusal"), &[]);
    let client = client(&daemon.root);
    client.insert_static(&StampedTransform::new("base_link", "laser", Stamp::ZERO, Se2::identity())).unwrap();
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    let now = Stamp::now();
    publisher.send(&odom(now, 0.0)).unwrap();
    publisher.send(&StampedTransform::new("base_link", "laser", now, Se2::identity())).unwrap();
    publisher.flush().unwrap();
    let d = publisher.delivery();
    assert_eq!((d.sent, d.stored, d.refused), (2, 1, 1), "{d:?}");
    match d.last_refusal {
        Some(Refusal::StaticLink { child, parent }) => {
            assert_eq!((child.as_str(), parent.as_str()), ("laser", "base_link"))
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn odometry_exits_non_zero_when_every_update_it_sent_was_refused() {
    let daemon = Daemon::start(&unique_root("odo-refused"), &[]);
    // base_link is static: every dynamic update of it is refused.
    let out = run(&["static", "--service", &daemon.root, "odom", "base_link", "0", "0", "0"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let dir = TempDir::new("odo-refused");
    let csv = dir.0.join("wheels.csv");
    let lines: String = (0..20).map(|i| format!("{},{},{}\n", 1.0 + i as f64 * 0.02, i, i)).collect();
    std::fs::write(&csv, lines).unwrap();
    let out = run(&["odometry", "--service", &daemon.root, "--csv", csv.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "exit non-zero: {stderr}");
    assert!(stderr.contains("refused") && stderr.contains("static link"), "{stderr}");
}

#[test]
fn a_static_that_cannot_be_saved_is_reported_and_the_cli_fails() {
    let dir = TempDir::new("unsaved");
    let sub = dir.0.join("sub");
    std::fs::create_dir_all(&sub).unwrap();
    let state = sub.join("state.json");
    let daemon = Daemon::start(&unique_root("unsaved"), &["--state", state.to_str().unwrap()]);
    let ok = run(&["static", "--service", &daemon.root, "base_link", "laser", "0.1", "0", "0"]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    assert!(std::fs::read_to_string(&state).unwrap().contains("laser"), "saved before the answer");
    std::fs::remove_dir_all(&sub).unwrap();
    let out = run(&["static", "--service", &daemon.root, "base_link", "sonar", "0.2", "0", "0"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("could not save"), "{stderr}");
    let c = client(&daemon.root);
    let err = c.insert_static(&StampedTransform::new("base_link", "gps", Stamp::ZERO, Se2::identity()));
    assert!(matches!(err, Err(ClientError::NotPersisted { .. })), "{err:?}");
}

#[test]
fn serve_refuses_a_state_file_it_cannot_write() {
    let dir = TempDir::new("unwritable");
    let state = dir.0.join("missing/dir/state.json");
    let out = run(&["serve", "--service", &unique_root("unwritable"), "--state", state.to_str().unwrap()]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("cannot write the state file"), "{stderr}");
}

#[test]
fn a_links_kind_and_parent_change_only_by_explicit_request() {
    let daemon = Daemon::start(&unique_root("kinds"), &[]);
    let root = daemon.root.as_str();
    let c = client(root);
    assert!(run(&["static", "--service", root, "base_link", "laser", "0.2", "0", "0"]).status.success());
    // re-parenting a static: refused, naming the current parent
    let out = run(&["static", "--service", root, "mast", "laser", "0", "0", "0"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("\"base_link\"") && stderr.contains("re-parenting"),
        "{stderr}"
    );
    // a dynamic update of a static: refused
    let err =
        c.insert(&StampedTransform::new("base_link", "laser", Stamp::now(), Se2::identity())).unwrap_err();
    assert!(matches!(err, ClientError::Refused(Refusal::StaticLink { .. })), "{err:?}");
    let held = c.links().unwrap();
    assert_eq!((held.len(), held[0].info.parent.as_str()), (1, "base_link"), "unchanged");
    // explicitly: remove, then anything goes
    assert!(run(&["static", "--service", root, "--remove", "laser"]).status.success());
    assert!(c.links().unwrap().is_empty());
    assert!(!run(&["static", "--service", root, "--remove", "laser"]).status.success(), "nothing to remove");
    c.insert(&StampedTransform::new("mast", "laser", Stamp::now(), Se2::identity())).unwrap();
    // a deliberate re-kind with --replace
    assert!(!run(&["static", "--service", root, "mast", "laser", "0", "0", "0"]).status.success());
    assert!(
        run(&["static", "--service", root, "--replace", "mast", "laser", "0", "0", "0"]).status.success()
    );
}

#[test]
fn clear_over_ipc_as_tf2() {
    let daemon = Daemon::start(&unique_root("clear"), &[]);
    let c = client(&daemon.root);
    c.insert_static(&StampedTransform::new("base_link", "laser", Stamp::ZERO, Se2::identity())).unwrap();
    c.insert(&odom(Stamp::now(), 1.0)).unwrap();
    let out = run(&["clear", "--service", &daemon.root, "--dynamic-only"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(c.can_lookup("base_link", "laser", At::Latest).unwrap(), "statics stay");
    assert!(!c.can_lookup("odom", "base_link", At::Latest).unwrap(), "dynamic samples gone");
    c.insert(&odom(Stamp::now(), 2.0)).unwrap();
    assert_eq!(c.clear(false).unwrap(), 2);
    assert!(c.links().unwrap().is_empty());
}

#[test]
fn a_link_recovers_from_one_far_future_sample_and_a_clock_jump_back_clears_once() {
    let daemon = Daemon::start(&unique_root("time-jumps"), &["--max-ahead", "off"]);
    let c = client(&daemon.root);
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    let now = Stamp::now().as_nanos();
    let year_2200 = Stamp::from_nanos(7_258_118_400 * 1_000_000_000);
    publisher.send(&odom(Stamp::from_nanos(now), 0.0)).unwrap();
    publisher.send(&odom(year_2200, 0.0)).unwrap();
    for i in 1..=5 {
        publisher.send(&odom(Stamp::from_nanos(now + i * 1_000_000), i as f64)).unwrap();
    }
    publisher.flush().unwrap();
    let d = publisher.delivery();
    assert_eq!((d.stored, d.refused), (7, 0), "{d:?}");
    let latest = c.lookup("odom", "base_link", At::Latest).unwrap();
    assert_eq!(latest.stamp, Stamp::from_nanos(now + 5_000_000), "the link goes on after the bad sample");
    // a bag loop: the clock jumps back an hour
    for i in 0..5 {
        publisher.send(&odom(Stamp::from_nanos(now - 3_600_000_000_000 + i), 0.0)).unwrap();
    }
    publisher.flush().unwrap();
    assert_eq!(publisher.delivery().refused, 0);
    let (stats, _) = c.stats().unwrap();
    assert_eq!(stats.time_jumps, 2, "the far-future sample's return and the bag loop, once each");
}

#[test]
fn stamps_far_ahead_of_the_daemons_clock_are_refused_by_default() {
    let daemon = Daemon::start(&unique_root("ahead"), &[]);
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    publisher.send(&odom(Stamp::from_nanos(Stamp::now().as_nanos() + 3_600_000_000_000), 0.0)).unwrap();
    publisher.flush().unwrap();
    let d = publisher.delivery();
    assert!(matches!(d.last_refusal, Some(Refusal::FutureStamp { .. })), "{d:?}");
}
