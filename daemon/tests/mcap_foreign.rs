//! A bag from another writer, laid out as ROS 2's recorder lays it out (zstd chunks, no QoS
//! metadata, leading slashes, a topic of another type, stamps from a year ago), played into
//! real daemons: tilted links refused and counted unless `--project`, statics stored as
//! statics, and a link a live publisher owns left to it.

mod common;
mod mcap_common;

use std::time::Duration;

use common::{Daemon, TempDir, client, run, unique_root};
use frametree::ipc::PublisherBuilder;
use frametree::{At, LinkKind, Se2, Stamp, StampedTransform, TransformSource};
use mcap_common::{ForeignBag, cdr, transform};

const YEAR_NS: i64 = 365 * 24 * 3600 * 1_000_000_000;
const SAMPLES: i64 = 200;
const PERIOD_NS: i64 = 10_000_000;

/// The bag: `/tf_static` (map -> odom, and a camera pitched down), `/tf` at 100 Hz (odom ->
/// base_link, and a wheel rolled out of the plane), `/chatter` of another type.
fn write_bag(path: &std::path::Path) -> i64 {
    write_bag_with(path, Some(mcap::Compression::Zstd))
}

/// The same bag, its chunks compressed with `compression`.
fn write_bag_with(path: &std::path::Path, compression: Option<mcap::Compression>) -> i64 {
    let origin = Stamp::now().as_nanos() - YEAR_NS;
    let mut bag = ForeignBag::create_with(path, 768 * 1024, compression);
    let (statics, tf) = (bag.tf_channel("/tf_static"), bag.tf_channel("/tf"));
    let chatter = bag.channel("/chatter", "std_msgs/msg/String", "cdr");
    bag.write(
        statics,
        origin,
        &cdr(vec![
            transform("/map", "/odom", origin, [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
            transform("base_link", "camera", origin, [0.1, 0.0, 0.4], [0.0, 0.5, 0.0]),
        ]),
    );
    for i in 0..SAMPLES {
        let t = origin + i * PERIOD_NS;
        let msg = cdr(vec![
            transform("odom", "base_link", t, [i as f64 * 0.01, 0.0, 0.0], [0.0, 0.0, i as f64 * 0.005]),
            transform("base_link", "wheel", t, [0.0, 0.2, 0.0], [0.3, 0.0, 0.0]),
        ]);
        bag.write(tf, t, &msg);
        bag.write(chatter, t, &[0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]);
    }
    bag.finish();
    origin
}

#[test]
fn a_ros2_recorders_bag_from_last_year_plays_with_tilts_refused_and_counted() {
    plays_with_tilts_refused_and_counted(Some(mcap::Compression::Zstd));
}

/// rosbag2's recorder writes zstd by default, `--compression-format lz4` or none on request.
#[test]
fn a_foreign_bag_of_lz4_chunks_or_of_plain_ones_plays_the_same() {
    plays_with_tilts_refused_and_counted(Some(mcap::Compression::Lz4));
    plays_with_tilts_refused_and_counted(None);
}

fn plays_with_tilts_refused_and_counted(compression: Option<mcap::Compression>) {
    let dir = TempDir::new("mcap-foreign");
    let path = dir.0.join("rosbag2_2025_12_19-10_00_00_0.mcap");
    let origin = write_bag_with(&path, compression);
    let bytes = std::fs::read(&path).expect("read the bag back");
    let chunks = mcap::Summary::read(&bytes).expect("a summary").expect("indexed").chunk_indexes;
    let want = compression.map_or("", |c| match c {
        mcap::Compression::Zstd => "zstd",
        mcap::Compression::Lz4 => "lz4",
    });
    assert!(!chunks.is_empty() && chunks.iter().all(|c| c.compression == want), "{want} chunks");
    let file = path.to_str().expect("UTF-8 path");
    let d = Daemon::start(&unique_root("mcap-foreign"), &[]);
    let out = run(&["play", file, "--service", &d.root, "--rate", "max"]);
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stdout}{stderr}");
    assert!(stdout.contains(&format!("{} tilted refused", SAMPLES + 1)), "{stdout}");
    assert!(stderr.contains("camera: 1 transforms tilted") && stderr.contains("wheel: 200"), "{stderr}");

    let c = client(&d.root);
    for i in [0, 1, 57, SAMPLES - 1] {
        let at = At::Stamp(Stamp::from_nanos(origin + i * PERIOD_NS));
        let map_from_base = c.lookup("map", "base_link", at).expect("a year-old stamp answers");
        let want = Se2::new(1.0, 0.0, 0.0) * Se2::new(i as f64 * 0.01, 0.0, i as f64 * 0.005);
        assert!(map_from_base.transform.approx_eq(&want, 1e-12), "{i}: {map_from_base:?}");
    }
    // Halfway between two samples: interpolated as the daemon does.
    let half =
        c.lookup("odom", "base_link", At::Stamp(Stamp::from_nanos(origin + PERIOD_NS / 2))).expect("between");
    assert!((half.transform.x() - 0.005).abs() < 1e-12);
    let links = c.links().expect("links");
    let kind = |child: &str| links.iter().find(|l| l.info.child.as_str() == child).map(|l| l.info.kind);
    assert_eq!(kind("odom"), Some(LinkKind::Static), "a static in the bag is a static");
    assert_eq!(kind("base_link"), Some(LinkKind::Dynamic));
    assert_eq!((kind("camera"), kind("wheel")), (None, None), "tilted links refused");
}

#[test]
fn project_keeps_tilted_yaws_and_a_live_publishers_link_stays_its_own() {
    let dir = TempDir::new("mcap-foreign-project");
    let path = dir.0.join("bag.mcap");
    write_bag(&path);
    let d = Daemon::start(&unique_root("mcap-foreign-project"), &[]);
    // A live publisher owns odom -> base_link.
    let mut owner = PublisherBuilder::new().service(&d.root).name("wheels").build().expect("publisher");
    let mine = StampedTransform::new("odom", "base_link", Stamp::now(), Se2::new(7.0, 0.0, 0.0));
    owner.send(&mine).expect("send");
    owner.flush().expect("stored");
    let out =
        run(&["play", path.to_str().expect("UTF-8"), "--service", &d.root, "--rate", "max", "--project"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        stdout.contains(&format!("refused {SAMPLES}")) && stdout.contains(" 0 tilted refused"),
        "{stdout}"
    );
    let c = client(&d.root);
    let base = c.lookup("odom", "base_link", At::Latest).expect("base");
    assert_eq!(base.transform, mine.transform, "the live publisher's link is untouched");
    let camera = c.lookup("base_link", "camera", At::Latest).expect("projected static");
    assert!(camera.transform.approx_eq(&Se2::new(0.1, 0.0, 0.0), 1e-12));
    let wheel =
        common::eventually(Duration::from_secs(5), || c.lookup("base_link", "wheel", At::Latest).ok());
    assert!(wheel.expect("projected wheel").transform.approx_eq(&Se2::new(0.0, 0.2, 0.0), 1e-12));
}

#[test]
fn start_and_end_choose_a_window_and_restamp_moves_it_to_now() {
    let dir = TempDir::new("mcap-foreign-window");
    let path = dir.0.join("bag.mcap");
    let origin = write_bag(&path);
    let file = path.to_str().expect("UTF-8");
    let d = Daemon::start(&unique_root("mcap-foreign-window"), &[]);
    let out = run(&["play", file, "--service", &d.root, "--rate", "max", "--start", "0.5", "--end", "1.0"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let c = client(&d.root);
    let at = |s: f64| At::Stamp(Stamp::from_nanos(origin + (s * 1e9) as i64));
    assert!(c.lookup("odom", "base_link", at(0.4)).is_err(), "before the window");
    assert!(c.lookup("odom", "base_link", at(0.75)).is_ok());
    assert_eq!(
        c.lookup("odom", "base_link", At::Latest).expect("latest").stamp,
        Stamp::from_nanos(origin + 1_000_000_000)
    );
    assert!(c.lookup("map", "odom", At::Latest).is_ok(), "a static before --start is stored");

    let e = Daemon::start(&unique_root("mcap-foreign-restamp"), &[]);
    let before = Stamp::now();
    let out = run(&["play", file, "--service", &e.root, "--rate", "max", "--restamp"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let newest = client(&e.root).lookup("odom", "base_link", At::Latest).expect("restamped");
    // The bag's start is now: its last sample (1.99 s in) is stamped 1.99 s after the play began.
    let offset = newest.stamp.nanos_since(before);
    assert!(offset >= (SAMPLES - 1) * PERIOD_NS, "{offset} ns after the start of the play");
}
