//! Pure conversions between ROS 2's 3-D transforms and frametree's planar ones, with the planar
//! check: z is dropped (a laser 0.3 m above the base is normal), a rotation that tilts out of
//! the plane (roll or pitch beyond a tolerance) is refused unless the caller asked to keep its
//! yaw. No transport here, so every rule is unit-tested.

use frametree::{Se2, Stamp, StampedTransform};
use ros2_client::builtin_interfaces::Time;

use super::msgs::{Header, Quaternion, Transform, TransformStamped, Vector3};

/// How strictly a 3-D rotation must lie in the plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Planar {
    /// The largest |roll| and |pitch| accepted, radians.
    pub tolerance: f64,
    /// Keep the yaw of a rotation tilted beyond the tolerance instead of refusing it.
    pub project: bool,
}

impl Default for Planar {
    fn default() -> Planar {
        Planar { tolerance: 1e-3, project: false }
    }
}

/// Why a ROS transform was not taken.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// The rotation leaves the plane by more than the tolerance.
    #[error(
        "tilted out of the plane: roll {roll:.6} rad, pitch {pitch:.6} rad (tolerance {tolerance} rad; --project keeps the yaw)"
    )]
    Tilted {
        /// Roll, radians.
        roll: f64,
        /// Pitch, radians.
        pitch: f64,
        /// The tolerance in force.
        tolerance: f64,
    },
    /// A number is NaN or infinite, or the quaternion has no length.
    #[error("not a rigid transform: {what}")]
    NotRigid {
        /// Which part.
        what: &'static str,
    },
    /// A frame name frametree cannot hold (after the leading `/` is stripped).
    #[error("frame {frame:?}: {reason}")]
    BadFrame {
        /// The name as received.
        frame: String,
        /// Why it is invalid.
        reason: frametree::FrameIdError,
    },
}

impl Refusal {
    /// A short name of the kind of refusal, for counters.
    pub fn kind(&self) -> &'static str {
        match self {
            Refusal::Tilted { .. } => "tilted",
            Refusal::NotRigid { .. } => "not_rigid",
            Refusal::BadFrame { .. } => "bad_frame",
        }
    }
}

/// A frame name as tf2 reads it: without a leading `/`.
pub fn frame_name(ros: &str) -> &str {
    ros.strip_prefix('/').unwrap_or(ros)
}

/// Roll, pitch and yaw (radians, ZYX order) of a unit quaternion.
pub fn roll_pitch_yaw(q: &Quaternion) -> (f64, f64, f64) {
    let Quaternion { x, y, z, w } = *q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    (roll, pitch, yaw)
}

fn normalised(q: &Quaternion) -> Result<Quaternion, Refusal> {
    let n = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    if !n.is_finite() || n < 1e-9 {
        return Err(Refusal::NotRigid { what: "rotation quaternion (zero length or not finite)" });
    }
    Ok(Quaternion { x: q.x / n, y: q.y / n, z: q.z / n, w: q.w / n })
}

/// The planar `parent_from_child` of a ROS transform.
///
/// ```
/// use frametree_daemon::ros2::msgs::{Quaternion, Transform, Vector3};
/// use frametree_daemon::ros2::planar::{Planar, to_se2};
/// let half = std::f64::consts::FRAC_PI_4; // a quarter turn about z
/// let t = Transform {
///     translation: Vector3 { x: 1.0, y: 2.0, z: 0.3 },
///     rotation: Quaternion { x: 0.0, y: 0.0, z: half.sin(), w: half.cos() },
/// };
/// let se2 = to_se2(&t, Planar::default()).unwrap();
/// assert!(se2.approx_eq(&frametree::Se2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2), 1e-12));
/// ```
///
/// # Errors
/// [`Refusal::NotRigid`] for non-finite numbers, [`Refusal::Tilted`] for a rotation out of the
/// plane (unless `planar.project`).
pub fn to_se2(t: &Transform, planar: Planar) -> Result<Se2, Refusal> {
    let Vector3 { x, y, z } = t.translation;
    if !(x.is_finite() && y.is_finite() && z.is_finite()) {
        return Err(Refusal::NotRigid { what: "translation" });
    }
    let q = normalised(&t.rotation)?;
    let (roll, pitch, yaw) = roll_pitch_yaw(&q);
    if !planar.project && (roll.abs() > planar.tolerance || pitch.abs() > planar.tolerance) {
        return Err(Refusal::Tilted { roll, pitch, tolerance: planar.tolerance });
    }
    // A projected rotation keeps the heading of its x axis in the plane.
    Ok(Se2::new(x, y, yaw))
}

/// The frametree transform a ROS `TransformStamped` stands for.
///
/// # Errors
/// As [`to_se2`], and [`Refusal::BadFrame`] for a name frametree cannot hold.
pub fn from_ros(msg: &TransformStamped, planar: Planar) -> Result<StampedTransform, Refusal> {
    let (parent, child) = (frame_name(&msg.header.frame_id), frame_name(&msg.child_frame_id));
    for (given, frame) in [(&msg.header.frame_id, parent), (&msg.child_frame_id, child)] {
        frametree::frame::validate(frame)
            .map_err(|reason| Refusal::BadFrame { frame: given.clone(), reason })?;
    }
    let value = to_se2(&msg.transform, planar)?;
    Ok(StampedTransform::new(parent, child, Stamp::from_nanos(msg.header.stamp.to_nanos()), value))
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

    fn rpy_quaternion(roll: f64, pitch: f64, yaw: f64) -> Quaternion {
        let (cr, sr) = ((roll / 2.0).cos(), (roll / 2.0).sin());
        let (cp, sp) = ((pitch / 2.0).cos(), (pitch / 2.0).sin());
        let (cy, sy) = ((yaw / 2.0).cos(), (yaw / 2.0).sin());
        Quaternion {
            w: cr * cp * cy + sr * sp * sy,
            x: sr * cp * cy - cr * sp * sy,
            y: cr * sp * cy + sr * cp * sy,
            z: cr * cp * sy - sr * sp * cy,
        }
    }

    fn transform(z: f64, q: Quaternion) -> Transform {
        Transform { translation: Vector3 { x: 0.5, y: -0.25, z }, rotation: q }
    }

    #[test]
    fn roll_pitch_yaw_round_trips() {
        for (r, p, y) in [(0.0, 0.0, 3.0), (0.1, -0.2, -3.1), (-0.3, 0.4, 1.0)] {
            let (r2, p2, y2) = roll_pitch_yaw(&rpy_quaternion(r, p, y));
            assert!((r - r2).abs() < 1e-12 && (p - p2).abs() < 1e-12 && (y - y2).abs() < 1e-12);
        }
    }

    #[test]
    fn z_is_dropped_and_yaw_kept_at_the_seam() {
        let se2 = to_se2(&transform(0.3, rpy_quaternion(0.0, 0.0, std::f64::consts::PI)), Planar::default())
            .expect("planar");
        assert!(se2.approx_eq(&Se2::new(0.5, -0.25, std::f64::consts::PI), 1e-12));
    }

    #[test]
    fn tilts_beyond_the_tolerance_are_refused_with_the_numbers() {
        let tilted = transform(0.0, rpy_quaternion(0.0, 0.5, 0.2));
        match to_se2(&tilted, Planar::default()) {
            Err(Refusal::Tilted { roll, pitch, tolerance }) => {
                assert!(roll.abs() < 1e-12 && (pitch - 0.5).abs() < 1e-12 && tolerance == 1e-3);
            }
            other => panic!("expected a tilt refusal, got {other:?}"),
        }
        // Within the tolerance: taken.
        assert!(to_se2(&transform(0.0, rpy_quaternion(5e-4, -5e-4, 0.2)), Planar::default()).is_ok());
        // Projected: the yaw is kept.
        let kept = to_se2(&tilted, Planar { project: true, ..Planar::default() }).expect("projected");
        assert!((kept.theta() - 0.2).abs() < 1e-12);
    }

    #[test]
    fn broken_numbers_are_refused() {
        let zero = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 };
        assert!(matches!(to_se2(&transform(0.0, zero), Planar::default()), Err(Refusal::NotRigid { .. })));
        let nan = transform(f64::NAN, rpy_quaternion(0.0, 0.0, 0.0));
        assert!(matches!(to_se2(&nan, Planar::default()), Err(Refusal::NotRigid { .. })));
        // An unnormalised quaternion is normalised, not refused.
        let long = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 2.0 };
        assert!(to_se2(&transform(0.0, long), Planar::default()).is_ok());
    }

    #[test]
    fn leading_slashes_are_stripped_and_bad_names_refused() {
        let msg = |parent: &str, child: &str| TransformStamped {
            header: Header { stamp: Time::new(12, 500), frame_id: parent.to_owned() },
            child_frame_id: child.to_owned(),
            transform: transform(0.0, rpy_quaternion(0.0, 0.0, 0.0)),
        };
        let t = from_ros(&msg("/odom", "base_link"), Planar::default()).expect("valid");
        assert_eq!((t.parent.as_str(), t.child.as_str()), ("odom", "base_link"));
        assert_eq!(t.stamp, Stamp::from_nanos(12_000_000_500));
        assert!(matches!(from_ros(&msg("", "base"), Planar::default()), Err(Refusal::BadFrame { .. })));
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
