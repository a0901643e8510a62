//! What the bridge counts: every transform that came from ROS is received, then refused (by
//! the bridge's own checks, or by the daemon) or forwarded; every link that went to ROS is
//! sent. Shared between the bridge's two threads, read for its log and its summary.

use std::fmt;
use std::sync::atomic::{AtomicU64, Ordering};

/// The bridge's counters; every field only grows.
#[derive(Debug, Default)]
pub struct Counters {
    /// Transforms received from ROS (`/tf` and `/tf_static`), the bridge's own excluded.
    pub received: AtomicU64,
    /// Refused by the planar check: rolled or pitched beyond the tolerance.
    pub refused_tilted: AtomicU64,
    /// Refused: NaN, infinite, or a quaternion without length.
    pub refused_not_rigid: AtomicU64,
    /// Refused: a frame name frametree cannot hold, or parent == child.
    pub refused_bad_frame: AtomicU64,
    /// Not forwarded because the daemon could not take them (absent, or its queue full).
    pub undelivered: AtomicU64,
    /// Delivered to the daemon's queue (the daemon may still refuse some: see `daemon_refused`).
    pub forwarded: AtomicU64,
    /// Of the forwarded, refused by the daemon (too old, a loop, owned by another publisher...),
    /// as its acknowledgements say.
    pub daemon_refused: AtomicU64,
    /// Of the forwarded, lost: the daemon died with them in its queue.
    pub lost: AtomicU64,
    /// Of the forwarded, stored in the tree, as the daemon's acknowledgements say.
    pub stored: AtomicU64,
    /// Links sent to ROS on `/tf`.
    pub sent_tf: AtomicU64,
    /// Links sent to ROS on `/tf_static` (each message carries every static link).
    pub sent_static: AtomicU64,
    /// Samples of frametree's dynamic links that arrived between two of the bridge's reads and
    /// were not sent on their own (`/tf` carries the newest at `--out-rate`).
    pub out_skipped: AtomicU64,
}

/// A copy of the counters at one moment.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Snapshot {
    /// See [`Counters::received`].
    pub received: u64,
    /// See [`Counters::refused_tilted`].
    pub refused_tilted: u64,
    /// See [`Counters::refused_not_rigid`].
    pub refused_not_rigid: u64,
    /// See [`Counters::refused_bad_frame`].
    pub refused_bad_frame: u64,
    /// See [`Counters::undelivered`].
    pub undelivered: u64,
    /// See [`Counters::forwarded`].
    pub forwarded: u64,
    /// See [`Counters::daemon_refused`].
    pub daemon_refused: u64,
    /// See [`Counters::lost`].
    pub lost: u64,
    /// See [`Counters::stored`].
    pub stored: u64,
    /// See [`Counters::sent_tf`].
    pub sent_tf: u64,
    /// See [`Counters::sent_static`].
    pub sent_static: u64,
    /// See [`Counters::out_skipped`].
    pub out_skipped: u64,
}

impl Counters {
    /// Adds `n` to `counter`.
    pub fn add(counter: &AtomicU64, n: u64) {
        counter.fetch_add(n, Ordering::Relaxed);
    }

    /// The counters now.
    pub fn snapshot(&self) -> Snapshot {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        Snapshot {
            received: get(&self.received),
            refused_tilted: get(&self.refused_tilted),
            refused_not_rigid: get(&self.refused_not_rigid),
            refused_bad_frame: get(&self.refused_bad_frame),
            undelivered: get(&self.undelivered),
            forwarded: get(&self.forwarded),
            daemon_refused: get(&self.daemon_refused),
            lost: get(&self.lost),
            stored: get(&self.stored),
            sent_tf: get(&self.sent_tf),
            sent_static: get(&self.sent_static),
            out_skipped: get(&self.out_skipped),
        }
    }
}

impl Snapshot {
    /// Everything the bridge refused itself.
    pub fn refused(&self) -> u64 {
        self.refused_tilted + self.refused_not_rigid + self.refused_bad_frame
    }

    /// Stored in the tree, as the daemon acknowledged (what is still on its way is not counted).
    pub fn accepted(&self) -> u64 {
        self.stored
    }
}

impl fmt::Display for Snapshot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "from ROS: received {}, accepted {}, refused {} (tilted {}, not rigid {}, bad frame {}, by the daemon {}), \
             undelivered {}, lost {}; to ROS: /tf {} (skipped {}), /tf_static {}",
            self.received,
            self.accepted(),
            self.refused() + self.daemon_refused,
            self.refused_tilted,
            self.refused_not_rigid,
            self.refused_bad_frame,
            self.daemon_refused,
            self.undelivered,
            self.lost,
            self.sent_tf,
            self.out_skipped,
            self.sent_static,
        )
    }
}
