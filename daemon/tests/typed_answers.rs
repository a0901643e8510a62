//! Each administrative request's typed answer through a real daemon: a static insert, a
//! removal and a clear each say where they stand with the state file (saved, no state file,
//! not saved), and a removal whether there was a link, a clear how many links changed.

mod common;

use common::{Daemon, TempDir, client, unique_root};
use frametree::ipc::{ClientError, Persistence};
use frametree::{Se2, Stamp, StampedTransform};

fn link(parent: &str, child: &str) -> StampedTransform {
    StampedTransform::new(parent, child, Stamp::ZERO, Se2::new(0.1, 0.0, 0.0))
}

#[test]
fn a_daemon_with_a_state_file_says_what_was_saved_and_what_was_not() {
    let dir = TempDir::new("typed-answers");
    let sub = dir.0.join("sub");
    std::fs::create_dir_all(&sub).unwrap();
    let state = sub.join("state.json");
    let daemon = Daemon::start(&unique_root("typed-answers"), &["--state", state.to_str().unwrap()]);
    let c = client(&daemon.root);
    for child in ["laser", "sonar", "gps"] {
        assert_eq!(c.insert_static_persisted(&link("base", child)).unwrap(), Persistence::Saved);
    }
    c.insert(&StampedTransform::new("odom", "base", Stamp::from_nanos(5), Se2::identity())).unwrap();

    assert!(c.remove_link("laser").unwrap(), "there was a link");
    assert!(!std::fs::read_to_string(&state).unwrap().contains("laser"), "removed from the file first");
    assert!(!c.remove_link("nowhere").unwrap(), "there was none");
    // Dynamic samples only: one link changed, statics kept.
    assert_eq!(c.clear(true).unwrap(), 1);
    assert!(std::fs::read_to_string(&state).unwrap().contains("sonar"));

    // The state file cannot be written any more: each answer says so.
    std::fs::remove_dir_all(&sub).unwrap();
    let err = c.remove_link("sonar");
    assert!(matches!(err, Err(ClientError::NotPersisted { ref child, .. }) if child == "sonar"), "{err:?}");
    let err = c.clear(false);
    assert!(matches!(err, Err(ClientError::NotPersisted { .. })), "{err:?}");
    let err = c.insert_static_persisted(&link("base", "radar"));
    assert!(matches!(err, Err(ClientError::NotPersisted { ref child, .. }) if child == "radar"), "{err:?}");
}

#[test]
fn a_daemon_without_a_state_file_says_so() {
    let daemon = Daemon::start(&unique_root("typed-answers-no-state"), &[]);
    let c = client(&daemon.root);
    assert_eq!(c.insert_static_persisted(&link("base", "laser")).unwrap(), Persistence::NoStateFile);
    assert_eq!(c.replace_static(&link("mast", "laser")).unwrap(), Persistence::NoStateFile);
    c.insert_static(&link("base", "sonar")).unwrap();
    assert!(c.remove_link("sonar").unwrap());
    assert_eq!(c.clear(false).unwrap(), 1, "the one link left");
}
