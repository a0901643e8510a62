//! The command line run into its common errors, as a person meets them: each fails, says what is
//! wrong in words (no Debug dump: no `{ `, no `(Some(`), and the runtime directory's refusal
//! says its mode in octal, its owner and what to do.

mod common;

use std::os::unix::fs::PermissionsExt;
use std::process::Command;

use common::{Daemon, TempDir, binary, unique_root};

/// Runs `frametree ARGS` with `env` set; its error message (it must fail).
fn error_of(args: &[&str], env: &[(&str, &std::path::Path)]) -> String {
    let mut cmd = Command::new(binary());
    cmd.args(args).env_remove("FRAMETREE_SERVICE");
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("run frametree");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{args:?} must fail; it printed {stderr}");
    assert!(stderr.starts_with("frametree: "), "{args:?}: {stderr}");
    assert!(!stderr.contains("{ ") && !stderr.contains("(Some("), "{args:?}: a Debug dump: {stderr}");
    stderr
}

#[test]
fn a_runtime_directory_others_may_enter_is_refused_in_words_with_what_to_do() {
    let tmp = TempDir::new("cli-errors-open");
    let dir = tmp.0.join("rt");
    std::fs::create_dir(&dir).unwrap();
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    let root = unique_root("cli-errors-open");
    let env = [("FRAMETREE_RUNTIME_DIR", dir.as_path())];
    for args in [
        &["serve", "--no-state", "--service", &root][..],
        &["frames", "--service", &root][..],
        &["static", "--service", &root, "a", "b", "0", "0", "0"][..],
    ] {
        let e = error_of(args, &env);
        assert!(e.contains("has mode 0777"), "the mode in octal: {e}");
        assert!(e.contains(&format!("owned by uid {}", unsafe { libc::geteuid() })), "the owner: {e}");
        assert!(e.contains("remove it") && e.contains("set FRAMETREE_RUNTIME_DIR"), "what to do: {e}");
    }
    let file = tmp.0.join("a-file");
    std::fs::write(&file, b"").unwrap();
    let e =
        error_of(&["serve", "--no-state", "--service", &root], &[("FRAMETREE_RUNTIME_DIR", file.as_path())]);
    assert!(e.contains("is not a directory") && e.contains("FRAMETREE_RUNTIME_DIR"), "{e}");
}

#[test]
fn the_common_mistakes_read_as_sentences() {
    let absent = unique_root("cli-errors-absent");
    let cases: [(&[&str], &str); 8] = [
        (&["frames", "--service", &absent], "no frametree daemon serves"),
        (&["echo", "--once", "--service", &absent, "map", "base"], "no frametree daemon serves"),
        (&["static", "--service", &absent, "map", "odom", "1", "0", "0"], "no frametree daemon serves"),
        (&["frames", "--service", "has space"], "is not a valid service root"),
        (&["serve", "--no-state", "--service", &absent, "--max-ahead", "soon"], "--max-ahead"),
        (&["serve", "--no-state", "--service", &absent, "--group", "no-such-group-here"], "no such group"),
        (&["web", "--service", &absent, "--listen", "0.0.0.0:0"], "not a loopback address"),
        (&["bench", "--scenarios", "nope"], "unknown scenario"),
    ];
    for (args, expected) in cases {
        let e = error_of(args, &[]);
        assert!(e.contains(expected), "{args:?}: {e}");
    }
    let daemon = Daemon::start(&unique_root("cli-errors-served"), &[]);
    let e = error_of(&["serve", "--no-state", "--service", &daemon.root], &[]);
    assert!(e.contains("another frametree daemon already serves"), "{e}");
    let e = error_of(&["echo", "--once", "--service", &daemon.root, "map", "base"], &[]);
    assert!(e.contains("map") || e.contains("base"), "names the frames: {e}");
}
