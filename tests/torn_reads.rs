//! The torn-read checks of `benches/concurrency.rs`, as a test that runs with the others: the
//! bench's fixture (`benches/common`: a chain of 5 dynamic links whose every value is known
//! exactly), one writer appending a new newest sample round after round, each insert pruning the
//! oldest, and two readers checking *every* answer, at a stamp inside the window and at the
//! latest common time. A torn answer (parts of two writes, a wrong interpolation, a stamp other
//! than the one asked for) fails the test. The bench paces its writer at 10 kHz and measures;
//! this one writes a fixed number of rounds as fast as it can, and asserts only outcomes.

#[path = "../benches/common/mod.rs"]
mod common;

use std::sync::Barrier;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};

use common::{SAMPLES, STEP_NS, build_frametree, expected, frame, ft_sample, index_of, stamp_ns, window};
use frametree::{At, Buffer, LookupError, TransformSource};

const DEPTH: usize = 5;
/// Rounds the writer appends (every link gets one new sample per round).
const ROUNDS: usize = 3_000;
/// Reads each reader makes before the writer starts, so that they overlap it.
const WARM_UP: u64 = 100;
const TOLERANCE: f64 = 1e-9;

#[derive(Clone, Copy, Debug)]
enum Mode {
    /// Half a step before one of the last 8 published rounds: every link interpolates.
    Stamp,
    /// The latest common time.
    Latest,
}

#[derive(Debug, Default)]
struct Seen {
    reads: u64,
    /// Lookups at a stamp the writer had pruned meanwhile (a reader that fell behind by a
    /// whole window): refused correctly, and not a torn read.
    pruned: u64,
    problems: Vec<String>,
}

/// One reader: reads and checks until `done`, then once more.
fn read(buffer: &Buffer, mode: Mode, published: &AtomicI64, done: &AtomicBool, warmed: &AtomicU64) -> Seen {
    let (root, leaf) = (frame(0), frame(DEPTH));
    let mut seen = Seen::default();
    let mut last_round = false;
    while !last_round {
        last_round = done.load(Ordering::Acquire);
        let common = published.load(Ordering::Acquire);
        let at = match mode {
            Mode::Stamp => Some(common - STEP_NS / 2 - (seen.reads % 8) as i64 * STEP_NS),
            Mode::Latest => None,
        };
        let answer = buffer.lookup(
            &root,
            &leaf,
            at.map_or(At::Latest, |t| At::Stamp(frametree::Stamp::from_nanos(t))),
        );
        seen.reads += 1;
        if seen.reads == WARM_UP {
            warmed.fetch_add(1, Ordering::Release);
        }
        match answer {
            Ok(t) => {
                let stamp = t.stamp.as_nanos();
                let stamp_ok = match at {
                    Some(asked) => stamp == asked,
                    // The newest stamp every link had when the read began, or a later round's.
                    None => stamp >= common && (stamp - common) % STEP_NS == 0,
                };
                let want = expected(DEPTH, index_of(stamp));
                if !stamp_ok || !t.transform.approx_eq(&want, TOLERANCE) {
                    seen.problems.push(format!(
                        "asked {at:?} (published {common}), got {stamp}: {:?}, want {want:?}",
                        t.transform
                    ));
                }
            }
            Err(LookupError::Extrapolation { .. })
                if at.is_some_and(|asked| {
                    published.load(Ordering::Acquire) - asked > window().as_nanos() as i64
                }) =>
            {
                seen.pruned += 1;
            }
            Err(e) => seen.problems.push(format!("lookup at {at:?} (published {common}) failed: {e}")),
        }
    }
    seen
}

#[test]
fn readers_never_see_a_torn_answer_while_the_writer_appends_and_prunes() {
    let buffer = build_frametree(DEPTH, SAMPLES, window());
    let published = AtomicI64::new(stamp_ns(SAMPLES - 1));
    let (done, warmed) = (AtomicBool::new(false), AtomicU64::new(0));
    let modes = [Mode::Stamp, Mode::Latest];
    let start = Barrier::new(modes.len() + 1);
    let seen: Vec<(Mode, Seen)> = std::thread::scope(|scope| {
        let readers: Vec<_> = modes
            .iter()
            .map(|&mode| {
                let (buffer, published, done, warmed, start) = (&buffer, &published, &done, &warmed, &start);
                scope.spawn(move || {
                    start.wait();
                    (mode, read(buffer, mode, published, done, warmed))
                })
            })
            .collect();
        start.wait();
        while warmed.load(Ordering::Acquire) < modes.len() as u64 {
            std::thread::yield_now();
        }
        for k in SAMPLES..SAMPLES + ROUNDS {
            for i in 1..=DEPTH {
                buffer.insert(ft_sample(i, k)).expect("writer insert");
            }
            published.store(stamp_ns(k), Ordering::Release);
            // Give the readers the core now and then (a 2-core machine runs all three).
            if k % 16 == 0 {
                std::thread::yield_now();
            }
        }
        done.store(true, Ordering::Release);
        readers.into_iter().map(|r| r.join().expect("reader")).collect()
    });
    for (mode, s) in &seen {
        assert!(
            s.problems.is_empty(),
            "{mode:?}: {} of {} reads wrong; first: {}",
            s.problems.len(),
            s.reads,
            s.problems[0]
        );
        assert!(s.reads > WARM_UP, "{mode:?} read while the writer wrote");
    }
    // The writer kept the window: exactly SAMPLES samples per link, the newest its last round.
    let newest = buffer.lookup(&frame(0), &frame(DEPTH), At::Latest).unwrap();
    assert_eq!(newest.stamp.as_nanos(), stamp_ns(SAMPLES + ROUNDS - 1));
    let oldest = stamp_ns(ROUNDS);
    assert!(buffer.lookup(&frame(0), &frame(DEPTH), At::Stamp(frametree::Stamp::from_nanos(oldest))).is_ok());
    assert!(
        buffer.lookup(&frame(0), &frame(DEPTH), At::Stamp(frametree::Stamp::from_nanos(oldest - 1))).is_err(),
        "pruned"
    );
}
