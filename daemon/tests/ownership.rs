//! Who owns a frame: the first live publisher of a child owns it; another's updates are
//! refused, counted on both sides and shown with both names; the owner's death releases it;
//! `--takeover` hands it over deliberately.

mod common;

use std::time::Duration;

use common::{Daemon, client, eventually, stdout, unique_root};
use frametree::ipc::PublisherBuilder;
use frametree::wire::Refusal;
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};

fn base(parent: &str, x: f64) -> StampedTransform {
    StampedTransform::new(parent, "base_link", Stamp::now(), Se2::new(x, 0.0, 0.0))
}

#[test]
fn a_second_publisher_of_a_child_is_refused_until_the_owner_dies() {
    let daemon = Daemon::start(&unique_root("owners"), &[]);
    let root = daemon.root.as_str();
    let c = client(root);
    let mut wheels = PublisherBuilder::new().service(root).name("wheels").build().unwrap();
    let mut slam = PublisherBuilder::new().service(root).name("slam").build().unwrap();
    wheels.send(&base("odom", 1.0)).unwrap();
    wheels.flush().unwrap();
    for _ in 0..10 {
        slam.send(&base("map", 2.0)).unwrap();
        wheels.send(&base("odom", 1.0)).unwrap();
    }
    slam.flush().unwrap();
    wheels.flush().unwrap();
    let d = slam.delivery();
    assert_eq!((d.stored, d.refused), (0, 10), "{d:?}");
    match &d.last_refusal {
        Some(Refusal::NotOwner { child, owner, .. }) => {
            assert_eq!((child.as_str(), owner.as_str()), ("base_link", "wheels"))
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(wheels.delivery().stored, 11);
    assert_eq!(c.lookup("odom", "base_link", At::Latest).unwrap().parent.as_str(), "odom", "never flipped");
    let (stats, _) = c.stats().unwrap();
    assert_eq!(stats.not_owner, 10);

    let text = stdout(&["frames", "--service", root]);
    assert!(text.contains("publisher wheels") && text.contains("(alive since"), "{text}");
    assert!(text.contains("10 updates refused from slam"), "{text}");
    let view = stdout(&["monitor", "--count", "1", "--service", root]);
    assert!(view.contains("base_link: owned by wheels; 10 updates refused from slam"), "{view}");

    // The owner goes: its link is released, and the other may publish.
    drop(wheels);
    let taken = eventually(Duration::from_secs(10), || {
        slam.send(&base("map", 3.0)).unwrap();
        slam.flush().ok()?;
        (slam.delivery().stored > 0).then_some(())
    });
    assert!(taken.is_some(), "released when the owner died");
    assert_eq!(c.lookup("map", "base_link", At::Latest).unwrap().parent.as_str(), "map");
}

#[test]
fn takeover_hands_a_child_over_deliberately() {
    let daemon = Daemon::start(&unique_root("takeover"), &[]);
    let root = daemon.root.as_str();
    let mut first = PublisherBuilder::new().service(root).name("first").build().unwrap();
    first.send(&base("odom", 1.0)).unwrap();
    first.flush().unwrap();
    let mut second = PublisherBuilder::new().service(root).name("second").takeover(true).build().unwrap();
    second.send(&base("odom", 2.0)).unwrap();
    second.flush().unwrap();
    assert_eq!(second.delivery().stored, 1);
    first.send(&base("odom", 3.0)).unwrap();
    first.flush().unwrap();
    assert_eq!(first.delivery().refused, 1, "the old owner is refused now");
    let owners = client(root).owners().unwrap();
    assert_eq!(owners[0].owner.as_ref().map(|o| o.1.as_str()), Some("second"));
    assert!(owners[0].alive);
}
