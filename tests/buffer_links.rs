//! Changing the tree beyond inserts: removing a link (its child becomes a root), clearing a
//! link's samples (a static value stays), emptying every link (frames stay known); and adding
//! many frames while lookups keep answering.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use frametree::{At, Buffer, LookupError, Se2, Stamp, StampedTransform, TransformSource};

fn s(secs: f64) -> Stamp {
    Stamp::from_secs_f64(secs)
}

fn tree() -> Buffer {
    let b = Buffer::new();
    b.insert_static(StampedTransform::new("map", "odom", s(0.0), Se2::new(1.0, 0.0, 0.0))).unwrap();
    b.insert(StampedTransform::new("odom", "base", s(1.0), Se2::new(0.0, 0.0, 0.0))).unwrap();
    b.insert(StampedTransform::new("odom", "base", s(2.0), Se2::new(1.0, 0.0, 0.0))).unwrap();
    b
}

#[test]
fn remove_link_makes_the_child_a_root_static_or_dynamic() {
    let b = tree();
    assert!(b.remove_link("base"));
    assert!(!b.remove_link("base"), "nothing left to remove");
    assert!(matches!(b.lookup("map", "base", At::Latest), Err(LookupError::NotConnected { .. })));
    assert!(b.remove_link("odom"));
    assert!(matches!(b.lookup("map", "odom", At::Latest), Err(LookupError::NotConnected { .. })));
    assert!(!b.remove_link("map"), "a root holds nothing");
    assert!(!b.remove_link("never_seen"));
    assert!(b.frames().unwrap().is_empty());
    // Removed links take new data again, of either kind.
    b.insert(StampedTransform::new("map", "odom", s(3.0), Se2::new(2.0, 0.0, 0.0))).unwrap();
    assert_eq!(b.lookup("map", "odom", At::Latest).unwrap().transform.x(), 2.0);
}

#[test]
fn clear_link_drops_samples_but_keeps_a_static_value() {
    let b = tree();
    assert!(b.clear_link("base"));
    assert!(!b.clear_link("base"), "already empty");
    assert!(matches!(b.lookup("odom", "base", At::Latest), Err(LookupError::NotConnected { .. })));
    assert!(!b.clear_link("odom"), "a static link has no samples to drop");
    assert_eq!(b.lookup("map", "odom", At::Stamp(s(9.0))).unwrap().transform.x(), 1.0);
    assert!(!b.clear_link("nowhere"));
}

#[test]
fn remove_all_empties_every_link_and_keeps_the_frames_known() {
    let b = tree();
    b.remove_all();
    assert!(b.links().is_empty());
    assert!(b.frames().unwrap().is_empty());
    // Known, so not connected rather than unknown.
    assert!(matches!(b.lookup("map", "base", At::Latest), Err(LookupError::NotConnected { .. })));
    assert!(!b.remove_link("odom"));
}

#[test]
fn a_hundred_thousand_new_frames_while_lookups_keep_answering() {
    let b = Arc::new(tree());
    let done = Arc::new(AtomicBool::new(false));
    let answered = Arc::new(AtomicU64::new(0));
    let reader = {
        let (b, done, answered) = (Arc::clone(&b), Arc::clone(&done), Arc::clone(&answered));
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                let t = b.lookup("map", "base", At::Stamp(s(1.5))).expect("the old path keeps answering");
                assert!(t.transform.approx_eq(&Se2::new(1.5, 0.0, 0.0), 1e-12));
                answered.fetch_add(1, Ordering::Relaxed);
            }
        })
    };
    let n = 100_000;
    for i in 0..n {
        let parent = if i == 0 { "base".to_owned() } else { format!("x{}", i / 2) };
        b.insert_static(StampedTransform::new(
            &parent,
            &format!("x{i}"),
            Stamp::ZERO,
            Se2::new(0.0, 1.0, 0.0),
        ))
        .unwrap();
    }
    done.store(true, Ordering::Relaxed);
    reader.join().unwrap();
    assert!(answered.load(Ordering::Relaxed) > 0);
    // x99999 is 17 links below x0: 18 links of y = 1 below base.
    let deep = b.lookup("base", "x99999", At::Latest).unwrap();
    assert!(deep.transform.approx_eq(&Se2::new(0.0, 18.0, 0.0), 1e-9), "{}", deep.transform);
    assert_eq!(b.frames().unwrap().len(), n + 3);
}

/// A cleared, removed or static-made link keeps its ring (rings only grow): the samples that
/// come after it, fewer than the ring holds or many more, start from an empty history and are
/// all found again, interpolated, with no trace of the old ones.
#[test]
fn a_link_refilled_after_a_clear_answers_from_its_new_samples_only() {
    let b = Buffer::new();
    let fill = |from: i64, n: i64, offset: f64| {
        for k in from..from + n {
            let value = Se2::new(k as f64 + offset, 0.0, 0.0);
            b.insert(StampedTransform::new("odom", "base", Stamp::from_nanos(k * 1_000), value)).unwrap();
        }
    };
    let check = |from: i64, n: i64, offset: f64| {
        let at = |t: i64| b.lookup("odom", "base", At::Stamp(Stamp::from_nanos(t)));
        for k in from..from + n - 1 {
            let mid = at(k * 1_000 + 500).unwrap().transform.x();
            assert!((mid - (k as f64 + 0.5 + offset)).abs() < 1e-12, "at {k}.5: {mid}");
        }
        assert!(at(from * 1_000 - 1).is_err(), "nothing older than the refill");
        assert_eq!(b.links()[0].samples, n as usize);
    };
    fill(0, 100, 0.0); // a ring of 128
    for (round, change) in ["clear", "remove", "static"].into_iter().enumerate() {
        match change {
            "clear" => assert!(b.clear_link("base")),
            "remove" => assert!(b.remove_link("base")),
            _ => {
                b.insert_static(StampedTransform::new("odom", "base", Stamp::ZERO, Se2::identity())).unwrap()
            }
        }
        let from = 1_000 * (round as i64 + 1);
        let offset = 0.25 * (round as f64 + 1.0);
        // Fewer samples than the kept ring holds, then past it (the ring grows from there).
        fill(from, 10, offset);
        check(from, 10, offset);
        fill(from + 10, 290, offset);
        check(from, 300, offset);
    }
}
