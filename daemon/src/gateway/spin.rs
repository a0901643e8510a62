//! When a loop spins and when it blocks: spin only while spinning pays.
//!
//! After a pass that found work, the loop spins (yielding) for more, for at most `limit`
//! empty passes and at most the spin time. The limit adapts between a few passes and
//! [`MAX_PASSES`]: work found while spinning doubles it, a spin that ran out empty halves it.
//! A 100 Hz publisher so drives it down to [`MIN_PASSES`] (a few microseconds after each
//! batch, then block), a client asking in a tight loop keeps it high (its next request is
//! caught spinning, without a wake-up). Pure.

use std::time::{Duration, Instant};

/// The most empty passes one spin takes.
pub const MAX_PASSES: u32 = 16;

/// The fewest: a spin always looks a few times (what a reply to the loop's own message
/// takes to come back, when the other side is awake).
pub const MIN_PASSES: u32 = 2;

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
                self.limit = (self.limit * 2).clamp(MIN_PASSES, MAX_PASSES);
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
        self.limit = (self.limit / 2).max(MIN_PASSES);
        self.empty = 0;
        self.since = now;
        false
    }

    /// After a block: a new spin starts from now.
    pub fn woken(&mut self) {
        self.since = Instant::now();
        self.empty = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spins_that_never_pay_shrink_to_a_few_passes_and_spins_that_pay_grow() {
        let mut spin = Spin::new(Duration::from_secs(3600));
        // Work, then nothing until the loop blocks, again and again: the spin dies down.
        for _ in 0..16 {
            assert!(spin.after_pass(true));
            while spin.after_pass(false) {}
            spin.woken();
        }
        assert_eq!(spin.limit(), MIN_PASSES);
        assert!(spin.after_pass(true));
        let mut passes = 0;
        while spin.after_pass(false) {
            passes += 1;
        }
        assert_eq!(passes, MIN_PASSES, "a few passes after work once spinning never paid");
        spin.woken();
        // Work found while spinning doubles it.
        assert!(spin.after_pass(true));
        assert!(spin.after_pass(false));
        assert!(spin.after_pass(true));
        assert_eq!(spin.limit(), MIN_PASSES * 2);
    }

    #[test]
    fn no_spin_time_means_no_spin() {
        let mut spin = Spin::new(Duration::ZERO);
        assert!(spin.after_pass(true));
        assert!(!spin.after_pass(false));
    }
}
