//! The shared-memory mirror against an in-process buffer, in one process (no daemon): random
//! trees under every kind of change (re-parenting, pruning by age and by count, statics,
//! removals, new frames), applied to a buffer whose links live in a mirror and to one whose
//! links live on the heap, answer bit for bit the same from the mirror's reader, the mirrored
//! buffer and the heap buffer; a concurrent writer never shows a reader a torn sample, the
//! capacity is enforced with a clear refusal, and another layout version is refused.

use std::io::{Seek, SeekFrom, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use frametree::mirror::{
    Capacity, LAYOUT_VERSION, MirrorBuffer, MirrorError, MirrorReader, MirrorWriter, ReadError,
};
use frametree::{
    At, Buffer, BufferConfig, InsertError, Se2, Stamp, StampedTransform, Storage, TransformSource,
};

fn path(name: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().subsec_nanos();
    std::env::temp_dir().join(format!("frametree-test-{name}-{}-{nanos}.mirror", std::process::id()))
}

fn mirrored(name: &str, capacity: Capacity, cache: Duration) -> (MirrorBuffer, MirrorReader, PathBuf) {
    let path = path(name);
    let config = BufferConfig { cache_duration: cache, ..BufferConfig::default() };
    let buffer = MirrorWriter::create(&path, capacity).expect("create").into_buffer(config);
    let reader = MirrorReader::open(&path).expect("open");
    (buffer, reader, path)
}

#[path = "support/rng.rs"]
mod rng;
use rng::Rng;

fn name(i: u64) -> String {
    format!("f{i}")
}

/// Asks a buffer and the mirror's reader the same questions: every answer and every error must
/// be equal, bit for bit.
fn compare<S: Storage>(
    buffer: &Buffer<S>,
    reader: &mut MirrorReader,
    rng: &mut Rng,
    frames: u64,
    now_ns: i64,
) -> usize {
    let mut checked = 0;
    for _ in 0..40 {
        let (t, s) = (name(rng.below(frames + 1)), name(rng.below(frames + 1)));
        let at = match rng.below(3) {
            0 => At::Latest,
            _ => At::Stamp(Stamp::from_nanos((rng.unit() * now_ns as f64) as i64)),
        };
        let mirror = reader.lookup(&t, &s, at).map_err(|e: ReadError| match e {
            ReadError::Lookup(e) => e,
            other => panic!("the mirror failed: {other}"),
        });
        let heap = buffer.lookup(&t, &s, at);
        match (&heap, &mirror) {
            (Ok(a), Ok(b)) => {
                assert_eq!(a.stamp, b.stamp);
                assert_eq!((a.parent.as_str(), a.child.as_str()), (b.parent.as_str(), b.child.as_str()));
                let bits = |x: &Se2| [x.x(), x.y(), x.cos(), x.sin(), x.theta()].map(f64::to_bits);
                assert_eq!(bits(&a.transform), bits(&b.transform), "{t} <- {s} at {at:?}");
            }
            _ => assert_eq!(heap, mirror, "{t} <- {s} at {at:?}"),
        }
        assert_eq!(
            buffer.chain(&t, &s, at),
            reader.chain(&t, &s, at).map_err(|e| match e {
                ReadError::Lookup(e) => e,
                other => panic!("{other}"),
            })
        );
        assert_eq!(
            buffer.latest_common_time(&t, &s).ok(),
            reader.latest_common_time(&t, &s).ok(),
            "latest common time of {t} <- {s}"
        );
        checked += 1;
    }
    assert_eq!(buffer.frames().unwrap(), reader.frames().unwrap());
    checked
}

#[test]
fn random_trees_answer_the_same_from_the_mirror_and_the_buffer() {
    let frames = 24;
    let capacity = Capacity { frames: 64, samples_per_link: 12 };
    let (buffer, mut reader, _path) = mirrored("diff", capacity, Duration::from_millis(400));
    let config = BufferConfig { max_samples_per_link: 12, ..buffer.config() };
    let heap = Buffer::with_config(config);
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut now_ns = 1_000_000i64;
    let mut checked = 0;
    for step in 0..1500 {
        now_ns += (rng.below(20) as i64 + 1) * 1_000_000;
        let child = rng.below(frames) + 1;
        let parent = rng.below(child);
        let value = Se2::new(rng.unit() * 4.0 - 2.0, rng.unit() * 4.0 - 2.0, rng.unit() * 6.0 - 3.0);
        // Some samples land in the past (out of order, or too old), most now.
        let stamp =
            Stamp::from_nanos(now_ns - (rng.below(4) == 0) as i64 * (rng.below(500) as i64) * 1_000_000);
        let t = StampedTransform::new(&name(parent), &name(child), stamp, value);
        let other_parent = name(rng.below(frames + 1));
        // The same change to both buffers, with the same outcome.
        macro_rules! both {
            (|$b:ident| $change:expr) => {{
                let in_mirror = {
                    let $b = &buffer;
                    $change
                };
                let on_heap = {
                    let $b = &heap;
                    $change
                };
                assert_eq!(in_mirror, on_heap, "step {step}");
            }};
        }
        match rng.below(20) {
            0 => both!(|b| b.insert_static(t.clone())),
            1 => both!(|b| b.remove_link(&name(child))),
            2 => both!(|b| b.clear_link(&name(child))),
            3 if step % 300 == 0 => both!(|b| b.clear()),
            // Re-parent onto a random frame (may be refused as a loop: both refuse alike).
            4 => both!(|b| b.insert(StampedTransform::new(&other_parent, &name(child), stamp, value))),
            _ => both!(|b| b.insert(t.clone())),
        };
        if step % 5 == 0 {
            let mut again = Rng(rng.0);
            checked += compare(&heap, &mut reader, &mut rng, frames, now_ns);
            compare(&buffer, &mut reader, &mut again, frames, now_ns);
            assert_eq!(buffer.links(), heap.links(), "step {step}");
        }
    }
    buffer.remove_all();
    heap.remove_all();
    checked += compare(&heap, &mut reader, &mut rng, frames, now_ns);
    println!("{checked} queries answered alike");
}

/// Every sample is a known function of its stamp: x = t (ms), y = −3 t, so any mix of two
/// writes shows.
fn value_at(ms: f64) -> Se2 {
    Se2::new(ms, -3.0 * ms, 0.0)
}

#[test]
fn a_fast_writer_never_shows_a_reader_of_the_mirror_a_torn_sample() {
    let capacity = Capacity { frames: 16, samples_per_link: 256 };
    let (buffer, _reader, path) = mirrored("torn", capacity, Duration::from_millis(100));
    let buffer = Arc::new(buffer);
    buffer.insert_static(StampedTransform::new("map", "odom", Stamp::ZERO, Se2::identity())).unwrap();
    buffer
        .insert(StampedTransform::new("odom", "base", Stamp::from_nanos(1_000_000), value_at(1.0)))
        .unwrap();
    buffer
        .insert(StampedTransform::new("odom", "base", Stamp::from_nanos(2_000_000), value_at(2.0)))
        .unwrap();
    let secs: f64 = std::env::var("FRAMETREE_TORN_SECS").ok().and_then(|s| s.parse().ok()).unwrap_or(1.5);
    let done = Arc::new(AtomicBool::new(false));
    let reads = Arc::new(AtomicU64::new(0));
    let newest = Arc::new(AtomicU64::new(2));
    let writer = {
        let (buffer, done, newest) = (Arc::clone(&buffer), Arc::clone(&done), Arc::clone(&newest));
        std::thread::spawn(move || {
            let mut k = 3u64;
            while !done.load(Ordering::Relaxed) {
                let t = StampedTransform::new(
                    "odom",
                    "base",
                    Stamp::from_nanos(k as i64 * 1_000_000),
                    value_at(k as f64),
                );
                buffer.insert(t).unwrap();
                if k.is_multiple_of(1000) {
                    // New frames now and then, while reading.
                    buffer
                        .insert_static(StampedTransform::new(
                            "base",
                            &format!("s{}", k / 1000 % 8),
                            Stamp::ZERO,
                            Se2::identity(),
                        ))
                        .unwrap();
                }
                newest.store(k, Ordering::Release);
                k += 1;
            }
        })
    };
    let readers: Vec<_> = (0..2)
        .map(|i| {
            let (done, reads, newest, path) =
                (Arc::clone(&done), Arc::clone(&reads), Arc::clone(&newest), path.clone());
            std::thread::spawn(move || {
                let reader = MirrorReader::open(&path).unwrap();
                let mut n = 0u64;
                let mut rng = Rng(7 + i);
                while !done.load(Ordering::Relaxed) {
                    let k = newest.load(Ordering::Acquire) as f64;
                    let at = match n % 2 {
                        0 => At::Latest,
                        _ => At::Stamp(Stamp::from_nanos(((k - 20.0 * rng.unit()) * 1e6) as i64)),
                    };
                    match reader.lookup("map", "base", at) {
                        Ok(r) => {
                            let ms = r.stamp.as_nanos() as f64 / 1e6;
                            let t = r.transform;
                            assert!(
                                (t.x() - ms).abs() < 1e-6 && (t.y() + 3.0 * ms).abs() < 1e-6,
                                "torn: {t} at {ms} ms"
                            );
                            n += 1;
                        }
                        // Pruned under the reader's feet: fine, but not torn.
                        Err(ReadError::Lookup(frametree::LookupError::Extrapolation { .. })) => {}
                        Err(e) => panic!("{e}"),
                    }
                }
                reads.fetch_add(n, Ordering::Relaxed);
            })
        })
        .collect();
    std::thread::sleep(Duration::from_secs_f64(secs));
    done.store(true, Ordering::Relaxed);
    writer.join().unwrap();
    for r in readers {
        r.join().unwrap();
    }
    let n = reads.load(Ordering::Relaxed);
    println!("{n} mirror reads checked, 0 torn, {} samples written", newest.load(Ordering::Relaxed));
    assert!(n > 1000, "the readers read ({n})");
}

#[test]
fn past_its_capacity_the_mirrored_buffer_refuses_new_frames_and_changes_nothing() {
    let (buffer, reader, _path) =
        mirrored("cap", Capacity { frames: 3, samples_per_link: 4 }, Duration::from_secs(10));
    let s = Stamp::from_secs_f64(1.0);
    buffer.insert(StampedTransform::new("a", "b", s, Se2::new(1.0, 0.0, 0.0))).unwrap();
    buffer.insert(StampedTransform::new("b", "c", s, Se2::new(1.0, 0.0, 0.0))).unwrap();
    let refused = buffer.insert(StampedTransform::new("c", "d", s, Se2::identity()));
    assert_eq!(refused, Err(InsertError::TooManyFrames { frame: "d".into(), limit: 3 }));
    assert!(refused.unwrap_err().to_string().contains("limit of 3 frames"));
    assert_eq!(buffer.frames().unwrap(), ["a", "b", "c"]);
    assert_eq!(reader.frames().unwrap(), ["a", "b", "c"]);
    assert!(buffer.lookup("a", "d", At::Latest).is_err());
    // Known frames still take samples; the ring's count bound is the mirror's.
    for i in 2..10 {
        buffer
            .insert(StampedTransform::new("a", "b", Stamp::from_secs_f64(i as f64), Se2::identity()))
            .unwrap();
    }
    assert_eq!(buffer.links()[0].samples, 4);
    assert_eq!(buffer.config().max_samples_per_link, 4);
}

#[test]
fn another_layout_version_is_refused_with_a_clear_error() {
    let (_buffer, _reader, path) =
        mirrored("version", Capacity { frames: 2, samples_per_link: 2 }, Duration::from_secs(1));
    // The version sits right after the magic.
    let mut file = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
    file.seek(SeekFrom::Start(8)).unwrap();
    file.write_all(&(LAYOUT_VERSION + 1).to_le_bytes()).unwrap();
    drop(file);
    let err = MirrorReader::open(&path).unwrap_err();
    assert_eq!(
        err,
        MirrorError::Layout { path: path.clone(), found: LAYOUT_VERSION + 1, expected: LAYOUT_VERSION }
    );
    assert!(err.to_string().contains("layout version"));
}

#[test]
fn a_dropped_buffer_stops_and_removes_its_mirror_and_its_readers_notice() {
    let (buffer, reader, path) =
        mirrored("stop", Capacity { frames: 2, samples_per_link: 2 }, Duration::from_secs(1));
    assert!(reader.frames().unwrap().is_empty());
    drop(buffer);
    assert!(!path.exists(), "the mirror file is removed");
    assert!(matches!(reader.frames(), Err(ReadError::Unavailable(MirrorError::Stopped { .. }))));
    assert!(matches!(MirrorReader::open(&path), Err(MirrorError::Missing { .. })));
}
