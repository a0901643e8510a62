//! `frametree record` against a publisher as fast as it goes: the bag holds every update the
//! daemon acknowledged, a recording that cannot keep up (a ring of 8 samples, two visits a
//! second) counts exactly what is absent from its bag, and one that meets a restarted daemon
//! takes what the new one took.

mod common;

use std::collections::BTreeSet;
use std::process::{Child, Command, Stdio};

use common::{Daemon, TempDir, binary, eventually, unique_root};
use frametree::bag::{BagReader, ReadOptions};
use frametree::ipc::{Publisher, PublisherBuilder};
use frametree::{LinkKind, Se2, Stamp, StampedTransform};

/// Starts `frametree record FILE --service ROOT EXTRA...` and waits for its file (made once it
/// has mapped the daemon's mirror).
fn start_recorder(file: &std::path::Path, root: &str, extra: &[&str]) -> Child {
    let recorder = Command::new(binary())
        .arg("record")
        .arg(file)
        .args(["--service", root, "--seconds", "600"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn the recorder");
    assert!(eventually(common::HANG_GUARD, || file.exists().then_some(())).is_some(), "no recording");
    recorder
}

/// Stops the recorder with SIGINT; its summary line and its stderr.
fn stop_recorder(recorder: Child) -> (String, String) {
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(recorder.id() as i32, libc::SIGINT) };
    let out = recorder.wait_with_output().expect("the recorder ends");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stdout}{stderr}");
    (stdout.into_owned(), stderr.into_owned())
}

/// The number before " missed" in a summary.
fn missed(summary: &str) -> u64 {
    let before = summary.trim_end().strip_suffix(" missed").unwrap_or_else(|| panic!("{summary}"));
    before.rsplit(' ').next().and_then(|n| n.parse().ok()).unwrap_or_else(|| panic!("{summary}"))
}

/// Sends `n` samples of `odom` → `base_link`, 1 µs apart ending about now, in batches of
/// `batch`, as fast as the daemon takes them; all must be stored. Their stamps.
fn publish(root: &str, n: i64, batch: usize) -> Vec<Stamp> {
    let mut publisher: Publisher =
        PublisherBuilder::new().service(root).timeout(common::HANG_GUARD).build().expect("publisher");
    let start = Stamp::now().as_nanos() - n * 1_000;
    let samples: Vec<StampedTransform> = (0..n)
        .map(|i| {
            let t = Stamp::from_nanos(start + i * 1_000);
            StampedTransform::new("odom", "base_link", t, Se2::new(i as f64 * 1e-3, 0.0, i as f64 * 1e-6))
        })
        .collect();
    for chunk in samples.chunks(batch) {
        loop {
            match publisher.send_batch(chunk) {
                Ok(()) => break,
                Err(frametree::ipc::PublisherError::Backpressure { .. }) => std::thread::yield_now(),
                Err(e) => panic!("not sent: {e}"),
            }
        }
    }
    publisher.flush().expect("every update acknowledged");
    let delivery = publisher.delivery();
    assert_eq!((delivery.stored, delivery.refused, delivery.lost), (n as u64, 0, 0), "{delivery:?}");
    samples.iter().map(|s| s.stamp).collect()
}

/// The dynamic samples of a bag (which must read cleanly), and its `/tf` messages (one per
/// visit that found something).
fn recorded(path: &std::path::Path) -> (Vec<StampedTransform>, usize) {
    let reader = BagReader::open(path).expect("open the bag");
    let (mut samples, mut messages) = (Vec::new(), 0);
    for msg in reader.messages(&ReadOptions::default()) {
        let msg = msg.expect("a clean bag");
        if msg.kind == LinkKind::Dynamic {
            samples.extend(msg.links);
            messages += 1;
        }
    }
    (samples, messages)
}

#[test]
fn a_recording_holds_every_update_of_a_publisher_as_fast_as_it_goes() {
    let dir = TempDir::new("mcap-record-all");
    let path = dir.0.join("fast.mcap");
    // Rings of 65,536 samples: the recorder visits far more often than that fills.
    let d = Daemon::start(&unique_root("mcap-rec-all"), &["--max-samples", "65536", "--max-frames", "8"]);
    let recorder = start_recorder(&path, &d.root, &[]);
    let sent = publish(&d.root, 60_000, 256);
    let (summary, stderr) = stop_recorder(recorder);
    assert_eq!(missed(&summary), 0, "{summary}{stderr}");
    assert!(summary.contains("60000 updates of 1 dynamic links"), "{summary}");

    let (samples, visits) = recorded(&path);
    let stamps: Vec<Stamp> = samples.iter().map(|s| s.stamp).collect();
    assert_eq!(stamps, sent, "every acknowledged update, once, in order");
    assert!(visits > 1, "taken over several visits, joined without a gap: {visits}");
    for (i, s) in samples.iter().enumerate() {
        assert_eq!(s.transform.x(), i as f64 * 1e-3);
    }
}

#[test]
fn a_recording_that_falls_behind_counts_exactly_what_its_bag_lacks() {
    let dir = TempDir::new("mcap-record-missed");
    let path = dir.0.join("slow.mcap");
    // A ring of 8 samples, visited twice a second: most of a burst is gone before a visit.
    let d = Daemon::start(&unique_root("mcap-rec-missed"), &["--max-samples", "8"]);
    let recorder = start_recorder(&path, &d.root, &["--poll", "2", "--compression", "lz4"]);
    let n = 5_000;
    let sent: BTreeSet<Stamp> = publish(&d.root, n, 50).into_iter().collect();
    let (summary, stderr) = stop_recorder(recorder);
    let missed = missed(&summary);
    assert!(missed > 0, "{summary}");
    assert!(stderr.contains("dropped by the daemon's rings"), "{stderr}");

    let (samples, _) = recorded(&path);
    let stamps: BTreeSet<Stamp> = samples.iter().map(|s| s.stamp).collect();
    assert_eq!(stamps.len(), samples.len(), "no sample twice");
    assert!(stamps.is_subset(&sent), "only what was sent");
    assert_eq!(missed, n as u64 - samples.len() as u64, "missed = what the bag lacks: {summary}");

    // The chunks are lz4, as asked (read above through the library).
    let bytes = std::fs::read(&path).expect("read");
    let summary = mcap::Summary::read(&bytes).expect("summary").expect("a finished bag");
    assert!(!summary.chunk_indexes.is_empty());
    assert!(summary.chunk_indexes.iter().all(|c| c.compression == "lz4"), "{:?}", summary.chunk_indexes);
}

#[test]
fn a_recording_rides_out_a_daemon_restart_and_takes_what_the_new_daemon_took() {
    let dir = TempDir::new("mcap-record-restart");
    let path = dir.0.join("restart.mcap");
    let mut d = Daemon::start(&unique_root("mcap-rec-restart"), &[]);
    let root = d.root.clone();
    let laser = ["static", "-q", "--service", &root, "base_link", "laser", "0.2", "0", "0"];
    common::stdout(&laser);
    let recorder = start_recorder(&path, &d.root, &[]);
    let mut sent = publish(&d.root, 1_000, 100);
    d.restart();
    // The new daemon (no state file) learns the static again, then takes more samples: the
    // recording takes them from the new mirror, counted from the new daemon's start.
    common::stdout(&laser);
    sent.extend(publish(&d.root, 1_000, 100));
    let (summary, stderr) = stop_recorder(recorder);
    assert_eq!(missed(&summary), 0, "{summary}{stderr}");

    let reader = BagReader::open(&path).expect("open the bag");
    let (mut stamps, mut static_messages) = (Vec::new(), 0);
    for msg in reader.messages(&ReadOptions::default()) {
        let msg = msg.expect("a clean bag");
        match msg.kind {
            LinkKind::Dynamic => stamps.extend(msg.links.iter().map(|l| l.stamp)),
            LinkKind::Static => static_messages += 1,
        }
    }
    assert_eq!(stamps, sent, "both daemons' samples, each once");
    assert!(static_messages >= 2, "the statics again from the new daemon: {static_messages}");
}
