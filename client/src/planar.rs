//! The planar rule, for transforms that arrive in 3-D (ROS 2's `/tf`, a URDF's joints): z is
//! dropped (a laser 0.3 m above the base is normal), and a rotation that rolls or pitches out
//! of the plane by more than a tolerance is refused, unless the caller asked to keep its yaw
//! (the heading of its x axis in the plane).

use crate::Se2;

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

/// Why a 3-D transform is not a planar one.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum PlanarError {
    /// The rotation leaves the plane by more than the tolerance.
    #[error(
        "tilted out of the plane: roll {:.6} rad, pitch {:.6} rad (tolerance {tolerance} rad; --project keeps the yaw)",
        shown(*roll), shown(*pitch)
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
}

/// An angle as printed: what rounds to zero is shown as 0, not -0.
fn shown(rad: f64) -> f64 {
    if rad.abs() < 5e-7 { 0.0 } else { rad }
}

/// A unit quaternion as (x, y, z, w).
pub type Quat = [f64; 4];

/// Roll, pitch and yaw (radians; rotations about the fixed x, y, z axes in that order, as
/// URDF's `rpy` and tf2's `getRPY`) of a unit quaternion.
pub fn roll_pitch_yaw(q: Quat) -> [f64; 3] {
    let [x, y, z, w] = q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw]
}

/// The quaternion of roll, pitch and yaw (the inverse of [`roll_pitch_yaw`]).
pub fn quaternion(rpy: [f64; 3]) -> Quat {
    let [r, p, y] = rpy.map(|a| a / 2.0);
    let (cr, sr, cp, sp, cy, sy) = (r.cos(), r.sin(), p.cos(), p.sin(), y.cos(), y.sin());
    [
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ]
}

/// The planar `parent_from_child` of a 3-D one: translation `xyz`, rotation `q` (normalised
/// here; any length but zero is taken).
///
/// ```
/// use frametree::planar::{Planar, quaternion, to_se2};
/// use std::f64::consts::FRAC_PI_2;
/// // A laser 0.3 m up, turned a quarter to the left: planar, z dropped.
/// let se2 = to_se2([1.0, 2.0, 0.3], quaternion([0.0, 0.0, FRAC_PI_2]), Planar::default())?;
/// assert!(se2.approx_eq(&frametree::Se2::new(1.0, 2.0, FRAC_PI_2), 1e-12));
/// // A camera pitched down: refused, unless its yaw is to be kept.
/// assert!(to_se2([0.0; 3], quaternion([0.0, 0.5, 0.0]), Planar::default()).is_err());
/// # Ok::<(), frametree::planar::PlanarError>(())
/// ```
///
/// # Errors
/// [`PlanarError::NotRigid`] for non-finite numbers, [`PlanarError::Tilted`] for a rotation
/// out of the plane (unless `planar.project`).
pub fn to_se2(xyz: [f64; 3], q: Quat, planar: Planar) -> Result<Se2, PlanarError> {
    if !xyz.iter().all(|v| v.is_finite()) {
        return Err(PlanarError::NotRigid { what: "translation" });
    }
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !n.is_finite() || n < 1e-9 {
        return Err(PlanarError::NotRigid { what: "rotation (zero length or not finite)" });
    }
    let [roll, pitch, yaw] = roll_pitch_yaw(q.map(|v| v / n));
    if !planar.project && (roll.abs() > planar.tolerance || pitch.abs() > planar.tolerance) {
        return Err(PlanarError::Tilted { roll, pitch, tolerance: planar.tolerance });
    }
    Ok(Se2::new(xyz[0], xyz[1], yaw))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roll_pitch_yaw_round_trips() {
        for rpy in [[0.0, 0.0, 3.0], [0.1, -0.2, -3.1], [-0.3, 0.4, 1.0]] {
            let back = roll_pitch_yaw(quaternion(rpy));
            assert!(rpy.iter().zip(back).all(|(a, b)| (a - b).abs() < 1e-12), "{rpy:?} -> {back:?}");
        }
    }

    #[test]
    fn z_is_dropped_and_yaw_kept_at_the_seam() {
        let pi = std::f64::consts::PI;
        let se2 = to_se2([0.5, -0.25, 0.3], quaternion([0.0, 0.0, pi]), Planar::default()).expect("planar");
        assert!(se2.approx_eq(&Se2::new(0.5, -0.25, pi), 1e-12));
    }

    #[test]
    fn tilts_beyond_the_tolerance_are_refused_with_the_numbers() {
        match to_se2([0.0; 3], quaternion([0.0, 0.5, 0.2]), Planar::default()) {
            Err(PlanarError::Tilted { roll, pitch, tolerance }) => {
                assert!(roll.abs() < 1e-12 && (pitch - 0.5).abs() < 1e-12 && tolerance == 1e-3);
            }
            other => panic!("expected a tilt refusal, got {other:?}"),
        }
        assert!(to_se2([0.0; 3], quaternion([5e-4, -5e-4, 0.2]), Planar::default()).is_ok());
        let kept =
            to_se2([0.0; 3], quaternion([0.0, 0.5, 0.2]), Planar { project: true, ..Planar::default() })
                .expect("projected");
        assert!((kept.theta() - 0.2).abs() < 1e-12);
    }

    #[test]
    fn broken_numbers_are_refused_and_long_quaternions_normalised() {
        let err = |xyz, q| matches!(to_se2(xyz, q, Planar::default()), Err(PlanarError::NotRigid { .. }));
        assert!(err([0.0; 3], [0.0; 4]));
        assert!(err([f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]));
        assert!(err([0.0; 3], [0.0, 0.0, f64::INFINITY, 1.0]));
        assert!(to_se2([0.0; 3], [0.0, 0.0, 0.0, 2.0], Planar::default()).is_ok());
    }
}
