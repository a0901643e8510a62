//! Differential-drive kinematics and the odometry integrator: round trips, the exact arcs of
//! the course notes, random constant twists against the analytic pose, and fine Euler
//! integration within its error bound.

use std::f64::consts::PI;

use frametree::Se2;
use frametree::odometry::{DiffDrive, Odometry};
use proptest::prelude::*;

fn robot() -> Odometry {
    Odometry::new(DiffDrive::new(0.1, 0.5).unwrap())
}

/// The pose after driving the constant twist (v, ω) for t seconds from the origin.
fn analytic(v: f64, omega: f64, t: f64) -> Se2 {
    if omega == 0.0 {
        return Se2::new(v * t, 0.0, 0.0);
    }
    let r = v / omega;
    let th = omega * t;
    Se2::new(r * th.sin(), r * (1.0 - th.cos()), th)
}

#[test]
fn wheel_speeds_then_body_velocity_is_the_identity() {
    for (r, l) in [(0.1, 0.5), (0.033, 0.16), (1.5, 3.0)] {
        let drive = DiffDrive::new(r, l).unwrap();
        for (v, omega) in [(0.0, 0.0), (1.0, 0.0), (0.0, 2.0), (-0.7, 1.3), (2.5, -4.0)] {
            let (left, right) = drive.wheel_speeds(v, omega);
            let (v2, omega2) = drive.body_velocity(left, right);
            assert!((v - v2).abs() < 1e-12 && (omega - omega2).abs() < 1e-12, "{v} {omega} -> {v2} {omega2}");
        }
    }
}

#[test]
fn equal_wheel_turns_drive_straight() {
    let mut o = robot();
    o.update_wheels(10.0, 10.0).unwrap();
    assert!(o.pose().approx_eq(&Se2::new(1.0, 0.0, 0.0), 1e-15), "{:?}", o.pose());
}

#[test]
fn one_wheel_drives_a_quarter_circle_exactly() {
    let mut o = robot();
    o.update_wheels(0.0, 5.0 * PI / 2.0).unwrap();
    assert!(o.pose().approx_eq(&Se2::new(0.25, 0.25, PI / 2.0), 1e-12), "{:?}", o.pose());
    // a quarter circle in one integration step is exact too
    let mut o = robot();
    o.integrate(PI / 2.0, PI / 2.0, 1.0).unwrap(); // radius 1
    assert!(o.pose().approx_eq(&Se2::new(1.0, 1.0, PI / 2.0), 1e-12), "{:?}", o.pose());
}

#[test]
fn a_full_circle_in_1000_steps_closes() {
    let mut o = robot();
    for _ in 0..1000 {
        o.integrate(2.0 * PI, 2.0 * PI, 0.001).unwrap();
    }
    assert!(o.pose().approx_eq(&Se2::identity(), 1e-9), "{:?}", o.pose());
}

#[test]
fn fine_euler_integration_agrees_within_its_error_bound() {
    // Euler's error over a fixed time grows like dt: halve the step, halve the error.
    let (v, omega, t) = (1.0, 0.8, 2.0);
    let exact = {
        let mut o = robot();
        o.integrate(v, omega, t).unwrap();
        o.pose()
    };
    let euler = |n: usize| {
        let dt = t / n as f64;
        let (mut x, mut y, mut th) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..n {
            x += v * th.cos() * dt;
            y += v * th.sin() * dt;
            th += omega * dt;
        }
        (exact.translation() - Se2::new(x, y, th).translation()).norm()
    };
    let (e1, e2) = (euler(10_000), euler(20_000));
    // the bound of explicit Euler for this twist: |err| <= v·ω·t²/(2n) (plus rounding)
    assert!(e1 <= v * omega * t * t / (2.0 * 10_000.0) * 1.01, "{e1}");
    assert!((e1 / e2 - 2.0).abs() < 0.05, "first order: {e1} / {e2}");
}

proptest! {
    #[test]
    fn integration_matches_the_analytic_pose(
        v in -3.0..3.0f64,
        omega in -6.0..6.0f64,
        steps in 1usize..200,
        total in 0.01..5.0f64,
    ) {
        let mut o = robot();
        let dt = total / steps as f64;
        for _ in 0..steps {
            o.integrate(v, omega, dt).unwrap();
        }
        let want = analytic(v, omega, total);
        prop_assert!(o.pose().approx_eq(&want, 1e-9), "{:?} vs {:?}", o.pose(), want);
    }

    #[test]
    fn wheel_increments_match_the_twist(d_left in -20.0..20.0f64, d_right in -20.0..20.0f64) {
        let drive = DiffDrive::new(0.1, 0.5).unwrap();
        let mut by_wheels = Odometry::new(drive);
        by_wheels.update_wheels(d_left, d_right).unwrap();
        let (v, omega) = drive.body_velocity(d_left, d_right);
        prop_assert!(by_wheels.pose().approx_eq(&analytic(v, omega, 1.0), 1e-9));
    }
}
