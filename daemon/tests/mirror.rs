//! The mirror with a real daemon: every `Client` read (served from the daemon's shared-memory
//! mirror, in this process) equals what an in-process `Buffer` fed the same transforms
//! answers, bit for bit; a 10 kHz publisher never shows a reader a torn sample; a killed
//! daemon is noticed and never answers from its dead memory; a restarted one is picked up by
//! the same client; a clean stop leaves no file and a killed daemon's leftover is replaced by
//! the next daemon; past `--max-frames` inserts are refused; another layout version is a clear
//! error.

mod common;

use std::os::unix::fs::MetadataExt;
use std::time::{Duration, Instant};

use common::{Daemon, client, eventually, unique_root};
use frametree::ipc::names::Names;
use frametree::ipc::{ClientError, PublisherBuilder};
use frametree::{
    At, Buffer, BufferConfig, InsertError, LinkKind, LookupError, Se2, Stamp, StampedTransform,
    TransformSource,
};

fn mirror_path(root: &str) -> std::path::PathBuf {
    Names::new(root).unwrap().mirror_path()
}

#[path = "../../tests/support/rng.rs"]
mod rng;
use rng::Rng;

fn name(i: u64) -> String {
    format!("f{i}")
}

fn bits(t: &Se2) -> [u64; 5] {
    [t.x(), t.y(), t.cos(), t.sin(), t.theta()].map(f64::to_bits)
}

#[test]
fn every_read_of_the_mirror_equals_an_in_process_buffer_fed_the_same_transforms() {
    let daemon = Daemon::start(
        &unique_root("mirror-diff"),
        &["--cache", "0.3", "--max-samples", "16", "--max-frames", "64"],
    );
    let c = client(&daemon.root);
    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    let local = Buffer::with_config(BufferConfig {
        cache_duration: Duration::from_millis(300),
        max_samples_per_link: 16,
    });
    let mut rng = Rng(0x1234_5678_9abc_def1);
    let frames = 16;
    let mut now_ns = 1_000_000i64;
    let (mut checked, mut answered) = (0, 0);
    // The daemon's own rules (issue 9) refuse what a bare Buffer takes: a kind or a static's
    // parent changing without an explicit request, a child fed by a live publisher changed by
    // a request, a publisher's stamps jumping back. The steps keep clear of them, so that the
    // data on both sides stays the same; a refusal by a rule fails the test.
    let mut published = std::collections::HashSet::new();
    let kind_of =
        |child: &str| local.links().into_iter().find(|l| l.child == child).map(|l| (l.kind, l.parent));
    for step in 0..400 {
        now_ns += (rng.below(20) as i64 + 1) * 1_000_000;
        let child = rng.below(frames) + 1;
        let parent = if rng.below(8) == 0 { rng.below(frames + 1) } else { rng.below(child) };
        let value = Se2::new(rng.unit() * 4.0 - 2.0, rng.unit() * 4.0 - 2.0, rng.unit() * 6.0 - 3.0);
        let back = if rng.below(4) == 0 { rng.below(400) as i64 * 1_000_000 } else { 0 };
        let t = StampedTransform::new(&name(parent), &name(child), Stamp::from_nanos(now_ns - back), value);
        let held = kind_of(&t.child);
        let is_static = matches!(held, Some((LinkKind::Static, _)));
        'op: {
            match rng.below(10) {
                0 => {
                    let allowed = match &held {
                        None => true,
                        Some((LinkKind::Static, parent)) => *parent == t.parent,
                        Some((LinkKind::Dynamic, _)) => false,
                    };
                    if !allowed || published.contains(t.child.as_str()) {
                        break 'op;
                    }
                    assert_eq!(c.insert_static(&t).map_err(insert_error), local.insert_static(t))
                }
                // A batch through a publisher, applied by the time flush returns.
                1 => {
                    let batch: Vec<_> = (0..4)
                        .map(|i| {
                            let mut u = t.clone();
                            u.stamp = Stamp::from_nanos(now_ns + i * 100_000);
                            u
                        })
                        .filter(|u| u.parent != u.child)
                        .collect();
                    // A publisher's stamps only move forward here (a jump back clears its history).
                    if back != 0 || is_static || batch.is_empty() || local.insert(batch[0].clone()).is_err() {
                        break 'op;
                    }
                    published.insert(t.child.to_string());
                    for u in &batch[1..] {
                        local.insert(u.clone()).unwrap();
                    }
                    publisher.send_batch(&batch).unwrap();
                    publisher.flush().unwrap();
                    let delivery = publisher.delivery();
                    assert_eq!(delivery.refused, 0, "step {step}: {:?}", delivery.last_refusal);
                }
                _ => {
                    if is_static || published.contains(t.child.as_str()) {
                        break 'op;
                    }
                    assert_eq!(c.insert(&t).map_err(insert_error), local.insert(t), "step {step}")
                }
            }
        }
        for _ in 0..10 {
            let (a, b) = (name(rng.below(frames + 1)), name(rng.below(frames + 1)));
            let at = if rng.below(3) == 0 {
                At::Latest
            } else {
                At::Stamp(Stamp::from_nanos((rng.unit() * now_ns as f64) as i64))
            };
            let remote = c.lookup(&a, &b, at).map_err(lookup_error);
            let here = local.lookup(&a, &b, at);
            match (&remote, &here) {
                (Ok(r), Ok(h)) => {
                    assert_eq!(
                        (r.stamp, bits(&r.transform)),
                        (h.stamp, bits(&h.transform)),
                        "{a} <- {b} at {at:?}"
                    );
                    answered += 1;
                }
                _ => assert_eq!(remote, here, "{a} <- {b} at {at:?}"),
            }
            assert_eq!(c.chain(&a, &b, at).map_err(lookup_error), local.chain(&a, &b, at));
            assert_eq!(c.latest_common_time(&a, &b).map_err(lookup_error), local.latest_common_time(&a, &b));
            assert_eq!(c.can_lookup(&a, &b, at).unwrap(), local.can_lookup(&a, &b, at).unwrap());
            checked += 1;
        }
        assert_eq!(c.frames().unwrap(), local.frames().unwrap());
    }
    println!("{checked} reads compared ({answered} with a transform), all equal");
    assert!(answered > checked / 10, "the trees were connected often enough to mean something");
}

fn lookup_error(e: ClientError) -> LookupError {
    match e {
        ClientError::Lookup(e) => e,
        other => panic!("not a lookup error: {other}"),
    }
}

fn insert_error(e: ClientError) -> InsertError {
    match e {
        ClientError::Insert(e) => e,
        other => panic!("not an insert error: {other}"),
    }
}

#[test]
fn a_10_khz_publisher_never_shows_a_reader_of_the_mirror_a_torn_sample() {
    let daemon = Daemon::start(&unique_root("mirror-torn"), &["--cache", "0.5", "--max-samples", "8192"]);
    let c = client(&daemon.root);
    c.insert_static(&StampedTransform::new("map", "odom", Stamp::ZERO, Se2::identity())).unwrap();
    let secs: f64 = std::env::var("FRAMETREE_TORN_SECS").ok().and_then(|s| s.parse().ok()).unwrap_or(2.0);
    let root = daemon.root.clone();
    // x = t (ms), y = −3 t: any mix of two samples shows.
    let writer = std::thread::spawn(move || {
        let mut p = PublisherBuilder::new().service(&root).build().unwrap();
        let start = Instant::now();
        let mut k = 1u64;
        while start.elapsed().as_secs_f64() < secs {
            // 10 samples per millisecond of wall time, sent one by one.
            let due = (start.elapsed().as_secs_f64() * 10_000.0) as u64;
            while k <= due {
                let ms = k as f64 / 10.0;
                let t = StampedTransform::new(
                    "odom",
                    "base",
                    Stamp::from_nanos(k as i64 * 100_000),
                    Se2::new(ms, -3.0 * ms, 0.0),
                );
                p.send(&t).unwrap();
                k += 1;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        p.flush().unwrap();
        k
    });
    let start = Instant::now();
    let (mut reads, mut answers) = (0u64, 0u64);
    while start.elapsed().as_secs_f64() < secs {
        let at = match reads % 2 {
            0 => At::Latest,
            _ => At::Stamp(Stamp::from_nanos((start.elapsed().as_secs_f64() * 1e9 * 0.9) as i64)),
        };
        match c.lookup("map", "base", at) {
            Ok(r) => {
                let ms = r.stamp.as_nanos() as f64 / 1e6;
                let t = r.transform;
                assert!((t.x() - ms).abs() < 1e-6 && (t.y() + 3.0 * ms).abs() < 1e-6, "torn: {t} at {ms} ms");
                answers += 1;
            }
            Err(ClientError::Lookup(_)) => {}
            Err(e) => panic!("{e}"),
        }
        reads += 1;
    }
    let sent = writer.join().unwrap();
    println!("{reads} mirror reads ({answers} answers checked), 0 torn, {sent} samples published");
    assert!(answers > 1000, "enough answers were checked ({answers})");
}

#[test]
fn a_killed_daemon_is_noticed_a_restarted_one_is_picked_up_and_no_file_is_left() {
    let root = unique_root("mirror-live");
    let path = mirror_path(&root);
    let mut daemon = Daemon::start(&root, &[]);
    let c = client(&root);
    let put =
        |x: f64| c.insert_static(&StampedTransform::new("map", "odom", Stamp::ZERO, Se2::new(x, 0.0, 0.0)));
    put(1.0).unwrap();
    assert_eq!(c.lookup("map", "odom", At::Latest).unwrap().transform.x(), 1.0);
    assert!(path.exists());
    let old_inode = std::fs::metadata(&path).unwrap().ino();

    daemon.kill9();
    let killed = Instant::now();
    // Until noticed the answer can only be the last state; once noticed, never an answer.
    let noticed = eventually(Duration::from_secs(10), || match c.lookup("map", "odom", At::Latest) {
        Err(ClientError::DaemonUnavailable { .. }) => Some(killed.elapsed()),
        Ok(t) => {
            assert_eq!(t.transform.x(), 1.0);
            None
        }
        Err(e) => panic!("{e}"),
    })
    .expect("the killed daemon was noticed");
    println!("a SIGKILLed daemon was noticed after {noticed:?}");
    assert!(matches!(c.lookup("map", "odom", At::Latest), Err(ClientError::DaemonUnavailable { .. })));
    // The killed daemon's file stays until a collector frees it, and other tests' daemons in
    // this runtime directory collect what dead daemons left (gc.rs shows both in a directory of
    // its own), so whether it is still there is not asked here.

    // The next daemon replaces the leftover; the same client reads the new tree.
    daemon.restart();
    assert_ne!(std::fs::metadata(&path).unwrap().ino(), old_inode, "the leftover was replaced");
    assert_eq!(
        c.lookup("map", "odom", At::Latest),
        Err(ClientError::Lookup(LookupError::UnknownFrame { frame: "map".into() }))
    );
    put(2.0).unwrap();
    assert_eq!(c.lookup("map", "odom", At::Latest).unwrap().transform.x(), 2.0);

    // A clean stop: state stopped, file gone, the client says so at once.
    assert!(daemon.stop().unwrap().success());
    assert!(!path.exists(), "a clean stop leaves no file");
    assert!(matches!(c.lookup("map", "odom", At::Latest), Err(ClientError::DaemonUnavailable { .. })));
    assert!(matches!(c.frames(), Err(ClientError::DaemonUnavailable { .. })));
}

#[test]
fn past_max_frames_the_daemon_refuses_new_frames_and_changes_nothing() {
    let daemon = Daemon::start(&unique_root("mirror-cap"), &["--max-frames", "3"]);
    let c = client(&daemon.root);
    let s = Stamp::from_secs_f64(1.0);
    c.insert(&StampedTransform::new("a", "b", s, Se2::new(1.0, 0.0, 0.0))).unwrap();
    c.insert(&StampedTransform::new("b", "c", s, Se2::new(1.0, 0.0, 0.0))).unwrap();
    let refused = c.insert(&StampedTransform::new("c", "d", s, Se2::identity()));
    assert_eq!(refused, Err(ClientError::Insert(InsertError::TooManyFrames { frame: "d".into(), limit: 3 })));
    assert_eq!(c.frames().unwrap(), ["a", "b", "c"]);
    assert!(c.lookup("a", "c", At::Latest).unwrap().transform.approx_eq(&Se2::new(2.0, 0.0, 0.0), 1e-12));
}

#[test]
fn a_mirror_of_another_layout_version_is_a_clear_error() {
    let root = unique_root("mirror-version");
    let path = mirror_path(&root);
    // What a daemon of another build would have left: the magic, then version 999.
    let mut bytes = vec![0u8; 8192];
    bytes[..8].copy_from_slice(b"FTMIRROR");
    bytes[8..16].copy_from_slice(&999u64.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let err = client(&root).lookup("a", "b", At::Latest).unwrap_err();
    let _ = std::fs::remove_file(&path);
    match err {
        ClientError::Protocol { detail, .. } => assert!(detail.contains("layout version 999"), "{detail}"),
        other => panic!("{other:?}"),
    }
}
