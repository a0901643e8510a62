//! Real-time scheduling for the serving thread (`serve --realtime PRIO`) and for publishers that
//! must keep their rate on a host whose cores are busy.
//!
//! Readers of the mirror cost the daemon nothing but CPU time: they write no shared memory and
//! the daemon never waits for them. On a host with fewer cores than busy readers, that CPU is
//! what the daemon loses; a robot's drivers run at a real-time priority for the same reason.
//! `SCHED_FIFO` makes the thread preempt every normal one (the kernel's real-time throttling,
//! 95 % of each second by default, still leaves the rest to them).

use std::fmt;

/// The highest priority `SCHED_FIFO` takes on Linux.
pub const MAX_PRIORITY: u8 = 99;

/// Why the calling thread could not be made real-time.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RealtimeError {
    /// The priority is not within 1..=99.
    Priority(u8),
    /// The kernel refused (no `CAP_SYS_NICE` and an `RLIMIT_RTPRIO` below the priority).
    NotPermitted {
        /// The priority asked for.
        priority: u8,
    },
    /// Any other refusal, with its errno.
    Os {
        /// The priority asked for.
        priority: u8,
        /// The kernel's error number.
        errno: i32,
    },
}

impl fmt::Display for RealtimeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RealtimeError::Priority(p) => {
                write!(f, "real-time priority {p} is not within 1..={MAX_PRIORITY}")
            }
            RealtimeError::NotPermitted { priority } => write!(
                f,
                "not permitted to run at SCHED_FIFO priority {priority}: it needs CAP_SYS_NICE or an \
                 RLIMIT_RTPRIO of at least {priority} (`ulimit -r`; in a systemd unit: \
                 CPUSchedulingPolicy=fifo and CPUSchedulingPriority={priority})"
            ),
            RealtimeError::Os { priority, errno } => write!(
                f,
                "cannot run at SCHED_FIFO priority {priority}: {}",
                std::io::Error::from_raw_os_error(*errno)
            ),
        }
    }
}

impl std::error::Error for RealtimeError {}

/// Makes the calling thread `SCHED_FIFO` at `priority` (1..=99). Threads it starts afterwards
/// inherit the policy.
///
/// # Errors
/// [`RealtimeError`]: a priority out of range, or the kernel refused; the thread is unchanged.
pub fn make_current_thread_realtime(priority: u8) -> Result<(), RealtimeError> {
    if !(1..=MAX_PRIORITY).contains(&priority) {
        return Err(RealtimeError::Priority(priority));
    }
    let param = libc::sched_param { sched_priority: i32::from(priority) };
    // SAFETY: pthread_self() is the calling thread; `param` is a valid sched_param.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    match rc {
        0 => Ok(()),
        libc::EPERM => Err(RealtimeError::NotPermitted { priority }),
        errno => Err(RealtimeError::Os { priority, errno }),
    }
}

/// The calling thread's policy and priority: `Some(priority)` when it is `SCHED_FIFO`.
pub fn current_thread_fifo_priority() -> Option<u8> {
    let mut policy = 0;
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: valid out-pointers for the calling thread.
    let rc = unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
    (rc == 0 && policy == libc::SCHED_FIFO).then_some(param.sched_priority as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_priority_out_of_range_is_refused_and_changes_nothing() {
        let before = current_thread_fifo_priority();
        for p in [0, 100, 255] {
            assert_eq!(make_current_thread_realtime(p), Err(RealtimeError::Priority(p)));
        }
        assert_eq!(current_thread_fifo_priority(), before);
    }

    #[test]
    fn a_thread_made_realtime_is_fifo_or_says_why_not() {
        // In a thread of its own, so the test runner's threads keep their policy.
        std::thread::spawn(|| match make_current_thread_realtime(5) {
            Ok(()) => assert_eq!(current_thread_fifo_priority(), Some(5)),
            Err(e @ RealtimeError::NotPermitted { .. }) => {
                assert_eq!(current_thread_fifo_priority(), None);
                assert!(e.to_string().contains("CAP_SYS_NICE"), "{e}");
            }
            Err(e) => panic!("unexpected: {e}"),
        })
        .join()
        .unwrap();
    }
}
