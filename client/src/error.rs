//! The errors of the buffer's operations: one enum per operation, each variant documented with
//! when it happens and carrying the data to act on (which frame, which stamps). Messages live
//! only in `Display`; nothing is formatted until an error is shown.

use std::fmt;

use thiserror::Error;

use crate::frame::FrameIdError;
use crate::time::Stamp;

/// Which way a requested stamp falls outside what a link holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Extrapolation {
    /// Before the oldest sample.
    Past,
    /// After the newest sample.
    Future,
    /// The link holds a single sample, at another stamp.
    SingleSample,
}

/// Why a [lookup](crate::TransformSource::lookup) (or a lookup through the daemon) failed.
#[derive(Clone, Debug, PartialEq)]
pub enum LookupError {
    /// A frame id in the request is not valid (empty, too long, leading '/', whitespace...).
    InvalidFrame {
        /// The id as given.
        frame: String,
        /// What is wrong with it.
        reason: FrameIdError,
    },
    /// A frame id is valid but no transform has ever named it.
    UnknownFrame {
        /// The unknown frame.
        frame: String,
    },
    /// Both frames exist but lie in different trees: no chain of links joins them.
    NotConnected {
        /// The requested target frame.
        target: String,
        /// The requested source frame.
        source: String,
        /// The root of the target's tree.
        target_root: String,
        /// The root of the source's tree.
        source_root: String,
    },
    /// A link on the path has no data at the requested time, and frametree never extrapolates.
    Extrapolation {
        /// The child frame of the link that lacks data.
        child: String,
        /// That link's parent frame (of its newest sample).
        parent: String,
        /// Before, after, or beside the single sample.
        kind: Extrapolation,
        /// The stamp the lookup needed.
        requested: Stamp,
        /// The oldest stamp the link holds.
        oldest: Stamp,
        /// The newest stamp the link holds.
        newest: Stamp,
    },
    /// The parents recorded at the requested time form a loop (possible only through
    /// out-of-order history: inserts refuse loops over the newest parents).
    Loop {
        /// A frame on the loop.
        frame: String,
        /// The stamp at which the loop exists.
        at: Stamp,
    },
}

impl fmt::Display for LookupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LookupError::InvalidFrame { frame, reason } => {
                write!(f, "frame id {frame:?} is not valid: {reason}")
            }
            LookupError::UnknownFrame { frame } => {
                write!(f, "frame {frame:?} does not exist (no transform names it)")
            }
            LookupError::NotConnected { target, source, target_root, source_root } => write!(
                f,
                "frames {target:?} and {source:?} are not connected: {target:?} is in the tree of \
                 {target_root:?}, {source:?} in the tree of {source_root:?}"
            ),
            LookupError::Extrapolation { child, parent, kind, requested, oldest, newest } => {
                write!(f, "no data for {parent:?} -> {child:?} at {requested}: ")?;
                match kind {
                    Extrapolation::Past => {
                        write!(f, "that is before the oldest sample ({oldest}; newest {newest})")
                    }
                    Extrapolation::Future => {
                        write!(f, "that is after the newest sample ({newest}; oldest {oldest})")
                    }
                    Extrapolation::SingleSample => write!(f, "the link holds a single sample, at {oldest}"),
                }
            }
            LookupError::Loop { frame, at } => write!(f, "the parents of {frame:?} at {at} form a loop"),
        }
    }
}

impl std::error::Error for LookupError {}

/// Why [`Buffer::insert`](crate::Buffer::insert) or
/// [`Buffer::insert_static`](crate::Buffer::insert_static) refused a transform. A refused insert
/// changes nothing.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum InsertError {
    /// The parent or child id is not valid.
    #[error("frame id {frame:?} is not valid: {reason}")]
    InvalidFrame {
        /// The id as given.
        frame: String,
        /// What is wrong with it.
        reason: FrameIdError,
    },
    /// Parent and child are the same frame.
    #[error("a transform from {frame:?} to itself is not a link")]
    SelfTransform {
        /// The frame named twice.
        frame: String,
    },
    /// The transform holds a NaN or an infinite number.
    #[error("the transform {parent:?} -> {child:?} holds a NaN or infinite number")]
    NonFinite {
        /// Its parent frame.
        parent: String,
        /// Its child frame.
        child: String,
    },
    /// The stamp is older than the link's newest sample minus the cache duration.
    #[error(
        "the sample of {parent:?} -> {child:?} at {stamp} is older than the cache keeps \
         (oldest kept: {oldest_allowed})"
    )]
    TooOld {
        /// Its parent frame.
        parent: String,
        /// Its child frame.
        child: String,
        /// The refused stamp.
        stamp: Stamp,
        /// The oldest stamp the link accepts now.
        oldest_allowed: Stamp,
    },
    /// The transform names a new frame, but the tree holds as many frames as it may (the
    /// daemon's `--max-frames`, the size of its shared-memory mirror).
    #[error(
        "no room for frame {frame:?}: the tree holds its limit of {limit} frames (a daemon's limit is `frametree serve --max-frames N`)"
    )]
    TooManyFrames {
        /// The new frame that did not fit.
        frame: String,
        /// The most frames the tree holds.
        limit: usize,
    },
    /// Making `parent` the parent of `child` would close a loop over the newest parents.
    #[error(
        "making {parent:?} the parent of {child:?} would close a loop ({child:?} is an ancestor of {parent:?})"
    )]
    Loop {
        /// The proposed parent.
        parent: String,
        /// The child.
        child: String,
    },
}
