//! The memory behind the runtime directory's files: reserved at start, and what is left.

use std::collections::HashSet;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use super::uid;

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

/// The files directly in `dir` now (to tell later which ones a process made since).
pub fn files_in(dir: &Path) -> HashSet<PathBuf> {
    std::fs::read_dir(dir).map(|entries| entries.flatten().map(|e| e.path()).collect()).unwrap_or_default()
}

/// Reserves the memory of every file of this user in `dir` but those in `older` (what was there
/// before the caller made its own: other processes' files are theirs to reserve), with
/// `posix_fallocate` over each file's length, so that no page of iceoryx2's segments is
/// allocated later, when it is first touched: a full file system is then an error now, not a
/// SIGBUS while serving. Returns the bytes reserved.
///
/// # Errors
/// [`ReserveError`] for the first file that cannot be reserved.
pub fn reserve(dir: &Path, older: &HashSet<PathBuf>) -> Result<u64, ReserveError> {
    use std::os::fd::AsRawFd;
    let mut total = 0;
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(0) };
    for entry in entries.flatten() {
        let path = entry.path();
        if older.contains(&path) {
            continue;
        }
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
