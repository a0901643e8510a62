//! Velocity lookups against closed-form motion: a robot driving an arc (v = 0.5 m/s,
//! ω = 0.3 rad/s, sampled at 100 Hz) seen from odom, from itself and from map; the window's
//! edges; the options; the failures.

use std::f64::consts::PI;
use std::time::Duration;

use frametree::{
    At, Buffer, Extrapolation, LookupError, Se2, Stamp, StampedTransform, TransformSource, VelocityError,
    VelocityQuery,
};

const V: f64 = 0.5;
const OMEGA: f64 = 0.3;
const HZ: i64 = 100;
/// Samples from 0 s to 10 s.
const SECONDS: i64 = 10;
/// map ← odom: a static turned by this angle.
const MAP_ANGLE: f64 = 0.7;
const THETA0: f64 = 2.5;
/// The finite difference over a window of length T measures the chord: v · sinc(ωT/2).
const TOL: f64 = 1e-4;

fn secs(s: f64) -> Stamp {
    Stamp::from_secs_f64(s)
}

fn ms(n: u64) -> Duration {
    Duration::from_millis(n)
}

/// The pose of base_link in odom at `t` seconds: an arc starting at the origin, heading THETA0.
fn odom_from_base(t: f64) -> Se2 {
    let theta = THETA0 + OMEGA * t;
    let r = V / OMEGA;
    Se2::new(r * (theta.sin() - THETA0.sin()), -r * (theta.cos() - THETA0.cos()), theta)
}

fn arc() -> Buffer {
    let buffer = Buffer::with_cache_duration(Duration::from_secs(60));
    for i in 0..=SECONDS * HZ {
        let t = Stamp::from_nanos(i * 1_000_000_000 / HZ);
        buffer
            .insert(StampedTransform::new("odom", "base_link", t, odom_from_base(t.as_secs_f64())))
            .unwrap();
    }
    let map_from_odom = Se2::new(3.0, -2.0, MAP_ANGLE);
    buffer.insert_static(StampedTransform::new("map", "odom", Stamp::ZERO, map_from_odom)).unwrap();
    buffer
}

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() < TOL, "{what}: {a} vs {b}");
}

#[test]
fn in_odom_the_velocity_is_v_along_the_heading() {
    let buffer = arc();
    for t in [1.0, 4.5, 8.25] {
        let v = buffer.lookup_velocity("base_link", "odom", At::Stamp(secs(t)), ms(100)).unwrap();
        let theta = THETA0 + OMEGA * t;
        assert_eq!(v.stamp, secs(t));
        close(v.velocity.vx, V * theta.cos(), "vx");
        close(v.velocity.vy, V * theta.sin(), "vy");
        close(v.velocity.omega, OMEGA, "omega");
        assert!(v.reference == "odom" && v.tracking == "base_link" && v.observation == "odom");
    }
}

#[test]
fn in_its_own_frame_the_robot_moves_straight_ahead() {
    let buffer = arc();
    let q = VelocityQuery::new("base_link", "odom", At::Stamp(secs(3.3)), ms(100)).reference("base_link");
    let v = buffer.lookup_velocity_with(&q).unwrap().velocity;
    close(v.vx, V, "vx");
    close(v.vy, 0.0, "vy");
    close(v.omega, OMEGA, "omega");
}

#[test]
fn seen_from_map_the_direction_turns_by_the_static_angle() {
    let buffer = arc();
    let t = 6.0;
    let v = buffer.lookup_velocity("base_link", "map", At::Stamp(secs(t)), ms(100)).unwrap().velocity;
    let heading = THETA0 + OMEGA * t + MAP_ANGLE;
    close(v.vx, V * heading.cos(), "vx");
    close(v.vy, V * heading.sin(), "vy");
    close(v.omega, OMEGA, "omega");
    // Expressing the map observation in odom's axes gives odom's numbers back.
    let q = VelocityQuery::new("base_link", "map", At::Stamp(secs(t)), ms(100)).reference("odom");
    let in_odom = buffer.lookup_velocity_with(&q).unwrap().velocity;
    close(in_odom.vx, V * (THETA0 + OMEGA * t).cos(), "vx in odom");
    close(in_odom.vy, V * (THETA0 + OMEGA * t).sin(), "vy in odom");
}

#[test]
fn the_turn_rate_has_no_seam_at_pi() {
    let buffer = arc();
    // The heading passes π at t = (π − θ0)/ω, inside the data.
    let t = (PI - THETA0) / OMEGA;
    let v = buffer.lookup_velocity("base_link", "odom", At::Stamp(secs(t)), ms(200)).unwrap();
    let before = buffer.lookup("odom", "base_link", At::Stamp(v.start)).unwrap().transform.theta();
    let after = buffer.lookup("odom", "base_link", At::Stamp(v.end)).unwrap().transform.theta();
    assert!(before > 3.0 && after < -3.0, "the window straddles the seam: {before} → {after}");
    close(v.velocity.omega, OMEGA, "omega");
}

#[test]
fn a_point_ahead_of_the_robot_also_moves_sideways() {
    let buffer = arc();
    let q = VelocityQuery::new("base_link", "odom", At::Stamp(secs(2.0)), ms(100))
        .reference("base_link")
        .point(0.4, 0.0, "base_link");
    let v = buffer.lookup_velocity_with(&q).unwrap().velocity;
    close(v.vx, V, "vx");
    close(v.vy, OMEGA * 0.4, "vy = ω × r");
    // The same point given in map coordinates (where it is at that time).
    let point_in_map =
        buffer.lookup("map", "base_link", At::Stamp(secs(2.0))).unwrap().transform * nalgebra_point(0.4, 0.0);
    let q = VelocityQuery::new("base_link", "odom", At::Stamp(secs(2.0)), ms(100))
        .reference("base_link")
        .point(point_in_map.x, point_in_map.y, "map");
    let w = buffer.lookup_velocity_with(&q).unwrap().velocity;
    close(w.vx, v.vx, "vx");
    close(w.vy, v.vy, "vy");
}

fn nalgebra_point(x: f64, y: f64) -> frametree::nalgebra::Point2<f64> {
    frametree::nalgebra::Point2::new(x, y)
}

#[test]
fn the_window_is_centred_when_it_fits() {
    let buffer = arc();
    let v = buffer.lookup_velocity("base_link", "odom", At::Stamp(secs(5.0)), ms(100)).unwrap();
    assert_eq!((v.start, v.stamp, v.end), (secs(4.95), secs(5.0), secs(5.05)));
}

#[test]
fn near_the_oldest_data_the_window_starts_there() {
    let buffer = arc();
    let v = buffer.lookup_velocity("base_link", "odom", At::Stamp(secs(0.02)), ms(100)).unwrap();
    assert_eq!((v.start, v.stamp, v.end), (secs(0.0), secs(0.05), secs(0.1)));
    close(v.velocity.omega, OMEGA, "omega");
}

#[test]
fn near_the_newest_data_the_window_ends_there() {
    let buffer = arc();
    let v = buffer.lookup_velocity("base_link", "odom", At::Stamp(secs(9.99)), ms(100)).unwrap();
    assert_eq!((v.start, v.end), (secs(9.9), secs(10.0)));
    let latest = buffer.lookup_velocity("base_link", "odom", At::Latest, ms(100)).unwrap();
    assert_eq!((latest.start, latest.stamp, latest.end), (secs(9.9), secs(9.95), secs(10.0)));
}

#[test]
fn an_interval_longer_than_the_data_is_refused() {
    let buffer = arc();
    let e = buffer
        .lookup_velocity("base_link", "odom", At::Stamp(secs(5.0)), Duration::from_secs(11))
        .unwrap_err();
    assert_eq!(
        e,
        VelocityError::ShortData { interval: Duration::from_secs(11), oldest: secs(0.0), newest: secs(10.0) }
    );
    assert!(e.to_string().contains("less than the averaging interval"), "{e}");
}

#[test]
fn a_stamp_outside_the_data_is_the_lookups_extrapolation_error() {
    let buffer = arc();
    for (t, kind) in [(10.5, Extrapolation::Future), (-0.5, Extrapolation::Past)] {
        let e = buffer.lookup_velocity("base_link", "odom", At::Stamp(secs(t)), ms(100)).unwrap_err();
        assert!(
            matches!(&e, VelocityError::Lookup(LookupError::Extrapolation { kind: k, .. }) if *k == kind),
            "{t}: {e:?}"
        );
    }
}

#[test]
fn unknown_frames_and_a_zero_interval_fail() {
    let buffer = arc();
    let e = buffer.lookup_velocity("nowhere", "odom", At::Latest, ms(100)).unwrap_err();
    assert!(matches!(e, VelocityError::Lookup(LookupError::UnknownFrame { .. })), "{e:?}");
    let e = buffer.lookup_velocity("base_link", "odom", At::Latest, Duration::ZERO).unwrap_err();
    assert_eq!(e, VelocityError::BadInterval { interval: Duration::ZERO });
}

#[test]
fn a_static_path_stands_still() {
    let buffer = arc();
    let v = buffer.lookup_velocity("odom", "map", At::Stamp(secs(123.0)), ms(100)).unwrap();
    assert_eq!((v.velocity.vx, v.velocity.vy, v.velocity.omega), (0.0, 0.0, 0.0));
}

#[test]
fn the_window_moves_inside_the_data_of_every_link_on_the_path() {
    // odom ← base_link over [0, 10] s; base_link ← wheel over [4, 6] s only.
    let buffer = arc();
    for i in 0..=20 {
        let t = secs(4.0 + i as f64 * 0.1);
        buffer.insert(StampedTransform::new("base_link", "wheel", t, Se2::new(0.1, 0.0, 0.0))).unwrap();
    }
    let v = buffer.lookup_velocity("wheel", "odom", At::Stamp(secs(4.01)), ms(200)).unwrap();
    assert_eq!((v.start, v.end), (secs(4.0), secs(4.2)));
    let v = buffer.lookup_velocity("wheel", "odom", At::Stamp(secs(5.95)), ms(200)).unwrap();
    assert_eq!((v.start, v.end), (secs(5.8), secs(6.0)));
    let e =
        buffer.lookup_velocity("wheel", "odom", At::Stamp(secs(5.0)), Duration::from_secs(3)).unwrap_err();
    assert_eq!(
        e,
        VelocityError::ShortData { interval: Duration::from_secs(3), oldest: secs(4.0), newest: secs(6.0) }
    );
}
