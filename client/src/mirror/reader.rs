//! [`MirrorReader`]: a client's read-only view of the daemon's mirror. Queries run the same
//! code as [`Buffer`](crate::Buffer)'s ([`query`](crate::buffer::query)) over the mapped links,
//! in the caller's thread, without a lock or a message: the daemon is never woken.
//!
//! The file is opened read-only and mapped `PROT_READ`, so a client cannot change the tree.
//! Liveness: the daemon holds an exclusive lock on the file while it lives, and a thread of
//! it writes a heartbeat (`CLOCK_MONOTONIC`) into the header every 50 ms. A query reads the
//! clock and the heartbeat; only when the heartbeat is late (or a read found a write that
//! never ended) does the reader try a shared lock, at most every [`LIVENESS_PERIOD`]: getting
//! it means the daemon is gone, and every query fails from then on. So a live daemon costs a
//! reader no syscall, and a killed one is noticed within about 0.35 s. The header's state
//! says whether the daemon stopped cleanly.

use std::fs::{File, OpenOptions};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use rustc_hash::FxHashMap;

use super::MirrorError;
use super::layout::{Header, LAYOUT_VERSION, Layout, MAGIC, Region, STATE_SERVING, STATE_STOPPED};
use crate::buffer::cache::FixedLink;
use crate::buffer::graph::Graph;
use crate::buffer::paths::Paths;
use crate::buffer::query;
use crate::error::LookupError;
use crate::frame::{FrameId, FrameName};
use crate::ipc::names::monotonic_ns;
use crate::stamped::StampedTransform;
use crate::time::{At, Stamp};

/// How often, at most, a reader checks (a syscall) that the daemon still holds its mirror,
/// when its heartbeat is late.
pub const LIVENESS_PERIOD: Duration = Duration::from_millis(100);

/// A heartbeat older than this makes a reader check the lock.
const LATE_NS: i64 = 250_000_000;

/// Why a query on the mirror failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ReadError {
    /// The query's own error: exactly what `Buffer` returns for the same tree.
    #[error(transparent)]
    Lookup(#[from] LookupError),
    /// The mirror cannot be read any more (its daemon stopped or died).
    #[error(transparent)]
    Unavailable(#[from] MirrorError),
}

/// A mapped mirror and this reader's copy of its frame names.
pub struct MirrorReader {
    region: Region,
    file: File,
    path: PathBuf,
    generation: u64,
    ids: FxHashMap<Box<str>, FrameId>,
    names: Vec<FrameName>,
    /// `CLOCK_MONOTONIC` (ns) before which a late heartbeat is not checked again.
    next_check_ns: i64,
    /// The paths this reader's lookups found (this mirror's only).
    paths: Paths<()>,
}

impl std::fmt::Debug for MirrorReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MirrorReader").field("path", &self.path).field("frames", &self.names.len()).finish()
    }
}

impl MirrorReader {
    /// Opens and maps the mirror at `path` read-only, after checking its layout and that its
    /// daemon is alive.
    ///
    /// # Errors
    /// [`MirrorError::Missing`] (no daemon made one), [`MirrorError::Stopped`],
    /// [`MirrorError::Dead`], [`MirrorError::Layout`] (another layout version),
    /// [`MirrorError::Corrupt`], [`MirrorError::Io`].
    pub fn open(path: &Path) -> Result<MirrorReader, MirrorError> {
        let file = match OpenOptions::new().read(true).open(path) {
            Ok(file) => file,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(MirrorError::Missing { path: path.to_owned() });
            }
            Err(e) if e.kind() == std::io::ErrorKind::PermissionDenied => {
                return Err(MirrorError::Forbidden { path: path.to_owned() });
            }
            Err(e) => {
                return Err(MirrorError::Io {
                    path: path.to_owned(),
                    what: "cannot open",
                    detail: e.to_string(),
                });
            }
        };
        let corrupt = |detail: String| MirrorError::Corrupt { path: path.to_owned(), detail };
        let len = file
            .metadata()
            .map_err(|e| MirrorError::Io {
                path: path.to_owned(),
                what: "cannot stat",
                detail: e.to_string(),
            })?
            .len() as usize;
        if len < std::mem::size_of::<Header>() {
            return Err(corrupt(format!("{len} bytes, shorter than a header")));
        }
        // SAFETY: a read-only shared mapping of `len` bytes of a file we hold open.
        let ptr = unsafe {
            libc::mmap(std::ptr::null_mut(), len, libc::PROT_READ, libc::MAP_SHARED, file.as_raw_fd(), 0)
        };
        if ptr == libc::MAP_FAILED {
            let e = std::io::Error::last_os_error();
            return Err(MirrorError::Io { path: path.to_owned(), what: "cannot map", detail: e.to_string() });
        }
        // Until checked, a one-frame layout whose total is the file's length: enough to read
        // the header and to unmap the right length.
        let provisional = Layout { total_len: len, ..Layout::new(1, 1).expect("a valid layout") };
        // SAFETY: mapped above with `len` bytes; the region unmaps it.
        let mut region = unsafe { Region::new(ptr.cast(), provisional) };
        let h = region.header();
        let get = |cell: &std::sync::atomic::AtomicU64| cell.load(Ordering::Acquire);
        if get(&h.magic) != MAGIC {
            return Err(corrupt("not a frametree mirror (bad magic)".into()));
        }
        if get(&h.version) != LAYOUT_VERSION {
            return Err(MirrorError::Layout {
                path: path.to_owned(),
                found: get(&h.version),
                expected: LAYOUT_VERSION,
            });
        }
        let layout = Layout::new(get(&h.max_frames) as usize, get(&h.ring_capacity) as usize)
            .filter(|l| l.total_len == get(&h.total_len) as usize && l.total_len <= len)
            .ok_or_else(|| corrupt("capacities that do not match its size".into()))?;
        let generation = get(&h.generation);
        region.set_layout_keeping_len(layout, len);
        let mut reader = MirrorReader {
            region,
            file,
            path: path.to_owned(),
            generation,
            ids: FxHashMap::default(),
            names: Vec::new(),
            next_check_ns: 0,
            paths: Paths::new(),
        };
        reader.check_now()?;
        Ok(reader)
    }

    /// Where it is mapped from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The random id of the daemon that made this mirror.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Changes the daemon applied so far.
    pub fn changes(&self) -> u64 {
        self.region.header().changes.load(Ordering::Acquire)
    }

    /// Whether the daemon still serves this mirror, checked now.
    ///
    /// # Errors
    /// [`MirrorError::Stopped`] or [`MirrorError::Dead`].
    pub fn check_now(&mut self) -> Result<(), MirrorError> {
        self.next_check_ns = monotonic_ns() + LIVENESS_PERIOD.as_nanos() as i64;
        let path = || self.path.clone();
        match self.region.header().state.load(Ordering::Acquire) {
            STATE_SERVING => {}
            STATE_STOPPED => return Err(MirrorError::Stopped { path: path() }),
            _ => return Err(MirrorError::Corrupt { path: path(), detail: "an unknown state".into() }),
        }
        match self.file.try_lock_shared() {
            // Nobody holds it exclusively: its daemon is gone.
            Ok(()) => {
                let _ = self.file.unlock();
                Err(MirrorError::Dead { path: path() })
            }
            Err(std::fs::TryLockError::WouldBlock) => Ok(()),
            Err(std::fs::TryLockError::Error(e)) => {
                Err(MirrorError::Io { path: path(), what: "cannot check the lock of", detail: e.to_string() })
            }
        }
    }

    /// The liveness check when due, and this reader's names brought up to date.
    #[inline]
    fn prepare(&mut self) -> Result<(), MirrorError> {
        let h = self.region.header();
        let (serving, beat) =
            (h.state.load(Ordering::Acquire) == STATE_SERVING, h.heartbeat_ns.load(Ordering::Acquire));
        let now = monotonic_ns();
        if !serving || (now - beat as i64 > LATE_NS && now >= self.next_check_ns) {
            self.check_now()?;
        }
        let published = self.region.frames();
        while self.names.len() < published {
            let id = self.names.len();
            let name = self.region.name(id);
            self.ids.insert(name.as_str().into(), FrameId(id as u32));
            self.names.push(name);
        }
        Ok(())
    }

    /// Runs `q` on the mirror as it is now.
    #[inline]
    fn query<R>(
        &mut self,
        mut q: impl FnMut(&View<'_>, &mut Paths<()>) -> Result<R, LookupError>,
    ) -> Result<R, ReadError> {
        self.prepare()?;
        loop {
            let stalled = AtomicBool::new(false);
            let view = View { region: &self.region, ids: &self.ids, names: &self.names, stalled: &stalled };
            let result = q(&view, &mut self.paths);
            if !stalled.load(Ordering::Relaxed) {
                return result.map_err(ReadError::Lookup);
            }
            // A write that did not end: the daemon may have died in the middle of it.
            self.check_now()?;
        }
    }

    /// As [`Buffer::lookup`](crate::Buffer::lookup).
    ///
    /// # Errors
    /// [`ReadError`].
    #[inline]
    pub fn lookup(&mut self, target: &str, source: &str, at: At) -> Result<StampedTransform, ReadError> {
        self.query(|g, paths| query::lookup(g, (paths, 0), target, source, at))
    }

    /// As [`Buffer::lookup_between`](crate::Buffer::lookup_between).
    ///
    /// # Errors
    /// [`ReadError`].
    pub fn lookup_between(
        &mut self,
        target: &str,
        target_at: At,
        source: &str,
        source_at: At,
        fixed: &str,
    ) -> Result<StampedTransform, ReadError> {
        self.query(|g, paths| {
            query::lookup_between(g, (paths, 0), target, target_at, source, source_at, fixed)
        })
    }

    /// As [`Buffer::latest_common_time`](crate::Buffer::latest_common_time).
    ///
    /// # Errors
    /// [`ReadError`].
    pub fn latest_common_time(&mut self, target: &str, source: &str) -> Result<Stamp, ReadError> {
        self.query(|g, _| query::latest_common_time(g, target, source))
    }

    /// As [`Buffer::chain`](crate::Buffer::chain).
    ///
    /// # Errors
    /// [`ReadError`].
    pub fn chain(&mut self, target: &str, source: &str, at: At) -> Result<Vec<String>, ReadError> {
        self.query(|g, _| query::chain(g, target, source, at))
    }

    /// As [`Buffer::frames`](crate::Buffer::frames).
    ///
    /// # Errors
    /// [`ReadError::Unavailable`].
    pub fn frames(&mut self) -> Result<Vec<String>, ReadError> {
        self.query(|g, _| Ok(query::frames(g)))
    }
}

/// The mirror as one query sees it.
struct View<'a> {
    region: &'a Region,
    ids: &'a FxHashMap<Box<str>, FrameId>,
    names: &'a [FrameName],
    stalled: &'a AtomicBool,
}

impl Graph for View<'_> {
    type Link<'b>
        = FixedLink<'b>
    where
        Self: 'b;

    fn frame_count(&self) -> usize {
        self.names.len()
    }

    #[inline]
    fn id(&self, name: &str) -> Option<FrameId> {
        self.ids.get(name).copied()
    }

    fn name(&self, id: u32) -> FrameName {
        match self.names.get(id as usize) {
            Some(name) => name.clone(),
            // Named after this query began (links name only published frames).
            None if (id as usize) < self.region.frames() => self.region.name(id as usize),
            None => FrameName::new("?"),
        }
    }

    #[inline(always)]
    fn link(&self, id: FrameId) -> Option<FixedLink<'_>> {
        (id.index() < self.region.layout().max_frames)
            .then(|| self.region.link(id.index(), Some(self.stalled)))
    }

    type Hint = ();

    fn hint(&self, _: FrameId) {}

    #[inline(always)]
    unsafe fn hinted_link(&self, id: FrameId, (): ()) -> Option<FixedLink<'_>> {
        self.link(id)
    }

    fn max_steps(&self) -> usize {
        self.region.frames().max(self.names.len()) + 1
    }

    #[inline]
    fn uniform_history(&self) -> bool {
        self.region.header().mixed_links.load(Ordering::Acquire) == 0
    }
}
