//! Where frametree's iceoryx2 files live and who may open them.
//!
//! iceoryx2's stock `ipc::Service` keeps its files under `/tmp/iceoryx2` and its shared memory
//! under `/dev/shm`, both writable by every local user, and makes its global management
//! segment world-writable (0666, fixed in its code, not in its configuration). Another user can
//! then squat a service root, corrupt that segment (every new node fails), or fill `/dev/shm`
//! so that a segment's first touch kills the process with SIGBUS.
//!
//! frametree therefore runs iceoryx2 on [`Service`]: iceoryx2's own service flavour, built
//! from its file-backed building blocks instead of POSIX shared memory, with its configuration
//! ([`config`]) pointing every file at one **runtime directory** ([`runtime_dir`]):
//! `FRAMETREE_RUNTIME_DIR` if set; `/run/frametree` for root; `$XDG_RUNTIME_DIR/frametree` (a
//! per-user tmpfs) otherwise; `/dev/shm/frametree-<uid>` as the last resort. Names inside
//! carry a per-user prefix (`ft<uid>_`).
//!
//! The directory is the gate ([`ensure_runtime_dir`]): mode 0700, refused with the reason when
//! it is not a directory or others may enter it. `serve --group NAME` makes it the group's,
//! 0750 (members read the mirror, 0640); with `--group-write`, 2770 (members also make nodes
//! and publish: iceoryx2 is built with `dev_permissions`, so its files can be opened by a
//! second user at all, and [`tighten`] takes from them what the sharing does not call for).
//!
//! Same user = trusted: a process of the same user (or of a `--group-write` group) can still
//! write into these files (and so upset the iceoryx2 bookkeeping of every frametree process
//! using them, until they restart); other users cannot enter the directory at all.

use std::fmt::Debug;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use iceoryx2::config::Config;
use iceoryx2::node::Node;
use iceoryx2::prelude::SemanticString as _;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_bb_lock_free::mpmc::counting_bit_set::RelocatableCountingBitSet;
use iceoryx2_cal::event::trigger::State;
use iceoryx2_cal::event::trigger::unix_datagram_socket::GenericUnixDatagramSocketTrigger;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::{
    arc_sync_policy, bag, dynamic_storage, hash, monitoring, reactor, resizable_shared_memory, serialize,
    shared_memory, static_storage, zero_copy_connection,
};

/// The environment variable that names the runtime directory (for a system daemon, e.g.
/// `/run/frametree`, and for the members of its group who read it).
pub const RUNTIME_DIR_ENV: &str = "FRAMETREE_RUNTIME_DIR";

/// frametree's iceoryx2 service flavour: `ipc::Service` with every storage a file in the
/// runtime directory (tmpfs), so nothing is created in the host-wide `/dev/shm` or `/tmp`.
/// Its ports are bound to one thread, as `ipc::Service`'s are.
#[derive(Debug, Clone)]
pub struct Service {}

type FileStorage<T> = dynamic_storage::file::Storage<T>;

impl iceoryx2::service::Service for Service {
    type StaticStorage = static_storage::file::Storage;
    type ConfigSerializer = serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> = FileStorage<T>;
    type Bag = bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> = FileStorage<T>;
    type ServiceNameHasher = hash::recommended::Recommended;
    type SharedMemory = shared_memory::file::Memory<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::dynamic::DynamicMemory<
        PoolAllocator,
        shared_memory::file::Memory<PoolAllocator>,
    >;
    type Connection = zero_copy_connection::file::Connection;
    type Event = GenericUnixDatagramSocketTrigger<
        RelocatableCountingBitSet,
        FileStorage<State<RelocatableCountingBitSet, ()>>,
    >;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
        arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> = FileStorage<KeyType>;
    type BlackboardPayload = shared_memory::file::Memory<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl iceoryx2::service::internal::ServiceInternal<Service> for Service {}

/// The effective user id of this process.
pub fn uid() -> u32 {
    // SAFETY: geteuid cannot fail.
    unsafe { libc::geteuid() }
}

/// The runtime directory this process uses (see the module docs for the order).
pub fn runtime_dir() -> PathBuf {
    let env = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty()).map(PathBuf::from);
    if let Some(dir) = env(RUNTIME_DIR_ENV) {
        return dir;
    }
    let uid = uid();
    if uid == 0 {
        return PathBuf::from("/run/frametree");
    }
    if let Some(xdg) = env("XDG_RUNTIME_DIR") {
        return xdg.join("frametree");
    }
    PathBuf::from(format!("/dev/shm/frametree-{uid}"))
}

/// The runtime directory cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeDirError {
    /// It did not exist and could not be made.
    #[error("cannot create the runtime directory {}: {source}", path.display())]
    Create {
        /// The directory.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Something else than a directory (a symbolic link, a file) has its name.
    #[error("{} is not a directory (a link or a file has its name); remove it or set {RUNTIME_DIR_ENV}", path.display())]
    NotADirectory {
        /// The path.
        path: PathBuf,
    },
    /// Another user owns it: using it would let them read and write this user's IPC.
    #[error(
        "the runtime directory {} belongs to uid {owner}, not to this user (uid {uid}); \
         frametree refuses to use it (another user may have made it first); \
         set {RUNTIME_DIR_ENV} to a directory of your own",
        path.display()
    )]
    NotOwned {
        /// The directory.
        path: PathBuf,
        /// Its owner.
        owner: u32,
        /// This process's user.
        uid: u32,
    },
    /// Other users (not of its group) may enter it.
    #[error(
        "the runtime directory {} has mode {mode:04o}: other users may enter it; frametree wants \
         0700 (0750 or 0770 and the group's with `serve --group`): run `chmod 700 {}`",
        path.display(), path.display()
    )]
    TooOpen {
        /// The directory.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// It is another user's, shared with a group of this user for reading only.
    #[error(
        "the runtime directory {} is uid {owner}'s, shared with this user's group {gid} for reading only",
        path.display()
    )]
    ReadOnly {
        /// The directory.
        path: PathBuf,
        /// Its owner.
        owner: u32,
        /// Its group.
        gid: u32,
    },
}

/// What this process may do in a checked runtime directory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DirAccess {
    /// It is this user's.
    Own,
    /// It is another user's (a daemon's), shared for writing with a group this user is in
    /// (`serve --group NAME --group-write`).
    Member,
}

/// Whether this process is in group `gid` (as its effective or a supplementary group).
fn in_group(gid: u32) -> bool {
    // SAFETY: getegid cannot fail; getgroups with a buffer of the size it reported.
    unsafe {
        if libc::getegid() == gid {
            return true;
        }
        let n = libc::getgroups(0, std::ptr::null_mut());
        let mut groups = vec![0; n.max(0) as usize];
        let n = libc::getgroups(n, groups.as_mut_ptr());
        groups.truncate(n.max(0) as usize);
        groups.contains(&gid)
    }
}

/// Makes `dir` (mode 0700, parents too) if it is missing, then checks it: a directory (not a
/// link) that only its owner and its group may enter, and either this user's own or another
/// user's shared for writing with a group this user is in.
///
/// # Errors
/// [`RuntimeDirError`], saying which rule failed.
pub fn ensure_runtime_dir(dir: &Path) -> Result<DirAccess, RuntimeDirError> {
    let created = std::fs::DirBuilder::new().recursive(true).mode(0o700).create(dir);
    if let Err(source) = created
        && std::fs::symlink_metadata(dir).is_err()
    {
        return Err(RuntimeDirError::Create { path: dir.to_owned(), source });
    }
    let meta = std::fs::symlink_metadata(dir)
        .map_err(|source| RuntimeDirError::Create { path: dir.to_owned(), source })?;
    if !meta.file_type().is_dir() {
        return Err(RuntimeDirError::NotADirectory { path: dir.to_owned() });
    }
    let mode = meta.permissions().mode() & 0o7777;
    if mode & 0o007 != 0 {
        return Err(RuntimeDirError::TooOpen { path: dir.to_owned(), mode });
    }
    let uid = uid();
    if meta.uid() == uid {
        return Ok(DirAccess::Own);
    }
    if in_group(meta.gid()) {
        if mode & 0o070 == 0o070 {
            return Ok(DirAccess::Member);
        }
        return Err(RuntimeDirError::ReadOnly { path: dir.to_owned(), owner: meta.uid(), gid: meta.gid() });
    }
    Err(RuntimeDirError::NotOwned { path: dir.to_owned(), owner: meta.uid(), uid })
}

/// Gives `path` to group `gid` with `mode` (for `serve --group`).
///
/// # Errors
/// The system's error (e.g. this user is not a member of the group).
pub fn share_with_group(path: &Path, gid: u32, mode: u32) -> std::io::Result<()> {
    std::os::unix::fs::chown(path, None, Some(gid))?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode))
}

/// Shares the runtime directory `dir` with group `gid` (`serve --group`): for reading, the
/// directory becomes 0750 (the mirror is shared by its maker); for writing, the directory
/// and every directory of this user below it 2770 and every file 0660, all the group's, so
/// that what was made before (a node's directory, iceoryx2's management file) is theirs too.
///
/// # Errors
/// The system's error, for the first path that cannot be shared.
pub fn share_tree(dir: &Path, gid: u32, write: bool) -> std::io::Result<()> {
    if !write {
        return share_with_group(dir, gid, 0o750);
    }
    share_with_group(dir, gid, 0o2770)?;
    // iceoryx2 sets the modes of the directories it makes, which drops the set-group-id bit:
    // made here first, its two directories keep it, and so what is made in them is the group's.
    for sub in ["services", "nodes"] {
        let _ = std::fs::DirBuilder::new().mode(0o770).create(dir.join(sub));
    }
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d)?.flatten() {
            let path = entry.path();
            let meta = std::fs::symlink_metadata(&path)?;
            if meta.uid() != uid() || meta.file_type().is_symlink() {
                continue;
            }
            if meta.is_dir() {
                share_with_group(&path, gid, 0o2770)?;
                stack.push(path);
            } else {
                share_with_group(&path, gid, 0o660)?;
            }
        }
    }
    Ok(())
}

/// The iceoryx2 configuration of the runtime directory `dir`: every file in it, named with
/// this user's prefix. Built in code, so no config file is searched for and every frametree
/// process of the user agrees.
pub fn config_in(dir: &Path) -> Config {
    let mut cfg = Config::default();
    let mut root = dir.as_os_str().as_encoded_bytes().to_vec();
    if root.last() != Some(&b'/') {
        root.push(b'/');
    }
    // An unusable path (too long, not valid for iceoryx2) keeps iceoryx2's default; the
    // runtime directory check then fails first with a clearer message.
    if let Ok(root) = iceoryx2::prelude::Path::new(&root) {
        cfg.global.set_root_path(&root);
    }
    // The directory's owner names everything in it, so that a group member sharing a daemon's
    // directory (`--group-write`) finds the daemon's services under the same names.
    let owner = std::fs::metadata(dir).map(|m| m.uid()).unwrap_or_else(|_| uid());
    if let Ok(prefix) = iceoryx2::prelude::FileName::new(format!("ft{owner}_").as_bytes()) {
        cfg.global.prefix = prefix;
    }
    cfg
}

/// [`config_in`] the [`runtime_dir`].
pub fn config() -> Config {
    config_in(&runtime_dir())
}

/// An iceoryx2 node cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The runtime directory cannot be used.
    #[error(transparent)]
    RuntimeDir(#[from] RuntimeDirError),
    /// iceoryx2 refused.
    #[error("cannot create an iceoryx2 node in {}: {detail}", dir.display())]
    Iceoryx {
        /// The runtime directory.
        dir: PathBuf,
        /// iceoryx2's error.
        detail: String,
    },
}

/// The iceoryx2 node of one frametree process, named `name` (which says what the process is,
/// in node listings), in the checked runtime directory, with no signal handling of its own.
///
/// # Errors
/// [`NodeError`]: the runtime directory's problem, or iceoryx2's.
pub fn node(name: &'static str) -> Result<Node<Service>, NodeError> {
    use iceoryx2::prelude::{NodeBuilder, NodeName, SignalHandlingMode};
    let dir = runtime_dir();
    ensure_runtime_dir(&dir)?;
    let cfg = config_in(&dir);
    let iceoryx = |detail: String| NodeError::Iceoryx { dir: dir.clone(), detail };
    let node_name = NodeName::new(name).map_err(|e| iceoryx(format!("bad node name {name:?}: {e:?}")))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Service>()
        .map_err(|e| iceoryx(format!("{e:?}")))?;
    tighten(&dir);
    Ok(node)
}

/// The memory of the files in `dir` could not be reserved.
#[derive(Debug, thiserror::Error)]
#[error("cannot reserve {bytes} bytes for {}: {source} (is the runtime directory's file system full?)", path.display())]
pub struct ReserveError {
    /// The file.
    pub path: PathBuf,
    /// Its size.
    pub bytes: u64,
    /// Why.
    pub source: std::io::Error,
}

/// Reserves the memory of every file of this user in `dir` (`posix_fallocate` over each file's
/// length), so that no page of iceoryx2's segments is allocated later, when it is first
/// touched: a full file system is then an error now, not a SIGBUS while serving. Returns the
/// bytes reserved.
///
/// # Errors
/// [`ReserveError`] for the first file that cannot be reserved.
pub fn reserve(dir: &Path) -> Result<u64, ReserveError> {
    use std::os::fd::AsRawFd;
    let mut total = 0;
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(0) };
    for entry in entries.flatten() {
        let path = entry.path();
        let Ok(meta) = std::fs::symlink_metadata(&path) else { continue };
        if !meta.is_file() || meta.uid() != uid() || meta.len() == 0 {
            continue;
        }
        // Files made read-only (a service's static configuration) are never written again.
        let Ok(file) = std::fs::OpenOptions::new().write(true).open(&path) else { continue };
        let len = meta.len();
        // SAFETY: a valid open descriptor; the range lies within the file, so nothing changes
        // but the allocation.
        let err = unsafe { libc::posix_fallocate(file.as_raw_fd(), 0, len as libc::off_t) };
        if err != 0 {
            return Err(ReserveError { path, bytes: len, source: std::io::Error::from_raw_os_error(err) });
        }
        total += len;
    }
    Ok(total)
}

/// The bytes still free for this user on the file system of `dir` (`statvfs`).
///
/// # Errors
/// The system's error.
pub fn free_bytes(dir: &Path) -> std::io::Result<u64> {
    use std::os::unix::ffi::OsStrExt;
    let path = std::ffi::CString::new(dir.as_os_str().as_bytes()).map_err(std::io::Error::other)?;
    // SAFETY: an all-zero statvfs is a valid value to be overwritten.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: a NUL-terminated path and a valid, writable statvfs.
    if unsafe { libc::statvfs(path.as_ptr(), &mut st) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(st.f_bavail.saturating_mul(st.f_frsize))
}

/// Takes from this user's files and directories in `dir` (and below) every permission the
/// directory's sharing does not call for.
///
/// frametree builds iceoryx2 with its `dev_permissions` feature, so iceoryx2 makes its files
/// 0666 and its directories 0777: that is what lets a second user of a group publish
/// (`serve --group-write`), and the runtime directory is the gate (no one else can enter it).
/// Each process tightens what it made once it made its node, the daemon again on every
/// housekeeping: files 0600 (0640 for the mirror when the group may read, 0660 when it may
/// write), directories 0700 (0770 when it may write).
pub fn tighten(dir: &Path) {
    let Ok(top) = std::fs::metadata(dir) else { return };
    let group_writes = top.permissions().mode() & 0o070 == 0o070;
    let group_reads = top.permissions().mode() & 0o050 == 0o050;
    tighten_below(dir, group_writes.then_some(top.gid()), group_reads);
}

/// `group`: the group that may write (whose every file must be), if any.
fn tighten_below(dir: &Path, group: Option<u32>, group_reads: bool) {
    let group_writes = group.is_some();
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let Ok(meta) = std::fs::symlink_metadata(&path) else { continue };
        if meta.uid() != uid() || meta.file_type().is_symlink() {
            continue;
        }
        let mode = meta.permissions().mode() & 0o7777;
        let allowed = if meta.is_dir() {
            if group_writes { 0o2770 } else { 0o700 }
        } else if group_writes {
            0o660
        } else if group_reads && path.extension().is_some_and(|e| e == "mirror") {
            0o640
        } else {
            0o600
        };
        if let Some(gid) = group
            && meta.gid() != gid
        {
            // A file made in a directory without the set-group-id bit (a node's own).
            let _ = std::os::unix::fs::lchown(&path, None, Some(gid));
        }
        if mode & !allowed != 0 {
            let _ = std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode & allowed));
        }
        if meta.is_dir() {
            tighten_below(&path, group, group_reads);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_private_directory_is_made_and_checked() {
        let base = std::env::temp_dir().join(format!("ft-domain-{}", std::process::id()));
        let dir = base.join("frametree");
        ensure_runtime_dir(&dir).unwrap();
        let mode = std::fs::metadata(&dir).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o700);
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = ensure_runtime_dir(&dir).unwrap_err();
        assert!(matches!(e, RuntimeDirError::TooOpen { mode: 0o777, .. }), "{e}");
        for shared in [0o750, 0o2770] {
            std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(shared)).unwrap();
            assert_eq!(ensure_runtime_dir(&dir).unwrap(), DirAccess::Own);
        }
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).unwrap();
        let file = dir.join("f");
        std::fs::write(&file, b"").unwrap();
        std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o666)).unwrap();
        tighten(&dir);
        assert_eq!(std::fs::metadata(&file).unwrap().permissions().mode() & 0o777, 0o600);
        std::fs::remove_file(&file).unwrap();
        std::fs::remove_dir(&dir).unwrap();
        std::os::unix::fs::symlink("/", &dir).unwrap();
        let e = ensure_runtime_dir(&dir).unwrap_err();
        assert!(matches!(e, RuntimeDirError::NotADirectory { .. }), "{e}");
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn the_configuration_points_into_the_directory() {
        let cfg = config_in(Path::new("/run/user/1000/frametree"));
        assert_eq!(cfg.global.root_path().to_string(), "/run/user/1000/frametree/");
        assert_eq!(cfg.global.prefix.to_string(), format!("ft{}_", uid()));
    }
}
