//! What a link holds at a stamp inside its history ([`SampleAt`]): the sample there, the older
//! sample across a change of parent, or the interpolation of the two around it (translation
//! linear, rotation along the shortest arc: [`Se2::interpolate`]).

use super::cells::LinkCells;
use super::guess::{guess, search_near};
use super::ring::{LinkRead, RingView, Sampled};
use super::slot::{RawSample, Slot, parent_of, raw_stamped, stamp_of};
use crate::se2::Se2;
use crate::time::Stamp;

/// The read behind [`Store::sample_at`](super::Store::sample_at): what the link holds at a
/// stamp.
pub struct SampleAt(pub(super) Stamp);

impl LinkRead for SampleAt {
    type Out = Sampled;
    #[inline(always)]
    fn read(&self, cells: &LinkCells, ring: &RingView<'_>) -> Sampled {
        let t = self.0;
        if cells.is_static() {
            let s = cells.static_raw();
            return Ok(Some((s.parent, s.value())));
        }
        // `t` inside the history, before its newest sample: the sample at `t`, or the two
        // around it. (`oldest <= t < newest` as one unsigned comparison of the wrapping
        // differences, exact since `oldest <= newest`; a racing read that breaks that is
        // discarded.)
        let into = t.as_nanos().wrapping_sub(ring.oldest.as_nanos());
        let span = ring.newest.as_nanos().wrapping_sub(ring.oldest.as_nanos());
        if ring.len >= 2 && (into as u64) < (span as u64) {
            let guess = guess(ring, into);
            let (mut older, mut newer) = (ring.slot(guess), ring.slot(guess + 1));
            let (mut o, mut n) = (stamp_of(older), stamp_of(newer));
            // Evenly spaced stamps: the guess is right, and its two samples are the ones
            // around `t`.
            if !(o <= t && t < n) {
                let after = search_near(ring, guess, o, t);
                (older, newer) = (ring.slot(after - 1), ring.slot(after));
                (o, n) = (stamp_of(older), stamp_of(newer));
            }
            return Ok(Some(at_or_between((older, o), (newer, n), t)));
        }
        ring.edge(t)
    }
}

/// What a link holds at `t` from the two samples around it (`older <= t < newer`, their
/// stamps already read): the older one when it is at `t`, else [`between`] the two.
#[inline(always)]
fn at_or_between((older, o): (&Slot, Stamp), newer: (&Slot, Stamp), t: Stamp) -> (u32, Se2) {
    let older = raw_stamped(older, o);
    if o == t {
        return (older.parent, older.value());
    }
    between(older, newer, t)
}

/// The link's value at `t` between `older` and the sample in `newer` (`older <= t < newer`),
/// with its parent: the older sample when the parent changes in between, else the
/// interpolation of the two. Of the newer sample only its stamp, parent, translation and angle
/// are read (its cosine and sine are not needed).
#[inline(always)]
fn between(older: RawSample, (newer, n): (&Slot, Stamp), t: Stamp) -> (u32, Se2) {
    if older.parent != parent_of(newer) {
        return (older.parent, older.value());
    }
    let n = n.as_nanos();
    let [x, y, _, _, theta] = &newer.value.0;
    let newer_value = [x, y, theta].map(|v| f64::from_bits(v.load(std::sync::atomic::Ordering::Relaxed)));
    // older <= t < newer: while the span fits an i64, so does the time into it, and the
    // wrapping differences are the exact ones. The window (at most i64::MAX ns) keeps every
    // span of a link within an i64, so the i128 branch serves only a read racing a write
    // (discarded by the seqlock) and stays exact should that ever change.
    let (o, t) = (older.stamp.as_nanos(), t.as_nanos());
    let span = n.wrapping_sub(o);
    let ratio = if span > 0 {
        t.wrapping_sub(o) as f64 / span as f64
    } else {
        (i128::from(t) - i128::from(o)) as f64 / (i128::from(n) - i128::from(o)) as f64
    };
    (older.parent, older.value().interpolate_to(newer_value, ratio))
}
