//! After a gateway died: the iceoryx2 files of the runtime directory that would take the next
//! one down, removed by path (read as text or listed, never mapped), so that its owner can do
//! it without touching a file another process may have scribbled on.
//!
//! Why by path: garbage in iceoryx2's shared bookkeeping makes iceoryx2 itself panic, abort or
//! fault in whichever process reads it, and the two readers that every new gateway meets are
//! iceoryx2's dead-node cleanup (it walks each dead node's services: their dynamic configs and
//! connections) and the opening of the daemon's own services. So the owner, before it starts
//! the next gateway, takes away
//! - every **dead node** (its `nodes/<id>/` directory and its monitor files): iceoryx2 then
//!   takes it for a node that never existed (`State::DoesNotExist`) and no process cleans it
//!   up, so no process reads the files it was attached to;
//! - the **daemon's own services** (static config and dynamic config): the next gateway makes
//!   them anew, so neither a damaged one nor the dead gateway's ports in one (each admits one
//!   daemon port) stand in its way; and the services dead nodes were in (a dead publisher's
//!   acknowledgements, a dead client's wake-up: only the daemon and that peer use them), so
//!   the next gateway finds them gone instead of holding the dead gateway's port;
//! - the **port files of dead nodes** (data segments, connections, event sockets and their
//!   storage), named by the port ids their node directory lists;
//! - the **global management segment** (a node counter): garbage in it fails every new node.
//!
//! Live processes keep their mappings of removed files; peers reconnect to the new services
//! (a publisher when its daemon's subscriber is no longer alive, see [`subscriber_alive`]).
//! Static configs that cannot be read at all are removed too: nobody can open them anyway.
//!
//! A node is dead when no process holds the write lock on its `.node_monitor` file (iceoryx2's
//! own test of liveness), or when its details name the dead gateway's pid.

use std::collections::HashSet;
use std::os::fd::AsRawFd as _;
use std::path::{Path, PathBuf};

use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::{NodeState, NodeView as _};
use iceoryx2::prelude::CallbackProgression;
use iceoryx2::service::port_factory::PortFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use super::Service;

/// What [`scrub`] removed.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Scrubbed {
    /// Dead nodes whose entries were removed.
    pub nodes: u64,
    /// Services removed (to be made anew), unreadable static configs included.
    pub services: u64,
    /// Files removed in all.
    pub files: u64,
}

/// The largest static config read (iceoryx2's are well below 4 KiB).
const MAX_STATIC_CONFIG: u64 = 64 << 10;

/// Removes from the runtime directory `dir` the dead nodes (the process `dead_pid`'s always),
/// the services whose name `is_daemons` accepts, and the port files of the dead nodes.
/// Errors of single files are skipped (the next gateway's death scrubs again).
///
/// The dead nodes that were only in other roots' services are left alone, and of the dead
/// nodes' services only the root's (`in_root`) are taken away: another root's dead nodes and
/// services are its own daemon's to clean, and its live peers keep using them.
pub fn scrub(
    dir: &Path,
    dead_pid: u32,
    is_daemons: impl Fn(&str) -> bool,
    in_root: impl Fn(&str) -> bool,
) -> Scrubbed {
    let mut done = Scrubbed::default();
    let mut dead_ports = HashSet::new();
    let mut dead_nodes_services = HashSet::new();
    // The hash of every service of the root (a node's service tags name services by hash),
    // and of every static config that cannot be read (it may be the root's, written over).
    let roots_services: HashSet<String> = read_dir(&dir.join("services"))
        .filter_map(|entry| {
            let path = entry.path();
            let hash = path.file_stem()?.to_str()?.rsplit('_').next()?.to_owned();
            let small = entry.metadata().is_ok_and(|m| m.len() <= MAX_STATIC_CONFIG);
            let config = small.then(|| std::fs::read_to_string(&path).ok()).flatten();
            match config.as_deref().and_then(StaticConfig::parse) {
                Some(c) => in_root(&c.name).then_some(hash),
                None => Some(hash),
            }
        })
        .collect();
    let nodes = dir.join("nodes");
    for entry in read_dir(&nodes) {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(id) = name.strip_suffix(".node_monitor").and_then(|n| n.rsplit('_').next()) else {
            continue;
        };
        let node_dir = nodes.join(id);
        let the_dead_gateway = dead_pid_is(&node_dir, dead_pid);
        if !the_dead_gateway && locked(&entry.path()) {
            continue;
        }
        let (mut ports, mut services) = (Vec::new(), Vec::new());
        for tag in read_dir(&node_dir) {
            let tag = tag.file_name().to_string_lossy().into_owned();
            if let Some(port) = tag.strip_suffix(".port_tag").and_then(|t| t.rsplit('_').next()) {
                ports.push(port.to_owned());
            } else if let Some(service) = tag.strip_suffix(".service_tag").and_then(|t| t.rsplit('_').next())
            {
                services.push(service.to_owned());
            }
        }
        // A dead node only in other roots' services is theirs; one in none is nobody's.
        if !the_dead_gateway && !services.is_empty() && !services.iter().any(|h| roots_services.contains(h)) {
            continue;
        }
        dead_ports.extend(ports);
        dead_nodes_services.extend(services);
        if std::fs::remove_dir_all(&node_dir).is_ok() {
            done.files += 1;
        }
        for suffix in ["", "_context", "_owner_lock"] {
            if std::fs::remove_file(nodes.join(format!("{name}{suffix}"))).is_ok() {
                done.files += 1;
            }
        }
        done.nodes += 1;
    }
    let mut dead_services = HashSet::new();
    for entry in read_dir(&dir.join("services")) {
        let path = entry.path();
        if path.extension().is_none_or(|e| e != "service") {
            continue;
        }
        let text = match entry.metadata() {
            Ok(m) if m.len() <= MAX_STATIC_CONFIG => std::fs::read_to_string(&path).ok(),
            _ => None,
        };
        let hash = path.file_stem().and_then(|s| s.to_str()).and_then(|s| s.rsplit('_').next());
        let dead_nodes = hash.is_some_and(|h| dead_nodes_services.contains(h));
        let remove = match text.as_deref().and_then(StaticConfig::parse) {
            Some(config) if (dead_nodes && in_root(&config.name)) || is_daemons(&config.name) => {
                dead_services.insert(config.unique_id.to_string());
                true
            }
            Some(_) => false,
            None => true,
        };
        if remove && std::fs::remove_file(&path).is_ok() {
            done.services += 1;
            done.files += 1;
        }
    }
    for entry in read_dir(dir) {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some((stem, ext)) = name.rsplit_once('.') else { continue };
        let ours = match ext {
            "dynamic" => stem.split('_').any(|t| dead_services.contains(t) || dead_ports.contains(t)),
            "data" | "connection" | "event" | "event_mgmt" => stem.split('_').any(|t| dead_ports.contains(t)),
            // The node counter new node ids are made from: garbage in it fails every new node
            // (`UnableToGenerateUniqueNodeId`); the next node makes it anew.
            "global_mgmt" => true,
            _ => false,
        };
        if ours && std::fs::remove_file(entry.path()).is_ok() {
            done.files += 1;
        }
    }
    done
}

/// The bytes of `dir`'s files that iceoryx2 writes once, as a path and the bytes its file
/// starts with: the static configs of the services whose name `is_daemons` accepts (written
/// when a service is made), and the global management segment's header (its version, before
/// the node counter). A later read that starts otherwise says a file was written over.
pub fn written_once(dir: &Path, is_daemons: impl Fn(&str) -> bool) -> Vec<(PathBuf, Vec<u8>)> {
    let mut found = Vec::new();
    for entry in read_dir(dir) {
        if entry.file_name().to_string_lossy().ends_with(".global_mgmt")
            && let Ok(bytes) = std::fs::read(entry.path())
            && bytes.len() >= 8
        {
            found.push((entry.path(), bytes[..8].to_vec()));
        }
    }
    for entry in read_dir(&dir.join("services")) {
        let path = entry.path();
        if path.extension().is_none_or(|e| e != "service")
            || entry.metadata().is_ok_and(|m| m.len() > MAX_STATIC_CONFIG)
        {
            continue;
        }
        let Ok(bytes) = std::fs::read(&path) else { continue };
        let ours = std::str::from_utf8(&bytes)
            .ok()
            .and_then(StaticConfig::parse)
            .is_some_and(|c| is_daemons(&c.name));
        if ours {
            found.push((path, bytes));
        }
    }
    found
}

/// Whether a live node holds a subscriber of `service` (a publisher's daemon serves). A
/// subscriber whose node is dead, or was scrubbed away, is not.
pub fn subscriber_alive<Payload, Header>(service: &PubSubFactory<Service, Payload, Header>) -> bool
where
    Payload: std::fmt::Debug + iceoryx2_bb_elementary_traits::iceoryx_send::IceoryxSend + ?Sized,
    Header: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend,
{
    pubsub_side_alive(service, false)
}

/// Whether a live node holds a publisher of `service` (a pose stream's daemon serves it). A
/// publisher whose node is dead, or was scrubbed away, is not.
pub fn publisher_alive<Payload, Header>(service: &PubSubFactory<Service, Payload, Header>) -> bool
where
    Payload: std::fmt::Debug + iceoryx2_bb_elementary_traits::iceoryx_send::IceoryxSend + ?Sized,
    Header: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend,
{
    pubsub_side_alive(service, true)
}

/// Whether a live node holds a port of one side of `service`: its publishers, or its subscribers.
fn pubsub_side_alive<Payload, Header>(
    service: &PubSubFactory<Service, Payload, Header>,
    publishers: bool,
) -> bool
where
    Payload: std::fmt::Debug + iceoryx2_bb_elementary_traits::iceoryx_send::IceoryxSend + ?Sized,
    Header: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend,
{
    let mut nodes = HashSet::new();
    let config = service.dynamic_config();
    match publishers {
        true => config.list_publishers(|p| {
            nodes.insert(p.node_id);
            CallbackProgression::Continue
        }),
        false => config.list_subscribers(|s| {
            nodes.insert(s.node_id);
            CallbackProgression::Continue
        }),
    }
    any_alive(service, &nodes)
}

/// Whether a live node holds a server of `service` (a client's daemon serves its requests).
/// A server whose node is dead, or was scrubbed away, is not.
pub fn server_alive<Req, ReqHeader, Res, ResHeader>(
    service: &iceoryx2::service::port_factory::request_response::PortFactory<
        Service,
        Req,
        ReqHeader,
        Res,
        ResHeader,
    >,
) -> bool
where
    Req: std::fmt::Debug + iceoryx2_bb_elementary_traits::iceoryx_send::IceoryxSend + ?Sized,
    ReqHeader: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend,
    Res: std::fmt::Debug + iceoryx2_bb_elementary_traits::iceoryx_send::IceoryxSend + ?Sized,
    ResHeader: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend,
{
    let mut servers = HashSet::new();
    service.dynamic_config().list_servers(|s| {
        servers.insert(s.node_id);
        CallbackProgression::Continue
    });
    any_alive(service, &servers)
}

/// Whether one of the nodes of `service` that is alive is in `ids`.
fn any_alive(service: &impl PortFactory<Service = Service>, ids: &HashSet<UniqueNodeId>) -> bool {
    let mut alive = false;
    let _ = service.nodes(|state| {
        if let NodeState::Alive(view) = state
            && ids.contains(view.id())
        {
            alive = true;
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    });
    alive
}

/// The parts of a service's static config (iceoryx2's TOML) that [`scrub`] needs.
#[derive(Debug, PartialEq, Eq)]
struct StaticConfig {
    name: String,
    /// The service's unique id, as its dynamic config's file name carries it.
    unique_id: u128,
}

impl StaticConfig {
    fn parse(text: &str) -> Option<StaticConfig> {
        let (mut name, mut payload, mut unique) = (None, None, None);
        let mut section = "";
        for line in text.lines() {
            let line = line.trim();
            if line.starts_with('[') {
                section = line;
                continue;
            }
            let Some((key, value)) = line.split_once(" = ") else { continue };
            match (section, key) {
                ("", "service_name") => {
                    name = value.strip_prefix('"').and_then(|v| v.strip_suffix('"')).map(str::to_owned)
                }
                ("[unique_service_id]", "payload_value") => payload = value.parse::<u64>().ok(),
                ("[unique_service_id]", "unique_value") => unique = value.parse::<u64>().ok(),
                _ => {}
            }
        }
        Some(StaticConfig { name: name?, unique_id: (u128::from(unique?) << 64) | u128::from(payload?) })
    }
}

pub(super) fn read_dir(dir: &Path) -> impl Iterator<Item = std::fs::DirEntry> {
    std::fs::read_dir(dir).into_iter().flatten().flatten()
}

/// Whether a node's details name `pid` as its process.
fn dead_pid_is(node_dir: &Path, pid: u32) -> bool {
    let Ok(entries) = std::fs::read_dir(node_dir) else { return false };
    for entry in entries.flatten() {
        if entry.file_name().to_string_lossy().ends_with(".details")
            && entry.metadata().is_ok_and(|m| m.len() <= MAX_STATIC_CONFIG)
            && let Ok(text) = std::fs::read_to_string(entry.path())
        {
            return text.lines().any(|l| l.trim() == format!("process = {pid}"));
        }
    }
    false
}

/// Whether a process holds a lock on `file` (`F_GETLK`: asks, takes nothing). Never in a
/// process that holds iceoryx2 node locks: closing the file drops this process's own locks on
/// it, and its node would look dead to every other process.
pub(super) fn locked(file: &Path) -> bool {
    let Ok(f) = std::fs::File::open(file) else { return false };
    // SAFETY: a zeroed flock is a valid argument; F_GETLK only writes into it.
    let mut lock: libc::flock = unsafe { std::mem::zeroed() };
    lock.l_type = libc::F_WRLCK as libc::c_short;
    lock.l_whence = libc::SEEK_SET as libc::c_short;
    // SAFETY: fcntl(2) on an open descriptor with a valid flock.
    let rc = unsafe { libc::fcntl(f.as_raw_fd(), libc::F_GETLK, &mut lock) };
    // Unknown (the call failed) counts as held: only a node proven dead is removed.
    rc != 0 || lock.l_type != libc::F_UNLCK as libc::c_short
}

#[cfg(test)]
mod tests {
    use super::*;

    const RPC: &str = "service_hash = \"caac\"\nservice_name = \"probe/rpc\"\nattributes = []\n\n\
        [iceoryx2_version]\nmajor = 0\n\n[unique_service_id]\npayload_value = 2613339814086333455\n\
        unique_value = 4294971955\n";

    #[test]
    fn a_static_config_gives_its_name_and_the_dynamic_configs_id() {
        let config = StaticConfig::parse(RPC).unwrap();
        assert_eq!(config.name, "probe/rpc");
        assert_eq!(config.unique_id, 79228248460258316820431262735);
        assert_eq!(StaticConfig::parse("service_name = \"x\"\n\u{0}garbage"), None);
    }

    #[test]
    fn dead_nodes_and_the_daemons_services_go_others_stay() {
        let dir = std::env::temp_dir().join(format!("ft-scrub-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let (nodes, services) = (dir.join("nodes"), dir.join("services"));
        std::fs::create_dir_all(nodes.join("111")).unwrap();
        std::fs::create_dir_all(nodes.join("222")).unwrap();
        std::fs::create_dir_all(&services).unwrap();
        let write = |p: std::path::PathBuf, s: &str| std::fs::write(p, s).unwrap();
        // Node 111, dead, was in the root's request service and in another root's service.
        write(nodes.join("ft0_111.node_monitor"), "");
        write(nodes.join("ft0_111.node_monitor_context"), "0123456789abcdef");
        write(nodes.join("111/ft0_node.details"), "process = 4242\n");
        write(nodes.join("111/ft0_77.port_tag"), "");
        write(nodes.join("111/ft0_ac.service_tag"), "");
        write(nodes.join("111/ft0_caac.service_tag"), "");
        // Node 222, dead, was only in another root's service: that root's daemon cleans it.
        write(nodes.join("ft0_222.node_monitor"), "");
        write(nodes.join("ft0_222.node_monitor_context"), "0123456789abcdef");
        write(nodes.join("222/ft0_node.details"), "process = 4343\n");
        write(nodes.join("222/ft0_66.port_tag"), "");
        write(nodes.join("222/ft0_ac.service_tag"), "");
        write(services.join("ft0_ac.service"), &RPC.replace("probe/rpc", "other/publisher/1/acks"));
        write(services.join("ft0_caac.service"), RPC);
        write(services.join("ft0_beef.service"), &RPC.replace("probe/rpc", "other/rpc"));
        write(services.join("ft0_dead.service"), "\u{0}\u{1}garbage");
        write(dir.join("ft0_h_79228248460258316820431262735.dynamic"), "x");
        write(dir.join("ft0_h_88.dynamic"), "x");
        write(dir.join("ft0_h_77.data"), "x");
        write(dir.join("ft0_h_66.data"), "x");
        write(dir.join("ft0_h_77_99.connection"), "x");
        write(dir.join("ft0_h_98_99.connection"), "x");
        write(dir.join("probe.0123.mirror"), "x");
        write(dir.join("ft0_9204_node.0_10_0.global_mgmt"), "x");
        // No process holds the monitors' locks: both nodes are dead.
        let done = scrub(&dir, 1, |name| name == "probe/rpc", |name| name.starts_with("probe/"));
        assert_eq!(done, Scrubbed { nodes: 1, services: 2, files: 9 });
        let mut left = HashSet::new();
        for sub in [&dir, &nodes, &services] {
            for entry in read_dir(sub).filter(|e| e.path().is_file()) {
                left.insert(entry.path().strip_prefix(&dir).unwrap().to_string_lossy().into_owned());
            }
        }
        assert!(!nodes.join("111").exists(), "the dead node of the root is removed");
        assert!(nodes.join("222/ft0_node.details").exists(), "another root's dead node stays");
        let expected = [
            "services/ft0_ac.service",
            "services/ft0_beef.service",
            "ft0_h_88.dynamic",
            "ft0_h_66.data",
            "ft0_h_98_99.connection",
            "probe.0123.mirror",
            "nodes/ft0_222.node_monitor",
            "nodes/ft0_222.node_monitor_context",
        ];
        assert_eq!(left, expected.iter().map(|s| s.to_string()).collect());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn what_is_written_once_is_the_daemons_static_configs_and_the_counters_header() {
        let dir = std::env::temp_dir().join(format!("ft-scrub-once-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("services")).unwrap();
        std::fs::write(dir.join("services/ft0_caac.service"), RPC).unwrap();
        std::fs::write(dir.join("services/ft0_beef.service"), RPC.replace("probe/rpc", "other/rpc")).unwrap();
        std::fs::write(dir.join("ft0_9204_node.0_10_0.global_mgmt"), [7u8; 16]).unwrap();
        let mut once = written_once(&dir, |name| name == "probe/rpc");
        once.sort();
        assert_eq!(
            once,
            vec![
                (dir.join("ft0_9204_node.0_10_0.global_mgmt"), vec![7u8; 8]),
                (dir.join("services/ft0_caac.service"), RPC.as_bytes().to_vec()),
            ]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_node_is_dead_only_once_its_lock_is_free() {
        let file = std::env::temp_dir().join(format!("ft-scrub-lock-{}", std::process::id()));
        std::fs::write(&file, "").unwrap();
        let f = std::fs::OpenOptions::new().write(true).open(&file).unwrap();
        let mut ready = [0 as libc::c_int; 2];
        // SAFETY: pipe(2) into a two-int array.
        assert_eq!(unsafe { libc::pipe(ready.as_mut_ptr()) }, 0);
        // SAFETY: the child only calls async-signal-safe functions (fcntl, write, pause, _exit).
        let child = unsafe { libc::fork() };
        if child == 0 {
            unsafe {
                let mut lock: libc::flock = std::mem::zeroed();
                lock.l_type = libc::F_WRLCK as libc::c_short;
                lock.l_whence = libc::SEEK_SET as libc::c_short;
                libc::fcntl(f.as_raw_fd(), libc::F_SETLK, &lock);
                libc::write(ready[1], [1u8].as_ptr().cast(), 1);
                libc::pause();
                libc::_exit(0);
            }
        }
        let mut byte = 0u8;
        // SAFETY: read(2) of one byte into a byte; kill(2) and waitpid(2) on our own child.
        unsafe {
            assert_eq!(libc::read(ready[0], (&mut byte as *mut u8).cast(), 1), 1);
            assert!(locked(&file), "a live process's lock is seen");
            libc::kill(child, libc::SIGKILL);
            libc::waitpid(child, std::ptr::null_mut(), 0);
            libc::close(ready[0]);
            libc::close(ready[1]);
        }
        assert!(!locked(&file), "a dead process holds no lock");
        std::fs::remove_file(&file).unwrap();
    }
}
