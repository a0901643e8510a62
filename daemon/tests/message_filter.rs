//! The message filter and the velocity lookup over a `Client` of a real daemon process: the
//! same answers as over an in-process buffer, and waits that wake on the daemon's change
//! announcements (blocking and as a tokio stream).

mod common;

use std::time::Duration;

use common::{Daemon, client, eventually, unique_root};
use frametree::ipc::{ClientError, PublisherBuilder};
use frametree::{
    At, Buffer, FailureReason, LookupError, MessageFilter, Se2, Stamp, StampedTransform, TransformSource,
    VelocityError,
};

fn s(secs: f64) -> Stamp {
    Stamp::from_secs_f64(secs)
}

fn odom_base(secs: f64) -> StampedTransform {
    StampedTransform::new("odom", "base_link", s(secs), Se2::new(secs, 0.0, 0.0))
}

#[test]
fn a_client_filter_hands_back_messages_as_the_daemon_gets_their_transforms() {
    let daemon = Daemon::start(&unique_root("filter-wait"), &[]);
    let client = client(&daemon.root);
    client.insert(&odom_base(0.0)).unwrap();
    client.insert(&odom_base(0.1)).unwrap();
    let mut filter = MessageFilter::builder(client.clone(), "odom")
        .queue_size(2)
        .timeout(Duration::from_millis(300))
        .build::<&str>();
    assert!(filter.change_signal().is_some(), "a client hears the daemon's changes");
    filter.add("base_link", s(0.5), "waits for 1 s");
    filter.add("", s(0.5), "no frame");
    filter.add("base_link", s(-1.0), "before the data");
    filter.add("laser", s(0.5), "laser never comes");

    let root = daemon.root.clone();
    let writer = std::thread::spawn(move || {
        let mut publisher = PublisherBuilder::new().service(&root).build().unwrap();
        publisher.send(&odom_base(1.0)).unwrap();
    });
    let mut ready = Vec::new();
    while ready.is_empty() {
        ready = filter.wait(Duration::from_secs(30));
        assert!(filter.counters().passed + filter.waiting() as u64 > 0, "{filter:?}");
    }
    writer.join().unwrap();
    assert_eq!(ready[0].message, "waits for 1 s");
    assert!(ready[0].transform().transform.approx_eq(&Se2::new(0.5, 0.0, 0.0), 1e-9));

    // The laser's message is given up when its 300 ms are up; `wait` returns then.
    let gave_up = eventually(Duration::from_secs(30), || {
        filter.wait(Duration::from_secs(1));
        (filter.counters().no_transform == 1).then_some(())
    });
    assert!(gave_up.is_some());
    let mut reasons: Vec<_> = filter.failures().iter().map(|f| (f.message, f.reason)).collect();
    reasons.sort_by_key(|(m, _)| *m);
    assert_eq!(
        reasons,
        [
            ("before the data", FailureReason::OutTheBack),
            ("laser never comes", FailureReason::NoTransform),
            ("no frame", FailureReason::EmptyFrameId),
        ]
    );
    filter.add("base_link", s(2.0), "a");
    filter.add("base_link", s(3.0), "b");
    filter.add("base_link", s(4.0), "c");
    assert_eq!(filter.counters().queue_full, 1);
    assert_eq!(filter.failures()[0].message, "a");
}

#[test]
fn a_client_filter_as_a_stream_wakes_on_the_daemons_announcements() {
    let daemon = Daemon::start(&unique_root("filter-stream"), &[]);
    let client = client(&daemon.root);
    client.insert(&odom_base(0.0)).unwrap();
    let mut filter = MessageFilter::new(client.clone(), "odom", 0);
    for (i, t) in [0.25, 0.75, 1.5].iter().enumerate() {
        filter.add("base_link", s(*t), i);
    }
    let root = daemon.root.clone();
    let writer = std::thread::spawn(move || {
        let mut publisher = PublisherBuilder::new().service(&root).build().unwrap();
        for t in [1.0, 2.0] {
            publisher.send(&odom_base(t)).unwrap();
        }
    });
    let runtime = tokio::runtime::Builder::new_current_thread().enable_time().build().unwrap();
    let got = runtime.block_on(async {
        let mut got = Vec::new();
        while got.len() < 3 {
            let next = tokio::time::timeout(Duration::from_secs(30), filter.next_ready()).await;
            got.push(next.expect("a message within the guard").message);
        }
        got
    });
    writer.join().unwrap();
    assert_eq!(got, [0, 1, 2]);
    assert_eq!(filter.counters().passed, 3);
}

#[test]
fn a_velocity_through_the_daemon_equals_the_in_process_one() {
    let daemon = Daemon::start(&unique_root("velocity"), &[]);
    let local = Buffer::new();
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    let samples: Vec<_> = (0..=200)
        .map(|i| {
            let t = i as f64 * 0.01;
            StampedTransform::new("odom", "base_link", s(t), Se2::new(0.5 * t, 0.1 * t * t, 0.3 * t))
        })
        .collect();
    for chunk in samples.chunks(20) {
        publisher.send_batch(chunk).unwrap();
    }
    for t in &samples {
        local.insert(t.clone()).unwrap();
    }
    let client = client(&daemon.root);
    let arrived = eventually(Duration::from_secs(10), || {
        client.lookup("odom", "base_link", At::Latest).ok().filter(|t| t.stamp == s(2.0))
    });
    assert!(arrived.is_some(), "all samples arrived");
    for at in [At::Latest, At::Stamp(s(0.01)), At::Stamp(s(1.0))] {
        let interval = Duration::from_millis(100);
        let remote = client.lookup_velocity("base_link", "odom", at, interval).unwrap();
        let here = local.lookup_velocity("base_link", "odom", at, interval).unwrap();
        assert_eq!(remote, here, "{at}");
    }
    let e = client.lookup_velocity("base_link", "odom", At::Stamp(s(5.0)), Duration::from_millis(100));
    assert!(
        matches!(e, Err(VelocityError::Lookup(ClientError::Lookup(LookupError::Extrapolation { .. })))),
        "{e:?}"
    );
}
