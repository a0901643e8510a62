//! Where a stamp falls in a link's ring: publishers mostly send at a steady rate, so the index
//! of the sample at or before `t` is first guessed from the samples per nanosecond of the
//! history ([`per_ns`], kept by the writer), then a short search near the guess finishes it
//! when the stamps are not evenly spaced.

use super::ring::RingView;
use crate::time::Stamp;

/// `(len - 1) / span`: samples per nanosecond of a ring of `len` samples over `span` ns if they
/// were evenly spaced (0 when there is no span to guess within).
#[inline]
pub(super) fn per_ns(len: usize, span: i64) -> f64 {
    match len >= 2 && span > 0 {
        true => (len - 1) as f64 / span as f64,
        false => 0.0,
    }
}

/// Where `t` would fall if the stamps were evenly spaced, from `into = t - oldest` (with
/// `oldest <= t < newest`, and at least two samples): an index in `0..=len - 2`, the sample at
/// or before `t` when the guess is right.
#[inline(always)]
pub(super) fn guess(view: &RingView<'_>, into: i64) -> usize {
    // `into` is `t - oldest`, wrapping: the window keeps a link's span within an i64, so only a
    // read racing a write can overflow it (or find a `per_ns` of another state), and then the
    // guess is merely wrong (clamped, and searched from; the seqlock discards the read). The
    // clamp is a float's (a NaN, which only a racing read can make, goes to 0), so that the
    // number cast is in 0..=len - 2.
    let guess = into as f64 * view.per_ns;
    let guess = if guess > 0.0 { guess } else { 0.0 };
    let last = (view.len as i64 - 2) as f64;
    let guess = if guess < last { guess } else { last };
    // SAFETY: `guess` is a number in 0..=len - 2 (not NaN: the comparisons above send a NaN to
    // 0), so it fits in an i64. (Unchecked, the cast is one instruction; a checked `as` adds the
    // six of its saturation at every step of a lookup: BENCHMARKS.md, "One tree in one place".)
    unsafe { guess.to_int_unchecked::<i64>() as usize }
}

/// The index of the first sample newer than `t` (in `1..len`, clamped there should a racing
/// write break the premise), when the `guess`ed sample (stamped `at`) and the next do not hold
/// `t` between them: a binary search over the few samples beyond the guess, or over all of one
/// side when the stamps are far from even.
#[inline(always)]
pub(super) fn search_near(view: &RingView<'_>, guess: usize, at: Stamp, t: Stamp) -> usize {
    let len = view.len;
    let (mut lo, mut hi) = if at <= t { (guess + 1, len) } else { (0, guess) };
    // Nearly even: the answer is a few samples away.
    let (a, b) =
        if at <= t { (guess + 1, (guess + 4).min(len - 1)) } else { (guess.saturating_sub(3), guess) };
    if view.stamp(a) <= t && t < view.stamp(b) {
        (lo, hi) = (a + 1, b);
    }
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if view.stamp(mid) <= t { lo = mid + 1 } else { hi = mid }
    }
    lo.clamp(1, len - 1)
}

#[cfg(test)]
mod tests {
    use super::super::slot::{new_ring, write_slot};
    use super::*;
    use crate::se2::Se2;

    /// A ring of samples at `stamps` (sorted), with the `per_ns` the writer keeps.
    fn ring<'a>(slots: &'a [super::super::slot::Slot], stamps: &[i64]) -> RingView<'a> {
        for (slot, &s) in slots.iter().zip(stamps) {
            write_slot(slot, Stamp::from_nanos(s), 1, &Se2::identity());
        }
        let (oldest, newest) = (stamps[0], stamps[stamps.len() - 1]);
        RingView {
            slots,
            head: 0,
            len: stamps.len(),
            oldest: Stamp::from_nanos(oldest),
            newest: Stamp::from_nanos(newest),
            per_ns: per_ns(stamps.len(), newest - oldest),
        }
    }

    #[test]
    fn per_ns_is_the_rate_of_the_samples() {
        // Samples 10 µs apart: one sample per 10,000 ns, however many there are.
        for len in 2..100 {
            assert_eq!(per_ns(len, 10_000 * (len as i64 - 1)), 1.0 / 10_000.0, "len = {len}");
        }
        // Three samples over 30 ns: two gaps in 30 ns, one sample per 15 ns on average.
        assert!((per_ns(3, 30) - 1.0 / 15.0).abs() < 1e-18);
        assert_eq!(per_ns(1, 0), 0.0, "one sample: nothing to guess within");
        assert_eq!(per_ns(2, 0), 0.0, "no span: nothing to guess within");
    }

    /// In an evenly spaced history the index guess is the sample before `t`, with no search,
    /// everywhere between two samples (at a sample's own stamp it may be the one before, which
    /// the caller's check sends to the search).
    #[test]
    fn the_index_guess_of_evenly_spaced_samples_is_the_sample_before_t() {
        let slots = new_ring(128);
        let stamps: Vec<i64> = (0..100).map(|k| 1_000 + 10_000 * k).collect();
        let view = ring(&slots, &stamps);
        for k in 0..99 {
            for off in [1, 2, 5_000, 9_998, 9_999] {
                assert_eq!(guess(&view, 10_000 * k + off), k as usize, "k = {k}, off = {off}");
            }
            assert!((k.max(1) - 1..=k).contains(&(guess(&view, 10_000 * k) as i64)), "k = {k}");
        }
        // Racing reads' nonsense stays in bounds.
        assert_eq!(guess(&view, -5), 0);
        assert_eq!(guess(&view, i64::MAX), 98);
    }

    #[test]
    fn the_search_finds_the_sample_after_t_in_uneven_histories() {
        let slots = new_ring(16);
        let stamps = [0, 1, 2, 3, 100, 101, 102, 1_000, 1_001];
        let view = ring(&slots, &stamps);
        for t in 0..1_001 {
            let after = stamps.iter().position(|&s| s > t).unwrap();
            let g = guess(&view, t);
            let at = view.stamp(g);
            let found = if at.as_nanos() <= t && t < view.stamp(g + 1).as_nanos() {
                g + 1
            } else {
                search_near(&view, g, at, Stamp::from_nanos(t))
            };
            assert_eq!(found, after, "t = {t}");
        }
    }
}
