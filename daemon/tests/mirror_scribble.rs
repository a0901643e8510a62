//! A same-user process that writes garbage into the daemon's mirror file with `write(2)`
//! (issue 24 §1): random bytes at random offsets, many rounds, into the header, the names, every
//! link's cells and the parent ids of the rings' samples, while a 1 kHz publisher and a
//! follower run. The daemon (the tree's owner) keeps its tree's structure in its own memory, so
//! it stays alive, stores every update the publisher sends, answers requests, and its state
//! file stays valid: the statics come back after a restart. The follower reads the scribbled
//! file, so its answers may be wrong or errors (the scribbler's damage); it must never hang.
//!
//! Also `frametree monitor`'s header: it shows the gateway's restarts and lost answers, and a
//! killed gateway is counted there.

mod common;

use std::os::unix::fs::FileExt;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use common::{Daemon, HANG_GUARD, TempDir, client, eventually, run, unique_root};
use frametree::ipc::PublisherBuilder;
use frametree::ipc::names::Names;
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};

#[path = "../../tests/support/rng.rs"]
#[allow(dead_code)] // only part of it is used here
mod rng;
use rng::Rng;

/// The daemon's mirror capacities in this test (`--max-frames`, `--max-samples`).
const FRAMES: usize = 16;
const SAMPLES: usize = 64;

/// Where the parts of the mirror are, as `client/src/mirror/layout.rs` lays them out: a 4 KiB
/// header, 64-byte names, 192-byte link cells, then the rings of 56-byte samples (stamp, parent
/// id at byte 8, value), each part starting on a page.
struct Offsets {
    cells: usize,
    rings: usize,
    ring_stride: usize,
    total: usize,
}

const CELLS_STRIDE: usize = 192;
const SLOT_BYTES: usize = 56;
const PARENT_IN_SLOT: usize = 8;

impl Offsets {
    fn of(frames: usize, samples: usize) -> Offsets {
        let page = |n: usize| n.div_ceil(4096) * 4096;
        let cells = page(4096 + frames * 64);
        let rings = page(cells + frames * CELLS_STRIDE);
        let ring_stride = (samples * SLOT_BYTES).div_ceil(64) * 64;
        Offsets { cells, rings, ring_stride, total: rings + frames * ring_stride }
    }
}

/// Whether process `pid` runs (and is not a zombie).
fn alive(pid: i32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .is_ok_and(|s| s.rsplit(')').next().is_some_and(|rest| !rest.trim_start().starts_with('Z')))
}

fn odom_base(k: u64) -> StampedTransform {
    StampedTransform::new("odom", "base", Stamp::now(), Se2::new(k as f64, 0.0, 0.0))
}

#[test]
fn garbage_written_into_the_mirror_file_never_hurts_the_owner() {
    let dir = TempDir::new("mirror-scribble");
    let state = dir.0.join("state.json");
    let (frames, samples) = (FRAMES.to_string(), SAMPLES.to_string());
    let args = ["--state", state.to_str().unwrap(), "--max-frames", &frames, "--max-samples", &samples];
    let mut daemon = Daemon::start(&unique_root("mirror-scribble"), &args);
    let c = client(&daemon.root);
    // Frame ids in the order they are named: map 0, odom 1, base 2, laser 3 (imu 4, later).
    let odom = StampedTransform::new("map", "odom", Stamp::ZERO, Se2::new(5.0, 0.0, 0.0));
    let laser = StampedTransform::new("base", "laser", Stamp::ZERO, Se2::new(0.2, 0.0, 0.0));
    c.insert_static(&odom).unwrap();
    c.insert_static(&laser).unwrap();

    let mirror = Names::new(&daemon.root).unwrap().mirror_path();
    let at = Offsets::of(FRAMES, SAMPLES);
    let file =
        std::fs::OpenOptions::new().write(true).open(&mirror).expect("the mirror, writable by its user");
    assert_eq!(file.metadata().unwrap().len() as usize, at.total, "the offsets are the layout's");

    let mut publisher = PublisherBuilder::new().service(&daemon.root).build().unwrap();
    for k in 0..20 {
        publisher.send(&odom_base(k)).unwrap();
    }
    assert!(eventually(HANG_GUARD, || publisher.flush().ok()).is_some());

    // The follower: lookups on the scribbled mirror until told to stop; any answer counts.
    let (stop, answered) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicU64::new(0)));
    let follower = {
        let (stop, answered, root) = (Arc::clone(&stop), Arc::clone(&answered), daemon.root.clone());
        std::thread::spawn(move || {
            let c = client(&root);
            while !stop.load(Ordering::Relaxed) {
                let _ = c.lookup("map", "laser", At::Latest);
                answered.fetch_add(1, Ordering::Relaxed);
                std::thread::sleep(Duration::from_millis(1));
            }
        })
    };

    let mut rng = Rng(0x5eed_0f6a_7ba6_e5d1);
    let stored_before = publisher.delivery().stored;
    for round in 0..3_000u64 {
        let offset = match round % 4 {
            // Anywhere: header, names, cells, rings.
            0 => rng.below((at.total - 16) as u64) as usize,
            // The cells of one of the first five links (every field: sequence, ring head,
            // length, capacity, kind, counts, the static sample and its parent).
            1 => at.cells + rng.below(5) as usize * CELLS_STRIDE + rng.below(CELLS_STRIDE as u64) as usize,
            // The parent id of a sample of one of those links' rings.
            _ => {
                let slot = rng.below(SAMPLES as u64) as usize * SLOT_BYTES;
                at.rings + rng.below(5) as usize * at.ring_stride + slot + PARENT_IN_SLOT
            }
        };
        let bytes: Vec<u8> = (0..1 + rng.below(16)).map(|_| rng.next() as u8).collect();
        file.write_at(&bytes, offset as u64).expect("write(2) into the mirror");

        publisher.send(&odom_base(20 + round)).expect("the publisher is served");
        if round % 100 == 50 {
            // Requests the owner answers from its buffer: the links name every parent.
            assert!(c.hello().is_ok(), "the daemon answers requests (round {round})");
            assert!(c.links().is_ok_and(|l| l.len() >= 3), "the daemon lists its links (round {round})");
        }
        if round == 1_500 {
            let imu = StampedTransform::new("base", "imu", Stamp::ZERO, Se2::new(0.0, 0.1, 0.0));
            c.insert_static(&imu).expect("a static stored while the file is scribbled on");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(eventually(HANG_GUARD, || publisher.flush().ok()).is_some(), "every update acknowledged");
    stop.store(true, Ordering::Relaxed);
    follower.join().expect("the follower never panicked");
    assert!(answered.load(Ordering::Relaxed) > 0, "the follower's lookups returned");

    assert!(alive(daemon.pid()), "the owner lives");
    let d = publisher.delivery();
    assert_eq!((d.sent, d.stored, d.refused, d.lost, d.pending), (3_020, 3_020, 0, 0, 0), "{d:?}");
    assert!(d.stored > stored_before);
    let (stats, _) = c.stats().expect("the daemon answers stats");
    assert!(stats.updates >= 3_020 && stats.refused == 0, "{stats:?}");

    // The state file stays valid: the statics come back after a restart.
    daemon.restart();
    let c = client(&daemon.root);
    for (s, x, y) in [(&odom, 5.0, 0.0), (&laser, 0.2, 0.0)] {
        let back = eventually(HANG_GUARD, || c.lookup(&s.parent, &s.child, At::Latest).ok());
        assert!(back.expect("the static is back").transform.approx_eq(&Se2::new(x, y, 0.0), 1e-12), "{s:?}");
    }
    let imu = c.lookup("base", "imu", At::Latest).expect("the static stored under garbage is back");
    assert!(imu.transform.approx_eq(&Se2::new(0.0, 0.1, 0.0), 1e-12));
}

/// The pid of a child process of `parent` (started by any of its threads).
fn child_of(parent: i32) -> Option<i32> {
    let tasks = std::fs::read_dir(format!("/proc/{parent}/task")).ok()?;
    tasks.flatten().find_map(|task| {
        let children = std::fs::read_to_string(task.path().join("children")).ok()?;
        children.split_whitespace().next()?.parse().ok()
    })
}

/// The numbers of monitor's header line, gateway restarts and answers lost; `None` while it
/// cannot monitor (no gateway serves its requests yet).
fn monitor_header(root: &str) -> Option<(u64, u64)> {
    let out = run(&["monitor", "--count", "1", "--service", root]);
    if !out.status.success() {
        return None;
    }
    let view = String::from_utf8(out.stdout).expect("UTF-8 output");
    let header = view.lines().next().unwrap_or_default().to_owned();
    let number = |after: &str| -> u64 {
        let rest = header.split(after).nth(1).unwrap_or_else(|| panic!("no {after:?} in {header:?}"));
        rest.trim_start().split(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap()
    };
    Some((number("gateway restarts"), number("answers lost")))
}

#[test]
fn monitor_shows_the_gateways_restarts_and_lost_answers() {
    let daemon = Daemon::start(&unique_root("monitor-gateway"), &[]);
    assert_eq!(monitor_header(&daemon.root), Some((0, 0)));
    let gateway = eventually(HANG_GUARD, || child_of(daemon.pid())).expect("the daemon's gateway child");
    // SAFETY: kill(2) on a child of our own child.
    unsafe { libc::kill(gateway, libc::SIGKILL) };
    let counted = eventually(HANG_GUARD, || {
        let (restarts, lost) = monitor_header(&daemon.root)?;
        (restarts >= 1).then_some(lost)
    });
    assert!(counted.is_some(), "the killed gateway is counted as restarted");
}
