//! Record and play through real daemons: `frametree record` of a daemon fed by `frametree
//! odometry` and `frametree static`, read back with the library's reader, played with
//! `frametree play` into a fresh daemon, whose lookups at many stamps are compared bit for bit
//! with the bag loaded into a `Buffer`, and with the recorded daemon.

mod common;

use std::process::{Command, Stdio};
use std::time::Duration;

use common::{Daemon, TempDir, binary, client, eventually, stdout, unique_root};
use foxglove::schemas::FrameTransforms;
use frametree::bag::{self, BagReader, ReadOptions};
use frametree::{At, LinkKind, Stamp, TransformSource};
use prost::Message as _;

#[test]
fn a_recorded_daemon_plays_back_into_a_fresh_one_bit_for_bit() {
    let dir = TempDir::new("mcap-roundtrip");
    let path = dir.0.join("run.mcap");
    let file = path.to_str().expect("UTF-8 path");
    let a = Daemon::start(&unique_root("mcap-rt-a"), &[]);
    stdout(&["static", "-q", "--service", &a.root, "base_link", "laser", "0.2", "0", "0.1"]);
    stdout(&["static", "-q", "--service", &a.root, "map", "odom", "1", "2", "-3.0"]);
    let recorder = Command::new(binary())
        .args(["record", file, "--service", &a.root, "--seconds", "120", "--foxglove"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn the recorder");
    // The file exists once the recorder has met the daemon and listed its links.
    assert!(eventually(Duration::from_secs(10), || path.exists().then_some(())).is_some(), "no recording");
    stdout(&["odometry", "--service", &a.root, "--seconds", "1", "--rate", "100", "--figure-eight"]);
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(recorder.id() as i32, libc::SIGINT) };
    let out = recorder.wait_with_output().expect("recorder ends");
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{summary}{}", String::from_utf8_lossy(&out.stderr));
    assert!(summary.contains("recorded ") && summary.contains("2 statics"), "{summary}");

    // What the library reads back is what daemon A holds, sample for sample.
    let reader = BagReader::open(&path).expect("open the bag");
    let (mut dynamic, mut statics) = (Vec::new(), Vec::new());
    for msg in reader.messages(&ReadOptions::default()) {
        let msg = msg.expect("a clean bag");
        match msg.kind {
            LinkKind::Dynamic => dynamic.extend(msg.links),
            LinkKind::Static => statics.extend(msg.links),
        }
    }
    let ca = client(&a.root);
    assert!(dynamic.len() > 20, "{} samples recorded", dynamic.len());
    for t in &dynamic {
        assert_eq!((t.parent.as_str(), t.child.as_str()), ("odom", "base_link"));
        let live = ca.lookup("odom", "base_link", At::Stamp(t.stamp)).expect("recorded stamp is in A");
        assert_eq!(live.stamp, t.stamp);
        assert!(live.transform.approx_eq(&t.transform, 1e-12), "{t:?} vs {live:?}");
    }
    let newest = ca.lookup("odom", "base_link", At::Latest).expect("A's newest");
    assert_eq!(dynamic.last().map(|t| t.stamp), Some(newest.stamp), "the last sample is recorded");
    assert_eq!(statics.iter().filter(|t| t.child.as_str() == "laser").count(), 1);

    // The Foxglove channel holds the same samples, as Foxglove's own schema.
    let bytes = std::fs::read(&path).expect("read");
    let foxglove: Vec<FrameTransforms> = mcap::MessageStream::new(&bytes)
        .expect("mcap")
        .map(|m| m.expect("message"))
        .filter(|m| m.channel.topic == "/foxglove/tf")
        .inspect(|m| {
            assert_eq!(m.channel.schema.as_ref().map(|s| s.name.as_str()), Some("foxglove.FrameTransforms"))
        })
        .map(|m| FrameTransforms::decode(&m.data[..]).expect("protobuf"))
        .collect();
    let shown: Vec<f64> =
        foxglove.iter().flat_map(|m| &m.transforms).filter_map(|t| t.translation.map(|v| v.x)).collect();
    assert_eq!(shown.len(), dynamic.len(), "every sample");
    assert_eq!(shown[0], dynamic[0].transform.x());

    // Played into a fresh daemon: the same tree as the bag loaded in process, bit for bit.
    let b = Daemon::start(&unique_root("mcap-rt-b"), &[]);
    let played = stdout(&["play", file, "--service", &b.root, "--rate", "max"]);
    assert!(played.contains("refused 0, lost 0"), "{played}");
    let (buffer, loaded) = bag::load(&path, &ReadOptions::default()).expect("load");
    assert!(loaded.errors.is_empty() && loaded.refused == 0, "{loaded:?}");
    let cb = client(&b.root);
    let (first, last) = (dynamic[0].stamp, newest.stamp);
    let span = last.nanos_since(first);
    for i in 0..=500 {
        let at = At::Stamp(Stamp::from_nanos(first.as_nanos() + span * i / 500));
        let from_b = cb.lookup("map", "laser", at).expect("B answers");
        assert_eq!(from_b, buffer.lookup("map", "laser", at).expect("the bag answers"), "at {at:?}");
    }
    // And the recorded daemon: at every recorded stamp (the quaternion's yaw differs from A's
    // angle in the last bits only); between them too when the recording missed nothing.
    let missed_none = summary.contains("; 0 missed");
    for (i, t) in dynamic.iter().enumerate() {
        let mut stamps = vec![t.stamp];
        if missed_none && i + 1 < dynamic.len() {
            stamps
                .push(Stamp::from_nanos(t.stamp.as_nanos() + dynamic[i + 1].stamp.nanos_since(t.stamp) / 3));
        }
        for s in stamps {
            let (from_a, from_b) =
                (ca.lookup("map", "laser", At::Stamp(s)), cb.lookup("map", "laser", At::Stamp(s)));
            let (from_a, from_b) = (from_a.expect("A answers"), from_b.expect("B answers"));
            assert!(from_a.transform.approx_eq(&from_b.transform, 1e-12), "at {s}: {from_a:?} vs {from_b:?}");
        }
    }
}

#[test]
fn a_play_rides_out_a_daemon_restart_and_sends_the_statics_again() {
    let dir = TempDir::new("mcap-restart");
    let path = dir.0.join("slow.mcap");
    // 8 s of odom -> base_link at 50 Hz, played at the recorded pace, stamped up to now.
    let start = Stamp::now().as_nanos() - 9_000_000_000;
    let mut writer = bag::BagWriter::create(&path).expect("create");
    let at = Stamp::from_nanos(start);
    let laser =
        frametree::StampedTransform::new("base_link", "laser", at, frametree::Se2::new(0.2, 0.0, 0.0));
    writer.write_static(at, std::slice::from_ref(&laser)).expect("static");
    for i in 0..400 {
        let t = Stamp::from_nanos(start + i * 20_000_000);
        let pose = frametree::Se2::new(i as f64 * 0.01, 0.0, 0.0);
        writer
            .write_dynamic(t, &[frametree::StampedTransform::new("odom", "base_link", t, pose)])
            .expect("tf");
    }
    writer.finish().expect("finish");

    let mut d = Daemon::start(&unique_root("mcap-restart"), &[]);
    let player = Command::new(binary())
        .args(["play", path.to_str().expect("UTF-8"), "--service", &d.root])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn play");
    let c = client(&d.root);
    assert!(eventually(Duration::from_secs(10), || c.lookup("odom", "laser", At::Latest).ok()).is_some());
    d.restart();
    let c = client(&d.root);
    // The restarted daemon (no state file) learns the static again from the play.
    let laser_again = eventually(Duration::from_secs(20), || c.lookup("base_link", "laser", At::Latest).ok());
    assert_eq!(laser_again.expect("the static sent again").transform, laser.transform);
    let out = player.wait_with_output().expect("play ends");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stdout}{stderr}");
    assert!(stdout.contains("1 daemon restarts ridden out"), "{stdout}");
    assert!(stderr.contains("the daemon is gone; waiting for it"), "{stderr}");
    let newest = c.lookup("odom", "base_link", At::Latest).expect("samples after the restart");
    assert_eq!(newest.stamp, Stamp::from_nanos(start + 399 * 20_000_000), "played to the end");
}

#[test]
fn a_directory_is_recorded_as_a_ros2_bag_directory_with_its_metadata() {
    let dir = TempDir::new("mcap-dir");
    let bag_dir = dir.0.join("field_test");
    let d = Daemon::start(&unique_root("mcap-dir"), &[]);
    stdout(&["static", "-q", "--service", &d.root, "base_link", "laser", "0.2", "0", "0.1"]);
    let out = stdout(&["record", bag_dir.to_str().expect("UTF-8"), "--service", &d.root, "--seconds", "0.3"]);
    assert!(out.contains("1 statics"), "{out}");
    let yaml = std::fs::read_to_string(bag_dir.join("metadata.yaml")).expect("metadata.yaml");
    for line in ["  storage_identifier: mcap\n", "    - field_test_0.mcap\n", "        name: /tf_static\n"] {
        assert!(yaml.contains(line), "{line:?} in {yaml}");
    }
    assert!(yaml.contains("        type: tf2_msgs/msg/TFMessage\n        serialization_format: cdr\n"));
    let reader = BagReader::open(&bag_dir.join("field_test_0.mcap")).expect("the bag inside");
    let statics: Vec<_> = reader.messages(&ReadOptions::default()).map(|m| m.expect("clean")).collect();
    assert_eq!(statics.len(), 1);
    assert_eq!(statics[0].links[0].child.as_str(), "laser");
}
