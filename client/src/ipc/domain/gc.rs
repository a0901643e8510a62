//! What dead processes left in the runtime directory, and its removal: mirrors whose daemon is
//! gone, and the iceoryx2 files (segments, connections, locks) of dead nodes.
//!
//! "Dead" is proven, never guessed: a daemon holds an exclusive lock on its mirror for its whole
//! life (see `mirror::MirrorWriter`), so a mirror whose lock this process can take has no
//! daemon; a half-made mirror (`NAME.new.PID`) also needs its maker's pid to be gone; and
//! iceoryx2 tells a dead node by its own file lock. A daemon killed with SIGKILL leaves a
//! mirror (112 MiB at the defaults) in RAM-backed storage; any daemon's start, its housekeeping
//! (when a file open for writing is closed, as a dying daemon's mirror is) and `frametree gc`
//! free it.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use iceoryx2::node::{Node, NodeState};
use iceoryx2::prelude::CallbackProgression;

use super::{Service, config_in};

/// What a collection freed.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Freed {
    /// The mirrors removed, with their sizes in bytes.
    pub mirrors: Vec<(PathBuf, u64)>,
    /// Dead nodes whose iceoryx2 files were removed.
    pub nodes: u64,
    /// Bytes of the runtime directory's files before and after, for the total freed.
    pub bytes_before: u64,
    /// See `bytes_before`.
    pub bytes_after: u64,
}

impl Freed {
    /// Whether nothing was freed.
    pub fn is_empty(&self) -> bool {
        self.mirrors.is_empty() && self.nodes == 0
    }

    /// Bytes freed in all (mirrors and iceoryx2 files).
    pub fn bytes(&self) -> u64 {
        self.bytes_before.saturating_sub(self.bytes_after)
    }
}

impl std::fmt::Display for Freed {
    /// `freed 224.6 MiB: the mirrors of 2 dead daemons, the files of 3 dead processes`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_empty() {
            return f.write_str("nothing to free: no dead process left anything");
        }
        write!(f, "freed {}: ", mib(self.bytes()))?;
        let plural = |n: usize| if n == 1 { "" } else { "s" };
        let mut parts = Vec::new();
        if !self.mirrors.is_empty() {
            let n = self.mirrors.len();
            parts.push(format!("the mirror{} of {n} dead daemon{}", plural(n), plural(n)));
        }
        if self.nodes > 0 {
            parts.push(format!(
                "the files of {} dead process{}",
                self.nodes,
                if self.nodes == 1 { "" } else { "es" }
            ));
        }
        f.write_str(&parts.join(", "))
    }
}

/// `bytes` in MiB, rounded to one decimal (`343.5 MiB`).
pub fn mib(bytes: u64) -> String {
    format!("{:.1} MiB", bytes as f64 / f64::from(1 << 20))
}

/// The bytes of the regular files in `dir` and below.
fn bytes_in(dir: &Path) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    entries
        .flatten()
        .filter_map(|e| Some((e.path(), std::fs::symlink_metadata(e.path()).ok()?)))
        .map(|(path, meta)| {
            if meta.is_dir() {
                bytes_in(&path)
            } else if meta.is_file() {
                meta.len()
            } else {
                0
            }
        })
        .sum()
}

/// Whether process `pid` is alive (or cannot be told apart from alive).
fn alive(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}

/// Whether `path` is a mirror or a half-made one whose owner is provably gone.
fn dead_mirror(path: &Path) -> bool {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let half_made_by = name
        .rsplit_once(".new.")
        .filter(|(stem, _)| stem.contains('.'))
        .and_then(|(_, pid)| pid.parse::<u32>().ok());
    if !name.ends_with(".mirror") && half_made_by.is_none() {
        return false;
    }
    if half_made_by.is_some_and(alive) {
        return false;
    }
    // A shared lock would do for a reader; the exclusive one also fails while a reader looks.
    std::fs::File::open(path).is_ok_and(|file| file.try_lock().is_ok())
}

/// Removes the mirrors in `dir` whose daemon is gone; what was removed, with sizes.
pub fn collect_mirrors(dir: &Path) -> Vec<(PathBuf, u64)> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut freed = Vec::new();
    for entry in entries.flatten() {
        let path = entry.path();
        let Ok(meta) = std::fs::symlink_metadata(&path) else { continue };
        // Another user's file is not this user's to remove.
        if !meta.is_file() || meta.uid() != super::uid() || !dead_mirror(&path) {
            continue;
        }
        if std::fs::remove_file(&path).is_ok() {
            freed.push((path, meta.len()));
        }
    }
    freed
}

/// Frees everything of dead owners in `dir`: their mirrors, and their nodes' iceoryx2 files.
pub fn collect(dir: &Path) -> Freed {
    let bytes_before = bytes_in(dir);
    let config = config_in(dir);
    let mut dead = 0;
    let _ = Node::<Service>::list(&config, |state| {
        if let NodeState::Dead(view) = state
            && view.try_remove_stale_resources().is_ok()
        {
            dead += 1;
        }
        CallbackProgression::Continue
    });
    remove_half_made_nodes(dir);
    let mirrors = collect_mirrors(dir);
    Freed { mirrors, nodes: dead, bytes_before, bytes_after: bytes_in(dir) }
}

/// Removes by path the dead nodes that iceoryx2's cleanup reports removed and leaves: nodes
/// killed while they made a tag (a service's or a port's), whose every tag is still half-made.
/// iceoryx2 lists only finished tags, so it finds nothing to do, counts the node cleaned, and
/// finds it dead again at the next look, for ever. Such a node was in no service and had no
/// port yet (a tag is made before the node joins the service or makes the port), so its
/// directory and monitor files are all there is of it. The number of nodes removed.
///
/// Only for a process that holds no iceoryx2 node (the daemon's owner, `frametree gc`): telling
/// a dead node opens and closes each node's lock file, and closing a file drops every lock this
/// process holds on it (POSIX record locks), so a node's own process would make itself look
/// dead.
pub fn remove_half_made_nodes(dir: &Path) -> u64 {
    let nodes = dir.join("nodes");
    let mut removed = 0;
    for entry in super::scrub::read_dir(&nodes) {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(id) = name.strip_suffix(".node_monitor").and_then(|n| n.rsplit('_').next()) else {
            continue;
        };
        let node_dir = nodes.join(id);
        if super::scrub::locked(&entry.path()) || !only_half_made_tags(&node_dir) {
            continue;
        }
        let _ = std::fs::remove_dir_all(&node_dir);
        for suffix in ["", "_context", "_owner_lock"] {
            let _ = std::fs::remove_file(nodes.join(format!("{name}{suffix}")));
        }
        removed += 1;
    }
    removed
}

/// Whether the node directory `node_dir` holds nothing but tags that were never finished: a
/// static storage is made read-write for its owner only (0600) and made read-only when it is
/// written (0400, or 0444 as this build's iceoryx2 makes it).
fn only_half_made_tags(node_dir: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(node_dir) else { return false };
    let mut any = false;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let is_tag = name.ends_with(".service_tag") || name.ends_with(".port_tag");
        let half_made =
            entry.metadata().is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o777 == 0o600);
        if !(is_tag && half_made) {
            return false;
        }
        any = true;
    }
    any
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_dead_nodes_with_nothing_but_half_made_tags_are_removed() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("ft-gc-nodes-{}", std::process::id()));
        let nodes = dir.join("nodes");
        let file = |path: PathBuf, mode: u32| {
            std::fs::write(&path, b"").unwrap();
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();
        };
        // Node 1: killed as it made a service tag. Node 2: a finished tag. Node 3: details too.
        // Node 4: no tag at all (a node iceoryx2 itself knows what to do with).
        for (id, tags) in [
            ("1", vec![("ft0_a.service_tag", 0o600), ("ft0_9.port_tag", 0o600)]),
            ("2", vec![("ft0_a.service_tag", 0o600), ("ft0_b.service_tag", 0o400)]),
            ("3", vec![("ft0_a.service_tag", 0o600), ("ft0_node.details", 0o600)]),
            ("4", vec![]),
        ] {
            std::fs::create_dir_all(nodes.join(id)).unwrap();
            for (tag, mode) in tags {
                file(nodes.join(id).join(tag), mode);
            }
            for suffix in ["", "_context", "_owner_lock"] {
                file(nodes.join(format!("ft0_{id}.node_monitor{suffix}")), 0o600);
            }
        }
        assert_eq!(remove_half_made_nodes(&dir), 1);
        assert!(!nodes.join("1").exists() && !nodes.join("ft0_1.node_monitor").exists());
        assert!(!nodes.join("ft0_1.node_monitor_context").exists());
        assert!(!nodes.join("ft0_1.node_monitor_owner_lock").exists());
        for id in ["2", "3", "4"] {
            assert!(nodes.join(id).exists() && nodes.join(format!("ft0_{id}.node_monitor")).exists(), "{id}");
        }
        assert_eq!(remove_half_made_nodes(&dir), 0, "nothing more to do");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn only_mirrors_nobody_holds_are_removed() {
        let dir = std::env::temp_dir().join(format!("ft-gc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (held, dead, other) = (dir.join("a.1.mirror"), dir.join("b.2.mirror"), dir.join("c.data"));
        let half_made_by_me = dir.join(format!("d.3.new.{}", std::process::id()));
        for f in [&held, &dead, &other, &half_made_by_me] {
            std::fs::write(f, [0u8; 100]).unwrap();
        }
        let holder = std::fs::File::open(&held).unwrap();
        holder.lock().unwrap();
        let freed = collect_mirrors(&dir);
        assert_eq!(freed, vec![(dead.clone(), 100)]);
        assert!(held.exists() && other.exists() && half_made_by_me.exists() && !dead.exists());
        drop(holder);
        assert_eq!(collect_mirrors(&dir), vec![(held.clone(), 100)], "its holder is gone");
        std::fs::remove_dir_all(&dir).unwrap();
        let freed =
            Freed { mirrors: vec![(held, 1 << 20)], nodes: 3, bytes_before: 3 << 20, bytes_after: 1 << 19 };
        assert_eq!(
            freed.to_string(),
            "freed 2.5 MiB: the mirror of 1 dead daemon, the files of 3 dead processes"
        );
        assert_eq!(Freed::default().to_string(), "nothing to free: no dead process left anything");
    }
}
