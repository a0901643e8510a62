//! What a daemon killed with SIGKILL leaves in the RAM-backed runtime directory (its mirror,
//! its node's iceoryx2 files) is freed by the next daemon of another root when it starts, or by
//! `frametree gc`; and a daemon reports only its own memory, rounded; and a service that a
//! process killed while it cleaned up left half-removed is made anew. Each test has a runtime
//! directory of its own, so that no other test's daemons take part.

mod common;

use std::io::{BufRead, BufReader};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use common::{TempDir, binary, unique_root};

/// A daemon on `root` in the runtime directory `dir`, and the lines of its log.
struct Served {
    child: Child,
    log: mpsc::Receiver<String>,
}

impl Served {
    fn start(dir: &Path, root: &str) -> Served {
        let mut child = Command::new(binary())
            .args(["serve", "--no-state", "--service", root])
            .env("FRAMETREE_RUNTIME_DIR", dir)
            .env("NO_COLOR", "1")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn the daemon");
        let (tx, log) = mpsc::channel();
        let stderr = child.stderr.take().unwrap();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        Served { child, log }
    }

    /// The log up to the line containing `marker`.
    fn log_until(&self, marker: &str) -> Vec<String> {
        let mut lines = Vec::new();
        loop {
            let line = self
                .log
                .recv_timeout(Duration::from_secs(20))
                .unwrap_or_else(|_| panic!("no {marker:?} in {lines:#?}"));
            let done = line.contains(marker);
            lines.push(line);
            if done {
                return lines;
            }
        }
    }

    /// SIGKILL, then waits until its gateway child, which the kernel sends after it, is gone
    /// too: until then the gateway's iceoryx2 node is alive, and nothing of it is to free.
    fn kill9(mut self) {
        let pid = self.child.id();
        let children =
            std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children")).unwrap_or_default();
        self.child.kill().unwrap();
        self.child.wait().unwrap();
        for child in children.split_whitespace() {
            let alive = || {
                std::fs::read_to_string(format!("/proc/{child}/stat")).is_ok_and(|stat| {
                    stat.rsplit(')').next().is_some_and(|rest| !rest.trim_start().starts_with('Z'))
                })
            };
            let deadline = std::time::Instant::now() + Duration::from_secs(20);
            while alive() {
                assert!(
                    std::time::Instant::now() < deadline,
                    "the gateway {child} outlived its owner by 20 s"
                );
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn private_dir(name: &str) -> (TempDir, PathBuf) {
    let tmp = TempDir::new(name);
    let dir = tmp.0.join("rt");
    std::fs::create_dir(&dir).unwrap();
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).unwrap();
    (tmp, dir)
}

fn mirrors(dir: &Path) -> Vec<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "mirror"))
        .collect();
    found.sort();
    found
}

/// A daemon of `name` started and killed with SIGKILL in `dir`: the mirror it left.
fn killed_daemon(dir: &Path, name: &str) -> PathBuf {
    let killed = Served::start(dir, &unique_root(name));
    killed.log_until("serving");
    let left = mirrors(dir);
    assert_eq!(left.len(), 1, "{left:?}");
    killed.kill9();
    assert_eq!(mirrors(dir), left, "SIGKILL leaves the mirror behind");
    left[0].clone()
}

#[test]
fn frametree_gc_frees_what_a_killed_daemon_left() {
    let (_tmp, dir) = private_dir("gc-cli");
    let left = killed_daemon(&dir, "gc-cli-killed");
    let out = Command::new(binary()).arg("gc").env("FRAMETREE_RUNTIME_DIR", &dir).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout} {}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains(&format!("removed {}", left.display())), "{stdout}");
    assert!(
        stdout.contains("the mirror of 1 dead daemon") && stdout.contains("the files of 1 dead process"),
        "{stdout}"
    );
    assert!(mirrors(&dir).is_empty());
    let nodes = std::fs::read_dir(dir.join("nodes")).map(|d| d.count()).unwrap_or(0);
    assert_eq!(nodes, 0, "the dead node's files are gone too");
    let again = Command::new(binary()).arg("gc").env("FRAMETREE_RUNTIME_DIR", &dir).output().unwrap();
    assert!(String::from_utf8_lossy(&again.stdout).contains("nothing to free"));
}

#[test]
fn the_next_daemon_of_another_root_frees_what_a_killed_one_left_and_reports_only_its_own_memory() {
    let (_tmp, dir) = private_dir("gc-next");
    let left = killed_daemon(&dir, "gc-next-killed");
    let next = Served::start(&dir, &unique_root("gc-next-other"));
    let log = next.log_until("serving").join("\n");
    assert!(log.contains("the mirror of 1 dead daemon, the files of 1 dead process"), "{log}");
    assert!(log.contains(&left.display().to_string()), "names what it removed: {log}");
    let own = mirrors(&dir);
    assert!(own.len() == 1 && own[0] != left, "only the new daemon's mirror is left: {own:?}");
    let reserved = log.lines().find(|l| l.contains("memory of the daemon's segments reserved")).expect(&log);
    let mib = reserved.split("reserved=").nth(1).and_then(|r| r.split(" MiB").next()).expect(reserved);
    let decimals = mib.split('.').nth(1).map_or(0, str::len);
    assert_eq!(decimals, 1, "rounded: {reserved}");
    let mib: f64 = mib.parse().unwrap();
    let own_bytes = std::fs::metadata(&own[0]).unwrap().len() as f64;
    assert!(mib * f64::from(1 << 20) < 2.0 * own_bytes, "not the dead daemon's mirror too: {reserved}");
}

/// The path and bytes of the static config (`services/*.service`) of the service `name`.
fn static_config(dir: &Path, name: &str) -> (PathBuf, Vec<u8>) {
    let line = format!("service_name = \"{name}\"");
    std::fs::read_dir(dir.join("services"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find_map(|p| {
            let bytes = std::fs::read(&p).ok()?;
            String::from_utf8_lossy(&bytes).lines().any(|l| l.trim() == line).then_some((p, bytes))
        })
        .unwrap_or_else(|| panic!("no static config of {name} in {}", dir.display()))
}

/// A cleaner of dead nodes (any daemon's start, its gateway's housekeeping, `frametree gc`)
/// removes a dead service's dynamic config before its static one; killed between the two, it
/// leaves a static config that iceoryx2 takes for a service forever "hanging in creation". The
/// next daemon of that root makes the service anew and serves.
#[test]
fn a_service_left_half_removed_by_a_killed_cleaner_is_made_anew() {
    let (_tmp, dir) = private_dir("gc-half");
    let root = unique_root("gc-half");
    let killed = Served::start(&dir, &root);
    killed.log_until("serving");
    let (path, bytes) = static_config(&dir, &format!("{root}/updates"));
    let mode = std::fs::metadata(&path).unwrap().permissions().mode();
    killed.kill9();
    let out = Command::new(binary()).arg("gc").env("FRAMETREE_RUNTIME_DIR", &dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(!path.exists(), "gc removed the dead daemon's service");
    // What the killed cleaner left: the static config alone, as it was (written and final).
    std::fs::write(&path, bytes).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();

    let next = Served::start(&dir, &root);
    let log = next.log_until("serving").join("\n");
    assert!(log.contains("a service left half-removed: removed, to be made anew"), "{log}");
    let run = |args: &[&str]| {
        let out = Command::new(binary())
            .args(args)
            .args(["--service", &root])
            .env("FRAMETREE_RUNTIME_DIR", &dir)
            .output()
            .unwrap();
        let text =
            format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        assert!(out.status.success(), "frametree {args:?}: {text}\n{log}");
        text
    };
    // Through the service made anew: a publisher's updates are stored.
    run(&["odometry", "--seconds", "0.3"]);
    let frames = run(&["frames"]);
    assert!(frames.contains("base_link"), "{frames}");
}
