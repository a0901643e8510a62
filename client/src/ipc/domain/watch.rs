//! What happened in the runtime directory: an inotify watch on it and on every directory
//! below, so that the daemon takes iceoryx2's extra modes away ([`super::tighten`]) when files
//! are made or their modes change, and looks for dead processes when a file open for writing
//! was closed (a process that ends closes its node's lock file), rather than walking the
//! directory and every node's files each second: an idle daemon does no file-system work.

use std::ffi::CString;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};

/// Made, moved in, mode or owner changed.
const MADE: u32 = libc::IN_CREATE | libc::IN_MOVED_TO | libc::IN_ATTRIB;

/// What is watched.
const MASK: u32 = MADE | libc::IN_CLOSE_WRITE;

/// What a [`DirWatch`] saw since it was last asked.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Seen {
    /// Files or directories were made, moved in, or had their mode or owner changed.
    pub made: bool,
    /// A file open for writing was closed (by a process that ended, among others).
    pub closed: bool,
}

/// A watch on a directory tree. When the kernel cannot watch (no inotify, the watch limit
/// reached), it says "changed" every time: the caller falls back to looking each time.
#[derive(Debug)]
pub struct DirWatch {
    fd: Option<OwnedFd>,
    root: PathBuf,
}

impl DirWatch {
    /// Watches `dir` and every directory below it.
    pub fn new(dir: &Path) -> DirWatch {
        // SAFETY: inotify_init1 takes flags only; a negative result is an error.
        let fd = unsafe { libc::inotify_init1(libc::IN_NONBLOCK | libc::IN_CLOEXEC) };
        // SAFETY: a fresh descriptor this process owns.
        let fd = (fd >= 0).then(|| unsafe { OwnedFd::from_raw_fd(fd) });
        let mut watch = DirWatch { fd, root: dir.to_owned() };
        watch.watch_tree();
        watch
    }

    /// What happened in the tree since the last call (or since [`DirWatch::new`]). New
    /// directories are watched from now on. Without a watch, everything "happened".
    pub fn take(&mut self) -> Seen {
        let everything = Seen { made: true, closed: true };
        let Some(fd) = &self.fd else { return everything };
        let (mut seen, mut new_dirs) = (Seen::default(), false);
        // Aligned for the kernel's `inotify_event` records.
        let mut buf = [0u64; 512];
        loop {
            // SAFETY: reads into a buffer of the size given, owned by this frame.
            let n =
                unsafe { libc::read(fd.as_raw_fd(), buf.as_mut_ptr().cast(), std::mem::size_of_val(&buf)) };
            if n <= 0 {
                break;
            }
            let bytes =
                // SAFETY: the kernel wrote `n` bytes at the buffer's start.
                unsafe { std::slice::from_raw_parts(buf.as_ptr().cast::<u8>(), n as usize) };
            let mut at = 0;
            let head = std::mem::size_of::<libc::inotify_event>();
            while at + head <= bytes.len() {
                // SAFETY: a whole event header lies at `at`; read unaligned as a copy.
                let event: libc::inotify_event =
                    unsafe { std::ptr::read_unaligned(bytes[at..].as_ptr().cast()) };
                if event.mask & libc::IN_Q_OVERFLOW != 0 {
                    // Events were lost: anything may have happened.
                    seen = everything;
                }
                seen.made |= event.mask & MADE != 0;
                seen.closed |= event.mask & libc::IN_CLOSE_WRITE != 0;
                new_dirs |= event.mask & (libc::IN_ISDIR | libc::IN_Q_OVERFLOW) != 0;
                at += head + event.len as usize;
            }
        }
        if new_dirs {
            self.watch_tree();
        }
        seen
    }

    /// Adds a watch to the root and every directory below (adding one twice is harmless).
    fn watch_tree(&mut self) {
        let Some(fd) = &self.fd else { return };
        let mut stack = vec![self.root.clone()];
        while let Some(dir) = stack.pop() {
            let Ok(path) = CString::new(dir.as_os_str().as_bytes()) else { continue };
            // SAFETY: a valid descriptor and a NUL-terminated path.
            if unsafe { libc::inotify_add_watch(fd.as_raw_fd(), path.as_ptr(), MASK | libc::IN_ONLYDIR) } < 0
            {
                // Cannot watch (the limit): fall back to looking every time.
                self.fd = None;
                return;
            }
            let Ok(entries) = std::fs::read_dir(&dir) else { continue };
            for entry in entries.flatten() {
                if entry.file_type().is_ok_and(|t| t.is_dir()) {
                    stack.push(entry.path());
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_modes_and_closes_anywhere_below_are_seen_once() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("ft-watch-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("nodes")).unwrap();
        let (made, closed) = (Seen { made: true, closed: false }, Seen { made: false, closed: true });
        let mut watch = DirWatch::new(&dir);
        assert_eq!(watch.take(), Seen::default(), "nothing happened yet");
        std::fs::create_dir(dir.join("nodes/a")).unwrap();
        assert_eq!(watch.take(), made);
        assert_eq!(watch.take(), Seen::default(), "each change is told once");
        std::fs::write(dir.join("nodes/a/f"), b"").unwrap();
        assert_eq!(watch.take(), Seen { made: true, closed: true }, "in a directory made after the watch");
        std::fs::set_permissions(dir.join("nodes/a/f"), std::fs::Permissions::from_mode(0o666)).unwrap();
        assert_eq!(watch.take(), made, "a mode changed");
        drop(std::fs::OpenOptions::new().write(true).open(dir.join("nodes/a/f")).unwrap());
        assert_eq!(watch.take(), closed, "a file open for writing was closed");
        assert_eq!(watch.take(), Seen::default());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
