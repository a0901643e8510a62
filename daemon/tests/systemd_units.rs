//! The shipped systemd units (`systemd/system`, `systemd/user`): `systemd-analyze verify`
//! accepts them, and their command line, run as systemd would run it, serves, saves the
//! statics where the unit says (mode 0600), and after a crash (what `Restart=on-failure`
//! restarts) comes back with them while the same client works on.

mod common;

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use common::{TempDir, binary, client, eventually, unique_root};
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};

fn unit(path: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The values of `key=` in the unit, in order.
fn values<'a>(unit: &'a str, key: &str) -> Vec<&'a str> {
    unit.lines().filter_map(|l| l.trim().strip_prefix(key)?.strip_prefix('=')).collect()
}

/// The unit with its `ExecStart` program replaced by the built binary.
fn with_built_binary(unit: &str, program: &str) -> String {
    assert!(unit.contains(&format!("ExecStart={program} ")), "ExecStart runs {program}");
    unit.replace(&format!("ExecStart={program} "), &format!("ExecStart={} ", binary()))
}

fn verify(unit: &str, name: &str, user: bool) {
    let dir = TempDir::new("unit-verify");
    let path = dir.0.join(name);
    std::fs::write(&path, unit).unwrap();
    let runtime = dir.0.join("xdg-runtime");
    std::fs::create_dir_all(&runtime).unwrap();
    std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700)).unwrap();
    let mut cmd = Command::new("systemd-analyze");
    if user {
        cmd.arg("--user").env("XDG_RUNTIME_DIR", &runtime);
    }
    let out = cmd.args(["verify", "--man=no"]).arg(&path).output().unwrap_or_else(|e| {
        panic!("cannot run systemd-analyze ({e}): install systemd (`.ci/run` does) to check the units")
    });
    assert!(
        out.status.success() && out.stderr.is_empty() && out.stdout.is_empty(),
        "systemd-analyze verify {name}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The unit's `ExecStart` command, with `${VAR}` expanded from `env`, split on spaces.
fn command(unit: &str, env: &[(&str, String)]) -> Vec<String> {
    let exec = values(unit, "ExecStart");
    assert_eq!(exec.len(), 1, "one ExecStart");
    exec[0]
        .split_whitespace()
        .map(|word| env.iter().fold(word.to_owned(), |w, (k, v)| w.replace(&format!("${{{k}}}"), v)))
        .collect()
}

fn spawn(argv: &[String], env: &[(&str, String)], root: &str) -> Child {
    let mut cmd = Command::new(&argv[0]);
    cmd.args(&argv[1..]).env("FRAMETREE_SERVICE", root).stdin(Stdio::null()).stdout(Stdio::null());
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.spawn().expect("start the unit's command")
}

/// Runs the command as systemd would (on service root `root`), crashes it, runs it again; its
/// statics must be saved in `state`.
fn serves_saves_and_recovers(argv: &[String], env: &[(&str, String)], root: &str, state: &Path) {
    let mut daemon = spawn(argv, env, root);
    let client = client(root);
    assert!(
        eventually(Duration::from_secs(10), || client.hello().ok()).is_some(),
        "the unit's daemon serves"
    );
    let laser = StampedTransform::new("base_link", "laser", Stamp::ZERO, Se2::new(0.3, 0.0, 0.0));
    client.insert_static(&laser).unwrap();
    let mode =
        std::fs::metadata(state).unwrap_or_else(|e| panic!("{}: {e}", state.display())).permissions().mode();
    assert_eq!(mode & 0o777, 0o600, "{}", state.display());

    daemon.kill().unwrap();
    daemon.wait().unwrap();
    let mut daemon = spawn(argv, env, root);
    let back = eventually(Duration::from_secs(10), || client.lookup("base_link", "laser", At::Latest).ok());
    assert!(back.expect("the same client works again").transform.approx_eq(&laser.transform, 1e-12));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(daemon.id() as i32, libc::SIGTERM) };
    assert!(daemon.wait().unwrap().success(), "SIGTERM is a clean stop (no restart)");
    if let Ok(names) = frametree::ipc::names::Names::new(root) {
        let _ = std::fs::remove_file(names.mirror_path());
    }
}

/// The runtime directory of this test process, which the daemon must share with it.
fn runtime_dir() -> String {
    frametree::ipc::domain::runtime_dir().to_string_lossy().into_owned()
}

#[test]
fn the_system_unit_is_valid_and_its_daemon_serves_and_recovers() {
    let text = unit("systemd/system/frametree.service");
    assert_eq!(values(&text, "Restart"), ["on-failure"]);
    assert_eq!(values(&text, "Environment"), ["FRAMETREE_RUNTIME_DIR=/run/frametree"]);
    assert_eq!(values(&text, "RuntimeDirectory"), ["frametree"], "systemd makes /run/frametree");
    assert_eq!(values(&text, "RuntimeDirectoryMode"), ["0700"]);
    assert_eq!(values(&text, "RuntimeDirectoryPreserve"), ["yes"], "clients re-attach after a restart");
    assert_eq!(values(&text, "StateDirectory"), ["frametree"]);
    verify(&with_built_binary(&text, "/usr/local/bin/frametree"), "frametree.service", false);

    let state = TempDir::new("unit-state");
    let env = [
        ("STATE_DIRECTORY", state.0.to_string_lossy().into_owned()),
        ("FRAMETREE_RUNTIME_DIR", runtime_dir()),
    ];
    let argv = command(&with_built_binary(&text, "/usr/local/bin/frametree"), &env);
    serves_saves_and_recovers(&argv, &env, &unique_root("unit"), &state.0.join("frametree.json"));
}

#[test]
fn the_user_unit_is_valid_and_its_daemon_serves_and_recovers() {
    let text = unit("systemd/user/frametree.service");
    assert_eq!(values(&text, "Restart"), ["on-failure"]);
    verify(&with_built_binary(&text, "%h/.cargo/bin/frametree"), "frametree.service", true);

    // The defaults a user session gives: the state in $XDG_STATE_HOME/frametree/ROOT.json.
    let home = TempDir::new("unit-home");
    let state_home: PathBuf = home.0.join("state");
    let env = [
        ("XDG_STATE_HOME", state_home.to_string_lossy().into_owned()),
        ("FRAMETREE_RUNTIME_DIR", runtime_dir()),
    ];
    let argv = command(&with_built_binary(&text, "%h/.cargo/bin/frametree"), &env);
    assert_eq!(&argv[1..], ["serve"], "the defaults, nothing else");
    // The default state file is named after the root, `/` written as `%2F`.
    let root = unique_root("unit");
    let state = state_home.join("frametree").join(format!("{}.json", root.replace('/', "%2F")));
    serves_saves_and_recovers(&argv, &env, &root, &state);
}
