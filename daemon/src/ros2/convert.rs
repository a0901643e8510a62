//! Pure conversions between ROS 2's `TransformStamped` and frametree's `StampedTransform`:
//! names as tf2 reads them (leading `/` stripped), stamps, and the planar rule of
//! [`crate::planar`]. No transport here, so every rule is unit-tested.

use frametree::{FrameIdError, Stamp, StampedTransform};
use ros2_client::builtin_interfaces::Time;

use super::msgs::{Header, Quaternion, Transform, TransformStamped, Vector3};
use crate::planar::{self, Planar, PlanarError};

/// Why a ROS transform was not taken.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// Not a planar rigid transform.
    #[error(transparent)]
    Planar(#[from] PlanarError),
    /// A frame name frametree cannot hold (after the leading `/` is stripped).
    #[error("frame {frame:?}: {reason}")]
    BadFrame {
        /// The name as received.
        frame: String,
        /// Why it is invalid.
        reason: FrameIdError,
    },
}

impl Refusal {
    /// A short name of the kind of refusal, for counters and "once per link" reports.
    pub fn kind(&self) -> &'static str {
        match self {
            Refusal::Planar(PlanarError::Tilted { .. }) => "tilted",
            Refusal::Planar(PlanarError::NotRigid { .. }) => "not_rigid",
            Refusal::BadFrame { .. } => "bad_frame",
        }
    }
}

/// A frame name as tf2 reads it: without a leading `/`.
pub fn frame_name(ros: &str) -> &str {
    ros.strip_prefix('/').unwrap_or(ros)
}

/// The frametree transform a ROS `TransformStamped` stands for.
///
/// # Errors
/// [`Refusal::Planar`] (see [`planar::to_se2`]) and [`Refusal::BadFrame`].
pub fn from_ros(msg: &TransformStamped, planar: Planar) -> Result<StampedTransform, Refusal> {
    let (parent, child) = (frame_name(&msg.header.frame_id), frame_name(&msg.child_frame_id));
    for (given, frame) in [(&msg.header.frame_id, parent), (&msg.child_frame_id, child)] {
        frametree::frame::validate(frame)
            .map_err(|reason| Refusal::BadFrame { frame: given.clone(), reason })?;
    }
    let Transform { translation: Vector3 { x, y, z }, rotation: q } = msg.transform;
    let value = planar::to_se2([x, y, z], [q.x, q.y, q.z, q.w], planar)?;
    Ok(StampedTransform::new(parent, child, Stamp::from_nanos(msg.header.stamp.to_nanos()), value))
}

/// `t` with `prefix` before both frame names (ROS' `odom` becomes frametree's
/// `robot1/odom`), checked again: the longer name may not fit.
///
/// # Errors
/// [`Refusal::BadFrame`].
pub fn with_prefix(t: StampedTransform, prefix: &str) -> Result<StampedTransform, Refusal> {
    if prefix.is_empty() {
        return Ok(t);
    }
    let (parent, child) = (format!("{prefix}{}", t.parent), format!("{prefix}{}", t.child));
    for frame in [&parent, &child] {
        frametree::frame::validate(frame)
            .map_err(|reason| Refusal::BadFrame { frame: frame.clone(), reason })?;
    }
    Ok(StampedTransform::new(&parent, &child, t.stamp, t.transform))
}

/// A frametree link as it goes out with `prefix`: only a link whose child has the prefix
/// goes, without it (and without it on the parent, where the parent has it too).
pub fn without_prefix(t: StampedTransform, prefix: &str) -> Option<StampedTransform> {
    if prefix.is_empty() {
        return Some(t);
    }
    let child = t.child.strip_prefix(prefix).filter(|c| !c.is_empty())?;
    let parent = t.parent.strip_prefix(prefix).filter(|p| !p.is_empty()).unwrap_or(&t.parent);
    Some(StampedTransform::new(parent, child, t.stamp, t.transform))
}

/// The ROS `TransformStamped` of a frametree link (z = 0, a rotation about z).
pub fn to_ros(t: &StampedTransform) -> TransformStamped {
    let half = t.transform.theta() / 2.0;
    TransformStamped {
        header: Header { stamp: Time::from_nanos(t.stamp.as_nanos()), frame_id: t.parent.to_string() },
        child_frame_id: t.child.to_string(),
        transform: Transform {
            translation: Vector3 { x: t.transform.x(), y: t.transform.y(), z: 0.0 },
            rotation: Quaternion { x: 0.0, y: 0.0, z: half.sin(), w: half.cos() },
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::Se2;

    fn msg(parent: &str, child: &str, rpy: [f64; 3]) -> TransformStamped {
        let [x, y, z, w] = planar::quaternion(rpy);
        TransformStamped {
            header: Header { stamp: Time::new(12, 500), frame_id: parent.to_owned() },
            child_frame_id: child.to_owned(),
            transform: Transform {
                translation: Vector3 { x: 0.5, y: -0.25, z: 0.3 },
                rotation: Quaternion { x, y, z, w },
            },
        }
    }

    #[test]
    fn leading_slashes_are_stripped_and_bad_names_refused() {
        let t = from_ros(&msg("/odom", "base_link", [0.0; 3]), Planar::default()).expect("valid");
        assert_eq!((t.parent.as_str(), t.child.as_str()), ("odom", "base_link"));
        assert_eq!(t.stamp, Stamp::from_nanos(12_000_000_500));
        let bad = from_ros(&msg("", "base", [0.0; 3]), Planar::default()).unwrap_err();
        assert_eq!(bad.kind(), "bad_frame");
        let tilted = from_ros(&msg("odom", "cam", [0.0, 0.4, 0.0]), Planar::default()).unwrap_err();
        assert_eq!(tilted.kind(), "tilted");
    }

    #[test]
    fn a_prefix_goes_on_coming_in_and_off_going_out() {
        let t = StampedTransform::new("odom", "base_link", Stamp::ZERO, Se2::new(1.0, 0.0, 0.0));
        let inside = with_prefix(t, "robot1/").unwrap();
        assert_eq!((inside.parent.as_str(), inside.child.as_str()), ("robot1/odom", "robot1/base_link"));
        let out = without_prefix(inside, "robot1/").unwrap();
        assert_eq!((out.parent.as_str(), out.child.as_str()), ("odom", "base_link"));
        // A global parent stays as it is; another robot's links do not go out.
        let map = StampedTransform::new("map", "robot1/odom", Stamp::ZERO, Se2::identity());
        assert_eq!(without_prefix(map, "robot1/").unwrap().parent, "map");
        let other = StampedTransform::new("map", "robot2/odom", Stamp::ZERO, Se2::identity());
        assert!(without_prefix(other, "robot1/").is_none());
        let long =
            StampedTransform::new("a", &"b".repeat(frametree::MAX_FRAME_LEN), Stamp::ZERO, Se2::identity());
        assert_eq!(with_prefix(long, "robot1/").unwrap_err().kind(), "bad_frame");
    }

    #[test]
    fn out_and_back_is_the_same_link() {
        let t =
            StampedTransform::new("map", "odom", Stamp::from_nanos(-1_500_000_000), Se2::new(1.0, 2.0, -2.5));
        let back = from_ros(&to_ros(&t), Planar::default()).expect("planar");
        assert_eq!((back.parent, back.child, back.stamp), (t.parent, t.child, t.stamp));
        assert!(back.transform.approx_eq(&t.transform, 1e-12));
    }
}
