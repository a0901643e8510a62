//! Memory held per stored sample: `frametree::Buffer` against `transforms::Registry`, same
//! run, same data: a star of 1,000 dynamic links under `frame_0`, 1,000 samples 10 ms apart
//! each (1,000,000 samples), inserted round by round as publishers would, with history limits
//! large enough that nothing is pruned.
//!
//! A counting `#[global_allocator]` (wrapping `std::alloc::System`) tracks the bytes currently
//! allocated (requested sizes, so the allocator's own per-block overhead is not included).
//! Each structure is built on its own thread, which is then joined: that hands frametree's
//! deferred garbage (rings outgrown while filling, replaced frame tables; freed through
//! `crossbeam-epoch`) to the global collector, and the lookups that follow on the main thread
//! collect it. The number reported is the bytes still allocated with the structure alive,
//! minus the bytes before it was built, divided by the samples stored. Goal for frametree:
//! at most 64 bytes per sample. A few lookups check that the structure holds what it should.
//!
//! Run: `cargo bench --bench memory` (a few seconds).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource};
use transforms::Registry;
use transforms::geometry::{Transform, Vector3};
use transforms::time::Stamp as TfStamp;

use common::{STEP_NS, frame, index_of, link_pose, stamp_ns, tf_time, tf_to_se2, yaw_quaternion};

/// Counts the bytes currently allocated through it.
struct Counting;

static CURRENT: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every method forwards to `System` with the same arguments; the counter is only
// bookkeeping.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded unchanged; the caller upholds `GlobalAlloc::alloc`'s contract.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            CURRENT.fetch_add(layout.size(), Ordering::Relaxed);
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as `alloc`.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            CURRENT.fetch_add(layout.size(), Ordering::Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from this allocator, that is from `System`, with `layout`.
        unsafe { System.dealloc(ptr, layout) };
        CURRENT.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: as `dealloc`; the caller upholds `GlobalAlloc::realloc`'s contract.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            CURRENT.fetch_add(new_size, Ordering::Relaxed);
            CURRENT.fetch_sub(layout.size(), Ordering::Relaxed);
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn allocated() -> usize {
    CURRENT.load(Ordering::SeqCst)
}

const LINKS: usize = 1_000;
const SAMPLES: usize = 1_000;
/// Far more than the 10 s the samples span: nothing is pruned.
const HISTORY: Duration = Duration::from_secs(3600);

/// Builds on a fresh thread and returns the structure once that thread has exited.
fn build_on_thread<T: Send>(build: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|scope| scope.spawn(build).join().expect("the build thread"))
}

fn build_frametree() -> Buffer {
    let buffer = Buffer::with_config(frametree::BufferConfig {
        cache_duration: HISTORY,
        max_samples_per_link: 16_384,
    });
    let names: Vec<String> = (0..=LINKS).map(frame).collect();
    for k in 0..SAMPLES {
        for i in 1..=LINKS {
            let (x, y, theta) = link_pose(i, k as f64);
            let t = StampedTransform::new(
                &names[0],
                &names[i],
                Stamp::from_nanos(stamp_ns(k)),
                Se2::new(x, y, theta),
            );
            buffer.insert(t).expect("insert");
        }
    }
    buffer
}

fn build_transforms() -> Registry {
    let mut registry = Registry::with_max_age(HISTORY);
    let names: Vec<String> = (0..=LINKS).map(frame).collect();
    for k in 0..SAMPLES {
        for i in 1..=LINKS {
            let (x, y, theta) = link_pose(i, k as f64);
            let t = Transform::new(
                &names[0],
                &names[i],
                Vector3::new(x, y, 0.0),
                yaw_quaternion(theta),
                TfStamp::At(tf_time(stamp_ns(k))),
            )
            .expect("a valid transform");
            registry.add_transform(t).expect("insert");
        }
    }
    registry
}

/// Link `i` at the stamp 5 ms after sample `k`.
fn probe(i: usize, k: usize) -> (String, String, i64, Se2) {
    let t = stamp_ns(k) + STEP_NS / 2;
    let (x, y, theta) = link_pose(i, index_of(t));
    (frame(0), frame(i), t, Se2::new(x, y, theta))
}

const PROBES: [(usize, usize); 4] = [(1, 0), (500, 499), (1000, 998), (777, 123)];

/// Lookups that must succeed with the right value; also pins the epoch many times, which
/// lets `crossbeam-epoch` free the garbage the build left.
fn check_frametree(buffer: &Buffer) -> Result<(), String> {
    for (i, k) in PROBES {
        let (target, source, t, want) = probe(i, k);
        let got =
            buffer.lookup(&target, &source, At::Stamp(Stamp::from_nanos(t))).map_err(|e| e.to_string())?;
        if !got.transform.approx_eq(&want, 1e-9) {
            return Err(format!("frametree {source} at {t}: {:?}, want {want:?}", got.transform));
        }
    }
    let (target, source) = (frame(0), frame(LINKS));
    for _ in 0..100_000 {
        std::hint::black_box(buffer.lookup(&target, &source, At::Latest).map_err(|e| e.to_string())?);
    }
    Ok(())
}

fn check_transforms(registry: &Registry) -> Result<(), String> {
    for (i, k) in PROBES {
        let (target, source, t, want) = probe(i, k);
        let got = registry.get_transform(&target, &source, tf_time(t)).map_err(|e| e.to_string())?;
        if !tf_to_se2(&got).approx_eq(&want, 1e-9) {
            return Err(format!("transforms {source} at {t}: {got:?}, want {want:?}"));
        }
    }
    Ok(())
}

struct Measured {
    library: &'static str,
    after_build: usize,
    settled: usize,
    after_drop: usize,
}

impl Measured {
    fn per_sample(bytes: usize) -> f64 {
        bytes as f64 / (LINKS * SAMPLES) as f64
    }
}

fn main() -> ExitCode {
    // Warm up what is allocated once per process or thread, not per buffer: the epoch
    // collector's thread-local state, the stdout buffer, thread spawning.
    {
        let warm = build_on_thread(|| {
            let b = Buffer::new();
            b.insert(StampedTransform::new("a", "b", Stamp::ZERO, Se2::identity())).unwrap();
            b
        });
        warm.lookup("a", "b", At::Latest).unwrap();
    }
    println!("memory: {LINKS} links x {SAMPLES} samples = {} samples, star under frame_0", LINKS * SAMPLES);

    let mut results = Vec::new();
    let mut failures = Vec::new();

    let before = allocated();
    let buffer = build_on_thread(build_frametree);
    let after_build = allocated() - before;
    if let Err(e) = check_frametree(&buffer) {
        failures.push(e);
    }
    let settled = allocated() - before;
    let links = buffer.links();
    let stored: usize = links.iter().map(|l| l.samples).sum();
    if links.len() != LINKS || stored != LINKS * SAMPLES {
        failures.push(format!("frametree holds {} links, {stored} samples", links.len()));
    }
    drop(links);
    drop(buffer);
    results.push(Measured {
        library: "frametree",
        after_build,
        settled,
        after_drop: allocated().saturating_sub(before),
    });

    let before = allocated();
    let registry = build_on_thread(build_transforms);
    let after_build = allocated() - before;
    if let Err(e) = check_transforms(&registry) {
        failures.push(e);
    }
    let settled = allocated() - before;
    drop(registry);
    results.push(Measured {
        library: "transforms",
        after_build,
        settled,
        after_drop: allocated().saturating_sub(before),
    });

    println!();
    println!(
        "{:<11} {:>14} {:>14} {:>14} {:>16}",
        "library", "after build", "settled", "B/sample", "left after drop"
    );
    for m in &results {
        println!(
            "{:<11} {:>12} B {:>12} B {:>14.1} {:>14} B",
            m.library,
            m.after_build,
            m.settled,
            Measured::per_sample(m.settled),
            m.after_drop
        );
    }
    let (ft, tf) = (Measured::per_sample(results[0].settled), Measured::per_sample(results[1].settled));
    println!();
    println!(
        "frametree {ft:.1} B/sample (goal <= 64: {}), transforms {tf:.1} B/sample, ratio {:.2}x",
        if ft <= 64.0 { "met" } else { "missed" },
        tf / ft
    );

    // Memory per frame: 100,000 frames, each the child of a static link (the table, the
    // index, the frame's name and link; no ring: a static link holds none).
    let frames = 100_000;
    let before = allocated();
    let buffer = build_on_thread(move || {
        let b = Buffer::new();
        for i in 1..=frames {
            let t = StampedTransform::new(&frame(i / 2), &frame(i), Stamp::ZERO, Se2::identity());
            b.insert_static(t).expect("insert");
        }
        b
    });
    if buffer.lookup(&frame(0), &frame(frames), At::Latest).is_err() {
        failures.push("the 100,000-frame tree does not answer".into());
    }
    for _ in 0..100_000 {
        std::hint::black_box(buffer.lookup(&frame(0), &frame(1), At::Latest).ok());
    }
    let per_frame = (allocated() - before) as f64 / (frames + 1) as f64;
    drop(buffer);
    println!("frametree {per_frame:.0} B/frame ({} frames, one static link each)", frames + 1);

    if failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        for f in failures {
            eprintln!("FAILED: {f}");
        }
        ExitCode::FAILURE
    }
}
