//! Readers and writers at once: no torn reads, no deadlock, no reader error.
//!
//! Every sample the writer stores is a known function of its stamp, so a reader can check any
//! answer it gets: a torn sample (half of one write, half of another) or a wrong interpolation
//! shows as a pose that does not match the function at the returned stamp. Meanwhile the writer
//! also adds new frames (which republishes the frame table) and wraps and grows the rings.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::thread;
use std::time::Duration;

use frametree::{At, Buffer, Extrapolation, LookupError, Se2, Stamp, StampedTransform, TransformSource};

const DEPTH: usize = 4;
const STEP_NS: i64 = 100_000;
const SAMPLES: i64 = 40_000;

/// Every link of the chain at `t`: a pure translation, so the chain's pose is `DEPTH` times it.
fn chain_value(t: Stamp) -> Se2 {
    let s = t.as_secs_f64();
    Se2::new(s, -2.0 * s, 0.0)
}

/// The spinning link at `t`: translation and rotation both follow the stamp.
fn spin_value(t: Stamp) -> Se2 {
    let s = t.as_secs_f64();
    Se2::new(s, 3.0, 0.5 * s)
}

fn frame(i: usize) -> String {
    format!("link_{i}")
}

#[test]
fn readers_see_whole_samples_while_a_writer_inserts() {
    let buffer = Arc::new(Buffer::with_cache_duration(Duration::from_millis(50)));
    let done = Arc::new(AtomicBool::new(false));
    let first = Stamp::from_nanos(STEP_NS);
    for i in 0..DEPTH {
        buffer.insert(StampedTransform::new(&frame(i), &frame(i + 1), first, chain_value(first))).unwrap();
    }
    buffer.insert(StampedTransform::new("link_0", "spin", first, spin_value(first))).unwrap();

    let readers: Vec<_> = (0..2)
        .map(|r| {
            let (buffer, done) = (Arc::clone(&buffer), Arc::clone(&done));
            thread::spawn(move || {
                let (mut checked, mut interpolated) = (0u64, 0u64);
                let leaf = frame(DEPTH);
                while !done.load(Ordering::Relaxed) {
                    let chain = buffer.lookup("link_0", &leaf, At::Latest).expect("chain at latest");
                    let expected = chain_value(chain.stamp);
                    let want = Se2::new(DEPTH as f64 * expected.x(), DEPTH as f64 * expected.y(), 0.0);
                    assert!(
                        chain.transform.approx_eq(&want, 1e-9),
                        "torn chain {:?} at {}",
                        chain.transform,
                        chain.stamp
                    );

                    let spin = buffer.lookup("link_0", "spin", At::Latest).expect("spin at latest");
                    assert!(
                        spin.transform.approx_eq(&spin_value(spin.stamp), 1e-9),
                        "torn spin at {}",
                        spin.stamp
                    );

                    // between two stamps, slightly in the past: interpolated, still exact
                    let t = Stamp::from_nanos(spin.stamp.as_nanos() - STEP_NS * 3 / 2 - r as i64);
                    match buffer.lookup("spin", "link_0", At::Stamp(t)) {
                        Ok(back) => {
                            let want = spin_value(t).inverse();
                            assert!(back.transform.approx_eq(&want, 1e-9), "torn interpolation at {t}");
                            interpolated += 1;
                        }
                        // right at the start, before three samples exist
                        Err(LookupError::Extrapolation { kind: Extrapolation::SingleSample, .. })
                            if t.as_nanos() < 4 * STEP_NS => {}
                        // or pruned meanwhile by the writer racing ahead while this reader was
                        // descheduled
                        Err(LookupError::Extrapolation { kind: Extrapolation::Past, .. }) => {}
                        Err(e) => panic!("{e}"),
                    }
                    checked += 1;
                }
                (checked, interpolated)
            })
        })
        .collect();

    let inserted = Arc::new(AtomicU64::new(0));
    let writer = {
        let (buffer, inserted) = (Arc::clone(&buffer), Arc::clone(&inserted));
        thread::spawn(move || {
            for n in 2..SAMPLES {
                let t = Stamp::from_nanos(n * STEP_NS);
                for i in 0..DEPTH {
                    buffer
                        .insert(StampedTransform::new(&frame(i), &frame(i + 1), t, chain_value(t)))
                        .unwrap();
                }
                buffer.insert(StampedTransform::new("link_0", "spin", t, spin_value(t))).unwrap();
                if n % 400 == 0 {
                    let extra = format!("extra_{n}");
                    buffer.insert_static(StampedTransform::new("spin", &extra, t, Se2::identity())).unwrap();
                }
                inserted.fetch_add(1, Ordering::Relaxed);
            }
        })
    };
    writer.join().expect("writer");
    done.store(true, Ordering::Relaxed);
    let counts: Vec<(u64, u64)> = readers.into_iter().map(|r| r.join().expect("reader")).collect();
    assert_eq!(inserted.load(Ordering::Relaxed), (SAMPLES - 2) as u64);
    assert!(counts.iter().all(|&(c, i)| c > 0 && i > 0), "every reader checked answers: {counts:?}");
    // the window held 50 ms = 501 samples per link, no more
    let links = buffer.links();
    let spin = links.iter().find(|l| l.child == "spin").unwrap();
    assert_eq!(spin.samples, 501);
    assert_eq!(buffer.frames().unwrap().len(), DEPTH + 2 + (SAMPLES as usize - 1) / 400);
}

#[test]
fn many_writers_and_readers_do_not_deadlock() {
    let buffer = Arc::new(Buffer::new());
    let handles: Vec<_> = (0..4)
        .map(|w| {
            let buffer = Arc::clone(&buffer);
            thread::spawn(move || {
                for n in 0..2_000i64 {
                    let t = Stamp::from_nanos(n * 1_000);
                    let child = format!("w{w}_c{}", n % 7);
                    buffer
                        .insert(StampedTransform::new("root", &child, t, Se2::new(n as f64, 0.0, 0.0)))
                        .unwrap();
                    let _ = buffer.lookup("root", &format!("w{}_c0", (w + 1) % 4), At::Latest);
                    let _ = buffer.frames();
                    if n % 500 == 0 {
                        buffer.clear();
                    }
                }
            })
        })
        .collect();
    for h in handles {
        h.join().expect("no thread panicked");
    }
    // A late clear() may have emptied links of writers that finished first; the buffer still
    // works and holds exactly the frames written after it.
    for w in 0..4 {
        for c in 0..7 {
            let child = format!("w{w}_c{c}");
            let t = Stamp::from_nanos(10_000_000);
            buffer.insert(StampedTransform::new("root", &child, t, Se2::identity())).unwrap();
        }
    }
    assert_eq!(buffer.frames().unwrap().len(), 1 + 4 * 7);
    assert!(buffer.can_lookup("w0_c0", "w3_c6", At::Latest).unwrap());
}

#[test]
fn readers_follow_links_to_frames_added_after_they_started() {
    // The writer hangs `moving` under a brand-new frame at every step, so readers keep reading
    // parent ids newer than the frame table they started their lookup with.
    let buffer = Arc::new(Buffer::new());
    buffer.insert_static(StampedTransform::new("root", "p_0", Stamp::ZERO, Se2::new(0.0, 0.0, 0.0))).unwrap();
    buffer.insert(StampedTransform::new("p_0", "moving", Stamp::ZERO, Se2::new(1.0, 0.0, 0.0))).unwrap();
    let done = Arc::new(AtomicBool::new(false));
    // Readers that have looked up once: the writer starts only when both run (on a loaded
    // machine it could otherwise finish before a reader thread was ever scheduled).
    let started = Arc::new(AtomicUsize::new(0));
    let readers: Vec<_> = (0..2)
        .map(|_| {
            let (buffer, done, started) = (Arc::clone(&buffer), Arc::clone(&done), Arc::clone(&started));
            thread::spawn(move || {
                let mut n = 0u64;
                while n == 0 || !done.load(Ordering::Relaxed) {
                    let r = buffer.lookup("root", "moving", At::Latest).expect("always connected");
                    // p_k sits at (k, 0) and moving at (1, 0) in it, stamped k ns
                    let k = r.stamp.as_nanos() as f64;
                    assert!(r.transform.approx_eq(&Se2::new(k + 1.0, 0.0, 0.0), 1e-9), "{r:?}");
                    let chain = buffer.chain("root", "moving", At::Latest).expect("chain");
                    assert_eq!(chain.len(), 3);
                    if n == 0 {
                        started.fetch_add(1, Ordering::Relaxed);
                    }
                    n += 1;
                }
                n
            })
        })
        .collect();
    // (A reader that panicked before its first lookup ends the wait: its join reports it.)
    while started.load(Ordering::Relaxed) < 2 && !readers.iter().any(|r| r.is_finished()) {
        thread::yield_now();
    }
    for k in 1..3_000i64 {
        let parent = format!("p_{k}");
        let t = Stamp::from_nanos(k);
        buffer
            .insert_static(StampedTransform::new("root", &parent, t, Se2::new(k as f64, 0.0, 0.0)))
            .unwrap();
        buffer.insert(StampedTransform::new(&parent, "moving", t, Se2::new(1.0, 0.0, 0.0))).unwrap();
    }
    done.store(true, Ordering::Relaxed);
    for r in readers {
        assert!(r.join().expect("reader") > 0);
    }
}

#[test]
fn the_buffer_and_its_errors_cross_threads() {
    fn send_sync<T: Send + Sync + 'static>() {}
    send_sync::<Buffer>();
    send_sync::<LookupError>();
    send_sync::<frametree::InsertError>();
    send_sync::<StampedTransform>();
}
