//! When a loop spins and when it blocks: spin only while spinning pays.
//!
//! After a pass that found work, the loop spins (yielding) for more, for at most `limit`
//! empty passes and at most the spin time. The limit adapts: work found while spinning, or
//! a wake-up that comes sooner than the spin time after the loop blocked (spinning would
//! have caught it), doubles it; a spin that ran out empty halves it. A 100 Hz publisher so
//! drives it to zero (block at once after each batch), a client asking in a tight loop keeps
//! it high (its next request is caught spinning, without a wake-up). Pure.

use std::time::{Duration, Instant};

/// The most empty passes one spin takes.
const MAX_PASSES: u32 = 256;

/// A loop's spin state.
#[derive(Clone, Debug)]
pub struct Spin {
    /// How long one spin may last.
    time: Duration,
    /// How many empty passes one spin may take now.
    limit: u32,
    /// Empty passes since the last work.
    empty: u32,
    /// When the current spin (or block) started.
    since: Instant,
}

impl Default for Spin {
    fn default() -> Spin {
        Spin::new(Duration::from_micros(200))
    }
}

impl Spin {
    /// Spins of at most `time` (zero: never spin).
    pub fn new(time: Duration) -> Spin {
        Spin { time, limit: MAX_PASSES / 4, empty: 0, since: Instant::now() }
    }

    /// The empty passes one spin may take now.
    pub fn limit(&self) -> u32 {
        self.limit
    }

    /// After a pass: whether to go on at once (`true`, having yielded the core if the pass was
    /// empty) or block (`false`).
    pub fn after_pass(&mut self, found_work: bool) -> bool {
        let now = Instant::now();
        if found_work {
            if self.empty > 0 {
                // Found while spinning: spinning paid.
                self.limit = (self.limit * 2).clamp(1, MAX_PASSES);
            }
            self.empty = 0;
            self.since = now;
            return true;
        }
        self.empty += 1;
        if self.empty <= self.limit && now.duration_since(self.since) < self.time {
            std::thread::yield_now();
            return true;
        }
        // The spin ran out empty.
        self.limit /= 2;
        self.empty = 0;
        self.since = now;
        false
    }

    /// After a block: `woken` when something (not the timeout) ended it.
    pub fn woken(&mut self, woken: bool) {
        let now = Instant::now();
        if woken && now.duration_since(self.since) < self.time {
            // It came soon after the loop gave up: a longer spin would have caught it.
            self.limit = (self.limit * 2).clamp(1, MAX_PASSES);
        }
        self.since = now;
        self.empty = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spins_that_never_pay_stop_and_spins_that_pay_grow() {
        let mut spin = Spin::new(Duration::from_secs(3600));
        // Work, then nothing until the loop blocks, again and again: the spin dies out.
        for _ in 0..16 {
            assert!(spin.after_pass(true));
            while spin.after_pass(false) {}
            spin.woken(false);
        }
        assert_eq!(spin.limit(), 0);
        assert!(spin.after_pass(true));
        assert!(!spin.after_pass(false), "no spin after work once spinning never paid");
        // A wake-up right after blocking: spinning would have paid.
        spin.woken(true);
        assert_eq!(spin.limit(), 1);
        // Work found while spinning doubles it.
        assert!(spin.after_pass(true));
        assert!(spin.after_pass(false));
        assert!(spin.after_pass(true));
        assert_eq!(spin.limit(), 2);
    }

    #[test]
    fn no_spin_time_means_no_spin() {
        let mut spin = Spin::new(Duration::ZERO);
        assert!(spin.after_pass(true));
        assert!(!spin.after_pass(false));
    }
}
