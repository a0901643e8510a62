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

mod dir;
mod gc;
mod memory;
mod scrub;
mod watch;

pub use dir::{
    DirAccess, RUNTIME_DIR_ENV, RuntimeDirError, ensure_runtime_dir, runtime_dir, share_tree,
    share_with_group, tighten, uid,
};
pub use gc::{Freed, collect, collect_mirrors, mib, remove_half_made_nodes};
pub use memory::{ReserveError, files_in, free_bytes, reserve};
pub use scrub::{Scrubbed, publisher_alive, scrub, server_alive, subscriber_alive, written_once};
pub use watch::{DirWatch, Seen};

use std::fmt::Debug;
use std::os::unix::fs::MetadataExt;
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
    // iceoryx2's dead-node cleanup reads every service a dead node was in, and garbage there
    // panics, aborts or faults the reader: only the daemon's gateway (whose death costs a
    // restart, see `scrub`) cleans up, by calling it; no publisher or client does so behind
    // its back as it makes a node, drops one or opens a service.
    cfg.global.node.cleanup_dead_nodes_on_creation = false;
    cfg.global.node.cleanup_dead_nodes_on_destruction = false;
    cfg.global.service.cleanup_dead_nodes_on_open = false;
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

impl NodeError {
    /// Whether the runtime directory is another user's, not shared for writing with this user:
    /// the caller may at most read that daemon's mirror.
    pub fn is_forbidden(&self) -> bool {
        matches!(
            self,
            NodeError::RuntimeDir(RuntimeDirError::NotOwned { .. } | RuntimeDirError::ReadOnly { .. })
        )
    }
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
    let node_name = NodeName::new(name).map_err(|e| iceoryx(format!("bad node name {name:?}: {e}")))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Service>()
        .map_err(|e| iceoryx(e.to_string()))?;
    tighten(&dir);
    Ok(node)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_configuration_points_into_the_directory() {
        let cfg = config_in(Path::new("/run/user/1000/frametree"));
        assert_eq!(cfg.global.root_path().to_string(), "/run/user/1000/frametree/");
        assert_eq!(cfg.global.prefix.to_string(), format!("ft{}_", uid()));
    }
}
