//! `serve --coalesce-ms`: the publishers' batches that come within the coalescing time after
//! one was stored wait, and are stored together at its end; a request through the daemon
//! first stores every batch that came before it.

mod common;

use std::time::{Duration, Instant};

use common::{Daemon, client, eventually, unique_root};
use frametree::ipc::PublisherBuilder;
use frametree::ipc::names::Names;
use frametree::mirror::MirrorReader;
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};

const HANG_GUARD: Duration = Duration::from_secs(20);

fn odom(nanos: i64) -> StampedTransform {
    StampedTransform::new("odom", "base", Stamp::from_nanos(nanos), Se2::new(nanos as f64, 0.0, 0.0))
}

/// The newest stamp of `odom -> base` in the mirror, once it is `nanos`; when it was seen.
fn seen(reader: &MirrorReader, nanos: i64) -> Instant {
    eventually(HANG_GUARD, || {
        let found = reader.lookup("odom", "base", At::Latest).ok()?;
        (found.stamp == Stamp::from_nanos(nanos)).then(Instant::now)
    })
    .unwrap_or_else(|| panic!("the update stamped {nanos} was never stored"))
}

#[test]
fn batches_within_the_coalescing_time_wait_for_its_end_and_a_request_stores_them_at_once() {
    let daemon = Daemon::start(&unique_root("coalesce"), &["--coalesce-ms", "1000"]);
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    let reader = MirrorReader::open(&Names::new(&daemon.root).unwrap().mirror_path()).unwrap();

    // The first batch after a quiet spell is stored as it comes, and starts a hold.
    publisher.send(&odom(1)).unwrap();
    let first = seen(&reader, 1);
    // One sent right after it waits for the hold's end: a second after the first was
    // forwarded, so well over half a second after the first was seen (unless storing the first
    // took the owner more than half a second).
    publisher.send(&odom(2)).unwrap();
    let second = seen(&reader, 2);
    let waited = second - first;
    assert!(waited >= Duration::from_millis(500), "the second batch waited only {waited:?}");

    // A request forwards what came before it first: a lookup through the daemon sees a batch
    // sent during the next hold, and so does the mirror, long before that hold ends.
    publisher.send(&odom(3)).unwrap();
    let client = client(&daemon.root);
    let found = client.lookup_through_daemon("odom", "base", At::Latest).unwrap();
    assert_eq!(found.stamp, Stamp::from_nanos(3));
    assert_eq!(reader.lookup("odom", "base", At::Latest).unwrap().stamp, Stamp::from_nanos(3));
    publisher.flush().unwrap();
}

#[test]
fn a_coalescing_time_out_of_range_is_refused_with_its_bounds() {
    for bad in ["-1", "1001", "nan"] {
        let arg = format!("--coalesce-ms={bad}");
        let out = common::run(&["serve", "--service", &unique_root("coalesce-bad"), "--no-state", &arg]);
        assert!(!out.status.success(), "--coalesce-ms {bad} was taken");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("--coalesce-ms"), "{bad}: {stderr}");
    }
}
