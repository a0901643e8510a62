//! The publisher's ledger, pure: what became of every update it handed to a daemon, from the
//! daemon's cumulative acknowledgements ([`Ack`]) and from what the publisher itself learns
//! (a daemon found dead). Every update accepted by `send` ends in exactly one of stored,
//! refused or lost; until then it is pending.

use crate::wire::{self, Ack, Decoded, Refusal};

/// What became of the updates a [`Publisher`](super::Publisher) sent.
///
/// `sent == stored + refused + lost + pending` always.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Delivery {
    /// Updates accepted by `send` (in a daemon's queue when it returned).
    pub sent: u64,
    /// Updates the daemon stored.
    pub stored: u64,
    /// Updates the daemon refused (see `last_refusal`).
    pub refused: u64,
    /// Updates that never reached a daemon: it died (SIGKILL) with them in its queue, or they
    /// went missing on the way. Counted when the publisher learns of it.
    pub lost: u64,
    /// Updates not acknowledged yet.
    pub pending: u64,
    /// The newest refusal.
    pub last_refusal: Option<Refusal>,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Settled {
    stored: u64,
    refused: u64,
    lost: u64,
}

impl Settled {
    fn of(ack: &Ack) -> Settled {
        let span = ack.updates_through.saturating_sub(ack.first_updates_before);
        Settled { stored: ack.stored, refused: ack.refused, lost: span.saturating_sub(ack.received) }
    }
}

/// Which series of acknowledgements `ack` belongs to: a daemon's, from one first update on.
fn series(ack: &Ack) -> (u64, u64) {
    (ack.daemon_id, ack.first_updates_before)
}

/// The ledger of one publisher.
#[derive(Clone, Debug, Default)]
pub(crate) struct Ledger {
    sent: u64,
    /// Settled by daemons that are gone.
    done: Settled,
    /// Every update before this one is settled by daemons that are gone.
    mark: u64,
    /// The newest acknowledgement of the daemon served now.
    current: Option<Ack>,
    /// The series (daemon id, first update) last found gone: its late acknowledgements are
    /// ignored. A daemon whose gateway died keeps its id and acknowledges in a new series.
    finished: Option<(u64, u64)>,
    last_refusal: Option<Refusal>,
}

impl Ledger {
    /// Updates the next batch starts after (its `updates_before`).
    pub(crate) fn sent(&self) -> u64 {
        self.sent
    }

    /// `n` more updates were accepted by `send`.
    pub(crate) fn on_sent(&mut self, n: u64) {
        self.sent += n;
    }

    /// Whether an acknowledgement of the daemon served now arrived.
    pub(crate) fn acknowledged(&self) -> bool {
        self.current.is_some()
    }

    /// Takes an acknowledgement; whether it was news.
    pub(crate) fn on_ack(&mut self, ack: &Ack) -> bool {
        // One that cannot be (garbage written into the mapped sample) settles nothing.
        let span = ack.updates_through.checked_sub(ack.first_updates_before);
        let counts = ack.stored.checked_add(ack.refused).filter(|&n| n <= ack.received);
        if ack.updates_through > self.sent
            || span.is_none_or(|span| counts.is_none_or(|_| ack.received > span))
        {
            return false;
        }
        if self.finished == Some(series(ack)) {
            return false;
        }
        match self.current {
            Some(c) if series(&c) == series(ack) => {
                if ack.updates_through < c.updates_through || *ack == c {
                    return false;
                }
                if ack.refused > c.refused {
                    self.note_refusal(ack);
                }
            }
            Some(c) => {
                // Another series: the daemon before was restarted, or its gateway.
                self.finish(c);
                self.start(ack);
            }
            None => self.start(ack),
        }
        self.current = Some(*ack);
        true
    }

    fn start(&mut self, ack: &Ack) {
        // What was sent between the last settled update and this daemon's first never arrived.
        self.done.lost += ack.first_updates_before.saturating_sub(self.mark);
        self.mark = self.mark.max(ack.first_updates_before);
        if ack.refused > 0 {
            self.note_refusal(ack);
        }
    }

    fn note_refusal(&mut self, ack: &Ack) {
        if let Ok(Decoded::Failed(r)) = wire::refusal(&ack.refusal) {
            self.last_refusal = Some(r);
        }
    }

    fn finish(&mut self, c: Ack) {
        let s = Settled::of(&c);
        self.done.stored += s.stored;
        self.done.refused += s.refused;
        self.done.lost += s.lost;
        self.mark = self.mark.max(c.updates_through);
        self.finished = Some(series(&c));
    }

    /// The daemon is gone (dead, or its queue dropped): everything pending is lost. The number
    /// of updates this loses.
    pub(crate) fn daemon_gone(&mut self) -> u64 {
        if let Some(c) = self.current.take() {
            self.finish(c);
        }
        let lost = self.sent.saturating_sub(self.mark);
        self.done.lost += lost;
        self.mark = self.sent;
        lost
    }

    /// The counts now.
    pub(crate) fn delivery(&self) -> Delivery {
        let now = self.current.as_ref().map(Settled::of).unwrap_or_default();
        let through = self.current.map_or(self.mark, |c| c.updates_through.max(self.mark));
        Delivery {
            sent: self.sent,
            stored: self.done.stored + now.stored,
            refused: self.done.refused + now.refused,
            lost: self.done.lost + now.lost,
            pending: self.sent.saturating_sub(through),
            last_refusal: self.last_refusal.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::InsertError;

    fn ack(daemon_id: u64, first: u64, through: u64, received: u64, stored: u64, refused: u64) -> Ack {
        Ack {
            daemon_id,
            first_updates_before: first,
            updates_through: through,
            received,
            stored,
            refused,
            ..Ack::default()
        }
    }

    fn check(l: &Ledger) -> Delivery {
        let d = l.delivery();
        assert_eq!(d.sent, d.stored + d.refused + d.lost + d.pending, "{d:?}");
        d
    }

    #[test]
    fn acknowledged_updates_settle_as_stored_or_refused() {
        let mut l = Ledger::default();
        l.on_sent(10);
        assert_eq!(check(&l).pending, 10);
        let mut a = ack(1, 0, 6, 6, 5, 1);
        a.refusal = wire::encode_refusal(&Refusal::Insert(InsertError::SelfTransform { frame: "a".into() }));
        assert!(l.on_ack(&a));
        assert!(!l.on_ack(&a), "the same acknowledgement twice is no news");
        let d = check(&l);
        assert_eq!((d.stored, d.refused, d.pending), (5, 1, 4));
        assert!(matches!(d.last_refusal, Some(Refusal::Insert(InsertError::SelfTransform { .. }))));
        l.on_ack(&ack(1, 0, 10, 10, 9, 1));
        assert_eq!(check(&l).pending, 0);
    }

    #[test]
    fn a_dead_daemon_turns_pending_into_lost_once() {
        let mut l = Ledger::default();
        l.on_sent(10);
        l.on_ack(&ack(1, 0, 4, 4, 4, 0));
        assert_eq!(l.daemon_gone(), 6);
        assert_eq!(l.daemon_gone(), 0, "counted once");
        l.on_ack(&ack(1, 0, 10, 10, 10, 0));
        let d = check(&l);
        assert_eq!((d.stored, d.lost, d.pending), (4, 6, 0), "late news of a dead daemon is ignored");
    }

    #[test]
    fn an_acknowledgement_that_cannot_be_settles_nothing() {
        let mut l = Ledger::default();
        l.on_sent(10);
        l.on_ack(&ack(1, 0, 4, 4, 4, 0));
        for garbage in [
            ack(7, 0, 11, 4, 4, 0),        // through more than was sent
            ack(7, 6, 5, 0, 0, 0),         // starts after its end
            ack(7, 0, 8, 9, 4, 0),         // received more than its span
            ack(7, 0, 8, 4, 4, 1),         // settled more than it received
            ack(7, 9, 10, 1, u64::MAX, 2), // counts that overflow
        ] {
            assert!(!l.on_ack(&garbage), "{garbage:?}");
        }
        let d = check(&l);
        assert_eq!((d.stored, d.lost, d.pending), (4, 0, 6));
    }

    #[test]
    fn a_restarted_daemon_settles_what_the_old_one_never_took() {
        let mut l = Ledger::default();
        l.on_sent(10);
        l.on_ack(&ack(1, 0, 4, 4, 4, 0));
        l.on_sent(5);
        // The new daemon's first batch started at update 12: 4..12 are lost.
        l.on_ack(&ack(2, 12, 15, 3, 3, 0));
        let d = check(&l);
        assert_eq!((d.stored, d.lost, d.pending), (7, 8, 0));
    }

    #[test]
    fn a_daemon_whose_gateway_died_settles_in_a_new_series_of_its_own_id() {
        let mut l = Ledger::default();
        l.on_sent(10);
        l.on_ack(&ack(1, 0, 4, 4, 4, 0));
        assert_eq!(l.daemon_gone(), 6, "the dead gateway held 4..10");
        l.on_sent(5);
        // The same daemon, a new series from update 10 on (the publisher's next batch).
        assert!(l.on_ack(&ack(1, 10, 15, 5, 5, 0)));
        assert!(!l.on_ack(&ack(1, 0, 10, 6, 6, 0)), "the old series' late news is ignored");
        let d = check(&l);
        assert_eq!((d.stored, d.lost, d.pending), (9, 6, 0));
        // Found before the publisher saw its daemon gone: what fell between is lost.
        l.on_sent(10);
        assert!(l.on_ack(&ack(1, 18, 25, 7, 7, 0)));
        let d = check(&l);
        assert_eq!((d.stored, d.lost, d.pending), (16, 9, 0));
    }

    #[test]
    fn gaps_inside_one_daemon_are_lost() {
        let mut l = Ledger::default();
        l.on_sent(10);
        l.on_ack(&ack(1, 0, 10, 7, 7, 0));
        let d = check(&l);
        assert_eq!((d.stored, d.lost, d.pending), (7, 3, 0));
    }
}
