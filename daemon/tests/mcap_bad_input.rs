//! Bad bags: a truncated file, a wrong schema on `/tf`, a non-finite pose, an unknown
//! compression. Each gives a clear error naming the file and the offset; nothing of a message
//! that failed is stored; the rest is read (by the library) and played (into a real daemon).

mod common;
mod mcap_common;

use std::path::{Path, PathBuf};

use common::{Daemon, TempDir, client, run, unique_root};
use frametree::bag::{BagReader, ReadError, ReadOptions};
use frametree::{At, TransformSource};
use mcap_common::{ForeignBag, cdr, transform};

const SAMPLES: i64 = 400;
const PERIOD_NS: i64 = 10_000_000;
/// The message whose pose is NaN; it also carries a good transform, which must not be stored.
const BROKEN: i64 = 123;

/// A bag of small chunks (so that cutting or breaking one leaves others): a static, then
/// `odom -> base_link` samples, one of them broken.
fn write_bag(path: &Path) -> i64 {
    let origin = 1_700_000_000_000_000_000;
    let mut bag = ForeignBag::create(path, 4096);
    let (statics, tf) = (bag.tf_channel("/tf_static"), bag.tf_channel("/tf"));
    bag.write(
        statics,
        origin,
        &cdr(vec![transform("base_link", "laser", origin, [0.2, 0.0, 0.0], [0.0; 3])]),
    );
    for i in 0..SAMPLES {
        let t = origin + i * PERIOD_NS;
        let x = if i == BROKEN { f64::NAN } else { i as f64 };
        let mut transforms = vec![transform("odom", "base_link", t, [x, 0.0, 0.0], [0.0; 3])];
        if i == BROKEN {
            transforms
                .insert(0, transform("base_link", "in_the_broken_message", t, [1.0, 0.0, 0.0], [0.0; 3]));
        }
        bag.write(tf, t, &cdr(transforms));
    }
    bag.finish();
    origin
}

/// Everything a read yields: the stamps of the `odom -> base_link` samples, and the errors.
fn read(path: &Path) -> (Vec<i64>, Vec<String>, Vec<ReadError>) {
    let reader = BagReader::open(path).expect("open");
    let (mut stamps, mut children, mut errors) = (Vec::new(), Vec::new(), Vec::new());
    for item in reader.messages(&ReadOptions::default()) {
        match item {
            Ok(msg) => {
                for l in msg.links {
                    children.push(l.child.to_string());
                    if l.child.as_str() == "base_link" {
                        stamps.push(l.stamp.as_nanos());
                    }
                }
            }
            Err(e) => errors.push(e),
        }
    }
    (stamps, children, errors)
}

/// The offset of the compression name of chunk `nth` (from 0).
fn compression_of_chunk(bytes: &[u8], nth: usize) -> usize {
    let mut at = bytes.windows(8).enumerate().filter(|(_, w)| *w == b"\x04\x00\x00\x00zstd");
    at.nth(nth).expect("a zstd chunk").0 + 4
}

fn copy(dir: &Path, name: &str, from: &Path, change: impl FnOnce(&mut Vec<u8>)) -> PathBuf {
    let mut bytes = std::fs::read(from).expect("read");
    change(&mut bytes);
    let path = dir.join(name);
    std::fs::write(&path, bytes).expect("write");
    path
}

#[test]
fn a_non_finite_pose_skips_its_whole_message_and_names_where_it_is() {
    let dir = TempDir::new("mcap-bad-nan");
    let path = dir.0.join("nan.mcap");
    write_bag(&path);
    let (stamps, children, errors) = read(&path);
    assert_eq!(stamps.len() as i64, SAMPLES - 1, "every other sample read");
    assert!(!children.iter().any(|c| c == "in_the_broken_message"), "nothing of the broken message");
    let [ReadError::Message { place, topic, .. }] = &errors[..] else { panic!("{errors:?}") };
    assert_eq!(topic, "/tf");
    assert!(place.in_chunk.is_some());
    let shown = errors[0].to_string();
    assert!(
        shown.contains(path.to_str().unwrap())
            && shown.contains("chunk at offset")
            && shown.contains("not a rigid"),
        "{shown}"
    );
}

#[test]
fn an_unknown_compression_skips_its_chunk_and_a_truncated_file_ends_the_read() {
    let dir = TempDir::new("mcap-bad-chunks");
    let good = dir.0.join("good.mcap");
    write_bag(&good);
    let unknown = copy(&dir.0, "unknown.mcap", &good, |b| {
        let at = compression_of_chunk(b, 0);
        b[at..at + 4].copy_from_slice(b"brot");
    });
    let (stamps, _, errors) = read(&unknown);
    assert!(!stamps.is_empty() && (stamps.len() as i64) < SAMPLES - 1, "{} read", stamps.len());
    assert!(stamps.contains(&(1_700_000_000_000_000_000 + (SAMPLES - 1) * PERIOD_NS)), "later chunks read");
    let [ReadError::Chunk { offset, .. }, ..] = &errors[..] else { panic!("{errors:?}") };
    assert!(*offset > 8);
    let shown = errors[0].to_string();
    assert!(
        shown.contains("unknown.mcap")
            && shown.contains(&format!("offset {offset}"))
            && shown.contains("brot"),
        "{shown}"
    );

    let cut = copy(&dir.0, "cut.mcap", &good, |b| b.truncate(b.len() * 3 / 5));
    let (stamps, _, errors) = read(&cut);
    assert!(!stamps.is_empty() && (stamps.len() as i64) < SAMPLES - 1, "{} read", stamps.len());
    let last = errors.last().expect("an error");
    assert!(matches!(last, ReadError::Truncated { .. }) && last.is_fatal(), "{errors:?}");
    assert!(last.to_string().contains("cut.mcap is truncated at offset"), "{last}");
}

#[test]
fn a_wrong_schema_on_tf_is_named_once_and_the_statics_still_play() {
    let dir = TempDir::new("mcap-bad-schema");
    let path = dir.0.join("schema.mcap");
    let mut bag = ForeignBag::create(&path, 4096);
    let statics = bag.tf_channel("/tf_static");
    let tf = bag.channel("/tf", "std_msgs/msg/String", "cdr");
    bag.write(statics, 1, &cdr(vec![transform("map", "odom", 1, [1.0, 0.0, 0.0], [0.0; 3])]));
    for i in 0..10 {
        bag.write(tf, 2 + i, &[0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]);
    }
    bag.finish();
    let (_, children, errors) = read(&path);
    assert_eq!(children, ["odom"]);
    let [ReadError::WrongSchema { topic, schema, .. }] = &errors[..] else { panic!("{errors:?}") };
    assert_eq!((topic.as_str(), schema.as_str()), ("/tf", "std_msgs/msg/String"));

    let d = Daemon::start(&unique_root("mcap-bad-schema"), &[]);
    let out = run(&["play", path.to_str().unwrap(), "--service", &d.root, "--rate", "max"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "problems make the play fail");
    assert!(
        stderr.contains("schema.mcap") && stderr.contains("topic /tf has schema \"std_msgs/msg/String\""),
        "{stderr}"
    );
    assert_eq!(stderr.matches("has schema").count(), 1, "once: {stderr}");
    let odom = client(&d.root).lookup("map", "odom", At::Latest).expect("the static played");
    assert_eq!(odom.transform.x(), 1.0);
}

#[test]
fn a_broken_bag_plays_what_it_can_into_the_daemon() {
    let dir = TempDir::new("mcap-bad-play");
    let good = dir.0.join("good.mcap");
    let origin = write_bag(&good);
    // The second chunk (the first holds the static, the fourth the broken message).
    let broken = copy(&dir.0, "broken.mcap", &good, |b| {
        let at = compression_of_chunk(b, 1);
        b[at..at + 4].copy_from_slice(b"brot");
        b.truncate(b.len() * 4 / 5);
    });
    let d = Daemon::start(&unique_root("mcap-bad-play"), &[]);
    let out = run(&["play", broken.to_str().unwrap(), "--service", &d.root, "--rate", "max"]);
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(!out.status.success(), "{stdout}");
    for what in
        ["broken.mcap: chunk at offset", "broken.mcap is truncated at offset", "not a rigid transform"]
    {
        assert!(stderr.contains(what), "{what} in {stderr}");
    }
    let c = client(&d.root);
    let broken_stamp = At::Stamp(frametree::Stamp::from_nanos(origin + BROKEN * PERIOD_NS + PERIOD_NS / 2));
    let between = c.lookup("odom", "base_link", broken_stamp).expect("samples around the broken one played");
    assert!(between.transform.x().is_finite());
    assert!(
        c.lookup("base_link", "in_the_broken_message", At::Latest).is_err(),
        "nothing of the broken message"
    );
    assert!(c.lookup("base_link", "laser", At::Latest).is_ok(), "the static played");
}
