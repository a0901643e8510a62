//! The runtime directory: which one a process uses, the rules it must meet to be used, and
//! the sharing with a group (`serve --group`), down to each file's mode.

use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// The environment variable that names the runtime directory (for a system daemon, e.g.
/// `/run/frametree`, and for the members of its group who read it).
pub const RUNTIME_DIR_ENV: &str = "FRAMETREE_RUNTIME_DIR";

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
        "the runtime directory {} (owned by {}) has mode {mode:04o}: other users may enter it, so \
         frametree will not use it (it wants 0700, or 0750 / 2770 and the group's with `serve --group`); \
         remove it (`rm -r {}`), or set {RUNTIME_DIR_ENV} to a directory of your own",
        path.display(), owner_words(*owner), path.display()
    )]
    TooOpen {
        /// The directory.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
        /// Its owner.
        owner: u32,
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

/// `uid N (NAME)`, and `, this user` when it is this process's.
fn owner_words(owner: u32) -> String {
    let mut words = format!("uid {owner}");
    let mut buf = [0 as libc::c_char; 1024];
    // SAFETY: all-zero is a valid passwd to be overwritten.
    let mut entry: libc::passwd = unsafe { std::mem::zeroed() };
    let mut found = std::ptr::null_mut();
    // SAFETY: valid pointers to an entry, a buffer of the size given, and the result.
    let err = unsafe { libc::getpwuid_r(owner, &mut entry, buf.as_mut_ptr(), buf.len(), &mut found) };
    if err == 0 && !found.is_null() {
        // SAFETY: a found entry's name is a NUL-terminated string in `buf`.
        let name = unsafe { std::ffi::CStr::from_ptr(entry.pw_name) };
        words += &format!(" ({})", name.to_string_lossy());
    }
    if owner == uid() {
        words += ", this user";
    }
    words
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
        return Err(RuntimeDirError::TooOpen { path: dir.to_owned(), mode, owner: meta.uid() });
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
    // its two directories get it back here (made now when missing, set by the walk below), so
    // that what is made in them later is the group's.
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
}
