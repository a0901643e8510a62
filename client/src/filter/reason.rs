//! Why a [`MessageFilter`](super::MessageFilter) gave a message up ([`FailureReason`], tf2's
//! `FilterFailureReason` with planar names), the given-up message itself ([`Failure`]), and the
//! filter's counters ([`FilterCounters`]).

use std::fmt;

use crate::frame::FrameName;
use crate::time::Stamp;

/// Why a message was given up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FailureReason {
    /// More than `queue_size` messages waited: the oldest waiting one was dropped.
    QueueFull,
    /// The message is older than what the source still holds for its path: it can never be
    /// answered.
    OutTheBack,
    /// Its transform did not become available within the filter's timeout.
    NoTransform,
    /// The message named no frame.
    EmptyFrameId,
    /// The message's frame id can never be valid (whitespace, a leading '/', too long...).
    InvalidFrameId,
}

impl FailureReason {
    /// Every reason, in the order of [`FilterCounters`]' fields.
    pub const ALL: [FailureReason; 5] = [
        FailureReason::QueueFull,
        FailureReason::OutTheBack,
        FailureReason::NoTransform,
        FailureReason::EmptyFrameId,
        FailureReason::InvalidFrameId,
    ];

    /// The reason's name: `queue_full`, `out_the_back`, `no_transform`, `empty_frame_id`,
    /// `invalid_frame_id`.
    ///
    /// ```
    /// use frametree::FailureReason;
    /// assert_eq!(FailureReason::OutTheBack.as_str(), "out_the_back");
    /// ```
    pub fn as_str(self) -> &'static str {
        match self {
            FailureReason::QueueFull => "queue_full",
            FailureReason::OutTheBack => "out_the_back",
            FailureReason::NoTransform => "no_transform",
            FailureReason::EmptyFrameId => "empty_frame_id",
            FailureReason::InvalidFrameId => "invalid_frame_id",
        }
    }
}

impl fmt::Display for FailureReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A message the filter gave up, with what it was added with.
#[derive(Clone, Debug, PartialEq)]
pub struct Failure<M> {
    /// The message.
    pub message: M,
    /// Its frame id.
    pub frame_id: FrameName,
    /// Its stamp.
    pub stamp: Stamp,
    /// Why it was given up.
    pub reason: FailureReason,
}

/// What a filter did with the messages added to it, since it was made.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FilterCounters {
    /// Messages added.
    pub added: u64,
    /// Messages handed back with their transforms.
    pub passed: u64,
    /// Given up: [`FailureReason::QueueFull`].
    pub queue_full: u64,
    /// Given up: [`FailureReason::OutTheBack`].
    pub out_the_back: u64,
    /// Given up: [`FailureReason::NoTransform`].
    pub no_transform: u64,
    /// Given up: [`FailureReason::EmptyFrameId`].
    pub empty_frame_id: u64,
    /// Given up: [`FailureReason::InvalidFrameId`].
    pub invalid_frame_id: u64,
    /// Failures not kept for [`MessageFilter::failures`](super::MessageFilter::failures)
    /// because more than its capacity were not collected (they are still counted above).
    pub failures_not_kept: u64,
}

impl FilterCounters {
    /// The counter of `reason`.
    pub fn of(&self, reason: FailureReason) -> u64 {
        match reason {
            FailureReason::QueueFull => self.queue_full,
            FailureReason::OutTheBack => self.out_the_back,
            FailureReason::NoTransform => self.no_transform,
            FailureReason::EmptyFrameId => self.empty_frame_id,
            FailureReason::InvalidFrameId => self.invalid_frame_id,
        }
    }

    pub(crate) fn count(&mut self, reason: FailureReason) {
        let counter = match reason {
            FailureReason::QueueFull => &mut self.queue_full,
            FailureReason::OutTheBack => &mut self.out_the_back,
            FailureReason::NoTransform => &mut self.no_transform,
            FailureReason::EmptyFrameId => &mut self.empty_frame_id,
            FailureReason::InvalidFrameId => &mut self.invalid_frame_id,
        };
        *counter += 1;
    }

    /// Messages given up, for any reason.
    pub fn failed(&self) -> u64 {
        FailureReason::ALL.iter().map(|r| self.of(*r)).sum()
    }
}
