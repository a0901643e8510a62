//! Parent tracking: where a link's history changes parent. While no link's history names two
//! parents, the tree has the same shape at every stamp, so a path found once holds at every
//! stamp until a link on it changes parent (what lets `paths.rs` follow remembered paths).
//!
//! The writer keeps, per link, the newest stamp at which the parent may change
//! (`LinkCells::mixed_until`); the history may name two parents while its oldest sample is
//! older than that. Conservative: it may say so of a history that no longer does (after a
//! replacement in place), never the reverse.

use std::sync::atomic::Ordering;

use super::cells::LinkCells;
use super::ring::RingView;
use super::slot::RawSample;
use crate::time::Stamp;

/// Whether the history in `ring` may name more than one parent (writer only). It reads the
/// cells only (the oldest stamp from them, not from the ring), so that for the mirror it
/// depends on the writer's private memory alone and the count of mixed links stays exact.
#[inline]
pub(super) fn is_mixed(cells: &LinkCells, ring: &RingView<'_>) -> bool {
    !cells.is_static() && ring.len > 1 && biased(ring.oldest) < cells.mixed_until.load(Ordering::Relaxed)
}

/// Records where a sample `(stamp, parent)` placed between `older` and `newer` makes the
/// parent change (writer only, inside a write).
#[inline]
pub(super) fn mark_parent_changes(
    cells: &LinkCells,
    (stamp, parent): (Stamp, u32),
    older: Option<RawSample>,
    newer: Option<RawSample>,
) {
    let mut until = cells.mixed_until.load(Ordering::Relaxed);
    if older.is_some_and(|o| o.parent != parent) {
        until = until.max(biased(stamp));
    }
    if let Some(n) = newer.filter(|n| n.parent != parent) {
        until = until.max(biased(n.stamp));
    }
    cells.mixed_until.store(until, Ordering::Relaxed);
}

/// A stamp as an unsigned number of the same order, [`Stamp::MIN`] being 0 (so that zeroed
/// cells mean "no change of parent").
#[inline]
fn biased(stamp: Stamp) -> u64 {
    (stamp.as_nanos() as u64) ^ (1 << 63)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn biased_stamps_keep_their_order_and_zero_is_the_oldest() {
        let stamps = [i64::MIN, -1, 0, 1, i64::MAX].map(Stamp::from_nanos);
        assert_eq!(biased(stamps[0]), 0);
        assert!(stamps.windows(2).all(|w| biased(w[0]) < biased(w[1])));
    }
}
