//! The message filter and the velocity lookup over a `Client` of a real daemon process: the
//! same answers as over an in-process buffer, waits that wake on the daemon's change
//! announcements (blocking and as a tokio stream), and `frametree echo --velocity`.

mod common;

use std::time::Duration;

use common::{Daemon, client, eventually, run, unique_root};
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
    let mut filter = MessageFilter::builder(client.clone(), "odom").queue_size(2).build::<&str>();
    assert!(filter.change_signal().is_some(), "a client hears the daemon's changes");
    filter.add("base_link", s(0.5), "waits for 1 s");
    filter.add("", s(0.5), "no frame");
    filter.add("base_link", s(-1.0), "before the data");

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
    let reasons: Vec<_> = filter.failures().iter().map(|f| (f.message, f.reason)).collect();
    assert_eq!(
        reasons,
        [("no frame", FailureReason::EmptyFrameId), ("before the data", FailureReason::OutTheBack)]
    );

    // A frame that never comes is given up when its time is up; `wait` returns then.
    let mut timed = MessageFilter::builder(client.clone(), "odom").timeout(Duration::from_millis(50)).build();
    timed.add("laser", s(0.5), "laser never comes");
    let gave_up = eventually(Duration::from_secs(30), || {
        timed.wait(Duration::from_secs(1));
        (timed.counters().no_transform == 1).then_some(())
    });
    assert!(gave_up.is_some());
    assert_eq!(timed.failures()[0].message, "laser never comes");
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

/// The static's angle in the echo test: a value whose arithmetic leaves noise in the last bits.
const TURN: f64 = 1.2345678;

#[test]
fn echo_prints_velocities_and_says_when_a_pose_is_static() {
    let daemon = Daemon::start(&unique_root("echo-velocity"), &[]);
    let client = client(&daemon.root);
    client
        .insert_static(&StampedTransform::new("map", "odom", Stamp::ZERO, Se2::new(0.0, 0.0, TURN)))
        .unwrap();
    for i in 0..=100 {
        let t = i as f64 * 0.01;
        client
            .insert(&StampedTransform::new("odom", "base_link", s(t), Se2::new(0.5 * t, 0.0, 0.0)))
            .unwrap();
    }
    let root = daemon.root.as_str();
    let out = run(&[
        "echo",
        "map",
        "base_link",
        "--velocity",
        "--interval",
        "0.2",
        "--at",
        "0.5",
        "--once",
        "--json",
        "--service",
        root,
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (v["target"].as_str(), v["source"].as_str(), v["stamp_ns"].as_i64()),
        (Some("map"), Some("base_link"), Some(500_000_000))
    );
    // 0.5 m/s along odom's x, turned by the static's angle in map.
    let (vx, vy) = (v["vx"].as_f64().unwrap(), v["vy"].as_f64().unwrap());
    assert!((vx - 0.5 * TURN.cos()).abs() < 1e-6 && (vy - 0.5 * TURN.sin()).abs() < 1e-6, "{v}");
    let text = run(&["echo", "odom", "base_link", "--velocity", "--once", "--service", root]);
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(
        text.starts_with(
            "At time 0.950000000 (over 0.900000000 to 1.000000000)\n- Linear: [0.500, 0.000] m/s in odom"
        ),
        "{text}"
    );
    let beyond = run(&["echo", "odom", "base_link", "--velocity", "--at", "5", "--once", "--service", root]);
    assert!(!beyond.status.success());
    assert!(String::from_utf8_lossy(&beyond.stderr).contains("no velocity of \"base_link\" in \"odom\""));
    let pose = String::from_utf8(run(&["echo", "map", "odom", "--once", "--service", root]).stdout).unwrap();
    assert!(pose.starts_with("At any time (static)\n"), "{pose}");
    let json = String::from_utf8(run(&["echo", "map", "odom", "--once", "--json", "--service", root]).stdout)
        .unwrap();
    assert!(json.contains(r#""theta":1.2345678}"#), "no floating-point noise: {json}");
}
