//! [`TailRead`]: what a recorder takes of one link at a visit, in one consistent state of it:
//! the dynamic samples newer than the newest it took (oldest first), at most as many as the
//! link took inserts since its last visit, with the link's insert count, so that the samples
//! the ring dropped before the visit are counted rather than lost silently.
//!
//! A ring whose newest sample is older than the newest taken was cleared meanwhile (a clock
//! that jumped back): all of it is new.

use std::cell::RefCell;
use std::sync::atomic::Ordering;

use super::cells::LinkCells;
use super::ring::{LinkRead, RingView};
use super::slot::RawSample;
use crate::time::Stamp;

/// Where a recorder's last visit of a link left off.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TailMark {
    /// The newest stamp taken (`None`: nothing taken yet).
    pub after: Option<Stamp>,
    /// The link's insert count at the last visit (`None`: never visited; then only the
    /// newest sample is taken, as the state the recording starts from).
    pub inserts: Option<u64>,
}

/// What a visit found besides the samples.
#[derive(Clone, Copy)]
pub struct TailState {
    /// The link's insert count now.
    pub inserts: u64,
    /// The link is static: its value (and no samples).
    pub static_sample: Option<RawSample>,
}

/// The read behind a recorder's visit: fills `out` (emptied first, at each attempt).
pub struct TailRead<'o> {
    pub(crate) mark: TailMark,
    pub(crate) out: RefCell<&'o mut Vec<RawSample>>,
}

impl LinkRead for TailRead<'_> {
    type Out = TailState;
    fn read(&self, cells: &LinkCells, ring: &RingView<'_>) -> TailState {
        let mut out = self.out.borrow_mut();
        out.clear();
        let inserts = cells.inserts.load(Ordering::Relaxed);
        if cells.is_static() {
            return TailState { inserts, static_sample: Some(cells.static_raw()) };
        }
        let state = TailState { inserts, static_sample: None };
        if ring.len == 0 {
            return state;
        }
        let first = match self.mark.after {
            Some(after) if ring.newest >= after => {
                ring.first_at_or_after(Stamp::from_nanos(after.as_nanos().saturating_add(1)))
            }
            _ => 0,
        };
        let new = self.mark.inserts.map_or(1, |seen| inserts.wrapping_sub(seen));
        let first = first.max(ring.len.saturating_sub(usize::try_from(new).unwrap_or(usize::MAX)));
        out.extend((first..ring.len).map(|i| ring.raw(i)));
        state
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::*;
    use crate::buffer::link::{HeapLink, Link, Store};
    use crate::buffer::write::Writer;
    use crate::se2::Se2;

    fn visit(link: &HeapLink<'_>, mark: TailMark) -> (TailState, Vec<i64>) {
        let mut out = Vec::new();
        let state = link.read(TailRead { mark, out: RefCell::new(&mut out) });
        (state, out.iter().map(|s| s.stamp.as_nanos()).collect())
    }

    #[test]
    fn a_visit_takes_what_came_since_the_last_and_the_first_only_the_newest() {
        let (owner, writer) = (Link::default(), Writer::default());
        let w = writer.lock();
        let link = owner.at(w.guard());
        let put =
            |t: i64| link.insert_dynamic(&w, (Stamp::from_nanos(t), 0, &Se2::identity()), Duration::MAX, 4);
        for t in 1..=3 {
            put(t);
        }
        let (state, taken) = visit(&link, TailMark::default());
        assert_eq!((state.inserts, taken), (3, vec![3]), "a first visit: the newest sample");
        let mark = TailMark { after: Some(Stamp::from_nanos(3)), inserts: Some(3) };
        for t in 4..=9 {
            put(t);
        }
        // Six inserts, a ring of four: the two oldest of them are gone (the caller counts them).
        let (state, taken) = visit(&link, mark);
        assert_eq!((state.inserts, taken), (9, vec![6, 7, 8, 9]));
        let mark = TailMark { after: Some(Stamp::from_nanos(9)), inserts: Some(9) };
        assert_eq!(visit(&link, mark).1, Vec::<i64>::new(), "nothing new");
        // Cleared (a clock that jumped back), then two older samples: both are new.
        link.clear_dynamic(&w);
        put(1);
        put(2);
        assert_eq!(visit(&link, mark).1, vec![1, 2]);
    }
}
