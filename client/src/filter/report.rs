//! The log of a filter's drops: tf2 logs a line per dropped message, which floods the log
//! exactly when most messages drop. Here the first drop is logged at once and the rest as one
//! line with counts per reason, at most every [`REPORT_EVERY`], plus what is left unreported
//! when the filter is dropped. (Nothing is logged unless the program installs a `tracing`
//! subscriber.)

use std::time::{Duration, Instant};

use super::reason::FailureReason;

/// The shortest time between two log lines of one filter.
pub const REPORT_EVERY: Duration = Duration::from_secs(10);

/// Counts of drops not yet logged.
#[derive(Debug, Default)]
pub(crate) struct DropReport {
    last: Option<Instant>,
    pending: [u64; FailureReason::ALL.len()],
}

impl DropReport {
    /// Counts one drop; the line to log now, if one is due.
    pub(crate) fn note(&mut self, reason: FailureReason, now: Instant) -> Option<String> {
        let index = FailureReason::ALL.iter().position(|r| *r == reason).unwrap_or(0);
        self.pending[index] += 1;
        match self.last {
            Some(last) if now.duration_since(last) < REPORT_EVERY => None,
            _ => {
                self.last = Some(now);
                self.take()
            }
        }
    }

    /// The line for every drop not logged yet (`None`: there is none), and forgets them.
    pub(crate) fn take(&mut self) -> Option<String> {
        let total: u64 = self.pending.iter().sum();
        if total == 0 {
            return None;
        }
        let counts: Vec<String> = FailureReason::ALL
            .iter()
            .zip(self.pending)
            .filter(|(_, n)| *n > 0)
            .map(|(r, n)| format!("{n} {r}"))
            .collect();
        self.pending = Default::default();
        let noun = if total == 1 { "message" } else { "messages" };
        Some(format!("gave up {total} {noun} ({})", counts.join(", ")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_drop_is_logged_then_counts_once_per_period() {
        let mut report = DropReport::default();
        let t0 = Instant::now();
        assert_eq!(
            report.note(FailureReason::QueueFull, t0).as_deref(),
            Some("gave up 1 message (1 queue_full)")
        );
        for _ in 0..500 {
            assert_eq!(report.note(FailureReason::QueueFull, t0 + Duration::from_secs(1)), None);
        }
        assert_eq!(report.note(FailureReason::NoTransform, t0 + Duration::from_secs(2)), None);
        assert_eq!(
            report.note(FailureReason::OutTheBack, t0 + REPORT_EVERY).as_deref(),
            Some("gave up 502 messages (500 queue_full, 1 out_the_back, 1 no_transform)")
        );
        assert_eq!(report.take(), None);
    }
}
