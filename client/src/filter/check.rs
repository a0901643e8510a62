//! Whether one message's transforms can be looked up now: the pure rule of the
//! [`MessageFilter`](super::MessageFilter), over any [`TransformSource`].

use std::time::Duration;

use super::reason::FailureReason;
use crate::error::{Extrapolation, LookupError};
use crate::frame::FrameName;
use crate::source::TransformSource;
use crate::stamped::StampedTransform;
use crate::time::{At, Stamp};

/// What to do with a message now.
#[derive(Debug)]
pub(crate) enum Check {
    /// Every target's transform, in the order of the targets.
    Ready(Vec<StampedTransform>),
    /// Not answerable yet. `later_too`: neither is a later message of the same frame (the data
    /// ends before the stamp, a frame is not known yet, the source cannot be read).
    Wait { later_too: bool },
    /// Never answerable.
    Fail(FailureReason),
}

/// The check of a message of `frame` at `stamp` against every target: each must be answerable
/// at `stamp`, and (with a tolerance) the data must reach `stamp + tolerance`.
pub(crate) fn check<S: TransformSource + ?Sized>(
    source: &S,
    targets: &[FrameName],
    frame: &str,
    stamp: Stamp,
    tolerance: Duration,
) -> Check {
    if frame.is_empty() {
        return Check::Fail(FailureReason::EmptyFrameId);
    }
    let mut transforms = Vec::with_capacity(targets.len());
    for target in targets {
        if !tolerance.is_zero()
            && let Err(e) = source.lookup(target, frame, At::Stamp(stamp.saturating_add(tolerance)))
        {
            return not_ready(S::lookup_error(&e));
        }
        match source.lookup(target, frame, At::Stamp(stamp)) {
            Ok(t) => transforms.push(t),
            Err(e) => return not_ready(S::lookup_error(&e)),
        }
    }
    Check::Ready(transforms)
}

/// What a failed lookup (with the buffer's error inside, if it was one) means for the message.
fn not_ready(error: Option<&LookupError>) -> Check {
    match error {
        Some(LookupError::Extrapolation { kind: Extrapolation::Past, .. }) => {
            Check::Fail(FailureReason::OutTheBack)
        }
        Some(LookupError::InvalidFrame { .. }) => Check::Fail(FailureReason::InvalidFrameId),
        Some(LookupError::Loop { .. }) => Check::Wait { later_too: false },
        // The future, an unknown frame, another tree, or a source that cannot be read now.
        _ => Check::Wait { later_too: true },
    }
}
