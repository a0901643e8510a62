//! Helpers of the multi-process tests: a daemon child process on a unique service root that is
//! stopped (SIGTERM, then SIGKILL) when dropped, and polling with a deadline.

#![allow(dead_code)] // each test file uses its own part

use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use frametree::ipc::{Client, ClientBuilder};

/// The built `frametree` binary.
pub fn binary() -> &'static str {
    env!("CARGO_BIN_EXE_frametree")
}

/// A service root no other test (or test run) uses.
pub fn unique_root(name: &str) -> String {
    static NEXT: AtomicU32 = AtomicU32::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().subsec_nanos();
    format!("ft-test/{name}/{}-{n}-{nanos}", std::process::id())
}

/// How long a test waits for something that must happen before it calls it a hang: far
/// beyond what any machine needs, so that no test depends on the machine's speed.
pub const HANG_GUARD: Duration = Duration::from_secs(60);

/// A client of `root`, with a timeout generous enough for a loaded CI machine.
pub fn client(root: &str) -> Client {
    ClientBuilder::new().service(root).timeout(Duration::from_secs(2)).build().expect("client")
}

/// Runs `frametree ARGS...` to completion.
pub fn run(args: &[&str]) -> Output {
    Command::new(binary()).args(args).env_remove("FRAMETREE_SERVICE").output().expect("run frametree")
}

/// Runs `frametree ARGS...`, which must succeed; its stdout.
pub fn stdout(args: &[&str]) -> String {
    let out = run(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).expect("UTF-8 output")
}

/// Polls `f` until it returns `Some`, for at most `within`.
pub fn eventually<T>(within: Duration, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let deadline = Instant::now() + within;
    loop {
        if let Some(v) = f() {
            return Some(v);
        }
        if Instant::now() >= deadline {
            return None;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The lines `from` (a child's stdout or stderr) prints, as they come, read by a thread of
/// their own; the channel ends when `from` does.
pub fn lines_of(from: impl std::io::Read + Send + 'static) -> std::sync::mpsc::Receiver<String> {
    use std::io::BufRead as _;
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(from).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

/// A daemon child process.
pub struct Daemon {
    child: Option<Child>,
    pub root: String,
    args: Vec<String>,
    /// Its debug log's lines, when started with [`Daemon::start_logged`].
    log: Option<std::sync::mpsc::Receiver<String>>,
}

impl Daemon {
    /// Starts `frametree serve --service ROOT EXTRA...` and waits until it answers.
    pub fn start(root: &str, extra: &[&str]) -> Daemon {
        let mut d = Daemon {
            child: None,
            root: root.to_owned(),
            args: extra.iter().map(|s| s.to_string()).collect(),
            log: None,
        };
        d.spawn();
        d
    }

    /// As [`Daemon::start`], with its log at debug level read by [`Daemon::log_until`].
    pub fn start_logged(root: &str, extra: &[&str]) -> Daemon {
        let mut args = vec!["-vv"];
        args.extend(extra);
        let mut d = Daemon::start(root, &args);
        d.log = d.child.as_mut().and_then(|c| c.stderr.take()).map(lines_of);
        d
    }

    /// The lines of its log up to the first that contains all of `what` (the last line).
    pub fn log_until(&self, what: &[&str]) -> Vec<String> {
        let log = self.log.as_ref().expect("started with start_logged");
        let mut lines = Vec::new();
        loop {
            let line =
                log.recv_timeout(HANG_GUARD).unwrap_or_else(|e| panic!("no {what:?} in {lines:#?}: {e}"));
            let done = what.iter().all(|w| line.contains(w));
            lines.push(line);
            if done {
                return lines;
            }
        }
    }

    fn spawn(&mut self) {
        let child = Command::new(binary())
            .args(["serve", "-q", "--service", &self.root])
            // Statics in a state file only where a test asks for one (the default file is in
            // the user's state directory).
            .args(if self.args.iter().any(|a| a == "--state") { &[][..] } else { &["--no-state"][..] })
            .args(&self.args)
            // A logged daemon's log is read by its test; the others' goes to the test's stderr.
            .stderr(if self.args.iter().any(|a| a == "-vv") { Stdio::piped() } else { Stdio::inherit() })
            .stdin(Stdio::null())
            .spawn()
            .expect("spawn the daemon");
        self.child = Some(child);
        let client = client(&self.root);
        let up = eventually(HANG_GUARD, || client.hello().ok());
        assert!(up.is_some(), "the daemon of {} did not come up", self.root);
    }

    /// The daemon's pid.
    pub fn pid(&self) -> i32 {
        self.child.as_ref().expect("running").id() as i32
    }

    /// Kills it with SIGKILL (no cleanup at all).
    pub fn kill9(&mut self) {
        if let Some(mut child) = self.child.take() {
            child.kill().expect("kill");
            child.wait().expect("reap");
        }
    }

    /// Starts it again with the same arguments.
    pub fn restart(&mut self) {
        self.stop();
        self.spawn();
    }

    /// Stops it with SIGTERM and waits for its exit (SIGKILL only after [`HANG_GUARD`]).
    pub fn stop(&mut self) -> Option<std::process::ExitStatus> {
        let mut child = self.child.take()?;
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        let deadline = Instant::now() + HANG_GUARD;
        loop {
            if let Some(status) = child.try_wait().expect("wait") {
                return Some(status);
            }
            if Instant::now() >= deadline {
                let _ = child.kill();
                return child.wait().ok();
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        self.stop();
        // A daemon killed with SIGKILL leaves its shared-memory mirror for the next daemon of
        // its root to replace; no test starts one again on a unique root, so remove it here
        // (a clean stop has removed it already).
        if let Ok(names) = frametree::ipc::names::Names::new(&self.root) {
            let _ = std::fs::remove_file(names.mirror_path());
        }
    }
}

/// A temporary directory removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(name: &str) -> TempDir {
        let dir = std::env::temp_dir().join(unique_root(name).replace('/', "_"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
