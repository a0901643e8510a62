//! Another local user against a daemon run by root (issue 11): each attack that worked on
//! stock iceoryx2 must fail, and a group given read access must be able to read and no more.
//!
//! The test runs as root, in a mount namespace of its own (`unshare(CLONE_NEWNS)`) with private
//! tmpfs mounts on `/dev/shm`, `/tmp` and `/run`, so that neither the attacker nor the daemon
//! ever touches the host's real files; the attacker is `nobody` (uid 65534), run through
//! `setpriv`. Without root, `setpriv` or namespaces it cannot run: it then fails, saying why,
//! unless `FRAMETREE_SKIP_MULTIUSER=1` asks to skip it (which it prints loudly).
//!
//! `harness = false`: entering a mount namespace needs a single-threaded process.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const NOBODY: u32 = 65534;
/// A group id no account is in: `serve --group` takes numbers, so /etc/group stays untouched.
const READERS: u32 = 4242;

/// One scenario: gets the binary `nobody` may run.
type Test = fn(&Path);

fn main() {
    if let Err(why) = preconditions() {
        if std::env::var_os("FRAMETREE_SKIP_MULTIUSER").is_some_and(|v| v == "1") {
            eprintln!("\n*** multi_user: SKIPPED because {why} (FRAMETREE_SKIP_MULTIUSER=1) ***\n");
            return;
        }
        eprintln!(
            "\n*** multi_user: CANNOT RUN: {why}.\n*** It needs root, setpriv and mount namespaces \
             (.ci/run has them); set FRAMETREE_SKIP_MULTIUSER=1 to skip it knowingly. ***\n"
        );
        std::process::exit(1);
    }
    // Read before the private mounts: the build may itself live under /tmp.
    let built = std::fs::read(env!("CARGO_BIN_EXE_frametree")).expect("the built binary");
    if let Err(e) = isolate() {
        eprintln!("multi_user: cannot set up the private mounts: {e}");
        std::process::exit(1);
    }
    let bin = install_binary(&built);
    let tests: [(&str, Test); 7] = [
        // First: it finds /run empty, as on a fresh host.
        ("another_user_cannot_squat_a_root", another_user_cannot_squat_a_root),
        ("nothing_of_root_is_writable_by_another_user", nothing_of_root_is_writable_by_another_user),
        ("a_full_tmpfs_kills_nobody", a_full_tmpfs_kills_nobody),
        ("a_group_may_read_and_only_read", a_group_may_read_and_only_read),
        ("a_group_with_write_may_publish", a_group_with_write_may_publish),
        ("a_group_may_publish_to_a_daemon_of_another_user", a_group_may_publish_to_a_daemon_of_another_user),
        ("the_state_file_is_private_or_the_groups", the_state_file_is_private_or_the_groups),
    ];
    let mut failed = Vec::new();
    for (name, test) in tests {
        eprintln!("test {name} ...");
        match std::panic::catch_unwind(|| test(&bin)) {
            Ok(()) => eprintln!("test {name} ... ok"),
            Err(_) => {
                eprintln!("test {name} ... FAILED");
                failed.push(name);
            }
        }
    }
    if !failed.is_empty() {
        eprintln!("multi_user: {} failed: {failed:?}", failed.len());
        std::process::exit(1);
    }
    eprintln!("multi_user: all {} passed", tests.len());
}

fn preconditions() -> Result<(), String> {
    // SAFETY: geteuid cannot fail.
    if unsafe { libc::geteuid() } != 0 {
        return Err("it is not running as root".into());
    }
    let setpriv = Command::new("setpriv").arg("--version").output();
    if !setpriv.is_ok_and(|o| o.status.success()) {
        return Err("`setpriv` (util-linux) is not installed".into());
    }
    Ok(())
}

/// A private mount namespace with empty tmpfs on the places users share.
fn isolate() -> std::io::Result<()> {
    let cstr = |s: &str| std::ffi::CString::new(s).unwrap();
    let check = |rc: libc::c_int| if rc == 0 { Ok(()) } else { Err(std::io::Error::last_os_error()) };
    // SAFETY: plain system calls with valid, NUL-terminated arguments; single-threaded here.
    unsafe {
        check(libc::unshare(libc::CLONE_NEWNS))?;
        check(libc::mount(
            std::ptr::null(),
            cstr("/").as_ptr(),
            std::ptr::null(),
            libc::MS_REC | libc::MS_PRIVATE,
            std::ptr::null(),
        ))?;
        for (dir, opts) in [
            ("/dev/shm", "mode=1777,size=64m"),
            ("/tmp", "mode=1777,size=512m"),
            ("/run", "mode=0755,size=512m"),
        ] {
            check(libc::mount(
                cstr("tmpfs").as_ptr(),
                cstr(dir).as_ptr(),
                cstr("tmpfs").as_ptr(),
                0,
                cstr(opts).as_ptr().cast(),
            ))?;
        }
    }
    Ok(())
}

/// The built binary, written where `nobody` may run it.
fn install_binary(built: &[u8]) -> PathBuf {
    let dir = Path::new("/tmp/ft-bin");
    std::fs::create_dir_all(dir).unwrap();
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    let bin = dir.join("frametree");
    std::fs::write(&bin, built).unwrap();
    std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o755)).unwrap();
    bin
}

/// Runs `sh -c script` as `nobody`, in group `READERS` too when `reader`.
fn as_nobody(reader: bool, script: &str) -> Output {
    as_user(NOBODY, reader, script).output().expect("run setpriv")
}

/// `sh -c script` as user `uid` (group `uid`), in group `READERS` too when `member`.
fn as_user(uid: u32, member: bool, script: &str) -> Command {
    let groups = if member { format!("--groups={READERS}") } else { "--clear-groups".to_owned() };
    let mut cmd = Command::new("setpriv");
    cmd.args([&format!("--reuid={uid}"), &format!("--regid={uid}"), &groups, "--", "sh", "-c", script])
        .env_clear()
        .env("PATH", "/usr/bin:/bin")
        .env("HOME", "/tmp");
    cmd
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout: {}\nstderr: {}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Runs the frametree binary as root.
fn frametree(bin: &Path, args: &[&str]) -> Output {
    Command::new(bin).args(args).env_remove("FRAMETREE_RUNTIME_DIR").output().expect("run frametree")
}

fn ok(o: Output) -> String {
    assert!(o.status.success(), "{}", text(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A root daemon, stopped when dropped.
struct Daemon(Child);

impl Daemon {
    fn start(bin: &Path, root: &str, extra: &[&str]) -> Daemon {
        let child = Command::new(bin)
            .args(["serve", "-q", "--service", root])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start the daemon");
        let mut d = Daemon(child);
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            if frametree(bin, &["frames", "--json", "--service", root]).status.success() {
                return d;
            }
            if let Ok(Some(status)) = d.0.try_wait() {
                panic!("the daemon of {root} exited: {status}");
            }
            assert!(Instant::now() < deadline, "the daemon of {root} did not answer");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn alive(&mut self) -> bool {
        self.0.try_wait().unwrap().is_none()
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        // SAFETY: signalling our own child.
        unsafe { libc::kill(self.0.id() as libc::pid_t, libc::SIGTERM) };
        let _ = self.0.wait();
    }
}

/// Every file and directory under `dir` (not following links).
fn walk(dir: &Path, out: &mut Vec<(PathBuf, std::fs::Metadata)>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let Ok(meta) = std::fs::symlink_metadata(entry.path()) else { continue };
        let is_dir = meta.is_dir();
        out.push((entry.path(), meta));
        if is_dir {
            walk(&entry.path(), out);
        }
    }
}

fn nothing_of_root_is_writable_by_another_user(bin: &Path) {
    let _daemon = Daemon::start(bin, "mu/writable", &["--no-state"]);
    ok(frametree(bin, &["static", "-q", "--service", "mu/writable", "map", "odom", "1", "2", "0"]));
    // Nothing of root's frametree lands in the shared places.
    for shared in ["/dev/shm", "/tmp"] {
        let mut all = Vec::new();
        walk(Path::new(shared), &mut all);
        let root_owned: Vec<_> = all
            .iter()
            .filter(|(p, m)| m.uid() == 0 && !p.starts_with("/tmp/ft-bin"))
            .map(|(p, _)| p)
            .collect();
        assert!(root_owned.is_empty(), "root's frametree left files in {shared}: {root_owned:?}");
    }
    // The runtime directory is root's alone, and nothing in it is group- or world-writable.
    let dir = Path::new("/run/frametree");
    let meta = std::fs::metadata(dir).unwrap();
    assert_eq!((meta.uid(), meta.mode() & 0o777), (0, 0o700), "the runtime directory");
    // iceoryx2 makes its files 0666 (`dev_permissions`); the daemon takes that away on its
    // next housekeeping after it saw them appear (inotify).
    let loose = || {
        let mut all = Vec::new();
        walk(dir, &mut all);
        assert!(
            all.iter().any(|(p, _)| p.to_string_lossy().ends_with(".global_mgmt")),
            "iceoryx2's management file is there"
        );
        all.into_iter()
            .filter(|(_, m)| m.mode() & 0o077 != 0)
            .map(|(p, m)| (p, m.mode() & 0o7777))
            .collect::<Vec<_>>()
    };
    let deadline = Instant::now() + Duration::from_secs(5);
    while !loose().is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    assert_eq!(loose(), [], "files or directories others (or the group) may open");
    // The attack: write 16 bytes into every iceoryx2 management file the attacker can find, or
    // plant one where stock iceoryx2 would look. It reaches none of root's.
    let attack = as_nobody(
        false,
        "for f in /dev/shm/* /run/frametree/* /run/frametree/*/*; do \
           [ -f \"$f\" ] && printf 0123456789abcdef > \"$f\" && echo \"wrote $f\"; done; \
         printf 0123456789abcdef > /dev/shm/iox2_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt; \
         printf 0123456789abcdef > /dev/shm/ft0_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt; \
         ls /run/frametree 2>&1; true",
    );
    let out = text(&attack);
    assert!(!out.contains("wrote /run"), "the attacker wrote a file of root's: {out}");
    assert!(out.contains("Permission denied"), "the attacker cannot even list the directory: {out}");
    // Every new frametree process of root's still works.
    ok(frametree(bin, &["static", "-q", "--service", "mu/writable", "odom", "base_link", "0.5", "0", "0"]));
    let pose =
        ok(frametree(bin, &["echo", "--once", "--json", "--service", "mu/writable", "map", "base_link"]));
    assert!((x_of(&pose) - 1.5).abs() < 1e-12, "{pose}");
}

fn another_user_cannot_squat_a_root(bin: &Path) {
    let root = "mu/squat";
    // The attacker goes first: stock iceoryx2's directory, and a daemon of its own on the root.
    let squat = as_nobody(
        false,
        "mkdir -p /tmp/iceoryx2/services /tmp/iceoryx2/nodes && chmod -R 777 /tmp/iceoryx2; mkdir /run/frametree 2>&1; true",
    );
    assert!(
        text(&squat).contains("Permission denied"),
        "nobody may not make root's runtime directory: {}",
        text(&squat)
    );
    let mut theirs = Command::new("setpriv")
        .args([&format!("--reuid={NOBODY}"), &format!("--regid={NOBODY}"), "--clear-groups", "--"])
        .arg(bin)
        // Small: its mirror must fit the 64 MiB /dev/shm of this test.
        .args(["serve", "-q", "--no-state", "--max-frames", "64", "--max-samples", "64", "--service", root])
        .env_clear()
        .env("PATH", "/usr/bin:/bin")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // The marker: the attacker's daemon answers its own user (in its own directory).
    let answers = format!("{} frames --json --service {root}", bin.display());
    let deadline = Instant::now() + Duration::from_secs(20);
    while !as_nobody(false, &answers).status.success() {
        assert!(theirs.try_wait().unwrap().is_none(), "the attacker's daemon exited");
        assert!(Instant::now() < deadline, "the attacker's daemon did not answer");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(theirs.try_wait().unwrap().is_none(), "the attacker's daemon runs (in its own directory)");
    // Root's daemon starts on the same root, and root's clients reach it, not the squatter.
    let mut daemon = Daemon::start(bin, root, &["--no-state"]);
    ok(frametree(bin, &["static", "-q", "--service", root, "world", "robot", "3", "0", "0"]));
    let pose = ok(frametree(bin, &["echo", "--once", "--json", "--service", root, "world", "robot"]));
    assert!((x_of(&pose) - 3.0).abs() < 1e-12, "{pose}");
    // The attacker pointed at root's runtime directory gets a clear refusal; the daemon is fine.
    let probe = as_nobody(
        false,
        &format!(
            "FRAMETREE_RUNTIME_DIR=/run/frametree {} echo --once --service {root} world robot",
            bin.display()
        ),
    );
    assert!(!probe.status.success() && text(&probe).contains("may not read the mirror"), "{}", text(&probe));
    assert!(daemon.alive());
    // SAFETY: signalling our own child.
    unsafe { libc::kill(theirs.id() as libc::pid_t, libc::SIGTERM) };
    let _ = theirs.wait();
}

fn a_full_tmpfs_kills_nobody(bin: &Path) {
    let root = "mu/full";
    // 600 frames: their links list is answered in 19 responses.
    let mut toml = String::new();
    for i in 0..600 {
        let parent = if i == 0 { "map".to_owned() } else { format!("f{}", i - 1) };
        toml.push_str(&format!(
            "[[link]]\nparent = \"{parent}\"\nchild = \"f{i}\"\nx = 0.01\ny = 0.0\ntheta = 0.0\n"
        ));
    }
    std::fs::write("/tmp/mu-full.toml", toml).unwrap();
    let mut daemon =
        Daemon::start(bin, root, &["--no-state", "--max-frames", "1024", "--statics", "/tmp/mu-full.toml"]);
    // The attacker fills every tmpfs it may write to (emptied again however this test ends).
    struct Emptied;
    impl Drop for Emptied {
        fn drop(&mut self) {
            let _ = std::fs::remove_file("/dev/shm/fill");
            let _ = std::fs::remove_file("/tmp/fill");
        }
    }
    let _emptied = Emptied;
    let fill = as_nobody(
        false,
        "dd if=/dev/zero of=/dev/shm/fill bs=1M 2>&1; dd if=/dev/zero of=/tmp/fill bs=1M 2>&1; df /dev/shm; true",
    );
    assert!(text(&fill).contains("No space left"), "{}", text(&fill));
    // A large answer, a new client, new stream ports: all still served, nothing died.
    for _ in 0..3 {
        let frames = ok(frametree(bin, &["frames", "--json", "--service", root]));
        assert_eq!(frames.matches("\"kind\": \"static\"").count(), 600, "every link is listed");
    }
    ok(frametree(bin, &["static", "-q", "--service", root, "f599", "tool", "0.1", "0", "0"]));
    let pose = ok(frametree(bin, &["echo", "--once", "--json", "--service", root, "map", "tool"]));
    assert!((x_of(&pose) - 6.1).abs() < 1e-9, "{pose}");
    assert!(daemon.alive(), "the daemon survived a full /dev/shm");

    // The daemon's own user fills the runtime directory but for 2 MiB: the answer memory was
    // reserved at start, so answers still go out; a new stream (new segments) is refused with
    // a clear error instead of a SIGBUS.
    let dir = Path::new("/run/frametree");
    let fill = dir.join("fill");
    let file = std::fs::File::create(&fill).unwrap();
    let free = frametree::ipc::domain::free_bytes(dir).unwrap();
    let len = free.saturating_sub(2 << 20) as libc::off_t;
    // SAFETY: a valid descriptor.
    assert_eq!(unsafe { libc::posix_fallocate(std::os::fd::AsRawFd::as_raw_fd(&file), 0, len) }, 0);
    let client =
        frametree::ipc::ClientBuilder::new().service(root).timeout(Duration::from_secs(2)).build().unwrap();
    let refused = client.stream("map", "f10").map(|_| ()).unwrap_err();
    assert!(matches!(refused, frametree::ipc::ClientError::Exhausted { .. }), "{refused}");
    let frames = ok(frametree(bin, &["frames", "--json", "--service", root]));
    assert_eq!(frames.matches("\"kind\": \"static\"").count(), 601);
    assert!(daemon.alive(), "the daemon survived a full runtime directory");
    drop(file);
    std::fs::remove_file(&fill).unwrap();
    client.stream("map", "f10").expect("a stream once there is room again");
}

/// The `x` of `echo --json`'s line.
fn x_of(pose: &str) -> f64 {
    let v: serde_json::Value = serde_json::from_str(pose.trim()).unwrap_or_else(|e| panic!("{pose}: {e}"));
    v["x"].as_f64().unwrap_or_else(|| panic!("no x in {pose}"))
}

fn a_group_may_read_and_only_read(bin: &Path) {
    // A second daemon asking for a group on a root already served is refused, and shares
    // nothing.
    let private = Daemon::start(bin, "mu/private", &["--no-state"]);
    let refused = frametree(
        bin,
        &[
            "serve",
            "-q",
            "--no-state",
            "--service",
            "mu/private",
            "--group",
            &READERS.to_string(),
            "--group-write",
        ],
    );
    assert!(!refused.status.success() && text(&refused).contains("already serves"), "{}", text(&refused));
    let dir = std::fs::metadata("/run/frametree").unwrap();
    assert_eq!((dir.gid(), dir.mode() & 0o7777), (0, 0o700), "nothing was shared");
    drop(private);

    let root = "mu/group";
    let mut daemon = Daemon::start(bin, root, &["--no-state", "--group", &READERS.to_string()]);
    ok(frametree(bin, &["static", "-q", "--service", root, "map", "dock", "2", "1", "0"]));
    let dir = std::fs::metadata("/run/frametree").unwrap();
    assert_eq!(
        (dir.gid(), dir.mode() & 0o777),
        (READERS, 0o750),
        "the runtime directory is the group's to enter"
    );
    let env = format!("FRAMETREE_RUNTIME_DIR=/run/frametree {}", bin.display());
    // A member reads.
    let read = as_nobody(true, &format!("{env} echo --once --json --service {root} map dock"));
    assert!(read.status.success(), "{}", text(&read));
    let v: serde_json::Value = serde_json::from_slice(&read.stdout).unwrap();
    assert_eq!((v["x"].as_f64(), v["y"].as_f64()), (Some(2.0), Some(1.0)), "{}", text(&read));
    // A member cannot write: no insert, no request.
    let write = as_nobody(true, &format!("{env} static --service {root} map intruder 9 9 0"));
    assert!(!write.status.success() && text(&write).contains("may only read"), "{}", text(&write));
    // Someone outside the group can do neither.
    let outside = as_nobody(false, &format!("{env} echo --once --service {root} map dock"));
    assert!(
        !outside.status.success() && text(&outside).contains("may not read the mirror"),
        "{}",
        text(&outside)
    );
    // Nothing changed, and the daemon serves on.
    let lookup = frametree(bin, &["echo", "--once", "--service", root, "map", "intruder"]);
    assert!(!lookup.status.success() && text(&lookup).contains("intruder"), "{}", text(&lookup));
    assert!(daemon.alive());
    drop(daemon);
    // Put the directory back to private for the tests after this one.
    std::fs::set_permissions("/run/frametree", std::fs::Permissions::from_mode(0o700)).unwrap();
}

fn a_group_with_write_may_publish(bin: &Path) {
    let root = "mu/group-write";
    let mut daemon =
        Daemon::start(bin, root, &["--no-state", "--group", &READERS.to_string(), "--group-write"]);
    let dir = std::fs::metadata("/run/frametree").unwrap();
    assert_eq!((dir.gid(), dir.mode() & 0o7777), (READERS, 0o2770), "the runtime directory is the group's");
    let env = format!("FRAMETREE_RUNTIME_DIR=/run/frametree {}", bin.display());
    // A member stores a static (a request) and publishes odometry (a publisher).
    let stored = as_nobody(true, &format!("{env} static --service {root} map dock 2 1 0"));
    assert!(stored.status.success(), "{}", text(&stored));
    let published =
        as_nobody(true, &format!("{env} odometry --service {root} --v 0.5 --rate 50 --seconds 1.5"));
    assert!(published.status.success(), "{}", text(&published));
    let pose = ok(frametree(bin, &["echo", "--once", "--json", "--service", root, "odom", "base_link"]));
    assert!(x_of(&pose) > 0.1, "the member's odometry arrived: {pose}");
    let pose = ok(frametree(bin, &["echo", "--once", "--json", "--service", root, "map", "dock"]));
    assert!((x_of(&pose) - 2.0).abs() < 1e-12, "{pose}");
    // Someone outside the group still can do nothing.
    let outside = as_nobody(false, &format!("{env} static --service {root} map intruder 9 9 0"));
    assert!(!outside.status.success(), "{}", text(&outside));
    assert!(daemon.alive());
    drop(daemon);
    std::fs::set_permissions("/run/frametree", std::fs::Permissions::from_mode(0o700)).unwrap();
}

/// The usual deployment: the daemon runs as a robot user (not root), and the members of its
/// group publish too. Every file must be the group's, since the daemon cannot read the others.
fn a_group_may_publish_to_a_daemon_of_another_user(bin: &Path) {
    const ROBOT: u32 = 4000;
    let root = "mu/robot";
    let env = format!("FRAMETREE_RUNTIME_DIR=/tmp/ft-robot {}", bin.display());
    let serve = format!(
        "exec env {env} serve -q --no-state --max-frames 64 --max-samples 64 --service {root} --group {READERS} --group-write"
    );
    let mut daemon = Daemon(as_user(ROBOT, true, &serve).stdout(Stdio::null()).spawn().unwrap());
    let ready = (0..200).any(|_| {
        std::thread::sleep(Duration::from_millis(50));
        as_user(ROBOT, true, &format!("{env} frames --json --service {root}"))
            .output()
            .unwrap()
            .status
            .success()
    });
    assert!(ready && daemon.alive(), "the robot user's daemon serves");
    let stored = as_nobody(true, &format!("{env} static --service {root} map dock 2 1 0"));
    assert!(stored.status.success(), "{}", text(&stored));
    let published =
        as_nobody(true, &format!("{env} odometry --service {root} --v 0.5 --rate 50 --seconds 1.5"));
    assert!(published.status.success(), "{}", text(&published));
    let pose = as_user(ROBOT, true, &format!("{env} echo --once --json --service {root} odom base_link"))
        .output()
        .unwrap();
    assert!(pose.status.success() && x_of(&String::from_utf8_lossy(&pose.stdout)) > 0.1, "{}", text(&pose));
    let frames = as_user(ROBOT, true, &format!("{env} frames --json --service {root}")).output().unwrap();
    assert!(String::from_utf8_lossy(&frames.stdout).contains("\"dock\""), "{}", text(&frames));
    assert!(daemon.alive());
}

fn the_state_file_is_private_or_the_groups(bin: &Path) {
    std::fs::create_dir_all("/tmp/mu-state").unwrap();
    for (group, mode, gid) in [(None, 0o600, 0), (Some(READERS), 0o640, READERS)] {
        let path = format!("/tmp/mu-state/{mode:o}.json");
        let mut args = vec!["--state".to_owned(), path.clone()];
        if let Some(g) = group {
            args.extend(["--group".to_owned(), g.to_string()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let root = format!("mu/state{mode:o}");
        let _daemon = Daemon::start(bin, &root, &args);
        ok(frametree(bin, &["static", "-q", "--service", &root, "base", "arm", "0", "1", "0"]));
        let meta = std::fs::metadata(&path).unwrap();
        assert_eq!((meta.mode() & 0o777, meta.gid()), (mode, gid), "{path}");
        let leftovers: Vec<_> = std::fs::read_dir("/tmp/mu-state")
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .filter(|n| n.to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
    }
    std::fs::set_permissions("/run/frametree", std::fs::Permissions::from_mode(0o700)).unwrap();
}
