//! How the commands behave for a person at a shell: a reader that goes away (`| head`) ends
//! them quietly, and `--help` shows the options every subcommand takes apart from its own.

mod common;

use std::io::{BufRead, BufReader};
use std::os::unix::process::ExitStatusExt;
use std::process::{Command, Stdio};

use common::{Daemon, HANG_GUARD, client, eventually, run, unique_root};
use frametree::{Se2, Stamp, StampedTransform, TransformSource};

#[test]
fn echo_into_a_closed_pipe_ends_quietly() {
    let daemon = Daemon::start(&unique_root("epipe"), &[]);
    client(&daemon.root)
        .insert_static(&StampedTransform::new("map", "odom", Stamp::now(), Se2::new(1.0, 2.0, 0.5)))
        .expect("stored");
    for extra in [&[][..], &["--json"][..]] {
        let mut child = Command::new(common::binary())
            .args(["echo", "map", "odom", "--rate", "200", "--service", &daemon.root])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn echo");
        let mut lines = BufReader::new(child.stdout.take().expect("stdout"));
        let mut first = String::new();
        lines.read_line(&mut first).expect("a first line");
        assert!(!first.trim().is_empty(), "{first:?}");
        drop(lines); // `head -1` is done: the pipe closes
        let status = eventually(HANG_GUARD, || child.try_wait().expect("wait"))
            .expect("echo must end once nobody reads it");
        let stderr = std::io::read_to_string(child.stderr.take().expect("stderr")).expect("stderr");
        assert!(status.success() || status.signal() == Some(libc::SIGPIPE), "{status:?}: {stderr}");
        assert!(stderr.is_empty(), "nothing on stderr, no 'Broken pipe', no panic: {stderr:?}");
    }
}

#[test]
fn help_shows_global_options_apart() {
    for sub in ["echo", "frames", "static"] {
        let out = run(&[sub, "--help"]);
        let help = String::from_utf8_lossy(&out.stdout);
        let global =
            help.find("Global options:").unwrap_or_else(|| panic!("{sub}: no global heading:\n{help}"));
        for flag in ["--verbose", "--quiet", "--service"] {
            let at = help.find(flag).unwrap_or_else(|| panic!("{sub}: {flag} missing"));
            assert!(at > global, "{sub}: {flag} belongs under Global options:\n{help}");
        }
    }
}

#[test]
fn static_says_what_it_stored_and_takes_negative_and_non_finite_numbers_as_values() {
    let daemon = Daemon::start(&unique_root("static-says"), &[]);
    let out = run(&["static", "map", "odom", "1", "-2", "0.5", "--service", &daemon.root]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{out:?}");
    assert!(said.starts_with("stored map -> odom: x 1 m, y -2 m, θ 0.5 rad (not saved"), "{said}");

    let out = run(&["static", "-q", "odom", "base", "0", "0", "0", "--service", &daemon.root]);
    assert!(out.status.success() && out.stdout.is_empty(), "-q says nothing: {out:?}");

    // `-inf` is a value, not a flag, and it is refused as the non-finite number it is.
    let out = run(&["static", "base", "laser", "0", "0", "-inf", "--service", &daemon.root]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(!err.contains("unexpected argument") && err.contains("finite"), "{err}");
    assert!(client(&daemon.root).lookup("base", "laser", frametree::At::Latest).is_err(), "nothing stored");
}

#[test]
fn serve_keeps_statics_in_the_users_state_directory_by_default() {
    let home = common::TempDir::new("xdg-state");
    let root = unique_root("default-state");
    let serve = || {
        Command::new(common::binary())
            .args(["serve", "-q", "--service", &root])
            .env("XDG_STATE_HOME", &home.0)
            .stdin(Stdio::null())
            .spawn()
            .expect("spawn serve")
    };
    let stop = |mut child: std::process::Child| {
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        eventually(HANG_GUARD, || child.try_wait().expect("wait")).expect("serve stops at SIGTERM");
    };
    let c = client(&root);
    let daemon = serve();
    eventually(HANG_GUARD, || c.hello().ok()).expect("serve comes up");
    c.insert_static(&StampedTransform::new("map", "odom", Stamp::now(), Se2::new(1.0, 2.0, 0.5)))
        .expect("stored");
    stop(daemon);
    let file = home.0.join("frametree").join(format!("{}.json", root.replace('/', "%2F")));
    assert!(file.exists(), "the state file is {}", file.display());
    let mode = std::fs::metadata(home.0.join("frametree")).unwrap().permissions();
    assert_eq!(std::os::unix::fs::PermissionsExt::mode(&mode) & 0o777, 0o700, "only the user reads it");

    let daemon = serve();
    let back = eventually(HANG_GUARD, || c.lookup("map", "odom", frametree::At::Latest).ok());
    stop(daemon);
    assert!(
        back.is_some_and(|t| t.transform.approx_eq(&Se2::new(1.0, 2.0, 0.5), 1e-12)),
        "the static came back"
    );
}

#[test]
fn static_stored_again_unchanged_says_so_and_not_that_the_daemon_has_no_state_file() {
    let dir = common::TempDir::new("static-again");
    let state = dir.0.join("state.json");
    let daemon = Daemon::start(&unique_root("static-again"), &["--state", state.to_str().unwrap()]);
    let root = daemon.root.as_str();
    let said = |args: &[&str]| {
        let out = run(&[&["static", "--service", root][..], args].concat());
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let first = said(&["base_link", "sonar", "0.1", "0", "0"]);
    assert!(first.contains("(saved in the daemon's state file)"), "{first}");
    let again = said(&["base_link", "sonar", "0.1", "0", "0"]);
    assert!(again.contains("unchanged") && !again.contains("no --state file"), "{again}");
    let moved = said(&["base_link", "sonar", "0.2", "0", "0"]);
    assert!(moved.contains("(saved in the daemon's state file)"), "{moved}");

    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/planar_robot.urdf");
    let first = said(&["--urdf", urdf, "--project"]);
    assert!(first.contains("stored base_link -> laser") && !first.contains("unchanged"), "{first}");
    assert!(!first.contains("no --state file"), "{first}");
    let again = said(&["--urdf", urdf, "--project"]);
    let laser = again.lines().find(|l| l.starts_with("stored base_link -> laser")).expect("laser");
    assert!(laser.contains("unchanged") && !again.contains("no --state file"), "{again}");
    assert!(std::fs::read_to_string(&state).unwrap().contains("laser"), "saved the first time");
}
