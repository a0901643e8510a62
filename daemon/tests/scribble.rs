//! A same-user process that writes garbage into iceoryx2's files (issue 24 §1): random bytes
//! at random offsets of every kind of file of the runtime directory (`.data` segments,
//! `.connection`, `.dynamic`, the services' static files, the nodes' and management files),
//! while a 1 kHz publisher and a mirror follower run. The daemon (the tree's owner) must stay
//! alive, the follower's lookups must never fail, the publisher's later updates must be
//! stored again, the gateway's deaths must be counted, and what was lost must be counted.
//!
//! Every kind is a round of its own (own runtime directory, daemon, publisher, follower);
//! `FRAMETREE_SCRIBBLE_KINDS=connections,dynamic` runs only the kinds named, and
//! `FRAMETREE_SCRIBBLE_SEED` replays a run. After the garbage, the gateway is also killed by
//! hand, so that every round sees a restart with the publisher running.
//!
//! It scribbles only inside a private mount namespace (`unshare --mount`) on a private tmpfs
//! over `/dev/shm`, never on the host's files. Without `unshare` (or the right to use it) it
//! cannot run, and fails saying so.
//!
//! The publisher runs as a process of its own with one `Publisher` for its whole life, so it
//! must come back by itself when the daemon's services are made anew (it maps iceoryx2's
//! files, so garbage may kill it: a dead one is started again, as a robot's supervisor
//! would); the follower reads only the daemon's mirror, which is not an iceoryx2 file.

mod common;

use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::{HANG_GUARD, binary, lines_of, unique_root};
use frametree::ipc::PublisherBuilder;
use frametree::ipc::names::Names;
use frametree::mirror::MirrorReader;
use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};

/// Set in the run inside the namespace; its value is the outer run's mount namespace.
const INNER: &str = "FRAMETREE_SCRIBBLE_INNER";
/// The root of the publisher process.
const PUBLISH_ROOT: &str = "FRAMETREE_SCRIBBLE_ROOT";
/// Where the private tmpfs goes, inside the namespace only.
const TMPFS: &str = "/dev/shm";

#[test]
fn garbage_in_any_iceoryx2_file_never_takes_the_tree_down() {
    let namespace = mount_namespace().expect("the test's mount namespace");
    let exe = std::env::current_exe().unwrap();
    let run = Command::new("unshare")
        .args(["--mount", "--propagation", "private"])
        .arg(&exe)
        .args(["scribble_in_a_private_namespace", "--exact", "--ignored", "--nocapture", "--test-threads=1"])
        .env(INNER, &namespace)
        .status();
    match run {
        Err(e) => panic!(
            "\n*** scribble: CANNOT RUN: `unshare` (util-linux) cannot be started: {e}.\n*** It needs \
             `unshare --mount` (root or CAP_SYS_ADMIN) to scribble on a private tmpfs. ***\n"
        ),
        Ok(status) => assert!(
            status.success(),
            "the run in the private namespace failed ({status}; its output is above: if `unshare` \
             itself failed, the test CANNOT RUN here: it needs root or CAP_SYS_ADMIN)"
        ),
    }
}

/// The publisher process of the scenario (run only when asked to).
#[test]
#[ignore = "a child process of garbage_in_any_iceoryx2_file_never_takes_the_tree_down, not a test"]
fn publisher_process() {
    let Ok(root) = std::env::var(PUBLISH_ROOT) else { return };
    // One publisher for the process's life, as an application keeps it: it must come back
    // by itself when the daemon's services are made anew. Only a failed build is retried.
    let mut publisher = None;
    let mut lost = 0;
    loop {
        if publisher.is_none() {
            publisher =
                PublisherBuilder::new().service(&root).timeout(Duration::from_millis(200)).build().ok();
        }
        if let Some(p) = &mut publisher {
            let t = StampedTransform::new("odom", "base", Stamp::now(), Se2::new(1.0, 0.0, 0.0));
            // Errors (the gateway died, its services were made anew) are the publisher's to
            // recover from on a later send.
            let _ = p.send(&t);
            // What the delivery contract counts lost, for the test to add up.
            let now_lost = p.delivery().lost;
            if now_lost > lost {
                println!("lost {}", now_lost - lost);
                lost = now_lost;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// The scenario, inside the private namespace.
#[test]
#[ignore = "run by garbage_in_any_iceoryx2_file_never_takes_the_tree_down in a private mount namespace"]
fn scribble_in_a_private_namespace() {
    let Ok(outer) = std::env::var(INNER) else { return };
    let inner = mount_namespace().expect("the mount namespace");
    assert_ne!(inner, outer, "not in a private mount namespace: refusing to scribble on the host's files");
    mount_private_tmpfs();
    let mut rng = Rng::seeded();
    eprintln!("scribble: seed {:#x} (FRAMETREE_SCRIBBLE_SEED replays it)", rng.0);
    // FRAMETREE_SCRIBBLE_KINDS=connections,… runs only the kinds named (by a word of theirs).
    let only = std::env::var("FRAMETREE_SCRIBBLE_KINDS").ok();
    let kinds: [(&str, IsKind); 6] = [
        ("data segments", |p| has_extension(p, "data")),
        ("connections", |p| has_extension(p, "connection")),
        ("dynamic configs", |p| has_extension(p, "dynamic")),
        ("services' static files", |p| p.components().any(|c| c.as_os_str() == "services")),
        ("nodes' files", |p| p.components().any(|c| c.as_os_str() == "nodes")),
        ("management files", |p| has_extension(p, "global_mgmt") || has_extension(p, "event_mgmt")),
    ];
    let mut failed = Vec::new();
    for (n, &(kind, is_kind)) in kinds.iter().enumerate() {
        if only.as_deref().is_some_and(|only| !only.split(',').any(|w| kind.contains(w))) {
            continue;
        }
        let outcome =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| scenario(n, kind, is_kind, &mut rng)));
        match outcome {
            Ok(()) => eprintln!("scribble: {kind}: ok"),
            Err(_) => {
                eprintln!("scribble: {kind}: FAILED");
                failed.push(kind);
            }
        }
    }
    let wake = "the wake-up event's dynamic config";
    if only.as_deref().is_none_or(|only| only.split(',').any(|w| wake.contains(w))) {
        match std::panic::catch_unwind(|| a_broken_wake_up_event_is_made_anew(kinds.len())) {
            Ok(()) => eprintln!("scribble: {wake}: ok"),
            Err(_) => {
                eprintln!("scribble: {wake}: FAILED");
                failed.push(wake);
            }
        }
    }
    assert!(failed.is_empty(), "garbage took the tree's service down in: {failed:?}");
}

/// Garbage over the head of the clients' wake-up event's dynamic config: iceoryx2 then refuses
/// every new peer (`VersionMismatch`), while the gateway, which opened the event before, runs
/// on unharmed. New clients must be served again all the same: the gateway finds the service
/// it can no longer open as a peer, and the next one makes it anew.
fn a_broken_wake_up_event_is_made_anew(n: usize) {
    let dir = PathBuf::from(TMPFS).join(format!("ft-scribble-{n}"));
    std::fs::create_dir(&dir).unwrap();
    std::fs::set_permissions(&dir, std::os::unix::fs::PermissionsExt::from_mode(0o700)).unwrap();
    // SAFETY: as in `scenario`: no other thread of this process reads the environment now.
    unsafe { std::env::set_var("FRAMETREE_RUNTIME_DIR", &dir) };
    let root = unique_root("scribble-wake");
    let _daemon = Reaped(
        Command::new(binary())
            .args(["serve", "--service", &root, "--no-state", "--max-frames", "16", "--max-samples", "256"])
            .stdin(Stdio::null())
            .spawn()
            .expect("start the daemon"),
    );
    let frames = || Command::new(binary()).args(["frames", "--json", "--service", &root]).output().ok();
    let served = |what: &str| {
        common::eventually(HANG_GUARD, || frames().filter(|o| o.status.success()).map(|_| ()))
            .unwrap_or_else(|| panic!("{what}, a client's request is answered"))
    };
    served("before the garbage");
    // The wake-up event's dynamic config is the one file that a new notifier on it changes.
    let dynamic = || -> Vec<(PathBuf, Vec<u8>)> {
        let files = files_in(&dir).into_iter().filter(|p| has_extension(p, "dynamic"));
        files.filter_map(|p| Some((p.clone(), std::fs::read(&p).ok()?))).collect()
    };
    let before = dynamic();
    let node = frametree::ipc::domain::node("scribble-wake").unwrap();
    let event = node.service_builder(&Names::new(&root).unwrap().daemon_wake()).event().open().unwrap();
    let notifier = event.notifier_builder().create().unwrap();
    let changed: Vec<PathBuf> = dynamic()
        .into_iter()
        .filter(|(p, bytes)| before.iter().any(|(q, old)| q == p && old != bytes))
        .map(|(p, _)| p)
        .collect();
    drop((notifier, event, node));
    let [wake] = &changed[..] else {
        panic!("one dynamic config changed by a new notifier, not {changed:?}")
    };
    let mut f = std::fs::OpenOptions::new().write(true).open(wake).unwrap();
    f.write_all(&[0xff; 16]).unwrap();
    drop(f);
    served("after garbage over the wake-up event's dynamic config");
}

/// Whether a file of the runtime directory is of a kind.
type IsKind = fn(&Path) -> bool;

/// Garbage into the files of one kind of a runtime directory of its own, with a daemon, a
/// publisher and a follower of their own.
fn scenario(n: usize, kind: &str, is_kind: IsKind, rng: &mut Rng) {
    let dir = PathBuf::from(TMPFS).join(format!("ft-scribble-{n}"));
    std::fs::create_dir(&dir).unwrap();
    std::fs::set_permissions(&dir, std::os::unix::fs::PermissionsExt::from_mode(0o700)).unwrap();
    // SAFETY: set while no other thread of this process reads the environment (the test runs
    // alone, and the threads of earlier scenarios only print their daemon's ended log).
    unsafe { std::env::set_var("FRAMETREE_RUNTIME_DIR", &dir) };

    let root = unique_root("scribble");
    let mut daemon = Reaped(
        Command::new(binary())
            // A small mirror: every scenario's fits the private tmpfs.
            .args(["serve", "--service", &root, "--no-state", "--max-frames", "16", "--max-samples", "256"])
            .stdin(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start the daemon"),
    );
    let log = Arc::new(Mutex::new(Vec::<String>::new()));
    {
        let (lines, log) = (lines_of(daemon.0.stderr.take().unwrap()), Arc::clone(&log));
        std::thread::spawn(move || {
            for line in lines {
                eprintln!("daemon: {line}");
                log.lock().unwrap().push(line);
            }
        });
    }
    let mirror_path = Names::new(&root).unwrap().mirror_path();
    let opened = common::eventually(HANG_GUARD, || MirrorReader::open(&mirror_path).ok());
    let reader = opened.expect("the daemon's mirror appears");

    let lost = Arc::new(AtomicU64::new(0));
    let mut publisher = Reaped(start_publisher(&root, &lost));
    let publisher_starts = AtomicU64::new(1);

    // The follower: a lookup every millisecond; after the first answer, every one must answer.
    let (stop, newest, lookups, failures) = (
        Arc::new(AtomicBool::new(false)),
        Arc::new(AtomicI64::new(0)),
        Arc::new(AtomicU64::new(0)),
        Arc::new(Mutex::new(Vec::<String>::new())),
    );
    let first = common::eventually(HANG_GUARD, || reader.lookup("odom", "base", At::Latest).ok());
    assert!(first.is_some(), "the publisher's updates reach the mirror");
    let follower = {
        let (stop, newest, lookups, failures) =
            (Arc::clone(&stop), Arc::clone(&newest), Arc::clone(&lookups), Arc::clone(&failures));
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                match reader.lookup("odom", "base", At::Latest) {
                    Ok(t) => {
                        newest.fetch_max(t.stamp.as_nanos(), Ordering::Relaxed);
                    }
                    Err(e) => failures.lock().unwrap().push(e.to_string()),
                }
                lookups.fetch_add(1, Ordering::Relaxed);
                std::thread::sleep(Duration::from_millis(1));
            }
        })
    };

    let mut written = 0;
    let files: Vec<PathBuf> = files_in(&dir).into_iter().filter(|p| is_kind(p)).collect();
    assert!(!files.is_empty(), "the runtime directory has {kind}");
    // 60 rounds of 1–16 bytes into one file of the kind, one round each 5 ms.
    for _ in 0..60 {
        let files: Vec<PathBuf> = files_in(&dir).into_iter().filter(|p| is_kind(p)).collect();
        if let Some(file) = files.get(rng.below(files.len().max(1) as u64) as usize) {
            written += scribble(file, rng);
        }
        keep_publishing(&mut publisher, &root, &publisher_starts, &lost);
        assert!(daemon.0.try_wait().unwrap().is_none(), "the daemon died of garbage in {kind}");
        std::thread::sleep(Duration::from_millis(5));
    }
    // Outcomes: the publisher's updates are stored again, and a new client's request is
    // answered, after whatever the garbage broke.
    let mut stored_after = |since: i64| {
        common::eventually(HANG_GUARD, || {
            keep_publishing(&mut publisher, &root, &publisher_starts, &lost);
            (newest.load(Ordering::Relaxed) > since).then_some(())
        })
        .is_some()
    };
    // The newest failed answer, for the assertion's message.
    let last_failure = Mutex::new(String::new());
    let answered = || {
        common::eventually(HANG_GUARD, || {
            let out = Command::new(binary()).args(["frames", "--json", "--service", &root]).output().ok()?;
            let ok = out.status.success() && String::from_utf8_lossy(&out.stdout).contains("base");
            if !ok {
                *last_failure.lock().unwrap() =
                    format!("{}: {}", out.status, String::from_utf8_lossy(&out.stderr).trim());
            }
            ok.then_some(())
        })
        .is_some()
    };
    let scribbled_until = Stamp::now().as_nanos();
    assert!(
        stored_after(scribbled_until),
        "after garbage in {kind}, the publisher's updates are stored again"
    );
    assert!(
        answered(),
        "after garbage in {kind}, a client's request is answered again (last: {})",
        last_failure.lock().unwrap()
    );
    // Then a gateway death while the publisher runs (whether or not the garbage killed one):
    // counted and logged by the daemon, its queued updates counted lost by the publisher,
    // and everything served again.
    // The publisher running now has its updates stored, so that it sees the death.
    assert!(stored_after(Stamp::now().as_nanos()), "after garbage in {kind}, updates are stored");
    let before = deaths(&log);
    let starts_at_kill = publisher_starts.load(Ordering::Relaxed);
    let gateway = gateway_of(daemon.0.id()).expect("a gateway serves");
    // SAFETY: kill(2) on the daemon's child.
    unsafe { libc::kill(gateway as i32, libc::SIGKILL) };
    let killed_at = Stamp::now().as_nanos();
    let counted = common::eventually(HANG_GUARD, || (deaths(&log) > before).then_some(()));
    assert!(counted.is_some(), "the gateway's death after garbage in {kind} is counted and logged");
    assert!(stored_after(killed_at), "after garbage in {kind} and a restart, updates are stored again");
    assert!(answered(), "after garbage in {kind} and a restart, a client's request is answered");
    assert!(daemon.0.try_wait().unwrap().is_none(), "the daemon died of garbage in {kind}");
    stop.store(true, Ordering::Relaxed);
    follower.join().unwrap();
    let failures = failures.lock().unwrap();
    assert!(
        failures.is_empty(),
        "the follower's lookups failed {} time(s): {:?}",
        failures.len(),
        &failures[..failures.len().min(5)]
    );
    assert!(lookups.load(Ordering::Relaxed) > 100, "the follower looked up all along");
    assert!(written > 0, "garbage was written");
    // What was lost is counted: the updates that died with a gateway are counted lost by
    // the publishers (their delivery contract), and the deaths by the daemon.
    // A publisher whose own mapping the garbage hit may die after the kill (iceoryx2 trusts
    // what it maps; the goal covers the processes not corrupted): its count dies with it, and
    // the one started after it saw no death. Otherwise the publisher that saw the kill counts.
    if publisher_starts.load(Ordering::Relaxed) > starts_at_kill {
        eprintln!("scribble: {kind}: the publisher died of its own scribbled mapping after the kill");
    } else {
        let counted_lost =
            common::eventually(HANG_GUARD, || (lost.load(Ordering::Relaxed) > 0).then_some(()));
        assert!(counted_lost.is_some(), "the updates lost with the gateways are counted");
    }
    drop(publisher);
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(daemon.0.id() as i32, libc::SIGTERM) };
    let status = daemon.0.wait().unwrap();
    assert!(status.success(), "the daemon ends cleanly at SIGTERM after all that: {status}");
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!(
        "scribble: {kind}: {written} bytes of garbage, {} gateway deaths, {} updates counted lost, {} publisher starts, {} lookups, none failed",
        deaths(&log),
        lost.load(Ordering::Relaxed),
        publisher_starts.load(Ordering::Relaxed),
        lookups.load(Ordering::Relaxed)
    );
}

/// Starts a publisher process; what it counts lost is added to `lost`.
fn start_publisher(root: &str, lost: &Arc<AtomicU64>) -> Child {
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["publisher_process", "--exact", "--ignored", "--nocapture", "--quiet"])
        .env(PUBLISH_ROOT, root)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start the publisher");
    let (lines, lost) = (lines_of(child.stdout.take().unwrap()), Arc::clone(lost));
    std::thread::spawn(move || {
        for line in lines {
            if let Some(n) = line.strip_prefix("lost ").and_then(|n| n.parse::<u64>().ok()) {
                lost.fetch_add(n, Ordering::Relaxed);
            }
        }
    });
    child
}

/// A child process killed (SIGKILL) and reaped when dropped, so that a failed assertion
/// leaves nothing running (the daemon's gateway ends with the daemon).
struct Reaped(Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts the publisher again if garbage killed it.
fn keep_publishing(publisher: &mut Reaped, root: &str, starts: &AtomicU64, lost: &Arc<AtomicU64>) {
    if publisher.0.try_wait().unwrap().is_some() {
        *publisher = Reaped(start_publisher(root, lost));
        starts.fetch_add(1, Ordering::Relaxed);
    }
}

/// The gateway deaths the daemon logged so far.
fn deaths(log: &Mutex<Vec<String>>) -> usize {
    log.lock().unwrap().iter().filter(|l| l.contains("the gateway died or was ended")).count()
}

/// The pid of the daemon's gateway child.
fn gateway_of(daemon: u32) -> Option<u32> {
    let children = std::fs::read_to_string(format!("/proc/{daemon}/task/{daemon}/children")).ok()?;
    children.split_whitespace().next()?.parse().ok()
}

fn has_extension(p: &Path, ext: &str) -> bool {
    p.extension().is_some_and(|e| e == ext)
}

/// Every regular file under `dir`.
fn files_in(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else { return files };
    for entry in entries.flatten() {
        let Ok(kind) = entry.file_type() else { continue };
        if kind.is_dir() {
            files.extend(files_in(&entry.path()));
        } else if kind.is_file() && !has_extension(&entry.path(), "mirror") {
            files.push(entry.path());
        }
    }
    files
}

/// Writes 1–16 random bytes at a random offset of `file` (never past its end); how many.
fn scribble(file: &Path, rng: &mut Rng) -> usize {
    let Ok(mut f) = std::fs::OpenOptions::new().write(true).open(file) else { return 0 };
    let len = f.metadata().map(|m| m.len()).unwrap_or(0);
    if len == 0 {
        return 0;
    }
    let n = (1 + rng.below(16)).min(len) as usize;
    let at = rng.below(len - n as u64 + 1);
    let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
    if f.seek(SeekFrom::Start(at)).is_err() || f.write_all(&bytes).is_err() {
        return 0;
    }
    n
}

/// The link of this process's mount namespace.
fn mount_namespace() -> std::io::Result<String> {
    Ok(std::fs::read_link("/proc/self/ns/mnt")?.to_string_lossy().into_owned())
}

fn mount_private_tmpfs() {
    let cstr = |s: &str| std::ffi::CString::new(s).unwrap();
    // SAFETY: mount(2) with valid NUL-terminated arguments, in a private namespace.
    let rc = unsafe {
        libc::mount(
            cstr("tmpfs").as_ptr(),
            cstr(TMPFS).as_ptr(),
            cstr("tmpfs").as_ptr(),
            0,
            cstr("mode=1777,size=512m").as_ptr().cast(),
        )
    };
    assert_eq!(rc, 0, "cannot mount a private tmpfs on {TMPFS}: {}", std::io::Error::last_os_error());
}

/// xorshift64*: enough randomness for garbage, and its seed is printed to replay a run.
struct Rng(u64);

impl Rng {
    fn seeded() -> Rng {
        let seed = std::env::var("FRAMETREE_SCRIBBLE_SEED")
            .ok()
            .and_then(|s| u64::from_str_radix(s.trim_start_matches("0x"), 16).ok());
        Rng(seed.unwrap_or_else(|| {
            Instant::now().elapsed().as_nanos() as u64
                ^ std::process::id() as u64
                ^ Stamp::now().as_nanos() as u64
        }) | 1)
    }

    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
}
