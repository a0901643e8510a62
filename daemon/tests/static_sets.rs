//! Sets of static links against a real daemon: `frametree static --urdf` (a planar robot with
//! a laser, a camera pitched down, a caster and two wheels), `static --file` (a TOML list),
//! and `serve --statics`. A set goes in whole or not at all, with every problem listed.

mod common;

use std::time::Duration;

use common::{Daemon, TempDir, client, eventually, run, unique_root};
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};

const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/planar_robot.urdf");

fn text(out: &std::process::Output) -> (String, String) {
    (String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn a_urdf_with_a_tilted_camera_is_refused_whole_then_taken_with_project() {
    let root = unique_root("urdf");
    let _daemon = Daemon::start(&root, &[]);
    let client = client(&root);

    let out = run(&["static", "--service", &root, "--urdf", URDF]);
    let (_, err) = text(&out);
    assert!(!out.status.success(), "a tilted camera must fail the set");
    assert!(
        err.contains("camera_mount") && err.contains("pitch 0.400000") && err.contains("nothing was stored"),
        "{err}"
    );
    assert!(client.links().expect("links").is_empty(), "nothing of the set may be stored");

    let out = run(&["static", "--service", &root, "--urdf", URDF, "--project"]);
    let (stdout, err) = text(&out);
    assert!(out.status.success(), "{err}");
    for joint in ["wheel_left_joint", "wheel_right_joint"] {
        assert!(stdout.contains(&format!("skipped joint \"{joint}\" (continuous)")), "{stdout}");
    }
    assert!(stdout.contains("stored base_link -> laser"), "{stdout}");
    let laser = client.lookup("base_link", "laser", At::Latest).expect("laser");
    assert!(laser.transform.approx_eq(&Se2::new(0.2, 0.0, 0.0), 1e-12));
    let camera = client.lookup("base_link", "camera", At::Latest).expect("camera, yaw kept");
    assert!(camera.transform.approx_eq(&Se2::new(0.15, 0.02, 0.1), 1e-9), "{camera:?}");
    assert!(client.lookup("base_link", "caster", At::Latest).is_ok());
    assert!(client.lookup("base_link", "wheel_left", At::Latest).is_err(), "moving joints are not statics");
}

#[test]
fn a_toml_list_is_checked_whole_and_against_the_tree() {
    let root = unique_root("static-file");
    let _daemon = Daemon::start(&root, &[]);
    let client = client(&root);
    let dir = TempDir::new("static-file");
    let write = |name: &str, body: &str| {
        let path = dir.0.join(name);
        std::fs::write(&path, body).expect("write");
        path.to_string_lossy().into_owned()
    };
    let link = |p: &str, c: &str, x: &str| {
        format!("[[link]]\nparent = \"{p}\"\nchild = \"{c}\"\nx = {x}\ny = 0\ntheta = 0\n")
    };

    // Two problems: both listed, nothing stored.
    let bad = write(
        "bad.toml",
        &(link("base", "laser", "0.2") + &link("base", "base", "0") + &link("base", "imu", "nan")),
    );
    let out = run(&["static", "--service", &root, "--file", &bad]);
    let (_, err) = text(&out);
    assert!(!out.status.success());
    assert!(err.contains("2 problems") && err.contains("link 2") && err.contains("link 3"), "{err}");
    assert!(client.links().expect("links").is_empty());

    // Against the tree: laser is held under another parent already.
    client
        .insert_static(&StampedTransform::new("mount", "laser", Stamp::now(), Se2::identity()))
        .expect("stored");
    let good = write("good.toml", &(link("base", "imu", "0.1") + &link("base", "laser", "0.2")));
    let out = run(&["static", "--service", &root, "--file", &good]);
    let (_, err) = text(&out);
    assert!(!out.status.success() && err.contains("laser is already a child of mount"), "{err}");
    assert!(client.lookup("base", "imu", At::Latest).is_err(), "imu must not be stored either");

    let fine = write("fine.toml", &(link("base", "imu", "0.1") + &link("mount", "laser", "0.2")));
    let out = run(&["static", "--service", &root, "--file", &fine, "--check"]);
    assert!(out.status.success() && text(&out).0.contains("would store base -> imu"), "{:?}", text(&out));
    assert!(client.lookup("base", "imu", At::Latest).is_err(), "--check stores nothing");
    let out = run(&["static", "--service", &root, "--file", &fine]);
    assert!(out.status.success(), "{:?}", text(&out));
    let laser = client.lookup("mount", "laser", At::Latest).expect("laser");
    assert!(laser.transform.approx_eq(&Se2::new(0.2, 0.0, 0.0), 1e-12));
}

#[test]
fn serve_loads_statics_at_start_or_refuses_to_start() {
    let root = unique_root("serve-statics");
    // The tilted camera: the daemon must not start.
    let out = std::process::Command::new(common::binary())
        .args(["serve", "--no-state", "--service", &root, "--statics", URDF])
        .output()
        .expect("run");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("camera_mount"), "{:?}", out);

    let dir = TempDir::new("serve-statics");
    let list = dir.0.join("statics.toml");
    std::fs::write(&list, "[[link]]\nparent = \"base_link\"\nchild = \"laser\"\nx = 0.2\ny = 0\ntheta = 0\n")
        .unwrap();
    let _daemon = Daemon::start(&root, &["--statics", &list.to_string_lossy()]);
    let client = client(&root);
    let found = eventually(Duration::from_secs(5), || client.lookup("base_link", "laser", At::Latest).ok());
    assert!(found.is_some_and(|t| t.transform.approx_eq(&Se2::new(0.2, 0.0, 0.0), 1e-12)));
}
