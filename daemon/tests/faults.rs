//! What goes wrong in the field: a daemon killed and restarted, a publisher killed, a second
//! daemon on a taken root, and garbage on the wire. The daemon survives all of it, cleans up
//! after the dead, and clients recover with no user code.

mod common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{Daemon, HANG_GUARD, TempDir, client, eventually, run, unique_root};
use frametree::ipc::domain;
use frametree::ipc::names::Names;
use frametree::ipc::{ClientError, PublisherBuilder};
use frametree::wire::{
    PROTOCOL_VERSION, Record, Reply, Request, RequestKind, Status, UpdateHeader, WireAt, WireName,
    WireTransform, kind,
};
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};
use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::prelude::*;

#[test]
fn a_killed_daemon_comes_back_with_its_statics_and_the_same_client_works_again() {
    let dir = TempDir::new("restart");
    let state = dir.0.join("state.json");
    let mut daemon = Daemon::start(&unique_root("restart"), &["--state", state.to_str().unwrap()]);
    let client = client(&daemon.root);
    let laser = StampedTransform::new("base_link", "laser", Stamp::ZERO, Se2::new(0.25, 0.0, 0.5));
    client.insert_static(&laser).unwrap();
    assert!(state.exists(), "saved when it changed");

    daemon.kill9();
    let err = client.lookup("base_link", "laser", At::Latest).unwrap_err();
    assert!(err.is_transport(), "{err:?}");

    daemon.restart();
    let back = eventually(HANG_GUARD, || client.lookup("base_link", "laser", At::Latest).ok());
    let back = back.expect("the same client works again");
    assert!(back.transform.approx_eq(&laser.transform, 1e-12), "the static is back");
}

#[test]
fn a_corrupt_state_file_stops_the_daemon_with_a_clear_message_and_is_kept() {
    let dir = TempDir::new("corrupt");
    let state = dir.0.join("state.json");
    std::fs::write(&state, "{ not json").unwrap();
    let out = run(&["serve", "--service", &unique_root("corrupt"), "--state", state.to_str().unwrap()]);
    assert!(!out.status.success());
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(msg.contains("is corrupt") && msg.contains("left as it is"), "{msg}");
    assert_eq!(std::fs::read_to_string(&state).unwrap(), "{ not json");
}

#[test]
fn a_second_daemon_on_the_same_root_is_refused() {
    let daemon = Daemon::start(&unique_root("twice"), &[]);
    let out = run(&["serve", "--no-state", "--service", &daemon.root]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("another frametree daemon already serves"));
    assert!(client(&daemon.root).hello().is_ok(), "the first one still serves");
}

/// Entry point of the publisher child process of the next test (run only when asked to).
#[test]
#[ignore = "a child process of a_killed_publisher_is_cleaned_up, not a test"]
fn child_publisher_process() {
    let Ok(root) = std::env::var("FRAMETREE_TEST_CHILD_ROOT") else { return };
    let mut publisher = PublisherBuilder::new().service(&root).build().unwrap();
    for i in 0.. {
        let t = StampedTransform::new("odom", "base", Stamp::from_nanos(i), Se2::new(i as f64, 0.0, 0.0));
        publisher.send(&t).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn a_killed_publisher_is_cleaned_up_and_the_daemon_keeps_serving() {
    let daemon = Daemon::start(&unique_root("killed-pub"), &[]);
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["child_publisher_process", "--exact", "--ignored", "--nocapture"])
        .env("FRAMETREE_TEST_CHILD_ROOT", &daemon.root)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let client = client(&daemon.root);
    let flowing = eventually(HANG_GUARD, || {
        client.lookup("odom", "base", At::Latest).ok().filter(|t| t.stamp.as_nanos() > 10)
    });
    assert!(flowing.is_some(), "the child publishes");
    child.kill().unwrap();
    child.wait().unwrap();

    // Whoever runs a cleanup first (the daemon's housekeeping, or any process creating an
    // iceoryx2 node, as parallel tests do) removes the dead publisher's resources.
    let pid = child.id();
    let gone = eventually(HANG_GUARD, || {
        let mut listed = false;
        let _ = Node::<domain::Service>::list(&domain::config(), |state| {
            if let NodeState::Dead(view) = &state {
                listed |= view.details().as_ref().is_some_and(|d| d.process_id().value() as u32 == pid);
            }
            CallbackProgression::Continue
        });
        (!listed).then_some(())
    });
    assert!(gone.is_some(), "the dead publisher's node was cleaned up");
    // and it keeps serving: lookups, and a new publisher gets a slot. Its first updates may be
    // refused (the link is the dead publisher's until the daemon has seen it gone): it sends
    // until one is stored.
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    let mut stamp = 1 << 40;
    let newest = eventually(HANG_GUARD, || {
        stamp += 1;
        publisher
            .send(&StampedTransform::new("odom", "base", Stamp::from_nanos(stamp), Se2::identity()))
            .unwrap();
        let _ = publisher.flush();
        client.lookup("odom", "base", At::Latest).ok().filter(|t| t.stamp.as_nanos() == stamp)
    });
    assert!(newest.is_some(), "the new publisher's updates are stored");
    assert_eq!(publisher.delivery().lost, 0, "{:?}", publisher.delivery());
    let (stats, _) = client.stats().unwrap();
    assert_eq!(stats.gaps, 0, "the killed publisher lost nothing it had sent");
}

type RawClient = iceoryx2::port::client::Client<domain::Service, Request, (), [Record], Reply>;

fn raw_request(port: &RawClient, req: Request) -> Reply {
    let pending = port.send_copy(req).unwrap();
    let deadline = Instant::now() + HANG_GUARD;
    loop {
        if let Some(answer) = pending.receive().unwrap() {
            return *answer.user_header();
        }
        assert!(Instant::now() < deadline, "the daemon answers every request");
        std::thread::sleep(Duration::from_micros(200));
    }
}

#[test]
fn garbage_on_the_wire_gets_error_statuses_and_never_hurts_the_daemon() {
    let daemon = Daemon::start(&unique_root("garbage"), &["--spin-us", "0"]);
    let names = Names::new(&daemon.root).unwrap();
    let node = NodeBuilder::new().config(&domain::config()).create::<domain::Service>().unwrap();
    let rpc = node
        .service_builder(&names.rpc())
        .request_response::<Request, [Record]>()
        .response_user_header::<Reply>()
        .open()
        .unwrap();
    let port = rpc.client_builder().create().unwrap();

    let mut lookup = Request::new(RequestKind::Lookup, 0);
    (lookup.target, lookup.source, lookup.target_at) =
        (WireName::new("a"), WireName::new("b"), WireAt::from(At::Latest));
    let mut unterminated = lookup;
    unterminated.target = WireName { bytes: [b'x'; 64] };
    let mut not_utf8 = lookup;
    not_utf8.source.bytes = [0xff; 64];
    not_utf8.source.bytes[5] = 0;
    let mut old_version = lookup;
    old_version.version = PROTOCOL_VERSION + 7;
    let mut unknown_kind = lookup;
    unknown_kind.kind = 0xee;
    let mut nan = Request::new(RequestKind::Insert, 0);
    nan.transform =
        WireTransform::new(&StampedTransform::new("a", "b", Stamp::ZERO, Se2::identity()), kind::DYNAMIC);
    nan.transform.pose.y = f64::NAN;
    let mut invalid_id = nan;
    invalid_id.transform.pose.y = 0.0;
    invalid_id.transform.child = WireName::new("has space");

    let cases = [
        (unterminated, Status::BadRequest),
        (not_utf8, Status::BadRequest),
        (old_version, Status::VersionMismatch),
        (unknown_kind, Status::BadRequest),
        (nan, Status::BadRequest),
        (invalid_id, Status::InvalidFrame),
        (lookup, Status::UnknownFrame),
    ];
    for (req, expected) in cases {
        let reply = raw_request(&port, req);
        assert_eq!(Status::decode(reply.status).unwrap(), expected, "{req:?}");
    }

    // garbage update batches: counted as refused or bad, nothing stored
    let updates = node
        .service_builder(&names.updates())
        .publish_subscribe::<[WireTransform]>()
        .user_header::<UpdateHeader>()
        .open()
        .unwrap();
    let publisher = updates.publisher_builder().initial_max_slice_len(4).create().unwrap();
    let good =
        WireTransform::new(&StampedTransform::new("p", "q", Stamp::ZERO, Se2::identity()), kind::DYNAMIC);
    let mut bad_name = good;
    bad_name.parent = WireName { bytes: [b'z'; 64] };
    let mut bad_kind = good;
    bad_kind.kind = 3;
    let mut bad_pose = good;
    bad_pose.pose.cos = f64::INFINITY;
    let header =
        UpdateHeader { version: PROTOCOL_VERSION, publisher_id: 77, seq: 0, ..UpdateHeader::default() };
    let mut sample = publisher.loan_slice_uninit(3).unwrap();
    *sample.user_header_mut() = header;
    sample.write_from_slice(&[bad_name, bad_kind, bad_pose]).send().unwrap();
    let mut sample = publisher.loan_slice_uninit(1).unwrap();
    *sample.user_header_mut() = UpdateHeader { version: 99, ..header };
    sample.write_from_slice(&[good]).send().unwrap();

    let client = client(&daemon.root);
    let counted =
        eventually(HANG_GUARD, || client.stats().ok().filter(|(s, _)| s.refused == 3 && s.bad_batches == 1));
    let (stats, publishers) = counted.expect("refusals and bad batches are counted");
    assert_eq!(stats.bad_requests, 5);
    assert_eq!(publishers.iter().find(|p| p.publisher_id == 77).unwrap().refused, 3);
    assert!(matches!(client.lookup("p", "q", At::Latest), Err(ClientError::Lookup(_))), "nothing stored");
    assert!(client.hello().is_ok(), "still serving");
}

#[test]
fn a_static_published_again_unchanged_does_not_rewrite_the_state_file() {
    let dir = TempDir::new("resave");
    let state = dir.0.join("state.json");
    let daemon = Daemon::start_logged(&unique_root("resave"), &["--state", state.to_str().unwrap()]);
    let client = client(&daemon.root);
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    let laser = StampedTransform::new("base_link", "laser", Stamp::ZERO, Se2::new(0.25, 0.0, 0.0));
    publisher.send_static_batch(std::slice::from_ref(&laser)).unwrap();
    publisher.flush().unwrap();
    let first = daemon.log_until(&["static links saved"]);
    assert!(first.last().unwrap().ends_with("generation=1"), "{first:#?}");
    for _ in 0..5 {
        publisher.send_static_batch(std::slice::from_ref(&laser)).unwrap();
    }
    publisher.flush().unwrap();
    // Markers: a new link, answered once saved, then another, whose change the daemon logs
    // after that save. Every save before it shows its generation, which only a change
    // advances (a burst written once keeps the newest): 2 is the first marker's (3, the
    // second's, may be logged before its change is), while resent values that counted as
    // changes would have made them 7 and 8.
    for child in ["sonar", "radar"] {
        let t = StampedTransform::new("base_link", child, Stamp::ZERO, Se2::new(0.1, 0.0, 0.0));
        assert_eq!(client.insert_static_persisted(&t).unwrap(), frametree::ipc::Persistence::Saved);
    }
    // Stored again unchanged: nothing new to save, and the answer says it is in the state file
    // (not "no state file").
    let sonar = StampedTransform::new("base_link", "sonar", Stamp::ZERO, Se2::new(0.1, 0.0, 0.0));
    assert_eq!(client.insert_static_persisted(&sonar).unwrap(), frametree::ipc::Persistence::Saved);
    let log = daemon.log_until(&["link changed", "radar"]);
    let saves: Vec<&String> = log.iter().filter(|l| l.contains("static links saved")).collect();
    assert!(saves.first().is_some_and(|l| l.ends_with("generation=2")), "{log:#?}");
    assert!(saves.iter().all(|l| l.ends_with("generation=2") || l.ends_with("generation=3")), "{log:#?}");
    let moved = StampedTransform::new("base_link", "laser", Stamp::ZERO, Se2::new(0.30, 0.0, 0.0));
    publisher.send_static_batch(&[moved]).unwrap();
    publisher.flush().unwrap();
    let resaved = eventually(HANG_GUARD, || {
        std::fs::read_to_string(&state).ok().filter(|s| s.contains("0.3")).map(|_| ())
    });
    assert!(resaved.is_some(), "a new value is saved");
}
