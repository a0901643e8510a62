//! The link removal calls of `Buffer` (issue 9 stopgap): remove a link, clear one link's
//! dynamic samples, remove every link.

use frametree::{At, Buffer, LinkKind, LookupError, Se2, Stamp, StampedTransform, TransformSource};

fn t(parent: &str, child: &str, s: i64) -> StampedTransform {
    StampedTransform::new(parent, child, Stamp::from_nanos(s), Se2::new(s as f64, 0.0, 0.0))
}

#[test]
fn remove_link_makes_the_child_a_root_whatever_its_kind() {
    let b = Buffer::new();
    b.insert_static(t("base", "laser", 0)).unwrap();
    b.insert(t("odom", "base", 1)).unwrap();
    assert!(b.remove_link("laser"));
    assert!(matches!(b.lookup("base", "laser", At::Latest), Err(LookupError::NotConnected { .. })));
    assert!(!b.remove_link("laser"), "nothing left");
    assert!(!b.remove_link("never"));
    assert!(b.remove_link("base"));
    assert!(b.links().is_empty());
    // A removed static may come back under another parent, or as dynamic.
    b.insert(t("mast", "laser", 5)).unwrap();
    assert_eq!(b.links()[0].kind, LinkKind::Dynamic);
}

#[test]
fn clear_link_keeps_a_static_and_remove_all_drops_everything() {
    let b = Buffer::new();
    b.insert_static(t("base", "laser", 0)).unwrap();
    b.insert(t("odom", "base", 1)).unwrap();
    assert!(!b.clear_link("laser"), "a static has no samples");
    assert!(b.can_lookup("base", "laser", At::Latest).unwrap());
    assert!(b.clear_link("base"));
    assert_eq!(b.links().len(), 1);
    b.insert(t("odom", "base", 1)).unwrap();
    b.remove_all();
    assert!(b.links().is_empty());
}
