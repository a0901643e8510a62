//! The README's command-line walk-through, run as written and in order: every `frametree ...`
//! line of the shell blocks of "The daemon, from two terminals" and "Looking inside", through
//! `sh` with the built binary first on `PATH`, against the daemon the walk-through starts (on a
//! service root of this test's, with the state file in a temporary state directory).

mod common;

use std::os::unix::process::CommandExt as _;
use std::path::Path;
use std::process::{Command, Stdio};

use common::{HANG_GUARD, TempDir, binary, client, eventually, lines_of, unique_root};

/// The shell lines of the README section that starts with `heading`.
fn section_commands(readme: &str, heading: &str) -> Vec<String> {
    let start = readme.find(heading).unwrap_or_else(|| panic!("no section {heading:?} in the README"));
    let section = &readme[start + heading.len()..];
    let section = &section[..section.find("\n## ").unwrap_or(section.len())];
    let mut lines = Vec::new();
    let mut in_sh = false;
    for line in section.lines() {
        match line.trim() {
            "```sh" => in_sh = true,
            "```" => in_sh = false,
            l if in_sh && l.starts_with("frametree ") => lines.push(l.to_owned()),
            _ => {}
        }
    }
    assert!(!lines.is_empty(), "section {heading:?} has commands");
    lines
}

fn sh(line: &str, dir: &Path, env: &[(&str, String)]) -> Command {
    let mut cmd = Command::new("sh");
    cmd.arg("-c").arg(line).current_dir(dir);
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd
}

#[test]
fn the_walk_through_works_as_written_in_order() {
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md")).unwrap();
    let mut lines = section_commands(&readme, "## The daemon, from two terminals");
    lines.extend(section_commands(&readme, "## Looking inside"));
    assert_eq!(lines[0], "frametree serve", "the walk-through starts the daemon first");

    let work = TempDir::new("readme");
    let root = unique_root("readme");
    let bin_dir = Path::new(binary()).parent().unwrap().to_string_lossy().into_owned();
    let env = [
        ("PATH", format!("{bin_dir}:{}", std::env::var("PATH").unwrap_or_default())),
        ("FRAMETREE_SERVICE", root.clone()),
        ("XDG_STATE_HOME", work.0.join("state").to_string_lossy().into_owned()),
    ];
    let mut daemon = sh(&format!("exec {}", lines[0]), &work.0, &env)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let up = eventually(HANG_GUARD, || client(&root).hello().ok());
    assert!(up.is_some(), "`frametree serve` serves");

    let has_dot =
        Command::new("sh").args(["-c", "command -v dot"]).output().is_ok_and(|o| o.status.success());
    for line in &lines[1..] {
        if line.contains("| dot ") && !has_dot {
            // The README says "if you have it"; the line before the pipe must still work.
            eprintln!(
                "readme: Graphviz `dot` is not installed: running only the part before the pipe of {line:?}"
            );
            let before = line.split('|').next().unwrap();
            let out = sh(before, &work.0, &env).output().unwrap();
            assert!(
                out.status.success() && String::from_utf8_lossy(&out.stdout).starts_with("digraph"),
                "{line}"
            );
            continue;
        }
        // `echo --rate` and `monitor` run until interrupted: a few seconds, then SIGINT.
        let endless =
            (line.contains("echo") && !line.contains("--once")) || line.starts_with("frametree monitor");
        let out = if endless {
            let mut cmd = sh(&format!("exec {line}"), &work.0, &env);
            // As a terminal's foreground job gets it: a test run in the background (`cmd &` in
            // a script) inherits SIGINT ignored, and Ctrl-C must still end the command.
            // SAFETY: signal(2) is async-signal-safe; nothing else runs before exec.
            unsafe {
                cmd.pre_exec(|| {
                    libc::signal(libc::SIGINT, libc::SIG_DFL);
                    Ok(())
                })
            };
            let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
            // Once it printed (however long the machine takes to start it), Ctrl-C.
            let printed = lines_of(child.stdout.take().unwrap());
            let first = printed.recv_timeout(HANG_GUARD).unwrap_or_default();
            // SAFETY: signalling our own child.
            unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
            let mut out = child.wait_with_output().unwrap();
            out.stdout = std::iter::once(first).chain(printed).collect::<Vec<_>>().join("\n").into_bytes();
            out
        } else {
            sh(line, &work.0, &env).output().unwrap()
        };
        let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        assert!(endless || out.status.success(), "{line}: {:?}\n{stdout}\n{stderr}", out.status);
        assert!(!stderr.contains("panicked"), "{line}: {stderr}");
        if !line.contains('>') {
            assert!(!stdout.trim().is_empty(), "{line} printed nothing: {stderr}");
        }
        if line.starts_with("frametree echo map base_link --once --json") {
            let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
            let (x, y, theta) =
                (v["x"].as_f64().unwrap(), v["y"].as_f64().unwrap(), v["theta"].as_f64().unwrap());
            // The README's comment: x 1.263…, y 2.143…, θ 0.5.
            assert!(
                (x - 1.263).abs() < 1e-3 && (y - 2.143).abs() < 1e-3 && (theta - 0.5).abs() < 1e-12,
                "{stdout}"
            );
        }
        if line.starts_with("frametree static") {
            assert!(stdout.contains("saved"), "`static` says it is saved: {stdout}");
        }
        if let Some(file) = line.split_whitespace().skip_while(|w| *w != "--svg").nth(1) {
            let svg = std::fs::read_to_string(work.0.join(file)).unwrap();
            assert!(svg.contains("<svg") && svg.contains("laser"), "{file}");
        }
    }
    // SAFETY: signalling our own child.
    unsafe { libc::kill(daemon.id() as i32, libc::SIGTERM) };
    assert!(daemon.wait().unwrap().success());
    let state = work.0.join("state/frametree").join(format!("{}.json", root.replace('/', "%2F")));
    assert!(
        std::fs::read_to_string(&state).unwrap().contains("laser"),
        "the statics were saved in the default state file"
    );
}
