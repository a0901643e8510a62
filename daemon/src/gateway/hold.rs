//! When publishers' update batches wait in the gateway (`serve --coalesce-ms`): after a
//! forward, the batches that come within the coalescing time wait and go together at its end,
//! so that a 100 Hz publisher wakes the daemon (gateway and owner) once a coalescing time, not
//! once a batch. A batch after a quiet spell goes at once (nothing was forwarded within the
//! time before it), and a request forwards every batch that came before it first, so a client
//! still sees them. While batches wait, the gateway does not listen to publishers' wake-ups:
//! the hold's end wakes it. Pure.

use std::time::{Duration, Instant};

/// The hold of update batches.
#[derive(Clone, Copy, Debug)]
pub struct Hold {
    /// How long batches wait after a forward, at most (zero: never).
    time: Duration,
    /// Until when they wait.
    until: Option<Instant>,
}

impl Hold {
    /// Batches wait `time` after each forward (zero: never).
    pub fn new(time: Duration) -> Hold {
        Hold { time, until: None }
    }

    /// Batches were forwarded at `now`, and with `drained` none is left waiting: those that
    /// come next wait. While some are left (a pass's budget ran out), the next pass forwards
    /// them at once: a hold after every budget's worth would let a queue that fills faster
    /// than a budget a coalescing time fall behind for good.
    pub fn forwarded(&mut self, now: Instant, drained: bool) {
        self.until = (drained && !self.time.is_zero()).then(|| now + self.time);
    }

    /// Whether batches wait at `now`.
    pub fn holding(&self, now: Instant) -> bool {
        self.until.is_some_and(|until| now < until)
    }

    /// How long the loop may block at `now`, at most, for the hold's end (`None`: no hold).
    pub fn wait_limit(&self, now: Instant) -> Option<Duration> {
        self.until.filter(|&until| now < until).map(|until| until - now)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn without_a_coalescing_time_nothing_ever_waits() {
        let t0 = Instant::now();
        let mut hold = Hold::new(Duration::ZERO);
        hold.forwarded(t0, true);
        assert!(!hold.holding(t0));
        assert_eq!(hold.wait_limit(t0), None);
    }

    #[test]
    fn batches_wait_until_the_coalescing_time_after_a_forward_has_passed() {
        let t0 = Instant::now();
        let mut hold = Hold::new(33 * MS);
        // Nothing forwarded yet: the first batch goes at once.
        assert!(!hold.holding(t0));
        hold.forwarded(t0, true);
        assert!(hold.holding(t0 + 10 * MS));
        assert_eq!(hold.wait_limit(t0 + 10 * MS), Some(23 * MS));
        assert!(hold.holding(t0 + 33 * MS - Duration::from_nanos(1)));
        // At its end the loop forwards what waited, and the next hold starts from there.
        assert!(!hold.holding(t0 + 33 * MS));
        assert_eq!(hold.wait_limit(t0 + 33 * MS), None);
        hold.forwarded(t0 + 34 * MS, true);
        assert_eq!(hold.wait_limit(t0 + 40 * MS), Some(27 * MS));
    }

    #[test]
    fn a_hold_that_ended_with_nothing_forwarded_leaves_the_next_batch_free() {
        let t0 = Instant::now();
        let mut hold = Hold::new(33 * MS);
        hold.forwarded(t0, true);
        // Quiet past the hold's end: a later batch goes as it comes.
        assert!(!hold.holding(t0 + 500 * MS));
        assert_eq!(hold.wait_limit(t0 + 500 * MS), None);
    }

    #[test]
    fn batches_left_by_a_pass_go_in_the_next_without_a_hold() {
        let t0 = Instant::now();
        let mut hold = Hold::new(33 * MS);
        hold.forwarded(t0, true);
        // The hold's end: more waited than one pass takes.
        hold.forwarded(t0 + 33 * MS, false);
        assert!(!hold.holding(t0 + 33 * MS));
        assert_eq!(hold.wait_limit(t0 + 33 * MS), None);
        // The pass that takes the last of them starts the next hold.
        hold.forwarded(t0 + 34 * MS, true);
        assert!(hold.holding(t0 + 40 * MS));
    }
}
