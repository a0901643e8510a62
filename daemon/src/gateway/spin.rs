//! When a loop spins and when it blocks: spin only while spinning pays.
//!
//! After a pass that found work, the loop spins (yielding) for more, for at most `limit`
//! empty passes and at most the spin time. The limit adapts between none and
//! [`MAX_PASSES`]: work found while spinning doubles it, a spin that ran out empty halves it,
//! and work that woke the loop within the spin time of its block (a spin would have caught
//! it) raises it again. A 100 Hz publisher so drives it to zero (after each batch the loop
//! blocks at once: no yield, no empty pass), a client asking in a tight loop keeps it high
//! (its next request is caught spinning, without a wake-up). Pure.

use std::time::{Duration, Instant};

/// The most empty passes one spin takes.
pub const MAX_PASSES: u32 = 16;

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
    /// How the spins went (see [`Tally`]).
    tally: Tally,
}

/// How a loop's spins went: what the adaptation is judged by.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Tally {
    /// Spins that found work.
    pub paid: u64,
    /// Spins that ran out empty.
    pub empty: u64,
    /// Blocks ended by work within the spin time (a spin would have caught it).
    pub missed: u64,
    /// Blocks ended later (or by a timeout).
    pub blocked: u64,
}

impl Tally {
    /// Says how the spins of `which` loop went (at debug level).
    pub fn log(&self, which: &str) {
        tracing::debug!(
            which,
            paid = self.paid,
            empty = self.empty,
            missed = self.missed,
            blocked = self.blocked,
            "spins"
        );
    }
}

impl Default for Spin {
    fn default() -> Spin {
        Spin::new(Duration::from_micros(200))
    }
}

impl Spin {
    /// Spins of at most `time` (zero: never spin).
    pub fn new(time: Duration) -> Spin {
        Spin { time, limit: MAX_PASSES / 4, empty: 0, since: Instant::now(), tally: Tally::default() }
    }

    /// The empty passes one spin may take now.
    pub fn limit(&self) -> u32 {
        self.limit
    }

    /// How the spins went so far.
    pub fn tally(&self) -> Tally {
        self.tally
    }

    /// After a pass: whether to go on at once (`true`, having yielded the core if the pass was
    /// empty) or block (`false`).
    pub fn after_pass(&mut self, found_work: bool) -> bool {
        let now = Instant::now();
        if found_work {
            if self.empty > 0 {
                // Found while spinning: spinning paid.
                self.tally.paid += 1;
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
        if self.limit > 0 {
            // The spin ran out empty.
            self.tally.empty += 1;
            self.limit /= 2;
        }
        self.empty = 0;
        self.since = now;
        false
    }

    /// After a pass that found work and left none waiting: whether to spin for more (`true`)
    /// or block at once (`false`: spinning has not paid lately).
    pub fn after_drained(&mut self) -> bool {
        self.empty = 0;
        self.since = Instant::now();
        self.limit > 0 && !self.time.is_zero()
    }

    /// After a block, with whether work woke it: a new spin starts from now. Work that came
    /// within the spin time of the block would have been caught spinning: the limit grows.
    pub fn woken(&mut self, by_work: bool) {
        let now = Instant::now();
        if by_work && now.duration_since(self.since) < self.time {
            self.tally.missed += 1;
            self.limit = (self.limit * 2).clamp(1, MAX_PASSES);
        } else {
            self.tally.blocked += 1;
        }
        self.since = now;
        self.empty = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spins_that_never_pay_die_out_and_spins_that_pay_grow() {
        let mut spin = Spin::new(Duration::from_secs(3600));
        // Work, then nothing until the loop blocks, again and again: the spin dies out.
        for _ in 0..16 {
            assert!(spin.after_pass(true));
            while spin.after_pass(false) {}
            spin.woken(false);
        }
        assert_eq!(spin.limit(), 0);
        assert!(spin.after_pass(true));
        assert!(!spin.after_pass(false), "no empty pass spun once spinning never paid");
        assert!(!spin.after_drained(), "nor a pass after one that left nothing waiting");
        // Work that wakes the loop within the spin time: a spin would have caught it.
        spin.woken(true);
        assert_eq!(spin.limit(), 1);
        assert!(spin.after_drained());
        assert!(spin.after_pass(false));
        // Work found while spinning doubles it.
        assert!(spin.after_pass(true));
        assert_eq!(spin.limit(), 2);
        let tally = spin.tally();
        assert_eq!((tally.paid, tally.missed, tally.blocked), (1, 1, 16));
        assert!(tally.empty >= 2, "{tally:?}");
    }

    #[test]
    fn work_that_wakes_the_loop_late_does_not_make_it_spin() {
        let mut spin = Spin::new(Duration::ZERO);
        assert!(spin.after_pass(true));
        assert!(!spin.after_pass(false));
        spin.woken(true);
        assert_eq!(spin.tally().missed, 0);
    }

    #[test]
    fn no_spin_time_means_no_spin() {
        let mut spin = Spin::new(Duration::ZERO);
        assert!(spin.after_pass(true));
        assert!(!spin.after_pass(false));
    }
}
