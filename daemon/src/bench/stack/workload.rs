//! The robot workload of the `stack` scenario, as pure data: odom → base_link and 20
//! joint-like links (two arms of 10) moving at 100 Hz, one batch of 21 per tick, two static
//! sensors on the base, and the 5 pairs every listener looks up at 30 Hz. A 24-frame tree.
//!
//! Every system of the scenario publishes exactly these batches, so what a listener receives
//! can be checked against what was sent: a batch's stamp is `start + tick × TICK`, so the
//! ticks between two stamps say how many batches should have arrived in between.

use std::time::Duration;

use frametree::{Se2, Stamp, StampedTransform};

/// The publisher's period (100 Hz).
pub const TICK: Duration = Duration::from_millis(10);

/// The listeners' period (30 Hz).
pub const LOOKUP_PERIOD: Duration = Duration::from_nanos(1_000_000_000 / 30);

/// Links per arm.
pub const ARM_LINKS: usize = 10;

/// Transforms in one batch: odom → base_link and both arms.
pub const BATCH: usize = 1 + 2 * ARM_LINKS;

/// The pairs each listener looks up (target, source), at the latest common time.
pub const PAIRS: [(&str, &str); 5] = [
    ("odom", "laser"),
    ("odom", "arm_l_10"),
    ("base_link", "arm_r_5"),
    ("arm_l_10", "arm_r_10"),
    ("laser", "imu"),
];

/// The name of link `i` (1-based) of arm `side` (`l` or `r`).
pub fn arm_frame(side: char, i: usize) -> String {
    format!("arm_{side}_{i}")
}

/// The two static links: a laser and an IMU on the base.
pub fn statics() -> Vec<StampedTransform> {
    vec![
        StampedTransform::new("base_link", "laser", Stamp::ZERO, Se2::new(0.2, 0.0, 0.0)),
        StampedTransform::new("base_link", "imu", Stamp::ZERO, Se2::new(-0.1, 0.05, 0.0)),
    ]
}

/// The stamp of tick `tick` of a run that started at `start`.
pub fn stamp_of(start: Stamp, tick: u64) -> Stamp {
    Stamp::from_nanos(start.as_nanos() + tick as i64 * TICK.as_nanos() as i64)
}

/// The batch of tick `tick`: every moving link, stamped `stamp`.
pub fn batch(tick: u64, stamp: Stamp) -> Vec<StampedTransform> {
    let phase = tick as f64 * 0.01;
    let mut out = Vec::with_capacity(BATCH);
    out.push(StampedTransform::new(
        "odom",
        "base_link",
        stamp,
        Se2::new(phase, 0.5 * phase.sin(), 0.1 * phase),
    ));
    for side in ['l', 'r'] {
        for i in 1..=ARM_LINKS {
            let parent = if i == 1 { "base_link".to_owned() } else { arm_frame(side, i - 1) };
            let joint = (phase + i as f64 * 0.1).sin();
            out.push(StampedTransform::new(&parent, &arm_frame(side, i), stamp, Se2::new(0.3, 0.0, joint)));
        }
    }
    out
}

/// What a listener counts of the batches it received: how many, and over which ticks, so
/// that `lost` is the batches between its first and its last that never came.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Arrivals {
    first_ns: Option<i64>,
    last_ns: i64,
    /// Batches received.
    pub batches: u64,
    /// Transforms received (statics included).
    pub updates: u64,
}

impl Arrivals {
    /// Counts a batch of `updates` transforms stamped `stamp` (a static batch: `stamp` None).
    pub fn on_batch(&mut self, stamp: Option<Stamp>, updates: usize) {
        self.updates += updates as u64;
        let Some(stamp) = stamp else { return };
        let ns = stamp.as_nanos();
        self.batches += 1;
        self.first_ns = Some(self.first_ns.map_or(ns, |f| f.min(ns)));
        self.last_ns = self.last_ns.max(ns);
    }

    /// Batches between the first and the last received that did not arrive.
    ///
    /// ```
    /// use frametree::Stamp;
    /// use frametree_daemon::bench::stack::workload::{Arrivals, TICK, stamp_of};
    /// let mut a = Arrivals::default();
    /// for tick in [0, 1, 3, 4] {
    ///     a.on_batch(Some(stamp_of(Stamp::ZERO, tick)), 21);
    /// }
    /// assert_eq!((a.batches, a.lost()), (4, 1));
    /// ```
    pub fn lost(&self) -> u64 {
        let Some(first) = self.first_ns else { return 0 };
        let expected = ((self.last_ns - first) as f64 / TICK.as_nanos() as f64).round() as u64 + 1;
        expected.saturating_sub(self.batches)
    }
}

#[cfg(test)]
mod tests {
    use frametree::{At, Buffer, TransformSource};

    use super::*;

    #[test]
    fn the_tree_has_24_frames_and_every_pair_resolves() {
        let buffer = Buffer::new();
        for t in statics() {
            buffer.insert_static(t).unwrap();
        }
        for tick in 0..3 {
            let b = batch(tick, stamp_of(Stamp::from_nanos(1_000_000_000), tick));
            assert_eq!(b.len(), BATCH);
            for t in b {
                buffer.insert(t).unwrap();
            }
        }
        assert_eq!(buffer.frames().unwrap().len(), 24);
        for (target, source) in PAIRS {
            buffer.lookup(target, source, At::Latest).unwrap();
        }
        let deep = buffer.chain("arm_l_10", "arm_r_10", At::Latest).unwrap();
        assert_eq!(deep.len(), 2 * ARM_LINKS + 1);
    }

    #[test]
    fn arrivals_count_statics_but_not_as_batches() {
        let mut a = Arrivals::default();
        a.on_batch(None, 2);
        assert_eq!((a.batches, a.updates, a.lost()), (0, 2, 0));
        a.on_batch(Some(stamp_of(Stamp::ZERO, 7)), BATCH);
        a.on_batch(Some(stamp_of(Stamp::ZERO, 9)), BATCH);
        assert_eq!((a.batches, a.updates, a.lost()), (2, 2 + 2 * BATCH as u64, 1));
    }
}
