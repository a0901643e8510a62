//! The gateway answers read-only requests itself, from the owner's mirror: a lookup through the
//! daemon is answered while the owner is stopped, still sees the updates sent before it, and
//! the owner's counters count what the gateway answered.

mod common;

use common::{Daemon, client, unique_root};
use frametree::ipc::PublisherBuilder;
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};

fn signal(pid: i32, signal: i32) {
    // SAFETY: kill(2) on the test's own daemon child.
    assert_eq!(unsafe { libc::kill(pid, signal) }, 0);
}

#[test]
fn lookups_through_the_daemon_are_answered_while_its_owner_is_stopped() {
    let daemon = Daemon::start(&unique_root("gateway-reads"), &[]);
    let client = client(&daemon.root);
    let t = StampedTransform::new("odom", "base", Stamp::from_nanos(10), Se2::new(1.0, 2.0, 0.3));
    client.insert(&t).unwrap();
    assert_eq!(client.lookup_through_daemon("odom", "base", At::Latest).unwrap(), t);
    // Stopped, the owner answers nothing: an answer can only come from the gateway. The
    // owner may be stopped before it told the gateway it handled the insert (then the
    // lookup is forwarded and times out): it is let go and stopped again.
    let mut answered = None;
    for _ in 0..5 {
        signal(daemon.pid(), libc::SIGSTOP);
        let outcome = client.lookup_through_daemon("odom", "base", At::Latest);
        let chain = client.chain("odom", "base", At::Latest);
        signal(daemon.pid(), libc::SIGCONT);
        if let Ok(found) = outcome {
            answered = Some((found, chain));
            break;
        }
    }
    let (found, chain) = answered.expect("a lookup answered while the owner was stopped");
    assert_eq!(found, t);
    assert_eq!(chain.unwrap(), ["base", "odom"]);
}

#[test]
fn a_lookup_through_the_daemon_sees_the_updates_sent_before_it() {
    let daemon = Daemon::start(&unique_root("gateway-order"), &[]);
    let client = client(&daemon.root);
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    for i in 1..=200 {
        let t = StampedTransform::new("odom", "base", Stamp::from_nanos(i), Se2::new(i as f64, 0.0, 0.0));
        publisher.send(&t).unwrap();
        let found = client.lookup_through_daemon("odom", "base", At::Latest).unwrap();
        assert_eq!(found.stamp, Stamp::from_nanos(i), "update {i}");
    }
}

#[test]
fn the_owners_counters_count_the_requests_the_gateway_answered() {
    let daemon = Daemon::start(&unique_root("gateway-counts"), &[]);
    let client = client(&daemon.root);
    client.insert(&StampedTransform::new("odom", "base", Stamp::from_nanos(1), Se2::identity())).unwrap();
    let (before, _) = client.stats().unwrap();
    let lookups = 25;
    for _ in 0..lookups {
        client.lookup_through_daemon("odom", "base", At::Latest).unwrap();
        assert!(client.lookup_through_daemon("odom", "nowhere", At::Latest).is_err());
        client.hello().unwrap();
    }
    let (after, _) = client.stats().unwrap();
    // The first `stats` request is counted once answered: in `after`.
    assert_eq!(after.requests - before.requests, 3 * lookups + 1);
    assert_eq!(after.bad_requests, before.bad_requests);
}
