//! [`TransformSource`]: what the in-process [`Buffer`] and the daemon's
//! [`Client`](crate::ipc::Client) have in common, so code can be written once against either.

use crate::buffer::Buffer;
use crate::error::LookupError;
use crate::stamped::StampedTransform;
use crate::time::At;

/// Something that answers lookups in a frame tree.
///
/// ```
/// use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource};
/// fn laser_in_map<S: TransformSource>(source: &S) -> Result<Se2, S::Error> {
///     Ok(source.lookup("map", "laser", At::Latest)?.transform)
/// }
/// let buffer = Buffer::new();
/// buffer.insert_static(StampedTransform::new("map", "laser", Stamp::ZERO, Se2::new(1.0, 2.0, 0.0))).unwrap();
/// assert_eq!(laser_in_map(&buffer).unwrap(), Se2::new(1.0, 2.0, 0.0));
/// ```
pub trait TransformSource {
    /// The error of a call: [`LookupError`] in process, `ClientError` (which wraps it) over IPC.
    type Error: std::error::Error + From<LookupError>;

    /// `target_from_source` at `at`.
    fn lookup(&self, target: &str, source: &str, at: At) -> Result<StampedTransform, Self::Error>;

    /// tf2's time-travel lookup through `fixed`.
    fn lookup_between(
        &self,
        target: &str,
        target_at: At,
        source: &str,
        source_at: At,
        fixed: &str,
    ) -> Result<StampedTransform, Self::Error>;

    /// Whether `lookup` would succeed now.
    fn can_lookup(&self, target: &str, source: &str, at: At) -> Result<bool, Self::Error>;

    /// The frames in the tree, sorted.
    fn frames(&self) -> Result<Vec<String>, Self::Error>;
}

impl TransformSource for Buffer {
    type Error = LookupError;

    fn lookup(&self, target: &str, source: &str, at: At) -> Result<StampedTransform, LookupError> {
        Buffer::lookup(self, target, source, at)
    }

    fn lookup_between(
        &self,
        target: &str,
        target_at: At,
        source: &str,
        source_at: At,
        fixed: &str,
    ) -> Result<StampedTransform, LookupError> {
        Buffer::lookup_between(self, target, target_at, source, source_at, fixed)
    }

    fn can_lookup(&self, target: &str, source: &str, at: At) -> Result<bool, LookupError> {
        Ok(Buffer::can_lookup(self, target, source, at))
    }

    fn frames(&self) -> Result<Vec<String>, LookupError> {
        Ok(Buffer::frames(self))
    }
}
