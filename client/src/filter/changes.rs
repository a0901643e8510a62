//! [`ChangeSignal`]: "the tree may have changed", raised by whoever hears about changes (a
//! [`Client`](crate::ipc::Client)'s watcher of the daemon's announcements) and waited on by the
//! [`MessageFilter`](super::MessageFilter), blocking (a condition variable) or from async code
//! (wakers), without looking again on a timer.

use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::task::Waker;
use std::time::{Duration, Instant};

/// A counter of changes that threads can block on and tasks can be woken by.
///
/// ```
/// use frametree::ChangeSignal;
/// use std::time::Duration;
/// let signal = ChangeSignal::new();
/// let seen = signal.generation();
/// let raiser = signal.clone();
/// std::thread::spawn(move || raiser.raise());
/// // Returns as soon as the other thread raised it (the timeout is only a guard).
/// assert!(signal.wait(seen, Duration::from_secs(30)) > seen);
/// ```
#[derive(Clone, Default)]
pub struct ChangeSignal {
    shared: Arc<Shared>,
}

#[derive(Default)]
struct Shared {
    state: Mutex<State>,
    changed: Condvar,
}

#[derive(Default)]
struct State {
    generation: u64,
    wakers: Vec<Waker>,
}

impl std::fmt::Debug for ChangeSignal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChangeSignal").field("generation", &self.generation()).finish()
    }
}

impl ChangeSignal {
    /// A signal never raised yet.
    pub fn new() -> ChangeSignal {
        ChangeSignal::default()
    }

    fn state(&self) -> MutexGuard<'_, State> {
        // The state is a counter and a list of wakers: valid whatever a panicking holder did.
        self.shared.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Says the tree may have changed: wakes every blocked thread and registered task.
    pub fn raise(&self) {
        let wakers = {
            let mut state = self.state();
            state.generation = state.generation.wrapping_add(1);
            std::mem::take(&mut state.wakers)
        };
        self.shared.changed.notify_all();
        wakers.into_iter().for_each(Waker::wake);
    }

    /// How many times it was raised: pass it to [`ChangeSignal::wait`] or
    /// [`ChangeSignal::register`] to hear of the changes after this moment.
    pub fn generation(&self) -> u64 {
        self.state().generation
    }

    /// Blocks until the signal is raised past `seen`, or `timeout` passes; the generation then.
    pub fn wait(&self, seen: u64, timeout: Duration) -> u64 {
        let deadline = Instant::now() + timeout;
        let mut state = self.state();
        while state.generation == seen {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            state = self.shared.changed.wait_timeout(state, left).unwrap_or_else(|p| p.into_inner()).0;
        }
        state.generation
    }

    /// Has `waker` woken at the next raise; `false` (and nothing registered) when the signal
    /// was raised past `seen` already.
    pub fn register(&self, seen: u64, waker: &Waker) -> bool {
        let mut state = self.state();
        if state.generation != seen {
            return false;
        }
        if !state.wakers.iter().any(|w| w.will_wake(waker)) {
            state.wakers.push(waker.clone());
        }
        true
    }

    /// Whether nobody but the caller holds this signal (a watcher thread then stops).
    pub(crate) fn is_orphan(&self) -> bool {
        Arc::strong_count(&self.shared) == 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::task::Wake;

    struct Count(AtomicUsize);
    impl Wake for Count {
        fn wake(self: Arc<Self>) {
            self.0.fetch_add(1, Ordering::SeqCst);
        }
    }

    #[test]
    fn a_registered_waker_is_woken_once_per_raise() {
        let signal = ChangeSignal::new();
        let count = Arc::new(Count(AtomicUsize::new(0)));
        let waker = Waker::from(Arc::clone(&count));
        let seen = signal.generation();
        assert!(signal.register(seen, &waker));
        assert!(signal.register(seen, &waker), "the same waker is kept once");
        signal.raise();
        signal.raise();
        assert_eq!(count.0.load(Ordering::SeqCst), 1);
        assert!(!signal.register(seen, &waker), "raised since `seen`: nothing to wait for");
    }

    #[test]
    fn wait_returns_at_once_when_already_raised() {
        let signal = ChangeSignal::new();
        signal.raise();
        assert_eq!(signal.wait(0, Duration::from_secs(30)), 1);
    }
}
