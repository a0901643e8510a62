//! The group laws of SE(2) and the worked examples of the course notes, over deterministic
//! examples that include angles at and near ±π, and over random values (proptest).

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use frametree::Se2;
use frametree::nalgebra::{Matrix2, Point2, Vector2, Vector3};
use proptest::prelude::*;

const EPS: f64 = 1e-9;

/// Deterministic examples: identity, axes, and angles at and around the ±π seam.
fn examples() -> Vec<Se2> {
    let angles = [0.0, 1e-12, -1e-12, 0.3, -2.0, FRAC_PI_2, PI, -PI, PI - 1e-9, -PI + 1e-9, 3.0 * PI, 7.0];
    let offsets = [(0.0, 0.0), (1.0, -2.0), (-1e3, 4e2), (1e-6, 3.0)];
    angles.iter().flat_map(|&a| offsets.iter().map(move |&(x, y)| Se2::new(x, y, a))).collect()
}

fn rot(theta: f64) -> Matrix2<f64> {
    let (s, c) = theta.sin_cos();
    Matrix2::new(c, -s, s, c)
}

fn assert_close(a: Se2, b: Se2, what: &str) {
    assert!(a.approx_eq(&b, EPS), "{what}: {a:?} != {b:?}");
}

#[test]
fn identity_is_neutral() {
    for t in examples() {
        assert_close(Se2::identity() * t, t, "I * t");
        assert_close(t * Se2::identity(), t, "t * I");
    }
}

#[test]
fn inverse_cancels_on_both_sides() {
    for t in examples() {
        assert_close(t * t.inverse(), Se2::identity(), "t * t⁻¹");
        assert_close(t.inverse() * t, Se2::identity(), "t⁻¹ * t");
        assert_close(t.inverse().inverse(), t, "(t⁻¹)⁻¹");
    }
}

#[test]
fn composition_is_associative_and_inverts_in_reverse_order() {
    let ex = examples();
    for (i, a) in ex.iter().enumerate().step_by(3) {
        for b in ex.iter().skip(i % 5).step_by(7) {
            for c in ex.iter().skip(i % 3).step_by(11) {
                let scale = 1.0 + a.translation().norm() + b.translation().norm() + c.translation().norm();
                assert!(((*a * *b) * *c).approx_eq(&(*a * (*b * *c)), EPS * scale), "associativity");
            }
            let scale = 1.0 + a.translation().norm() + b.translation().norm();
            assert!((*a * *b).inverse().approx_eq(&(b.inverse() * a.inverse()), EPS * scale), "(ab)⁻¹");
        }
    }
}

#[test]
fn matrix_form_is_homogeneous_and_multiplies_like_composition() {
    for a in examples() {
        let m = a.to_matrix();
        let r = m.fixed_view::<2, 2>(0, 0).into_owned();
        assert!((r - rot(a.theta())).norm() < EPS, "R block");
        assert_eq!((m[(0, 2)], m[(1, 2)]), (a.x(), a.y()), "d column");
        assert_eq!((m[(2, 0)], m[(2, 1)], m[(2, 2)]), (0.0, 0.0, 1.0), "bottom row");
        // [[R, d], [0, 1]]⁻¹ = [[Rᵀ, -Rᵀd], [0, 1]]
        let inv = a.inverse().to_matrix();
        let rt = r.transpose();
        let minus_rt_d = -(rt * Vector2::new(a.x(), a.y()));
        assert!((inv.fixed_view::<2, 2>(0, 0) - rt).norm() < EPS);
        assert!(
            (Vector2::new(inv[(0, 2)], inv[(1, 2)]) - minus_rt_d).norm()
                < EPS * (1.0 + a.x().abs() + a.y().abs())
        );
        for b in examples().into_iter().step_by(5) {
            let scale = 1.0 + a.translation().norm() + b.translation().norm();
            assert!(((a * b).to_matrix() - m * b.to_matrix()).norm() < EPS * scale, "matrix of a product");
        }
    }
}

#[test]
fn transform_point_equals_the_matrix_and_composition() {
    let p = Point2::new(0.7, -1.3);
    for a in examples() {
        let h = a.to_matrix() * Vector3::new(p.x, p.y, 1.0);
        let q = a.transform_point(p);
        assert!((Vector2::new(h.x, h.y) - q.coords).norm() < EPS * (1.0 + a.translation().norm()));
        assert_eq!(a * p, q);
        for b in examples().into_iter().step_by(9) {
            let scale = 1.0 + a.translation().norm() + b.translation().norm();
            assert!(
                ((a * b).transform_point(p) - a.transform_point(b.transform_point(p))).norm() < EPS * scale
            );
        }
    }
}

#[test]
fn theta_lies_in_minus_pi_exclusive_to_pi_inclusive() {
    assert_eq!(Se2::new(0.0, 0.0, -PI).theta(), PI);
    assert_eq!(Se2::new(0.0, 0.0, PI).theta(), PI);
    for t in examples() {
        assert!(t.theta() > -PI && t.theta() <= PI, "{}", t.theta());
    }
}

#[test]
fn no_seam_at_pi_composition_of_two_near_pi_turns() {
    let a = Se2::new(0.0, 0.0, PI - 1e-6);
    let b = Se2::new(0.0, 0.0, PI - 1e-6);
    assert!(((a * b).theta() - (-2e-6)).abs() < 1e-12);
    let c = Se2::new(0.0, 0.0, -PI + 1e-6);
    assert!((a.inverse() * c).theta() - 2e-6 < 1e-12);
}

#[test]
fn course_notes_rotation_by_pi_over_4() {
    let r = Se2::new(0.0, 0.0, FRAC_PI_4);
    let s2 = 2f64.sqrt();
    let p = r.transform_point(Point2::new(2.0 * s2, -2.0 * s2));
    assert!((p - Point2::new(4.0, 0.0)).norm() < 1e-12, "{p}");
    let q = r.transform_point(Point2::new(-3.0 * s2, 0.0));
    assert!((q - Point2::new(-3.0, -3.0)).norm() < 1e-12, "{q}");
}

#[test]
fn course_notes_inverse_of_rotation_pi_over_4_and_translation_4_8() {
    let t = Se2::new(4.0, 8.0, FRAC_PI_4);
    let s2 = 2f64.sqrt();
    let expected = Se2::new(-6.0 * s2, -2.0 * s2, -FRAC_PI_4);
    assert_close(t.inverse(), expected, "inverse");
    assert!((t.inverse().to_matrix() - t.to_matrix().try_inverse().unwrap()).norm() < 1e-12);
}

#[test]
fn interpolation_end_points_and_midpoint_across_the_seam() {
    for a in examples().into_iter().step_by(2) {
        for b in examples().into_iter().step_by(7) {
            assert_close(a.interpolate(&b, 0.0), a, "s = 0");
            let scale = 1.0 + a.translation().norm() + b.translation().norm();
            assert!(a.interpolate(&b, 1.0).approx_eq(&b, EPS * scale), "s = 1");
            assert!(a.interpolate_geodesic(&b, 1.0).approx_eq(&b, 1e-6 * scale), "geodesic s = 1");
        }
    }
    // shortest arc: 170° to -170° passes through 180°, not through 0°
    let a = Se2::new(0.0, 0.0, 170f64.to_radians());
    let b = Se2::new(0.0, 0.0, (-170f64).to_radians());
    assert!((a.interpolate(&b, 0.5).theta().abs() - PI).abs() < 1e-12);
    assert!((a.interpolate(&b, 0.25).theta() - 175f64.to_radians()).abs() < 1e-12);
}

#[test]
fn exp_and_log_are_inverse_and_exact_at_zero_rotation() {
    for t in examples() {
        let scale = 1.0 + t.translation().norm();
        assert!(Se2::exp(t.log()).approx_eq(&t, EPS * scale), "exp(log t) for {t:?}");
    }
    assert_eq!(Se2::exp(Vector3::new(2.0, -1.0, 0.0)), Se2::new(2.0, -1.0, 0.0));
    let tiny = Se2::exp(Vector3::new(1.0, 0.0, 1e-10));
    assert!(tiny.approx_eq(&Se2::new(1.0, 0.5e-10, 1e-10), 1e-15));
}

fn arb_se2() -> impl Strategy<Value = Se2> {
    (-100.0..100.0f64, -100.0..100.0f64, -10.0..10.0f64).prop_map(|(x, y, t)| Se2::new(x, y, t))
}

proptest! {
    #[test]
    fn prop_inverse(a in arb_se2()) {
        prop_assert!((a * a.inverse()).approx_eq(&Se2::identity(), 1e-9));
        prop_assert!(a.inv_mul(&a).approx_eq(&Se2::identity(), 1e-9));
    }

    #[test]
    fn prop_associative(a in arb_se2(), b in arb_se2(), c in arb_se2()) {
        prop_assert!(((a * b) * c).approx_eq(&(a * (b * c)), 1e-9));
    }

    #[test]
    fn prop_inverse_of_product(a in arb_se2(), b in arb_se2()) {
        prop_assert!((a * b).inverse().approx_eq(&(b.inverse() * a.inverse()), 1e-9));
    }

    #[test]
    fn prop_matrix_of_product(a in arb_se2(), b in arb_se2()) {
        prop_assert!(((a * b).to_matrix() - a.to_matrix() * b.to_matrix()).norm() < 1e-9);
    }

    #[test]
    fn prop_transform_point(a in arb_se2(), b in arb_se2(), x in -50.0..50.0f64, y in -50.0..50.0f64) {
        let p = Point2::new(x, y);
        prop_assert!(((a * b).transform_point(p) - a.transform_point(b.transform_point(p))).norm() < 1e-9);
        let h = a.to_matrix() * Vector3::new(x, y, 1.0);
        prop_assert!((a.transform_point(p).coords - Vector2::new(h.x, h.y)).norm() < 1e-9);
    }

    #[test]
    fn prop_interpolation(a in arb_se2(), b in arb_se2(), s in 0.0..1.0f64) {
        prop_assert!(a.interpolate(&b, 0.0).approx_eq(&a, 1e-12));
        prop_assert!(a.interpolate(&b, 1.0).approx_eq(&b, 1e-9));
        // the rotation turns by s times the shortest arc
        let arc = (a.inverse() * b).theta();
        let turned = (a.inverse() * a.interpolate(&b, s)).theta();
        prop_assert!((turned - s * arc).abs() < 1e-9, "{} vs {}", turned, s * arc);
        // the translation is on the chord
        let m = a.interpolate(&b, s);
        let chord = a.translation() + (b.translation() - a.translation()) * s;
        prop_assert!((m.translation() - chord).norm() < 1e-9);
    }

    #[test]
    fn prop_exp_log(a in arb_se2()) {
        prop_assert!(Se2::exp(a.log()).approx_eq(&a, 1e-9));
    }

    /// θ, kept beside the rotation, stays its angle through long chains of every operation
    /// (the one invariant of `Se2`'s two representations of its turn).
    #[test]
    fn prop_theta_matches_the_rotation(
        start in arb_se2(),
        steps in proptest::collection::vec((0..6u8, arb_se2(), 0.0..1.0f64), 1..200),
    ) {
        let mut t = start;
        for (op, other, s) in steps {
            t = match op {
                0 => t * other,
                1 => t.inverse(),
                2 => t.inv_mul(&other),
                3 => t.interpolate(&other, s),
                4 => t.interpolate_geodesic(&other, s),
                _ => Se2::exp(t.log()) * Se2::from_cos_sin(other.x(), other.y(), other.cos(), other.sin()),
            };
            let angle = t.sin().atan2(t.cos());
            let gap = (t.theta() - angle).rem_euclid(std::f64::consts::TAU);
            prop_assert!(gap.min(std::f64::consts::TAU - gap) < 1e-9, "θ {} but the rotation's angle {}", t.theta(), angle);
            prop_assert!(t.theta() > -PI && t.theta() <= PI);
            prop_assert!(((t.cos() * t.cos() + t.sin() * t.sin()) - 1.0).abs() < 1e-9);
        }
    }
}
