//! What the host gives every process alike: one monotonic clock ([`monotonic_ns`], so that
//! times taken in two processes can be subtracted) and ids that differ between processes
//! ([`random_id`]). Below both the mirror and the iceoryx2 side, which use them for liveness
//! and to tell peers apart; never used to answer a lookup (stamps are the publishers').

/// A random id for a client or publisher (not cryptographic; unique enough among peers).
pub fn random_id() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u32(std::process::id());
    h.write_u128(
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default().as_nanos(),
    );
    h.finish() | 1
}

/// `CLOCK_MONOTONIC` now, in nanoseconds: one clock for every process on the host, so that
/// stamps taken in two processes can be subtracted.
#[inline]
pub fn monotonic_ns() -> i64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec * 1_000_000_000 + ts.tv_nsec
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_clock_moves_forward() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(a > 0 && b >= a);
    }

    #[test]
    fn random_ids_are_odd_and_differ() {
        let (a, b) = (random_id(), random_id());
        assert!(a & 1 == 1 && b & 1 == 1);
        assert_ne!(a, b);
    }
}
