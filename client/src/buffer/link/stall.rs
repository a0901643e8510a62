//! What a reader does when it finds a write in progress on a link: spin a little (a write
//! takes well under a microsecond), then yield so that a writer preempted in the middle of
//! its write can run. In-process readers wait so until the write ends: the writer is a thread
//! of the same process, and no code between a link's two sequence stores can panic or block.
//! A reader of the mirror, whose writer is another process that may die in the middle of a
//! write, gives up after [`STALL_SPINS`] (see `fixed.rs`).

/// Reads of a write in progress after which a reader of another process's link stops
/// waiting: 64 spins, then 256 yields, far longer than any write unless the writer died or
/// stopped (the mirror reader then checks that the daemon lives, and tries again until
/// `STALL_TIMEOUT`).
pub(super) const STALL_SPINS: u32 = 320;

/// Waits a little after the `spins`-th read in a row that found a write in progress.
#[inline]
pub(super) fn pause(spins: u32) {
    if spins < 64 {
        std::hint::spin_loop();
    } else {
        std::thread::yield_now();
    }
}
