//! The floor under the daemon's CPU on this host: what a wake-up costs. A thread blocked in
//! `poll` is woken by a datagram the size of the owner's message for one batch of the workload,
//! at the workload's batch rate, and counts its own CPU time (`CLOCK_THREAD_CPUTIME_ID`): the
//! scheduler's switch, the system calls and the caches refilled after the sleep, with no work
//! done. The daemon wakes two processes a batch (gateway, owner), or two a coalescing time with
//! `serve --coalesce-ms`; a listener of tf2's model one a lookup period.

use std::os::unix::net::UnixDatagram;
use std::time::{Duration, Instant};

/// The bytes the gateway sends the owner for a batch of 21 updates.
pub const MESSAGE_BYTES: usize = 4000;

/// What a wake-up costs here.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Floor {
    /// The period between wake-ups, ms.
    pub period_ms: f64,
    /// Wake-ups measured.
    pub wakes: u64,
    /// The woken thread's CPU per wake-up, µs.
    pub us_per_wake: f64,
}

impl Floor {
    /// The CPU of `wakes_per_second` wake-ups, % of one core.
    pub fn pct_at(&self, wakes_per_second: f64) -> f64 {
        self.us_per_wake * wakes_per_second / 1e4
    }
}

/// Wakes a thread every `period` for `window`.
///
/// # Errors
/// When the socket pair cannot be made or used.
pub fn measure(period: Duration, window: Duration) -> std::io::Result<Floor> {
    let (tx, rx) = UnixDatagram::pair()?;
    let woken = std::thread::spawn(move || -> std::io::Result<(u64, Duration)> {
        let mut buf = vec![0u8; MESSAGE_BYTES];
        let mut wakes = 0;
        // The first datagram starts the count, an empty one ends it.
        rx.recv(&mut buf)?;
        let start = thread_cpu();
        loop {
            let mut fd =
                libc::pollfd { fd: std::os::fd::AsRawFd::as_raw_fd(&rx), events: libc::POLLIN, revents: 0 };
            // SAFETY: one valid pollfd.
            unsafe { libc::poll(&mut fd, 1, -1) };
            if rx.recv(&mut buf)? == 0 {
                return Ok((wakes, thread_cpu() - start));
            }
            wakes += 1;
        }
    });
    let message = vec![1u8; MESSAGE_BYTES];
    tx.send(&message)?;
    let end = Instant::now() + window;
    let mut next = Instant::now() + period;
    while next < end {
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
        tx.send(&message)?;
        next += period;
    }
    std::thread::sleep(period);
    tx.send(&[])?;
    let (wakes, cpu) = woken.join().map_err(|_| std::io::Error::other("the woken thread panicked"))??;
    Ok(Floor {
        period_ms: period.as_secs_f64() * 1e3,
        wakes,
        us_per_wake: cpu.as_secs_f64() * 1e6 / wakes.max(1) as f64,
    })
}

/// This thread's CPU time.
fn thread_cpu() -> Duration {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: a valid timespec to fill.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_datagram_is_a_wake_up_that_costs_some_cpu() {
        let floor = measure(Duration::from_millis(5), Duration::from_millis(100)).unwrap();
        // 100 ms / 5 ms: one wake-up per datagram sent after the first.
        assert_eq!(floor.wakes, 19, "{floor:?}");
        assert!(floor.us_per_wake > 0.0, "{floor:?}");
        assert!((floor.pct_at(100.0) - floor.us_per_wake / 100.0).abs() < 1e-12);
    }
}
