//! One stored sample ([`Slot`]: stamp, parent id, `parent_from_child`), as atomics laid out
//! the same on the heap and in the mirror's region, and its plain copy ([`RawSample`]).
//!
//! A transform is kept as the five `f64` bit patterns of its parts (x, y, cos θ, sin θ, θ),
//! written only from an [`Se2`] by [`write_slot`], so the parts read back agree with each
//! other (a read racing a write may mix two samples' parts; the link's seqlock discards it).

use std::sync::atomic::{AtomicI64, AtomicU32, AtomicU64, Ordering};

use crate::se2::Se2;
use crate::time::Stamp;

/// A transform stored as five `f64` bit patterns: x, y, cos θ, sin θ, θ.
#[derive(Default)]
#[repr(C)]
pub struct AtomicSe2(pub(super) [AtomicU64; 5]);

impl AtomicSe2 {
    #[inline]
    fn load(&self) -> [u64; 5] {
        let [a, b, c, d, e] = &self.0;
        [
            a.load(Ordering::Relaxed),
            b.load(Ordering::Relaxed),
            c.load(Ordering::Relaxed),
            d.load(Ordering::Relaxed),
            e.load(Ordering::Relaxed),
        ]
    }

    fn store(&self, bits: [u64; 5]) {
        for (cell, v) in self.0.iter().zip(bits) {
            cell.store(v, Ordering::Relaxed);
        }
    }
}

/// One stored sample: 56 bytes, the same in memory and in the mirror's region.
#[derive(Default)]
#[repr(C)]
pub struct Slot {
    pub(super) stamp: AtomicI64,
    pub(super) parent: AtomicU32,
    pub(super) value: AtomicSe2,
}

/// A sample copied out of a link: stamp, parent id, value bits.
#[derive(Clone, Copy)]
pub struct RawSample {
    pub(crate) stamp: Stamp,
    pub(crate) parent: u32,
    bits: [u64; 5],
}

impl RawSample {
    /// The stored transform.
    #[inline]
    pub(crate) fn value(&self) -> Se2 {
        let [x, y, c, s, theta] = self.bits.map(f64::from_bits);
        Se2::from_stored_parts(x, y, c, s, theta)
    }
}

/// The stamp of the sample in `slot`.
#[inline]
pub(super) fn stamp_of(slot: &Slot) -> Stamp {
    Stamp::from_nanos(slot.stamp.load(Ordering::Relaxed))
}

/// The parent of the sample in `slot`.
#[inline]
pub(super) fn parent_of(slot: &Slot) -> u32 {
    slot.parent.load(Ordering::Relaxed)
}

/// The sample in `slot`.
#[inline]
pub(super) fn raw(slot: &Slot) -> RawSample {
    RawSample { stamp: stamp_of(slot), parent: parent_of(slot), bits: slot.value.load() }
}

/// The sample in `slot`, whose stamp was read already.
#[inline]
pub(super) fn raw_stamped(slot: &Slot, stamp: Stamp) -> RawSample {
    RawSample { stamp, parent: parent_of(slot), bits: slot.value.load() }
}

/// Stores a sample (writer only, inside a write).
#[inline]
pub(super) fn write_slot(slot: &Slot, stamp: Stamp, parent: u32, value: &Se2) {
    slot.stamp.store(stamp.as_nanos(), Ordering::Relaxed);
    slot.parent.store(parent, Ordering::Relaxed);
    let bits = [value.x(), value.y(), value.cos(), value.sin(), value.theta()].map(f64::to_bits);
    slot.value.store(bits);
}

/// Copies a sample from one slot to another (writer only).
#[inline]
pub(super) fn copy_slot(from: &Slot, to: &Slot) {
    to.stamp.store(from.stamp.load(Ordering::Relaxed), Ordering::Relaxed);
    to.parent.store(from.parent.load(Ordering::Relaxed), Ordering::Relaxed);
    to.value.store(from.value.load());
}

/// A ring of `capacity` empty slots.
pub(super) fn new_ring(capacity: usize) -> Box<[Slot]> {
    (0..capacity).map(|_| Slot::default()).collect()
}
