//! [`Sink`]: a second home a [`Buffer`](super::Buffer) copies every accepted change into,
//! under its writer lock: fixed-capacity links laid out in a region (the daemon's
//! shared-memory mirror). Defined here so that the buffer never sees how the region is made.

use super::cache::FixedLink;
use crate::frame::FrameId;

/// Fixed-capacity storage for frame names and links, written by one buffer.
pub(crate) trait Sink: Send + Sync {
    /// The most frames it holds.
    fn max_frames(&self) -> usize;
    /// The most samples one link holds (its ring's capacity).
    fn max_samples(&self) -> usize;
    /// Names frame `id` (ids come in order, each once, below [`Sink::max_frames`]) and
    /// publishes it before any link can name it.
    fn add_frame(&self, id: FrameId, name: &str);
    /// The link of frame `id` (an id already added).
    fn link(&self, id: FrameId) -> FixedLink<'_>;
    /// How many links' histories may name two parents, after a change (the buffer's count).
    fn set_mixed_links(&self, count: u64);
    /// Called after each change: readers may count changes.
    fn changed(&self);
}
