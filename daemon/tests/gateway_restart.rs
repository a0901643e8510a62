//! Clients that were connected before the daemon's gateway died are served again by the next
//! gateway, without being made anew: a long-lived `Client`'s requests, an open `PoseStream`,
//! and a long-lived `Publisher`. The gateway is killed with SIGKILL by hand (what a damaged
//! iceoryx2 file does to it); the supervisor scrubs the daemon's services and makes them anew,
//! so each of these must notice and re-attach on its own, and the publisher's acknowledgements
//! (its own service, which the scrub removes too) must come again.

mod common;

use std::time::Duration;

use common::{Daemon, HANG_GUARD, client, eventually, unique_root};
use frametree::ipc::PublisherBuilder;
use frametree::{Se2, Stamp, StampedTransform, TransformSource};

/// The pid of the daemon's gateway child, once it has one.
fn gateway_of(daemon: i32) -> Option<i32> {
    let children = std::fs::read_to_string(format!("/proc/{daemon}/task/{daemon}/children")).ok()?;
    children.split_whitespace().next()?.parse().ok()
}

fn odom(i: i64) -> StampedTransform {
    StampedTransform::new("odom", "base", Stamp::from_nanos(i), Se2::new(i as f64, 0.0, 0.0))
}

#[test]
fn a_client_a_stream_and_a_publisher_made_before_a_gateway_died_are_served_by_the_next() {
    let daemon = Daemon::start_logged(&unique_root("gateway-restart"), &[]);
    let c = client(&daemon.root);
    c.insert_static(&StampedTransform::new("map", "odom", Stamp::ZERO, Se2::new(1.0, 0.0, 0.0))).unwrap();
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    publisher.send(&odom(1)).unwrap();
    publisher.flush().unwrap();
    let mut stream = c.stream("map", "base").unwrap();
    let first = eventually(HANG_GUARD, || stream.wait_next(Duration::from_millis(100)).ok()).expect("a pose");
    assert_eq!(first.stamp, Stamp::from_nanos(1));
    let (before, _) = c.stats().unwrap();

    let gateway = eventually(HANG_GUARD, || gateway_of(daemon.pid())).expect("the daemon has a gateway");
    // SAFETY: kill(2) on a pid we read as the daemon's child; no memory is involved.
    assert_eq!(unsafe { libc::kill(gateway, libc::SIGKILL) }, 0);
    daemon.log_until(&["the gateway died or was ended"]);
    let next = eventually(HANG_GUARD, || gateway_of(daemon.pid()).filter(|&g| g != gateway));
    assert!(next.is_some(), "a new gateway was started");

    // The long-lived client's requests are answered again (its first call after the restart
    // may time out while it re-attaches; it must not stay broken).
    let (after, _) = eventually(HANG_GUARD, || c.stats().ok()).expect("the old client is answered again");
    assert_eq!(after.gateway_restarts, before.gateway_restarts + 1, "the restart is counted");

    // The long-lived publisher's updates are stored again, and the open stream sees them.
    let mut k = 2;
    let stored = eventually(HANG_GUARD, || {
        k += 1;
        // A send the dead gateway swallowed is counted lost by the publisher, not an error.
        let _ = publisher.send(&odom(k));
        let _ = publisher.flush();
        let pose = c.lookup("map", "base", frametree::At::Latest).ok()?;
        (pose.stamp == Stamp::from_nanos(k)).then_some(k)
    })
    .expect("the old publisher's updates are stored again");
    let pose = eventually(HANG_GUARD, || {
        stream.wait_next(Duration::from_millis(100)).ok().filter(|p| p.stamp >= Stamp::from_nanos(stored))
    })
    .expect("the open stream delivers poses again");
    assert!(pose.transform.approx_eq(&Se2::new(1.0 + pose.stamp.as_nanos() as f64, 0.0, 0.0), 1e-12));
    // A later update reaches the stream too (it follows the new gateway, not a last sample).
    publisher.send(&odom(stored + 100)).unwrap();
    publisher.flush().unwrap();
    let later = eventually(HANG_GUARD, || {
        stream
            .wait_next(Duration::from_millis(100))
            .ok()
            .filter(|p| p.stamp == Stamp::from_nanos(stored + 100))
    });
    assert!(later.is_some(), "the stream follows later updates");
    // Its acknowledgements come again (the flush above returned Ok), and every update it sent
    // is accounted for: stored, or counted lost with the dead gateway.
    let d = publisher.delivery();
    assert_eq!((d.pending, d.sent), (0, d.stored + d.refused + d.lost), "{d:?}");
}
