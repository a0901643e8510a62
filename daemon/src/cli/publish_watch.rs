//! What a CLI publisher (`frametree odometry`) tells its user while it runs, so that it rides
//! out a daemon restart and never fails silently:
//! - an outage (no daemon, or one that does not take updates): said when it begins, with the
//!   updates the gone daemon had not taken (lost); said when it ends, with how long it lasted and how
//!   many updates could not be sent meanwhile; the publisher goes on and re-attaches by itself;
//! - refusals: the first at once, with its reason; then, while they go on, a count every
//!   [`REFUSALS_EVERY`]; and a word when updates are stored again.
//!
//! Pure rules over the publisher's outcomes and its [`Delivery`] ledger: unit-tested without
//! a daemon.

use std::time::{Duration, Instant};

use frametree::ipc::{Delivery, PublisherError};

/// How often a publisher whose updates keep being refused says how many.
pub const REFUSALS_EVERY: Duration = Duration::from_secs(3);

/// The outage under way.
#[derive(Debug)]
struct Outage {
    since: Instant,
    unsent: u64,
}

/// The refusals under way.
#[derive(Debug)]
struct Refusals {
    /// Refusals counted when the last message said so.
    said: u64,
    last_said: Instant,
}

/// The state of one publisher's reports.
#[derive(Debug)]
pub struct Watch {
    root: String,
    outage: Option<Outage>,
    refusals: Option<Refusals>,
    /// The ledger's counts at the last look.
    refused: u64,
    stored: u64,
}

impl Watch {
    /// A watch of a publisher of `root`.
    pub fn new(root: &str) -> Watch {
        Watch { root: root.to_owned(), outage: None, refusals: None, refused: 0, stored: 0 }
    }

    /// Takes the outcome of one `send` (`Ok`, or an error that is not the caller's fault) and
    /// the ledger after it; what to tell the user now, oldest first.
    ///
    /// # Errors
    /// The send's error when no daemon restart explains it (an invalid update, a forbidden
    /// root): the publisher should stop.
    pub fn after_send(
        &mut self,
        sent: Result<(), PublisherError>,
        delivery: &Delivery,
        now: Instant,
    ) -> Result<Vec<String>, PublisherError> {
        let mut say = Vec::new();
        match sent {
            Ok(()) => {
                if let Some(o) = self.outage.take() {
                    say.push(format!(
                        "the daemon of {:?} takes updates again after {:.1} s: {} updates could not be sent meanwhile",
                        self.root,
                        now.duration_since(o.since).as_secs_f64(),
                        o.unsent
                    ));
                }
            }
            Err(e @ (PublisherError::Invalid { .. } | PublisherError::Forbidden { .. })) => return Err(e),
            Err(e) => match &mut self.outage {
                Some(o) => o.unsent += 1,
                None => {
                    // The error says what the gone daemon had not taken (lost).
                    say.push(format!("{e}; going on: updates are sent again once a daemon takes them"));
                    self.outage = Some(Outage { since: now, unsent: 1 });
                }
            },
        }
        self.look_at(delivery, now, &mut say);
        Ok(say)
    }

    /// Refusals and stored updates since the last look.
    fn look_at(&mut self, d: &Delivery, now: Instant, say: &mut Vec<String>) {
        let reason =
            || d.last_refusal.as_ref().map_or_else(|| "no reason given".to_owned(), ToString::to_string);
        let (newly_refused, newly_stored) = (d.refused > self.refused, d.stored > self.stored);
        (self.refused, self.stored) = (d.refused, d.stored);
        match &mut self.refusals {
            None if newly_refused => {
                say.push(format!("update refused by the daemon: {}", reason()));
                self.refusals = Some(Refusals { said: d.refused, last_said: now });
            }
            Some(_) if newly_stored && !newly_refused => {
                say.push(format!(
                    "updates are stored again ({} refused in all, last: {})",
                    d.refused,
                    reason()
                ));
                self.refusals = None;
            }
            Some(r) if now.duration_since(r.last_said) >= REFUSALS_EVERY && d.refused > r.said => {
                say.push(format!(
                    "{} more updates refused in the last {:.0} s ({} in all), last: {}",
                    d.refused - r.said,
                    now.duration_since(r.last_said).as_secs_f64(),
                    d.refused,
                    reason()
                ));
                (r.said, r.last_said) = (d.refused, now);
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::wire::Refusal;

    fn delivery(stored: u64, refused: u64) -> Delivery {
        let last_refusal =
            (refused > 0).then(|| Refusal::StaticLink { child: "base_link".into(), parent: "odom".into() });
        Delivery { sent: stored + refused, stored, refused, lost: 0, pending: 0, last_refusal }
    }

    fn gone(lost: u64) -> Result<(), PublisherError> {
        Err(PublisherError::DaemonUnavailable { root: "r".into(), lost })
    }

    #[test]
    fn an_outage_is_said_when_it_begins_and_when_it_ends_with_what_was_not_sent() {
        let t0 = Instant::now();
        let mut w = Watch::new("r");
        assert!(w.after_send(Ok(()), &delivery(1, 0), t0).unwrap().is_empty());
        let began = w.after_send(gone(3), &delivery(1, 0), t0).unwrap();
        assert_eq!(began.len(), 1);
        assert!(began[0].contains("(3 earlier updates lost)") && began[0].contains("going on"), "{began:?}");
        for i in 1..=4 {
            let quiet = w.after_send(gone(0), &delivery(1, 0), t0 + Duration::from_millis(i * 20)).unwrap();
            assert!(quiet.is_empty(), "said once: {quiet:?}");
        }
        let ended = w.after_send(Ok(()), &delivery(2, 0), t0 + Duration::from_millis(2500)).unwrap();
        assert_eq!(ended.len(), 1);
        assert!(ended[0].contains("after 2.5 s: 5 updates could not be sent"), "{ended:?}");
        assert!(w.after_send(Ok(()), &delivery(3, 0), t0 + Duration::from_secs(3)).unwrap().is_empty());
    }

    #[test]
    fn the_first_refusal_is_said_at_once_then_a_count_every_few_seconds_then_the_end() {
        let t0 = Instant::now();
        let mut w = Watch::new("r");
        let first = w.after_send(Ok(()), &delivery(0, 1), t0).unwrap();
        assert_eq!(first.len(), 1);
        assert!(first[0].contains("refused") && first[0].contains("static link"), "{first:?}");
        let mut counts = Vec::new();
        for i in 1..=100u64 {
            counts.extend(
                w.after_send(Ok(()), &delivery(0, 1 + i), t0 + Duration::from_millis(i * 100)).unwrap(),
            );
        }
        // 10 s of refusals: a count every 3 s.
        assert_eq!(counts.len(), 3, "{counts:?}");
        assert!(counts[0].contains("30 more updates refused in the last 3 s (31 in all)"), "{counts:?}");
        let end = w.after_send(Ok(()), &delivery(1, 101), t0 + Duration::from_secs(11)).unwrap();
        assert_eq!(end.len(), 1);
        assert!(end[0].contains("stored again (101 refused in all"), "{end:?}");
    }

    #[test]
    fn an_invalid_update_is_not_an_outage() {
        let mut w = Watch::new("r");
        let invalid = PublisherError::Invalid {
            index: 0,
            error: frametree::InsertError::SelfTransform { frame: "a".into() },
        };
        assert!(w.after_send(Err(invalid), &delivery(0, 0), Instant::now()).is_err());
    }
}
