//! The [`ChangeSignal`] of a [`Client`](super::Client): a thread that listens to the daemon's
//! `changed` announcements (iceoryx2 listeners are bound to a thread, and block) and raises
//! the signal for each. It reopens the service when the daemon is gone or restarted, raising
//! the signal then too (changes may have been missed), and also raises it every
//! [`GUARD_PERIOD`], so a lost announcement delays a waiter by at most that. It stops within
//! [`LISTEN_SLICE`] once nobody else holds the signal.

use std::time::{Duration, Instant};

use super::domain;
use super::names::Names;
use crate::filter::ChangeSignal;

/// How long one listen lasts before the thread looks whether it is still wanted.
pub const LISTEN_SLICE: Duration = Duration::from_millis(50);

/// The longest time between two raises, heard or not.
pub const GUARD_PERIOD: Duration = Duration::from_secs(1);

/// Starts the watcher of the daemon of `names` and returns its signal. Without an iceoryx2
/// node, or without a daemon, the signal is raised every [`LISTEN_SLICE`].
pub(crate) fn watch(names: &Names) -> ChangeSignal {
    let signal = ChangeSignal::new();
    let (raised, names) = (signal.clone(), names.clone());
    // Without the thread, waits still end at their own deadlines.
    let _ = std::thread::Builder::new().name("frametree-changes".into()).spawn(move || run(&raised, &names));
    signal
}

fn run(signal: &ChangeSignal, names: &Names) {
    let node = domain::node("frametree-changes").ok();
    let mut last_raise = Instant::now();
    while !signal.is_orphan() {
        let listener = node.as_ref().and_then(|node| {
            let service = node.service_builder(&names.changed()).event().open().ok()?;
            let listener = service.listener_builder().create().ok()?;
            Some((service, listener))
        });
        let Some((_service, listener)) = listener else {
            // No daemon (yet), or no node: look again soon; whoever waits looks too.
            std::thread::sleep(LISTEN_SLICE);
            signal.raise();
            continue;
        };
        // Changes may have happened while no one listened.
        signal.raise();
        while !signal.is_orphan() {
            let mut heard = false;
            if listener.timed_wait(|_| heard = true, LISTEN_SLICE).is_err() {
                break;
            }
            if heard || last_raise.elapsed() >= GUARD_PERIOD {
                signal.raise();
                last_raise = Instant::now();
            }
        }
    }
}
