//! The buffer's lookup semantics, scenario by scenario (tf2's test names where they exist):
//! chains, V and Y trees, a 45° ring, interpolation and the shortest arc, re-parenting,
//! static + dynamic links, the cache window, repeated stamps, time travel, disconnected trees,
//! loops and bad ids refused.

use std::f64::consts::{FRAC_PI_4, PI};
use std::time::Duration;

use frametree::{
    At, Buffer, BufferConfig, Extrapolation, FrameIdError, InsertError, LinkKind, LookupError, Se2, Stamp,
    StampedTransform, TransformSource,
};

fn s(secs: f64) -> Stamp {
    Stamp::from_secs_f64(secs)
}

fn at(secs: f64) -> At {
    At::Stamp(s(secs))
}

fn tf(parent: &str, child: &str, secs: f64, x: f64, y: f64, theta: f64) -> StampedTransform {
    StampedTransform::new(parent, child, s(secs), Se2::new(x, y, theta))
}

fn put(buffer: &Buffer, parent: &str, child: &str, secs: f64, t: Se2) {
    buffer.insert(StampedTransform::new(parent, child, s(secs), t)).unwrap();
}

fn put_static(buffer: &Buffer, parent: &str, child: &str, t: Se2) {
    buffer.insert_static(StampedTransform::new(parent, child, Stamp::ZERO, t)).unwrap();
}

#[track_caller]
fn assert_pose(buffer: &Buffer, target: &str, source: &str, when: At, expected: Se2) {
    let r = buffer.lookup(target, source, when).unwrap_or_else(|e| panic!("{target} <- {source}: {e}"));
    assert!(r.parent == target && r.child == source, "names {r:?}");
    assert!(
        r.transform.approx_eq(&expected, 1e-9),
        "{target} <- {source} at {when}: {:?} != {expected:?}",
        r.transform
    );
}

#[test]
fn direct_parent_and_its_inverse() {
    let b = Buffer::new();
    let odom_from_base = Se2::new(1.0, 2.0, 0.5);
    put(&b, "odom", "base", 1.0, odom_from_base);
    assert_pose(&b, "odom", "base", at(1.0), odom_from_base);
    assert_pose(&b, "base", "odom", at(1.0), odom_from_base.inverse());
    let r = b.lookup("odom", "base", At::Latest).unwrap();
    assert_eq!(r.stamp, s(1.0));
}

#[test]
fn chain_composes_from_target_down_to_source() {
    let b = Buffer::new();
    let (m_o, o_b, b_l) = (Se2::new(10.0, 0.0, PI / 2.0), Se2::new(1.0, 1.0, -0.3), Se2::new(0.2, 0.0, PI));
    put(&b, "map", "odom", 1.0, m_o);
    put(&b, "odom", "base", 1.0, o_b);
    put(&b, "base", "laser", 1.0, b_l);
    assert_pose(&b, "map", "laser", at(1.0), m_o * o_b * b_l);
    assert_pose(&b, "laser", "map", at(1.0), (m_o * o_b * b_l).inverse());
    assert_pose(&b, "odom", "laser", at(1.0), o_b * b_l);
    assert_eq!(b.chain("map", "laser", at(1.0)).unwrap(), ["laser", "base", "odom", "map"]);
    assert_eq!(b.chain("laser", "map", at(1.0)).unwrap(), ["map", "odom", "base", "laser"]);
}

#[test]
fn v_tree_goes_through_the_common_ancestor() {
    let b = Buffer::new();
    let (a_b, a_c) = (Se2::new(1.0, 0.0, 0.5), Se2::new(0.0, -2.0, -2.5));
    put(&b, "a", "b", 1.0, a_b);
    put(&b, "a", "c", 1.0, a_c);
    assert_pose(&b, "b", "c", at(1.0), a_b.inverse() * a_c);
    assert_pose(&b, "c", "b", at(1.0), a_c.inverse() * a_b);
    assert_eq!(b.chain("b", "c", at(1.0)).unwrap(), ["c", "a", "b"]);
}

#[test]
fn y_tree_does_not_need_the_links_above_the_ancestor() {
    // root <- a <- {b, c}; the root <- a link has no data at t = 5, but b <- c does not need it.
    let b = Buffer::new();
    put(&b, "root", "a", 1.0, Se2::new(5.0, 5.0, 1.0));
    put(&b, "root", "a", 2.0, Se2::new(5.0, 5.0, 1.0));
    let (a_b, a_c) = (Se2::new(1.0, 0.0, 0.1), Se2::new(-1.0, 0.0, 0.2));
    put(&b, "a", "b", 5.0, a_b);
    put(&b, "a", "c", 5.0, a_c);
    assert_pose(&b, "b", "c", at(5.0), a_b.inverse() * a_c);
    assert_eq!(b.lookup("b", "c", At::Latest).unwrap().stamp, s(5.0));
    // through the root it does fail, naming the link without data
    match b.lookup("root", "c", at(5.0)) {
        Err(LookupError::Extrapolation {
            child,
            parent,
            kind: Extrapolation::Future,
            requested,
            oldest,
            newest,
        }) => {
            assert_eq!((child.as_str(), parent.as_str()), ("a", "root"));
            assert_eq!((requested, oldest, newest), (s(5.0), s(1.0), s(2.0)));
        }
        other => panic!("{other:?}"),
    }
}

/// Eight links, each a 45° turn about the point (-1, 0) of its parent: frames on a circle.
fn ring_45(b: &Buffer, dynamic: bool) -> Vec<String> {
    let names: Vec<String> = (0..=8).map(|i| format!("ring_{i}")).collect();
    let r = Se2::new(0.0, 0.0, FRAC_PI_4);
    let c = Se2::new(-1.0, 0.0, 0.0);
    let step = c * r * c.inverse();
    for w in names.windows(2) {
        if dynamic {
            put(b, &w[0], &w[1], 1.0, step);
            put(b, &w[0], &w[1], 2.0, step);
        } else {
            put_static(b, &w[0], &w[1], step);
        }
    }
    names
}

#[test]
fn ring_45_every_pair() {
    for dynamic in [false, true] {
        let b = Buffer::new();
        let names = ring_45(&b, dynamic);
        let c = Se2::new(-1.0, 0.0, 0.0);
        for (i, target) in names.iter().enumerate() {
            for (j, source) in names.iter().enumerate() {
                let turn = Se2::new(0.0, 0.0, (j as f64 - i as f64) * FRAC_PI_4);
                assert_pose(&b, target, source, at(1.5), c * turn * c.inverse());
            }
        }
        // eight turns of 45° close the circle
        assert_pose(&b, "ring_0", "ring_8", At::Latest, Se2::identity());
        assert_eq!(
            b.lookup("ring_0", "ring_8", At::Latest).unwrap().stamp,
            if dynamic { s(2.0) } else { Stamp::ZERO }
        );
    }
}

#[test]
fn interpolates_translation_linearly_between_samples() {
    let b = Buffer::new();
    put(&b, "odom", "base", 1.0, Se2::new(0.0, 0.0, 0.0));
    put(&b, "odom", "base", 3.0, Se2::new(4.0, -2.0, 1.0));
    assert_pose(&b, "odom", "base", at(1.0), Se2::new(0.0, 0.0, 0.0));
    assert_pose(&b, "odom", "base", at(1.5), Se2::new(1.0, -0.5, 0.25));
    assert_pose(&b, "odom", "base", at(2.0), Se2::new(2.0, -1.0, 0.5));
    assert_pose(&b, "odom", "base", at(3.0), Se2::new(4.0, -2.0, 1.0));
    // interpolated on both sides of a V
    put(&b, "odom", "dock", 1.0, Se2::new(1.0, 0.0, 0.0));
    put(&b, "odom", "dock", 3.0, Se2::new(1.0, 4.0, 0.0));
    let odom_base = Se2::new(2.0, -1.0, 0.5);
    let odom_dock = Se2::new(1.0, 2.0, 0.0);
    assert_pose(&b, "dock", "base", at(2.0), odom_dock.inverse() * odom_base);
}

#[test]
fn rotation_takes_the_shortest_arc_across_pi() {
    let b = Buffer::new();
    put(&b, "odom", "base", 0.0, Se2::new(0.0, 0.0, 170f64.to_radians()));
    put(&b, "odom", "base", 1.0, Se2::new(0.0, 0.0, (-170f64).to_radians()));
    let mid = b.lookup("odom", "base", at(0.5)).unwrap().transform;
    assert!((mid.theta() - PI).abs() < 1e-9, "{}", mid.theta());
    let quarter = b.lookup("odom", "base", at(0.75)).unwrap().transform;
    assert!((quarter.theta() - (-175f64).to_radians()).abs() < 1e-9, "{}", quarter.theta());
}

#[test]
fn latest_is_the_minimum_newest_stamp_of_the_dynamic_links() {
    let b = Buffer::new();
    put_static(&b, "map", "odom", Se2::new(1.0, 0.0, 0.0));
    for t in [1.0, 2.0, 3.0] {
        put(&b, "odom", "base", t, Se2::new(t, 0.0, 0.0));
    }
    for t in [1.5, 2.5] {
        put(&b, "base", "arm", t, Se2::new(0.0, t, 0.0));
    }
    assert_eq!(b.latest_common_time("map", "arm").unwrap(), s(2.5));
    let r = b.lookup("map", "arm", At::Latest).unwrap();
    assert_eq!(r.stamp, s(2.5));
    assert!(r.transform.approx_eq(&Se2::new(3.5, 2.5, 0.0), 1e-9));
    // the static link alone does not count
    assert_eq!(b.lookup("map", "odom", At::Latest).unwrap().stamp, Stamp::ZERO);
    assert_eq!(b.lookup("map", "base", At::Latest).unwrap().stamp, s(3.0));
    // the same frame: identity, at that frame's newest stamp
    let same = b.lookup("base", "base", At::Latest).unwrap();
    assert_eq!((same.transform, same.stamp), (Se2::identity(), s(3.0)));
}

#[test]
fn no_extrapolation_past_future_or_beside_a_single_sample() {
    let b = Buffer::new();
    put(&b, "odom", "base", 1.0, Se2::identity());
    put(&b, "odom", "base", 2.0, Se2::identity());
    put(&b, "odom", "single", 5.0, Se2::identity());
    let expect = |target: &str, source: &str, t: f64, kind: Extrapolation, range: (f64, f64)| match b.lookup(
        target,
        source,
        at(t),
    ) {
        Err(LookupError::Extrapolation { kind: k, requested, oldest, newest, .. }) => {
            assert_eq!(k, kind);
            assert_eq!((requested, oldest, newest), (s(t), s(range.0), s(range.1)));
        }
        other => panic!("{target} <- {source} at {t}: {other:?}"),
    };
    expect("odom", "base", 0.5, Extrapolation::Past, (1.0, 2.0));
    expect("odom", "base", 2.000_000_001, Extrapolation::Future, (1.0, 2.0));
    expect("base", "odom", 2.5, Extrapolation::Future, (1.0, 2.0));
    expect("odom", "single", 4.0, Extrapolation::SingleSample, (5.0, 5.0));
    assert!(b.can_lookup("odom", "single", at(5.0)).unwrap());
    assert!(!b.can_lookup("odom", "base", at(0.999)).unwrap());
    assert!(b.can_lookup("odom", "base", at(1.0)).unwrap());
}

#[test]
fn reparenting_never_interpolates_across_the_change() {
    // map <- odom (static); base is under odom until t = 2, then directly under map.
    let b = Buffer::new();
    let map_odom = Se2::new(10.0, 0.0, 0.0);
    put_static(&b, "map", "odom", map_odom);
    put(&b, "odom", "base", 1.0, Se2::new(1.0, 0.0, 0.0));
    put(&b, "map", "base", 2.0, Se2::new(50.0, 0.0, 1.0));
    put(&b, "map", "base", 3.0, Se2::new(60.0, 0.0, 1.0));
    // before the change the older sample holds: no blend between odom's and map's samples
    assert_pose(&b, "map", "base", at(1.5), map_odom * Se2::new(1.0, 0.0, 0.0));
    assert_pose(&b, "map", "base", at(1.999), map_odom * Se2::new(1.0, 0.0, 0.0));
    assert_pose(&b, "map", "base", at(2.0), Se2::new(50.0, 0.0, 1.0));
    assert_pose(&b, "map", "base", at(2.5), Se2::new(55.0, 0.0, 1.0));
    assert_eq!(b.chain("map", "base", at(1.5)).unwrap(), ["base", "odom", "map"]);
    assert_eq!(b.chain("map", "base", at(2.5)).unwrap(), ["base", "map"]);
    let links = b.links();
    let base = links.iter().find(|l| l.child == "base").unwrap();
    assert_eq!(base.parent, "map");
}

#[test]
fn static_links_hold_at_every_stamp_and_survive_clear() {
    let b = Buffer::new();
    let base_laser = Se2::new(0.2, 0.0, PI);
    b.insert_static(StampedTransform::new("base", "laser", s(100.0), base_laser)).unwrap();
    for t in [-5.0, 0.0, 1e6] {
        let r = b.lookup("base", "laser", at(t)).unwrap();
        assert_eq!(r.stamp, s(t));
        assert_eq!(r.transform, base_laser);
    }
    put(&b, "odom", "base", 1.0, Se2::new(1.0, 0.0, 0.0));
    assert_pose(&b, "odom", "laser", At::Latest, Se2::new(1.0, 0.0, 0.0) * base_laser);
    b.clear();
    assert_eq!(b.lookup("base", "laser", At::Latest).unwrap().transform, base_laser);
    // the cleared link no longer joins odom and base: not connected, not unknown
    assert!(matches!(b.lookup("odom", "laser", At::Latest), Err(LookupError::NotConnected { .. })));
    assert_eq!(b.frames().unwrap(), ["base", "laser"]);
}

#[test]
fn the_latest_call_decides_a_links_kind() {
    let b = Buffer::new();
    put(&b, "a", "b", 1.0, Se2::new(1.0, 0.0, 0.0));
    put(&b, "a", "b", 2.0, Se2::new(2.0, 0.0, 0.0));
    b.insert_static(tf("a", "b", 0.0, 7.0, 0.0, 0.0)).unwrap();
    assert_eq!(b.links()[0].kind, LinkKind::Static);
    assert_pose(&b, "a", "b", at(1.5), Se2::new(7.0, 0.0, 0.0));
    assert_pose(&b, "a", "b", at(-100.0), Se2::new(7.0, 0.0, 0.0));
    put(&b, "a", "b", 3.0, Se2::new(3.0, 0.0, 0.0));
    assert_eq!(b.links()[0].kind, LinkKind::Dynamic);
    assert_eq!(b.links()[0].samples, 1, "the static value is not part of the history");
    assert!(matches!(
        b.lookup("a", "b", at(1.5)),
        Err(LookupError::Extrapolation { kind: Extrapolation::SingleSample, .. })
    ));
}

#[test]
fn cache_window_prunes_and_refuses_older_samples() {
    let b = Buffer::with_cache_duration(Duration::from_secs(1));
    for i in 0..=30 {
        put(&b, "odom", "base", i as f64 * 0.1, Se2::new(i as f64, 0.0, 0.0));
    }
    let info = &b.links()[0];
    // newest 3.0: samples at 2.0 ..= 3.0 stay (exactly the window's age is kept)
    assert_eq!((info.oldest, info.newest, info.samples), (Some(s(2.0)), s(3.0), 11));
    assert_eq!(info.pruned, 20);
    assert!(matches!(
        b.lookup("odom", "base", at(1.95)),
        Err(LookupError::Extrapolation { kind: Extrapolation::Past, .. })
    ));
    // older than newest − window: refused, nothing changes
    match b.insert(tf("odom", "base", 1.999_999_999, 0.0, 0.0, 0.0)) {
        Err(InsertError::TooOld { stamp, oldest_allowed, .. }) => {
            assert_eq!((stamp, oldest_allowed), (s(1.999_999_999), s(2.0)));
        }
        other => panic!("{other:?}"),
    }
    // exactly at the edge, and out of order inside the window: accepted
    b.insert(tf("odom", "base", 2.0, 99.0, 0.0, 0.0)).unwrap();
    b.insert(tf("odom", "base", 2.05, 42.0, 0.0, 0.0)).unwrap();
    assert_pose(&b, "odom", "base", at(2.05), Se2::new(42.0, 0.0, 0.0));
    assert_pose(&b, "odom", "base", at(2.025), Se2::new(70.5, 0.0, 0.0));
    assert_eq!(b.links()[0].samples, 12);
}

#[test]
fn count_bound_keeps_the_newest_samples() {
    let b = Buffer::with_config(BufferConfig {
        cache_duration: Duration::from_secs(1000),
        max_samples_per_link: 5,
    });
    for i in 0..10 {
        put(&b, "odom", "base", i as f64, Se2::new(i as f64, 0.0, 0.0));
    }
    let info = &b.links()[0];
    assert_eq!((info.samples, info.oldest, info.newest, info.pruned), (5, Some(s(5.0)), s(9.0), 5));
    assert_pose(&b, "odom", "base", at(5.5), Se2::new(5.5, 0.0, 0.0));
    assert!(b.lookup("odom", "base", at(4.5)).is_err());
}

#[test]
fn repeated_stamps_replace_in_place() {
    let b = Buffer::new();
    for i in 0..1000 {
        put(&b, "odom", "base", 1.0, Se2::new(i as f64, 0.0, 0.0));
        put(&b, "odom", "base", 2.0, Se2::new(-(i as f64), 0.0, 0.0));
    }
    let info = &b.links()[0];
    assert_eq!((info.samples, info.inserts, info.pruned), (2, 2000, 0));
    assert_pose(&b, "odom", "base", at(1.0), Se2::new(999.0, 0.0, 0.0));
    assert_pose(&b, "odom", "base", at(2.0), Se2::new(-999.0, 0.0, 0.0));
}

#[test]
fn time_travel_through_a_fixed_frame() {
    // The robot drives +x in odom; where was the laser at t = 1, seen from the laser at t = 3?
    let b = Buffer::new();
    for t in [1.0, 2.0, 3.0] {
        put(&b, "odom", "base", t, Se2::new(t, 0.0, 0.0));
    }
    put_static(&b, "base", "laser", Se2::new(0.5, 0.0, PI / 2.0));
    let r = b.lookup_between("laser", at(3.0), "laser", at(1.0), "odom").unwrap();
    assert!(r.parent == "laser" && r.child == "laser");
    assert_eq!(r.stamp, s(3.0));
    // 2 m behind a laser turned +90° is at (0, +2) in the laser frame
    assert!(r.transform.approx_eq(&Se2::new(0.0, 2.0, 0.0), 1e-9), "{:?}", r.transform);
    let latest = b.lookup_between("base", At::Latest, "base", at(2.0), "odom").unwrap();
    assert_eq!(latest.stamp, s(3.0));
    assert!(latest.transform.approx_eq(&Se2::new(-1.0, 0.0, 0.0), 1e-9));
    assert!(b.lookup_between("base", at(9.0), "base", at(1.0), "odom").is_err());
}

#[test]
fn disconnected_trees_are_not_connected_whatever_the_stamps() {
    let b = Buffer::new();
    put(&b, "map", "odom", 1.0, Se2::identity());
    put(&b, "world", "gps", 5.0, Se2::identity());
    for when in [At::Latest, at(1.0), at(5.0), at(100.0), at(-3.0)] {
        match b.lookup("odom", "gps", when) {
            Err(LookupError::NotConnected { target, source, target_root, source_root }) => {
                assert_eq!([target, source, target_root, source_root], ["odom", "gps", "map", "world"]);
            }
            other => panic!("at {when}: {other:?}"),
        }
        assert!(!b.can_lookup("odom", "gps", when).unwrap());
    }
}

#[test]
fn unknown_and_same_frames() {
    let b = Buffer::new();
    put(&b, "map", "odom", 1.0, Se2::identity());
    assert!(
        matches!(b.lookup("map", "nowhere", At::Latest), Err(LookupError::UnknownFrame { frame }) if frame == "nowhere")
    );
    assert!(matches!(b.lookup("nowhere", "map", at(1.0)), Err(LookupError::UnknownFrame { .. })));
    // the same valid frame is the identity at the requested time, even if never seen
    let r = b.lookup("unseen", "unseen", at(4.0)).unwrap();
    assert_eq!((r.transform, r.stamp), (Se2::identity(), s(4.0)));
    assert_eq!(b.chain("unseen", "unseen", At::Latest).unwrap(), ["unseen"]);
    assert!(b.can_lookup("map", "map", at(-1.0)).unwrap());
}

#[test]
fn loops_are_refused_and_change_nothing() {
    let b = Buffer::new();
    put(&b, "a", "b", 1.0, Se2::new(1.0, 0.0, 0.0));
    put(&b, "b", "c", 1.0, Se2::new(1.0, 0.0, 0.0));
    let before = (b.frames(), b.links());
    for (parent, child) in [("c", "a"), ("b", "a"), ("c", "b")] {
        match b.insert(tf(parent, child, 2.0, 0.0, 0.0, 0.0)) {
            Err(InsertError::Loop { parent: p, child: c }) => {
                assert_eq!((p.as_str(), c.as_str()), (parent, child))
            }
            other => panic!("{parent} -> {child}: {other:?}"),
        }
        assert!(matches!(
            b.insert_static(tf(parent, child, 2.0, 0.0, 0.0, 0.0)),
            Err(InsertError::Loop { .. })
        ));
    }
    assert_eq!((b.frames(), b.links()), before);
    assert!(matches!(b.insert(tf("a", "a", 1.0, 0.0, 0.0, 0.0)), Err(InsertError::SelfTransform { .. })));
    // re-parenting c from b to a is no loop
    put(&b, "a", "c", 2.0, Se2::identity());
    assert_eq!(b.chain("a", "c", at(2.0)).unwrap(), ["c", "a"]);
}

#[test]
fn bad_ids_are_refused_on_insert_and_on_lookup() {
    let b = Buffer::new();
    put(&b, "map", "odom", 1.0, Se2::identity());
    let too_long = "x".repeat(64);
    let cases: [(&str, FrameIdError); 5] = [
        ("", FrameIdError::Empty),
        ("/map", FrameIdError::LeadingSlash),
        ("base link", FrameIdError::Whitespace { at: 4 }),
        ("base\nlink", FrameIdError::Control { at: 4 }),
        (&too_long, FrameIdError::TooLong { len: 64 }),
    ];
    for (bad, why) in cases {
        for t in [tf("map", bad, 2.0, 0.0, 0.0, 0.0), tf(bad, "odom", 2.0, 0.0, 0.0, 0.0)] {
            match b.insert(t) {
                Err(InsertError::InvalidFrame { frame, reason }) => {
                    assert_eq!((frame.as_str(), reason), (bad, why))
                }
                other => panic!("{bad:?}: {other:?}"),
            }
        }
        match b.lookup("map", bad, At::Latest) {
            Err(LookupError::InvalidFrame { frame, reason }) => {
                assert_eq!((frame.as_str(), reason), (bad, why))
            }
            other => panic!("{bad:?}: {other:?}"),
        }
        assert!(matches!(b.lookup(bad, bad, At::Latest), Err(LookupError::InvalidFrame { .. })));
    }
    for x in [f64::NAN, f64::INFINITY] {
        assert!(matches!(b.insert(tf("map", "odom", 2.0, x, 0.0, 0.0)), Err(InsertError::NonFinite { .. })));
        assert!(matches!(
            b.insert_static(tf("map", "new", 2.0, 0.0, 0.0, x)),
            Err(InsertError::NonFinite { .. })
        ));
    }
    // nothing refused was stored, not even the names
    assert_eq!(b.frames().unwrap(), ["map", "odom"]);
    assert_eq!(b.links()[0].samples, 1);
    assert!(matches!(b.lookup("map", "new", At::Latest), Err(LookupError::UnknownFrame { .. })));
}

#[test]
fn errors_say_what_happened_in_words() {
    let b = Buffer::new();
    put(&b, "odom", "base", 1.0, Se2::identity());
    put(&b, "odom", "base", 2.0, Se2::identity());
    let e = b.lookup("odom", "base", at(3.0)).unwrap_err().to_string();
    assert_eq!(
        e,
        "no data for \"odom\" -> \"base\" at 3.000000000: that is after the newest sample (2.000000000; oldest 1.000000000)"
    );
    let e = b.insert(tf("/odom", "base", 1.0, 0.0, 0.0, 0.0)).unwrap_err().to_string();
    assert_eq!(e, "frame id \"/odom\" is not valid: it starts with '/' (write 'map', not '/map')");
}

#[test]
fn out_of_order_history_loops_are_reported_not_followed_forever() {
    // b is under a, then re-parented under c; a later sample puts a under b. An old sample of
    // b (under a) inserted out of order makes a loop at t = 2 in the history.
    let b = Buffer::new();
    put(&b, "a", "b", 1.0, Se2::identity());
    put(&b, "c", "b", 3.0, Se2::identity());
    put(&b, "b", "a", 1.0, Se2::identity());
    put(&b, "b", "a", 3.0, Se2::identity());
    put(&b, "a", "b", 2.0, Se2::identity());
    put(&b, "root", "c", 1.0, Se2::identity());
    put(&b, "root", "c", 3.0, Se2::identity());
    match b.lookup("root", "a", at(2.5)) {
        Err(LookupError::Loop { at, .. }) => assert_eq!(at, s(2.5)),
        other => panic!("{other:?}"),
    }
    assert!(b.lookup("root", "a", at(3.0)).is_ok());
}

/// The widest span a link can hold (the window is at most `i64::MAX` ns, about 292 years):
/// stamps between its two samples interpolate exactly, and an older sample is pruned.
#[test]
fn the_widest_span_a_link_holds_interpolates_exactly() {
    let config = BufferConfig { cache_duration: Duration::MAX, ..Default::default() };
    let buffer = Buffer::with_config(config);
    let far = 4_600_000_000_000_000_000i64; // about 146 years either side of 0
    for (stamp, x) in [(-far, 0.0), (far, 10.0)] {
        let t = StampedTransform::new("odom", "base", Stamp::from_nanos(stamp), Se2::new(x, 0.0, 0.0));
        buffer.insert(t).unwrap();
    }
    for (stamp, x) in [(0, 5.0), (far / 2, 7.5), (-far / 2, 2.5)] {
        let found = buffer.lookup("odom", "base", At::Stamp(Stamp::from_nanos(stamp))).unwrap();
        assert!(found.transform.approx_eq(&Se2::new(x, 0.0, 0.0), 1e-9), "at {stamp}: {found:?}");
    }
    // A sample more than i64::MAX ns before the newest is refused, and the two stay.
    let beyond = StampedTransform::new(
        "odom",
        "base",
        Stamp::from_nanos(-far - 100_000_000_000_000_000),
        Se2::identity(),
    );
    assert!(matches!(buffer.insert(beyond), Err(InsertError::TooOld { .. })));
    assert_eq!(buffer.links()[0].samples, 2);
}
