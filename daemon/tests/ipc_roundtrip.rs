//! Through the daemon, across processes: the answers equal the in-process `Buffer`'s, the CLI
//! stores and prints, streams follow updates, `wait_for` resolves or times out, and a missing
//! daemon is an error within the timeout.

mod common;

use std::time::{Duration, Instant};

use common::{Daemon, client, eventually, run, unique_root};
use frametree::ipc::{ClientBuilder, ClientError, PublisherBuilder};
use frametree::{At, Buffer, LookupError, Se2, Stamp, StampedTransform, TransformSource};

fn s(secs: f64) -> Stamp {
    Stamp::from_secs_f64(secs)
}

/// The same updates, for the daemon and for a local buffer.
fn robot_updates() -> (Vec<StampedTransform>, Vec<StampedTransform>) {
    let statics = vec![
        StampedTransform::new("map", "odom", Stamp::ZERO, Se2::new(10.0, -3.0, 1.2)),
        StampedTransform::new("base_link", "laser", Stamp::ZERO, Se2::new(0.3, 0.0, std::f64::consts::PI)),
    ];
    let dynamic = (0..50)
        .flat_map(|i| {
            let t = i as f64 * 0.02;
            [
                StampedTransform::new("odom", "base_link", s(t), Se2::new(t, 0.5 * t, 0.3 * t - 3.0)),
                StampedTransform::new("base_link", "arm", s(t + 0.01), Se2::new(0.1, 0.0, 2.0 * t)),
            ]
        })
        .collect();
    (statics, dynamic)
}

#[test]
fn lookups_through_the_daemon_equal_the_in_process_buffer() {
    let daemon = Daemon::start(&unique_root("equal"), &[]);
    let (statics, dynamic) = robot_updates();
    let local = Buffer::new();
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    publisher.send_static_batch(&statics).unwrap();
    for chunk in dynamic.chunks(7) {
        publisher.send_batch(chunk).unwrap();
    }
    for t in &statics {
        local.insert_static(t.clone()).unwrap();
    }
    for t in &dynamic {
        local.insert(t.clone()).unwrap();
    }

    let client = client(&daemon.root);
    let newest = s(0.99);
    let arrived = eventually(Duration::from_secs(30), || {
        client.lookup("base_link", "arm", At::Latest).ok().filter(|t| t.stamp == newest)
    });
    assert!(arrived.is_some(), "all updates arrived");

    let queries = [
        ("map", "laser", At::Latest),
        ("map", "arm", At::Stamp(s(0.503))),
        ("laser", "map", At::Stamp(s(0.25))),
        ("arm", "laser", At::Latest),
        ("odom", "odom", At::Stamp(s(7.0))),
        ("map", "arm", At::Stamp(s(5.0))),
        ("map", "arm", At::Stamp(s(-1.0))),
        ("map", "gripper", At::Latest),
        ("map", "bad frame", At::Latest),
    ];
    for (target, source, at) in queries {
        let expected = local.lookup(target, source, at);
        let got = client.lookup(target, source, at);
        match (&expected, &got) {
            (Ok(e), Ok(g)) => {
                assert_eq!((&g.parent, &g.child, g.stamp), (&e.parent, &e.child, e.stamp));
                assert_eq!(g.transform, e.transform, "{target} <- {source} at {at}: bit for bit");
            }
            (Err(e), Err(ClientError::Lookup(g))) => assert_eq!(g, e),
            _ => panic!("{target} <- {source} at {at}: local {expected:?}, daemon {got:?}"),
        }
        assert_eq!(client.can_lookup(target, source, at).unwrap(), expected.is_ok());
    }
    let between = client.lookup_between("laser", At::Latest, "laser", At::Stamp(s(0.5)), "odom").unwrap();
    let expected = local.lookup_between("laser", At::Latest, "laser", At::Stamp(s(0.5)), "odom").unwrap();
    assert_eq!((between.stamp, between.transform), (expected.stamp, expected.transform));
    assert_eq!(client.frames().unwrap(), local.frames().unwrap());

    let links = client.links().unwrap();
    let base = links.iter().find(|l| l.info.child == "base_link").unwrap();
    assert_eq!((base.info.samples, base.publisher_id), (50, publisher.id()));
    let (stats, publishers) = client.stats().unwrap();
    assert_eq!((stats.updates, stats.refused, stats.gaps), (102, 0, 0));
    assert_eq!(
        publishers.iter().find(|p| p.publisher_id == publisher.id()).unwrap().batches,
        publisher.batches_sent()
    );
}

#[test]
fn static_command_and_echo_json_from_other_processes() {
    let daemon = Daemon::start(&unique_root("cli"), &[]);
    let stored = run(&["static", "map", "odom", "1.5", "-2", "-0.5", "--service", &daemon.root]);
    assert!(stored.status.success(), "{}", String::from_utf8_lossy(&stored.stderr));
    let out = run(&["echo", "map", "odom", "--once", "--json", "--service", &daemon.root]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().count(), 1, "{text}");
    assert!(text.starts_with(r#"{"target":"map","source":"odom","stamp_ns":"#), "{text}");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!((v["x"].as_f64(), v["y"].as_f64()), (Some(1.5), Some(-2.0)));
    assert!((v["theta"].as_f64().unwrap() + 0.5).abs() < 1e-12);

    // refused links and unknown frames: a clear message and a non-zero exit
    let refused = run(&["static", "odom", "map", "0", "0", "0", "--service", &daemon.root]);
    assert!(!refused.status.success());
    let msg = String::from_utf8_lossy(&refused.stderr);
    assert!(msg.contains("would close a loop"), "{msg}");
    let unknown = run(&["echo", "map", "gripper", "--once", "--service", &daemon.root]);
    assert!(!unknown.status.success());
    assert!(String::from_utf8_lossy(&unknown.stderr).contains("\"gripper\" does not exist"));
    let text_out = run(&["echo", "odom", "map", "--once", "--service", &daemon.root]);
    assert!(String::from_utf8_lossy(&text_out.stdout).contains("- Translation: ["));
}

#[test]
fn no_daemon_is_an_error_before_the_timeout() {
    let root = unique_root("absent");
    // A timeout no test sits out: the error comes from finding no daemon, not from the clock.
    let client = ClientBuilder::new().service(&root).timeout(Duration::from_secs(120)).build().unwrap();
    let started = Instant::now();
    match client.lookup("map", "odom", At::Latest) {
        Err(ClientError::DaemonUnavailable { root: r }) => assert_eq!(r, root),
        other => panic!("{other:?}"),
    }
    assert!(started.elapsed() < client.timeout(), "did not wait out its timeout");
    let mut publisher = PublisherBuilder::new().service(&root).build().unwrap();
    let t = StampedTransform::new("a", "b", Stamp::ZERO, Se2::identity());
    assert!(matches!(publisher.send(&t), Err(frametree::ipc::PublisherError::DaemonUnavailable { .. })));
    let out = run(&["echo", "map", "odom", "--once", "--timeout", "0.5", "--service", &root]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no frametree daemon serves"));
}

#[test]
fn a_pose_stream_follows_updates() {
    let daemon = Daemon::start(&unique_root("stream"), &[]);
    let client = client(&daemon.root);
    client
        .insert_static(&StampedTransform::new("map", "odom", Stamp::ZERO, Se2::new(1.0, 0.0, 0.0)))
        .unwrap();
    let mut stream = client.stream("map", "base").unwrap();
    // nothing about base yet: the news is that it does not exist
    let first = stream.wait_next(Duration::from_secs(10));
    assert!(matches!(first, Err(ClientError::Lookup(LookupError::UnknownFrame { .. }))), "{first:?}");

    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    for i in 1..=5 {
        let t = StampedTransform::new("odom", "base", Stamp::from_nanos(i), Se2::new(i as f64, 0.0, 0.0));
        publisher.send(&t).unwrap();
        let pose = stream.wait_next(Duration::from_secs(10)).expect("the next pose");
        assert_eq!(pose.stamp, Stamp::from_nanos(i));
        assert!(pose.transform.approx_eq(&Se2::new(1.0 + i as f64, 0.0, 0.0), 1e-12));
    }
    assert_eq!(stream.latest().unwrap().unwrap().stamp, Stamp::from_nanos(5));
    // No news, no pose: a link off the path publishes nothing on the stream; the next pose is
    // the next change on the path (a later marker, not a wait for nothing to happen).
    let before = stream.sequence();
    publisher
        .send(&StampedTransform::new("map", "elsewhere", Stamp::from_nanos(6), Se2::identity()))
        .unwrap();
    publisher.flush().unwrap(); // stored, in a pass of its own
    publisher
        .send(&StampedTransform::new("odom", "base", Stamp::from_nanos(6), Se2::new(6.0, 0.0, 0.0)))
        .unwrap();
    let marker = stream.wait_next(Duration::from_secs(10)).expect("the change on the path");
    assert_eq!(
        (marker.stamp, stream.sequence()),
        (Stamp::from_nanos(6), before + 1),
        "one pose, the change's"
    );

    // a second reader of the same pair shares the stream and starts from the current pose
    let mut other = client.stream("map", "base").unwrap();
    let current = eventually(Duration::from_secs(10), || other.latest().ok().flatten()).unwrap();
    assert_eq!(current.stamp, Stamp::from_nanos(6));

    // a burst read late: the newest wins, the others are counted as skipped
    let batch: Vec<_> = (7..=10)
        .map(|i| StampedTransform::new("odom", "base", Stamp::from_nanos(i), Se2::new(i as f64, 0.0, 0.0)))
        .collect();
    for t in &batch {
        publisher.send(t).unwrap();
    }
    let newest = eventually(Duration::from_secs(10), || {
        stream.latest().ok().flatten().filter(|p| p.stamp == Stamp::from_nanos(10))
    });
    assert!(newest.is_some());
    assert_eq!(
        stream.skipped() + stream.received(),
        stream.sequence(),
        "every pose was read or counted as skipped"
    );
    assert!(stream.received() >= 8);
}

#[test]
fn wait_for_resolves_when_the_transform_arrives_and_times_out_otherwise() {
    let daemon = Daemon::start(&unique_root("wait"), &[]);
    let root = daemon.root.clone();
    let runtime = tokio::runtime::Builder::new_current_thread().enable_time().build().unwrap();
    let client = client(&root);
    client.hello().expect("connected before the clock starts");

    let timed_out = runtime.block_on(client.wait_for("map", "robot", At::Latest, Duration::from_millis(150)));
    match timed_out {
        Err(ClientError::NotAvailable { last, .. }) => {
            assert!(matches!(*last, ClientError::Lookup(LookupError::UnknownFrame { .. })))
        }
        other => panic!("{other:?}"),
    }

    let publisher = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(200));
        let mut p = PublisherBuilder::new().service(&root).build().unwrap();
        p.send(&StampedTransform::new("map", "robot", Stamp::from_nanos(42), Se2::new(3.0, 0.0, 0.0)))
            .unwrap();
    });
    let got = runtime.block_on(client.wait_for("map", "robot", At::Latest, Duration::from_secs(30))).unwrap();
    assert_eq!(got.stamp, Stamp::from_nanos(42));
    publisher.join().unwrap();
}

#[test]
fn the_daemon_announces_every_change_of_the_tree() {
    use frametree::ipc::{domain, names::Names};
    let daemon = Daemon::start(&unique_root("changed"), &[]);
    let names = Names::new(&daemon.root).unwrap();
    let node = domain::node("frametree-test").unwrap();
    let service = node.service_builder(&names.changed()).event().open().unwrap();
    let listener = service.listener_builder().create().unwrap();
    let heard = |what: &str| {
        let mut heard = false;
        let deadline = Instant::now() + Duration::from_secs(30);
        while !heard && Instant::now() < deadline {
            listener.timed_wait(|_| heard = true, Duration::from_millis(100)).unwrap();
        }
        assert!(heard, "announced: {what}");
    };
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    publisher.send(&StampedTransform::new("map", "odom", Stamp::from_nanos(1), Se2::identity())).unwrap();
    heard("an update");
    client(&daemon.root)
        .insert_static(&StampedTransform::new("odom", "base", Stamp::ZERO, Se2::identity()))
        .unwrap();
    heard("an acknowledged insert");
}

#[test]
fn an_answer_longer_than_one_response_arrives_whole() {
    let daemon = Daemon::start(&unique_root("chunks"), &[]);
    let client = client(&daemon.root);
    // A chain of frames: its links list is answered in several responses.
    let n = frametree::wire::ANSWER_CHUNK * 3 + 5;
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    let batch: Vec<StampedTransform> = (0..n)
        .map(|i| {
            let parent = if i == 0 { "map".to_owned() } else { format!("f{}", i - 1) };
            StampedTransform::new(&parent, &format!("f{i}"), Stamp::now(), Se2::new(0.1, 0.0, 0.0))
        })
        .collect();
    let sent = eventually(Duration::from_secs(30), || publisher.send_static_batch(&batch).ok());
    assert!(sent.is_some(), "the batch was taken");
    publisher.flush().unwrap();
    assert_eq!(publisher.delivery().stored, n as u64);
    let links = client.links().unwrap();
    let mut children: Vec<String> = links.iter().map(|l| l.info.child.to_string()).collect();
    children.sort_by_key(|c| c[1..].parse::<usize>().unwrap());
    let expected: Vec<String> = (0..n).map(|i| format!("f{i}")).collect();
    assert_eq!(children, expected, "every link once");
    let chain = client.chain("map", &format!("f{}", n - 1), At::Latest).unwrap();
    assert_eq!(chain.len(), n + 1);
}
