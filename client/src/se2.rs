//! Rigid motions of the plane, SE(2): the value every link of the frame tree holds.
//!
//! An [`Se2`] is the homogeneous matrix `[[R, d], [0, 1]]` of a rotation `R` in SO(2) and a
//! translation `d`. The rotation is stored as a unit complex number `(cos θ, sin θ)` (nalgebra's
//! [`UnitComplex`]), never as a bare angle, so there is no seam at ±π; [`Se2::theta`] lies in
//! (-π, π].
//!
//! # Notation
//! Name values `a_from_b`: the pose of frame `b` expressed in frame `a`, the matrix that maps
//! coordinates in `b` to coordinates in `a`. Then composition reads right,
//! `a_from_c = a_from_b * b_from_c`, and `b_from_a = a_from_b.inverse()`, which is
//! `[[Rᵀ, -Rᵀd], [0, 1]]`.
//!
//! ```
//! use frametree::Se2;
//! let a_from_b = Se2::new(1.0, 2.0, 0.5);
//! let b_from_c = Se2::new(-3.0, 0.5, 3.0);
//! let a_from_c = a_from_b * b_from_c;
//! assert!((a_from_c.inverse() * a_from_c).approx_eq(&Se2::identity(), 1e-12));
//! assert!((a_from_b * a_from_b.inverse()).approx_eq(&Se2::identity(), 1e-12));
//! assert!((a_from_c.to_matrix() - a_from_b.to_matrix() * b_from_c.to_matrix()).norm() < 1e-12);
//! ```
//!
//! The angle θ is also kept beside the rotation (both are updated by every operation), so that
//! [`Se2::theta`], interpolation and composition never need `atan2`: lookups through a chain of
//! interpolated links do no library trigonometry for the small turns between samples. The two
//! cannot drift apart: no public constructor takes both, and every operation computes the new
//! angle from the old ones by the same arithmetic that turns the rotation (the property test
//! `prop_theta_matches_the_rotation` in `tests/se2_laws.rs` checks it over long chains).
//!
//! # Interpolation
//! [`Se2::interpolate`] is what tf2 does: the translation moves on the straight line between
//! the two values and the rotation turns along the shortest arc. [`Se2::interpolate_geodesic`]
//! instead follows the constant-twist screw motion between them (`a * exp(s · log(a⁻¹ b))`),
//! the path a robot driving a constant (v, ω) takes.

use std::f64::consts::{PI, TAU};
use std::fmt;
use std::ops::Mul;

use nalgebra::{Isometry2, Matrix3, Point2, Translation2, UnitComplex, Vector2, Vector3};

/// A rigid motion of the plane: a rotation followed by a translation.
///
/// `Copy`, 40 bytes. Equality is exact (compare with [`Se2::approx_eq`] after arithmetic).
#[derive(Clone, Copy, PartialEq)]
pub struct Se2 {
    iso: Isometry2<f64>,
    /// The angle of `iso.rotation`, in (-π, π]: kept beside it because interpolation needs
    /// both. The invariant holds by construction: every constructor computes one from the
    /// other, except [`Se2::from_stored_parts`], which takes parts copied out of an `Se2`.
    theta: f64,
}

/// `a` (within (-3π, 3π]) brought into (-π, π].
#[inline]
fn wrap(a: f64) -> f64 {
    if a > PI {
        a - TAU
    } else if a <= -PI {
        a + TAU
    } else {
        a
    }
}

/// Any finite angle brought into (-π, π].
fn normalize(a: f64) -> f64 {
    if a > -PI && a <= PI {
        return a;
    }
    let r = a - TAU * (a / TAU).round();
    if r <= -PI {
        r + TAU
    } else if r > PI {
        r - TAU
    } else {
        r
    }
}

/// `(cos x, sin x)`: Taylor polynomials for the small turns between samples (exact to the
/// last bit or two for |x| ≤ 1/4: the first terms left out are below 5e-20), the library's
/// `sin_cos` beyond.
#[inline]
fn cos_sin(x: f64) -> (f64, f64) {
    const C: [f64; 7] =
        [1.0, -1.0 / 2.0, 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40_320.0, -1.0 / 3_628_800.0, 1.0 / 479_001_600.0];
    const S: [f64; 7] = [
        1.0,
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5_040.0,
        1.0 / 362_880.0,
        -1.0 / 39_916_800.0,
        1.0 / 6_227_020_800.0,
    ];
    let x2 = x * x;
    if x.abs() <= 1.0 / 64.0 {
        // The turn between two samples is mostly this small (so it is tested first): four
        // terms each (the first left out are below 1e-19).
        let cos = (C[0] + C[1] * x2) + x2 * x2 * (C[2] + C[3] * x2);
        let sin = x * ((S[0] + S[1] * x2) + x2 * x2 * (S[2] + S[3] * x2));
        return (cos, sin);
    }
    if x.abs() > 0.25 {
        return library_cos_sin(x);
    }
    // Estrin's scheme: pairs of terms in parallel, joined by x^4 and x^8, for a short chain.
    let x4 = x2 * x2;
    let x8 = x4 * x4;
    let estrin =
        |k: &[f64; 7]| (k[0] + k[1] * x2) + x4 * (k[2] + k[3] * x2) + x8 * ((k[4] + k[5] * x2) + x4 * k[6]);
    (estrin(&C), x * estrin(&S))
}

/// `(cos x, sin x)` from the library, out of the way of the polynomials' callers: a call
/// there clobbers every floating-point register, and their loops spill less without it.
#[cold]
#[inline(never)]
fn library_cos_sin(x: f64) -> (f64, f64) {
    let (s, c) = x.sin_cos();
    (c, s)
}

impl Se2 {
    /// The motion that rotates by `theta` radians and then translates by `(x, y)`.
    ///
    /// ```
    /// use frametree::Se2;
    /// let t = Se2::new(4.0, 8.0, std::f64::consts::FRAC_PI_4);
    /// assert_eq!((t.x(), t.y()), (4.0, 8.0));
    /// assert!((t.theta() - std::f64::consts::FRAC_PI_4).abs() < 1e-15);
    /// ```
    pub fn new(x: f64, y: f64, theta: f64) -> Se2 {
        let theta = if theta.is_finite() { normalize(theta) } else { theta };
        Se2 { iso: Isometry2::new(Vector2::new(x, y), theta), theta }
    }

    /// The identity: no rotation, no translation.
    ///
    /// ```
    /// use frametree::Se2;
    /// let t = Se2::new(1.0, -2.0, 0.3);
    /// assert_eq!(Se2::identity() * t, t);
    /// ```
    #[inline]
    pub fn identity() -> Se2 {
        Se2 { iso: Isometry2::identity(), theta: 0.0 }
    }

    /// Builds a motion from a translation and the cosine and sine of its rotation.
    ///
    /// The pair `(cos, sin)` is renormalised, so any non-zero direction is accepted.
    ///
    /// ```
    /// use frametree::Se2;
    /// let t = Se2::from_cos_sin(1.0, 2.0, 0.0, 2.0);
    /// assert!((t.theta() - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    /// ```
    pub fn from_cos_sin(x: f64, y: f64, cos: f64, sin: f64) -> Se2 {
        let rotation = UnitComplex::from_complex(nalgebra::Complex::new(cos, sin));
        Se2::from_isometry(Isometry2::from_parts(Translation2::new(x, y), rotation))
    }

    /// Wraps a nalgebra isometry.
    ///
    /// ```
    /// use frametree::{Se2, nalgebra::{Isometry2, Vector2}};
    /// let iso = Isometry2::new(Vector2::new(1.0, 2.0), 0.25);
    /// assert_eq!(Se2::from_isometry(iso).as_isometry(), &iso);
    /// ```
    pub fn from_isometry(iso: Isometry2<f64>) -> Se2 {
        let angle = iso.rotation.angle();
        Se2 { iso, theta: if angle == -PI { PI } else { angle } }
    }

    /// Builds a motion from the parts of an `Se2` copied out bit for bit: `(cos, sin)` its
    /// unit rotation and `theta` the angle of it (a buffer's slot, written only from an `Se2`;
    /// the wire's parts, after its check that they agree). Not checked here: a read racing a
    /// write may mix two samples' parts, and the link's seqlock then discards whatever was
    /// computed from them.
    #[inline]
    pub(crate) fn from_stored_parts(x: f64, y: f64, cos: f64, sin: f64, theta: f64) -> Se2 {
        let rotation = UnitComplex::new_unchecked(nalgebra::Complex::new(cos, sin));
        Se2 { iso: Isometry2::from_parts(Translation2::new(x, y), rotation), theta }
    }

    /// The underlying nalgebra isometry.
    #[inline]
    pub fn as_isometry(&self) -> &Isometry2<f64> {
        &self.iso
    }

    /// The x component of the translation `d`.
    #[inline]
    pub fn x(&self) -> f64 {
        self.iso.translation.x
    }

    /// The y component of the translation `d`.
    #[inline]
    pub fn y(&self) -> f64 {
        self.iso.translation.y
    }

    /// The translation `d` as a vector.
    #[inline]
    pub fn translation(&self) -> Vector2<f64> {
        self.iso.translation.vector
    }

    /// The rotation `R` as a unit complex number `(cos θ, sin θ)`.
    #[inline]
    pub fn rotation(&self) -> UnitComplex<f64> {
        self.iso.rotation
    }

    /// `cos θ`, read from the stored rotation (no trigonometry).
    #[inline]
    pub fn cos(&self) -> f64 {
        self.iso.rotation.re
    }

    /// `sin θ`, read from the stored rotation (no trigonometry).
    #[inline]
    pub fn sin(&self) -> f64 {
        self.iso.rotation.im
    }

    /// The rotation angle in (-π, π]: -π is reported as +π.
    ///
    /// ```
    /// use frametree::Se2;
    /// use std::f64::consts::PI;
    /// assert_eq!(Se2::new(0.0, 0.0, -PI).theta(), PI);
    /// assert!((Se2::new(0.0, 0.0, 3.0 * PI / 2.0).theta() + PI / 2.0).abs() < 1e-12);
    /// ```
    #[inline]
    pub fn theta(&self) -> f64 {
        self.theta
    }

    /// The inverse motion `[[Rᵀ, -Rᵀd], [0, 1]]`: `b_from_a` for `a_from_b`.
    ///
    /// ```
    /// use frametree::Se2;
    /// let a_from_b = Se2::new(4.0, 8.0, 0.7);
    /// assert!((a_from_b * a_from_b.inverse()).approx_eq(&Se2::identity(), 1e-12));
    /// ```
    #[inline]
    pub fn inverse(&self) -> Se2 {
        Se2 { iso: self.iso.inverse(), theta: wrap(-self.theta) }
    }

    /// `self.inverse() * rhs`, computed without forming the inverse.
    ///
    /// ```
    /// use frametree::Se2;
    /// let (a, b) = (Se2::new(1.0, 2.0, 0.3), Se2::new(-1.0, 0.5, -2.9));
    /// assert!(a.inv_mul(&b).approx_eq(&(a.inverse() * b), 1e-12));
    /// ```
    #[inline]
    pub fn inv_mul(&self, rhs: &Se2) -> Se2 {
        Se2 { iso: self.iso.inv_mul(&rhs.iso), theta: wrap(rhs.theta - self.theta) }
    }

    /// Maps a point given in the child frame into the parent frame: `R p + d`.
    ///
    /// ```
    /// use frametree::{Se2, nalgebra::Point2};
    /// let t = Se2::new(1.0, 0.0, std::f64::consts::FRAC_PI_2);
    /// let p = t.transform_point(Point2::new(1.0, 0.0));
    /// assert!((p - Point2::new(1.0, 1.0)).norm() < 1e-15);
    /// ```
    pub fn transform_point(&self, p: Point2<f64>) -> Point2<f64> {
        self.iso.transform_point(&p)
    }

    /// Rotates a vector (a direction or a velocity): `R v`, no translation.
    pub fn transform_vector(&self, v: Vector2<f64>) -> Vector2<f64> {
        self.iso.rotation * v
    }

    /// The homogeneous 3×3 matrix `[[R, d], [0, 0, 1]]`.
    ///
    /// ```
    /// use frametree::Se2;
    /// let m = Se2::new(4.0, 8.0, 0.0).to_matrix();
    /// assert_eq!((m[(0, 2)], m[(1, 2)], m[(2, 2)]), (4.0, 8.0, 1.0));
    /// ```
    pub fn to_matrix(&self) -> Matrix3<f64> {
        self.iso.to_homogeneous()
    }

    /// Whether every component (translation, cos θ, sin θ) is finite.
    pub fn is_finite(&self) -> bool {
        self.x().is_finite()
            && self.y().is_finite()
            && self.cos().is_finite()
            && self.sin().is_finite()
            && self.theta.is_finite()
    }

    /// Whether `self` and `other` differ by at most `eps` in translation and in rotation
    /// (the chord `|R₁ − R₂|` of the unit circle, about the angle difference for small ones).
    pub fn approx_eq(&self, other: &Se2, eps: f64) -> bool {
        (self.translation() - other.translation()).norm() <= eps
            && (self.cos() - other.cos()).hypot(self.sin() - other.sin()) <= eps
    }

    /// Interpolates from `self` (at `s = 0`) to `other` (at `s = 1`) as tf2 does: the
    /// translation linearly, the rotation along the shortest arc.
    ///
    /// ```
    /// use frametree::Se2;
    /// use std::f64::consts::PI;
    /// let a = Se2::new(0.0, 0.0, PI - 0.1);
    /// let b = Se2::new(2.0, 0.0, -PI + 0.1);
    /// let mid = a.interpolate(&b, 0.5);
    /// assert!(mid.approx_eq(&Se2::new(1.0, 0.0, PI), 1e-12)); // across the seam, not via 0
    /// assert!(a.interpolate(&b, 0.0).approx_eq(&a, 1e-15));
    /// assert!(a.interpolate(&b, 1.0).approx_eq(&b, 1e-12));
    /// ```
    #[inline(always)]
    pub fn interpolate(&self, other: &Se2, s: f64) -> Se2 {
        self.interpolate_to([other.x(), other.y(), other.theta], s)
    }

    /// [`Se2::interpolate`] towards the motion `[x, y, θ]` (θ in (-π, π]): all it reads of it.
    #[inline(always)]
    pub(crate) fn interpolate_to(&self, [x, y, theta]: [f64; 3], s: f64) -> Se2 {
        let translation = self.translation().lerp(&Vector2::new(x, y), s);
        let turn = s * wrap(theta - self.theta);
        let (c, si) = cos_sin(turn);
        let rotation = self.iso.rotation * UnitComplex::new_unchecked(nalgebra::Complex::new(c, si));
        Se2 { iso: Isometry2::from_parts(translation.into(), rotation), theta: wrap(self.theta + turn) }
    }

    /// Interpolates along the screw motion of constant twist from `self` to `other`:
    /// `self * exp(s · log(self⁻¹ other))`. The rotation is the same as [`Se2::interpolate`]'s;
    /// the translation follows the arc instead of the chord.
    ///
    /// ```
    /// use frametree::Se2;
    /// use std::f64::consts::PI;
    /// let a = Se2::identity();
    /// let b = Se2::new(1.0, 1.0, PI / 2.0); // a quarter circle of radius 1 around (0, 1)
    /// let mid = a.interpolate_geodesic(&b, 0.5);
    /// let h = (PI / 4.0).sin();
    /// assert!(mid.approx_eq(&Se2::new(h, 1.0 - h, PI / 4.0), 1e-12));
    /// ```
    pub fn interpolate_geodesic(&self, other: &Se2, s: f64) -> Se2 {
        *self * Se2::exp(self.inv_mul(other).log() * s)
    }

    /// The exponential map: the motion reached by following the twist
    /// `(v_x, v_y, ω)` (body frame) for unit time. Exact for every ω; the only special case
    /// is `ω = 0` exactly, where `sin(ω/2)/(ω/2)` is 1.
    ///
    /// ```
    /// use frametree::{Se2, nalgebra::Vector3};
    /// use std::f64::consts::PI;
    /// // driving 1 m forward while turning a half circle ends 2/π m to the left
    /// let t = Se2::exp(Vector3::new(1.0, 0.0, PI));
    /// assert!(t.approx_eq(&Se2::new(0.0, 2.0 / PI, PI), 1e-12));
    /// ```
    pub fn exp(twist: Vector3<f64>) -> Se2 {
        let half = twist.z / 2.0;
        let chord = UnitComplex::new(half) * (Vector2::new(twist.x, twist.y) * sinc(half));
        let (c, s) = cos_sin(twist.z);
        let rotation = UnitComplex::new_unchecked(nalgebra::Complex::new(c, s));
        let theta = if twist.z.is_finite() { normalize(twist.z) } else { twist.z };
        Se2 { iso: Isometry2::from_parts(chord.into(), rotation), theta }
    }

    /// The logarithm, inverse of [`Se2::exp`]: the twist `(v_x, v_y, ω)` with ω in (-π, π].
    ///
    /// ```
    /// use frametree::Se2;
    /// let t = Se2::new(0.3, -1.2, 2.5);
    /// assert!(Se2::exp(t.log()).approx_eq(&t, 1e-12));
    /// ```
    pub fn log(&self) -> Vector3<f64> {
        let theta = self.theta();
        let half = theta / 2.0;
        let u = UnitComplex::new(-half) * self.translation() / sinc(half);
        Vector3::new(u.x, u.y, theta)
    }
}

/// `sin(x) / x`, and 1 at `x = 0`. Accurate for every finite `x`: for small `x`,
/// `sin(x)` is `x` to full precision, so the quotient has no cancellation.
pub(crate) fn sinc(x: f64) -> f64 {
    if x == 0.0 { 1.0 } else { x.sin() / x }
}

impl Default for Se2 {
    #[inline]
    fn default() -> Se2 {
        Se2::identity()
    }
}

impl Mul for Se2 {
    type Output = Se2;

    /// Composition: `a_from_b * b_from_c == a_from_c`.
    #[inline]
    fn mul(self, rhs: Se2) -> Se2 {
        Se2 { iso: self.iso * rhs.iso, theta: wrap(self.theta + rhs.theta) }
    }
}

impl Mul<&Se2> for &Se2 {
    type Output = Se2;

    #[inline]
    fn mul(self, rhs: &Se2) -> Se2 {
        *self * *rhs
    }
}

impl Mul<Point2<f64>> for Se2 {
    type Output = Point2<f64>;

    /// The same as [`Se2::transform_point`].
    fn mul(self, p: Point2<f64>) -> Point2<f64> {
        self.transform_point(p)
    }
}

impl From<Isometry2<f64>> for Se2 {
    fn from(iso: Isometry2<f64>) -> Se2 {
        Se2::from_isometry(iso)
    }
}

impl From<Se2> for Isometry2<f64> {
    fn from(t: Se2) -> Isometry2<f64> {
        t.iso
    }
}

impl fmt::Debug for Se2 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Se2")
            .field("x", &self.x())
            .field("y", &self.y())
            .field("theta", &self.theta())
            .finish()
    }
}

impl fmt::Display for Se2 {
    /// `x y θ`, with the precision given (default 6): `(1.000000, 2.000000, 0.500000 rad)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = f.precision().unwrap_or(6);
        write!(f, "({:.p$}, {:.p$}, {:.p$} rad)", self.x(), self.y(), self.theta())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinc_is_one_at_zero_and_smooth_near_it() {
        assert_eq!(sinc(0.0), 1.0);
        assert!((sinc(1e-300) - 1.0).abs() < 1e-15);
        assert!((sinc(1e-8) - 1.0).abs() < 1e-15);
        assert!((sinc(std::f64::consts::FRAC_PI_2) - 2.0 / std::f64::consts::PI).abs() < 1e-15);
    }

    #[test]
    fn the_polynomial_agrees_with_the_library() {
        for i in -1000..=1000 {
            let x = i as f64 * 0.25 / 1000.0;
            let (c, s) = cos_sin(x);
            assert!((c - x.cos()).abs() <= 2.0 * f64::EPSILON, "cos {x}");
            assert!((s - x.sin()).abs() <= 2.0 * f64::EPSILON * x.abs().max(f64::MIN_POSITIVE), "sin {x}");
        }
    }

    #[test]
    fn angles_wrap_into_minus_pi_exclusive_pi_inclusive() {
        assert_eq!(normalize(-PI), PI);
        assert_eq!(normalize(3.0 * PI), PI);
        assert!((normalize(7.0) - (7.0 - TAU)).abs() < 1e-15);
        assert_eq!(wrap(-PI), PI);
        assert_eq!(Se2::new(0.0, 0.0, PI).inverse().theta(), PI);
    }

    #[test]
    fn display_uses_precision() {
        assert_eq!(format!("{:.2}", Se2::new(1.0, 2.0, 0.5)), "(1.00, 2.00, 0.50 rad)");
    }
}
