//! The fixture the benchmarks share, built identically in `frametree::Buffer` and in
//! `transforms::Registry` (the 3D tf-like crate used as the baseline).
//!
//! A chain of dynamic links `frame_0 <- frame_1 <- ... <- frame_n`, every link holding
//! [`SAMPLES`] samples [`STEP_NS`] apart, starting at [`T0_NS`]. Link `i`'s value at (possibly
//! fractional) sample index `k` is affine in `k` ([`link_pose`]): linear interpolation of the
//! translation and shortest-arc interpolation of the yaw then give exactly `link_pose(i, k)`
//! between two stamps, so [`expected`] knows the right answer of any lookup, which lets the
//! benchmarks check results (and detect torn reads) without trusting either library.
//!
//! Not a benchmark by itself: `mod common;` from the bench targets.

#![allow(dead_code)] // each bench target uses a different part of it

use std::time::Duration;

use frametree::{Buffer, BufferConfig, Se2, Stamp, StampedTransform};
use transforms::Registry;
use transforms::geometry::{Quaternion, Transform, Vector3};
use transforms::time::{Stamp as TfStamp, Timestamp};

/// Samples per link in the fixture.
pub const SAMPLES: usize = 300;
/// Time between two samples of a link: 10 ms.
pub const STEP_NS: i64 = 10_000_000;
/// The stamp of sample 0: 1 s (the transforms crate's timestamps are unsigned).
pub const T0_NS: i64 = 1_000_000_000;

/// The history window that keeps exactly [`SAMPLES`] samples: both libraries prune samples
/// strictly older than `newest - window`.
pub fn window() -> Duration {
    Duration::from_nanos((SAMPLES as u64 - 1) * STEP_NS as u64)
}

/// The stamp of sample `k`, in nanoseconds.
pub fn stamp_ns(k: usize) -> i64 {
    T0_NS + k as i64 * STEP_NS
}

/// The (fractional) sample index of a stamp.
pub fn index_of(stamp_ns: i64) -> f64 {
    (stamp_ns - T0_NS) as f64 / STEP_NS as f64
}

/// The name of frame `i` (`frame_0` is the root).
pub fn frame(i: usize) -> String {
    format!("frame_{i}")
}

/// `x, y, θ` of link `i` (`frame_{i-1} <- frame_i`) at sample index `k`: affine in `k`, with a
/// yaw step of 2 mrad per sample, far below the half turn where the shortest arc would flip.
pub fn link_pose(i: usize, k: f64) -> (f64, f64, f64) {
    let i = i as f64;
    (0.5 + 0.1 * i + 1e-3 * k, -0.2 + 0.05 * i + 5e-4 * k, 0.1 * i - 0.3 + 2e-3 * k)
}

/// `frame_{i-1} <- frame_i` at sample `k`, for frametree.
pub fn ft_sample(i: usize, k: usize) -> StampedTransform {
    let (x, y, theta) = link_pose(i, k as f64);
    StampedTransform::new(&frame(i - 1), &frame(i), Stamp::from_nanos(stamp_ns(k)), Se2::new(x, y, theta))
}

/// A yaw-only unit quaternion.
pub fn yaw_quaternion(theta: f64) -> Quaternion {
    let half = theta / 2.0;
    Quaternion::from_wxyz(half.cos(), 0.0, 0.0, half.sin())
}

/// The transforms-crate timestamp of a stamp in nanoseconds.
pub fn tf_time(stamp_ns: i64) -> Timestamp {
    Timestamp::from_nanos(u64::try_from(stamp_ns).expect("fixture stamps are positive"))
}

/// `frame_{i-1} <- frame_i` at sample `k`, for transforms (z = 0, yaw only).
pub fn tf_sample(i: usize, k: usize) -> Transform {
    let (x, y, theta) = link_pose(i, k as f64);
    Transform::new(
        &frame(i - 1),
        &frame(i),
        Vector3::new(x, y, 0.0),
        yaw_quaternion(theta),
        TfStamp::At(tf_time(stamp_ns(k))),
    )
    .expect("a valid transform")
}

/// A frametree buffer keeping `window` of history (and any number of samples in it).
pub fn ft_buffer(window: Duration) -> Buffer {
    Buffer::with_config(BufferConfig { cache_duration: window, max_samples_per_link: 1 << 20 })
}

/// The chain of `depth` links with samples `0..samples`, in frametree. Samples are inserted
/// round by round (every link gets sample `k` before any gets `k + 1`), as publishers would.
pub fn build_frametree(depth: usize, samples: usize, window: Duration) -> Buffer {
    let buffer = ft_buffer(window);
    for k in 0..samples {
        for i in 1..=depth {
            buffer.insert(ft_sample(i, k)).expect("fixture insert");
        }
    }
    buffer
}

/// The same chain in a transforms registry with `max_age = window`.
pub fn build_transforms(depth: usize, samples: usize, window: Duration) -> Registry {
    let mut registry = Registry::with_max_age(window);
    for k in 0..samples {
        for i in 1..=depth {
            registry.add_transform(tf_sample(i, k)).expect("fixture insert");
        }
    }
    registry
}

/// The right answer: `frame_0 <- frame_depth` at sample index `k` (fractional between stamps).
pub fn expected(depth: usize, k: f64) -> Se2 {
    (1..=depth).fold(Se2::identity(), |acc, i| {
        let (x, y, theta) = link_pose(i, k);
        acc * Se2::new(x, y, theta)
    })
}

/// A transforms-crate result as an SE(2) value (its z and roll/pitch are zero here).
pub fn tf_to_se2(t: &Transform) -> Se2 {
    let (v, q) = (t.translation(), t.rotation());
    Se2::new(v.x, v.y, 2.0 * q.z.atan2(q.w))
}

/// `n` query stamps (a power of two, to cycle through with a mask), each 5 ms after a stamp
/// of the fixture, so that every link interpolates, spread over the whole history in a
/// scattered order (a multiplicative walk modulo the number of intervals).
pub fn query_stamps(n: usize) -> Vec<i64> {
    assert!(n.is_power_of_two());
    let intervals = SAMPLES - 1;
    (0..n).map(|q| stamp_ns((q * 7919 + 13) % intervals) + STEP_NS / 2).collect()
}
