//! [`StampedTransform`]: a transform between two named frames at a stamp, what publishers
//! insert and what lookups return.

use crate::error::InsertError;
use crate::frame::{self, FrameName};
use crate::se2::Se2;
use crate::time::Stamp;

/// `parent_from_child` at `stamp`: the pose of `child` expressed in `parent`.
///
/// Names are copied into fixed-capacity [`FrameName`]s, so building and returning one never
/// allocates for valid ids. [`StampedTransform::new`] never panics: names are checked when the
/// transform is inserted.
///
/// ```
/// use frametree::{Se2, Stamp, StampedTransform};
/// let t = StampedTransform::new("odom", "base_link", Stamp::from_nanos(5), Se2::new(1.0, 0.0, 0.0));
/// assert!(t.parent == "odom" && t.child == "base_link");
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct StampedTransform {
    /// The frame the transform maps into (for a lookup: the target).
    pub parent: FrameName,
    /// The frame the transform maps from (for a lookup: the source).
    pub child: FrameName,
    /// When the transform holds (for a lookup: the time actually used).
    pub stamp: Stamp,
    /// `parent_from_child`.
    pub transform: Se2,
}

impl StampedTransform {
    /// `parent_from_child = transform` at `stamp`.
    pub fn new(parent: &str, child: &str, stamp: Stamp, transform: Se2) -> StampedTransform {
        StampedTransform { parent: FrameName::new(parent), child: FrameName::new(child), stamp, transform }
    }

    /// The same transform seen the other way: `child_from_parent`.
    ///
    /// ```
    /// use frametree::{Se2, Stamp, StampedTransform};
    /// let t = StampedTransform::new("a", "b", Stamp::ZERO, Se2::new(1.0, 2.0, 0.3));
    /// let back = t.inverse();
    /// assert!(back.parent == "b" && back.child == "a");
    /// assert!((back.transform * t.transform).approx_eq(&Se2::identity(), 1e-12));
    /// ```
    pub fn inverse(&self) -> StampedTransform {
        StampedTransform {
            parent: self.child.clone(),
            child: self.parent.clone(),
            stamp: self.stamp,
            transform: self.transform.inverse(),
        }
    }

    /// The checks an insert makes before it looks at the tree: valid frame ids, two different
    /// frames, finite numbers.
    ///
    /// ```
    /// use frametree::{InsertError, Se2, Stamp, StampedTransform};
    /// let t = StampedTransform::new("a", "a", Stamp::ZERO, Se2::identity());
    /// assert!(matches!(t.check(), Err(InsertError::SelfTransform { .. })));
    /// ```
    ///
    /// # Errors
    /// [`InsertError::InvalidFrame`], [`InsertError::SelfTransform`], [`InsertError::NonFinite`].
    pub fn check(&self) -> Result<(), InsertError> {
        for name in [&self.parent, &self.child] {
            frame::validate(name)
                .map_err(|reason| InsertError::InvalidFrame { frame: name.to_string(), reason })?;
        }
        if self.parent == self.child {
            return Err(InsertError::SelfTransform { frame: self.child.to_string() });
        }
        if !self.transform.is_finite() {
            return Err(InsertError::NonFinite {
                parent: self.parent.to_string(),
                child: self.child.to_string(),
            });
        }
        Ok(())
    }
}
