//! [`MirrorReader`]: a client's read-only view of the daemon's mirror. Queries run the same
//! code as [`Buffer`](crate::Buffer)'s ([`query`](crate::buffer::query)) over the mapped links,
//! in the caller's thread, without a lock or a message: the daemon is never woken.
//!
//! The file is opened read-only and mapped `PROT_READ`, so a client cannot change the tree.
//! Liveness: the daemon holds an exclusive lock on the file while it lives, and a thread of
//! it writes a heartbeat (`CLOCK_MONOTONIC`) into the header every 100 ms. A query reads the
//! clock and the heartbeat; only when the heartbeat is late (or a read found a write that
//! never ended) does the reader try a shared lock, at most every [`LIVENESS_PERIOD`]: getting
//! it means the daemon is gone, and every query fails from then on. So a live daemon costs a
//! reader no syscall, and a killed one is noticed within about 0.35 s. The header's state
//! says whether the daemon stopped cleanly.
//!
//! A reader never waits without bound: a read that finds a link's write in progress for too
//! long gives up (see the buffer's `link/stall.rs`) and checks that the daemon lives; a daemon
//! gone is [`MirrorError::Dead`], and a write still not ended after [`STALL_TIMEOUT`] is
//! [`MirrorError::Stuck`].
//!
//! Queries are the [`TransformSource`] methods, so code written against that trait reads a
//! mirror as it reads a [`Buffer`](crate::Buffer) or a [`Client`](crate::ipc::Client). They
//! take `&self`: what a reader learns as it goes (the frame names published so far, the paths
//! its lookups found, when the liveness check is next due) lives in a `RefCell` and a `Cell`,
//! so a reader is `Send` but not shared between threads.

use std::cell::{Cell, RefCell, RefMut};
use std::fs::{File, OpenOptions};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use rustc_hash::FxHashMap;

use super::MirrorError;
use super::layout::{Header, LAYOUT_VERSION, Layout, MAGIC, Region, STATE_SERVING, STATE_STOPPED, load};
use crate::buffer::paths::Paths;
use crate::buffer::{FixedLink, Graph, RawSample, Store, TailMark, TailRead, TailState, query};
use crate::error::LookupError;
use crate::frame::{FrameId, FrameName};
use crate::host::monotonic_ns;
use crate::se2::Se2;
use crate::source::TransformSource;
use crate::stamped::StampedTransform;
use crate::time::{At, Stamp};

/// How often, at most, a reader checks (a syscall) that the daemon still holds its mirror,
/// when its heartbeat is late.
pub const LIVENESS_PERIOD: Duration = Duration::from_millis(100);

/// A heartbeat older than this makes a reader check the lock.
const LATE_NS: i64 = 250_000_000;

/// How long a query waits for a write in progress on a link of a live daemon before it fails
/// with [`MirrorError::Stuck`].
pub const STALL_TIMEOUT: Duration = Duration::from_secs(1);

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
    known: RefCell<Known>,
    /// `CLOCK_MONOTONIC` (ns) before which a late heartbeat is not checked again.
    next_check_ns: Cell<i64>,
}

/// What a reader learned of its mirror so far.
#[derive(Default)]
struct Known {
    ids: FxHashMap<Box<str>, FrameId>,
    names: Vec<FrameName>,
    /// The paths this reader's lookups found (this mirror's only).
    paths: Paths,
}

impl std::fmt::Debug for MirrorReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let frames = self.known.try_borrow().map(|k| k.names.len()).ok();
        f.debug_struct("MirrorReader").field("path", &self.path).field("frames", &frames).finish()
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
        let get = load;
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
        let reader = MirrorReader {
            region,
            file,
            path: path.to_owned(),
            generation,
            known: RefCell::new(Known { paths: Paths::new(), ..Known::default() }),
            next_check_ns: Cell::new(0),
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

    /// Changes the daemon applied so far (not [`TransformSource::changes`], the signal of a
    /// change, which a reader has none of).
    pub fn changes_applied(&self) -> u64 {
        load(&self.region.header().changes)
    }

    /// Whether the daemon still serves this mirror, checked now.
    ///
    /// # Errors
    /// [`MirrorError::Stopped`] or [`MirrorError::Dead`].
    pub fn check_now(&self) -> Result<(), MirrorError> {
        self.next_check_ns.set(monotonic_ns() + LIVENESS_PERIOD.as_nanos() as i64);
        let path = || self.path.clone();
        match load(&self.region.header().state) {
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
    fn prepare(&self) -> Result<RefMut<'_, Known>, MirrorError> {
        let h = self.region.header();
        let (serving, beat) = (load(&h.state) == STATE_SERVING, load(&h.heartbeat_ns));
        let now = monotonic_ns();
        if !serving || (now - beat as i64 > LATE_NS && now >= self.next_check_ns.get()) {
            self.check_now()?;
        }
        let mut known = self.known.borrow_mut();
        let published = self.region.frames();
        while known.names.len() < published {
            let id = known.names.len();
            let name = self.region.name(id);
            known.ids.insert(name.as_str().into(), FrameId(id as u32));
            known.names.push(name);
        }
        Ok(known)
    }

    /// Runs `q` on the mirror as it is now.
    #[inline]
    fn query<R>(
        &self,
        mut q: impl FnMut(&Snapshot<'_>, &mut Paths) -> Result<R, LookupError>,
    ) -> Result<R, ReadError> {
        let mut known = self.prepare()?;
        let Known { ids, names, paths } = &mut *known;
        let mut stalled_since = None;
        loop {
            let stalled = AtomicBool::new(false);
            let view = Snapshot { region: &self.region, ids, names, stalled: &stalled };
            let result = q(&view, paths);
            if !stalled.load(Ordering::Relaxed) {
                return result.map_err(ReadError::Lookup);
            }
            // A write that did not end: the daemon may have died in the middle of it.
            self.check_now()?;
            let since = *stalled_since.get_or_insert_with(monotonic_ns);
            if monotonic_ns() - since >= STALL_TIMEOUT.as_nanos() as i64 {
                return Err(ReadError::Unavailable(MirrorError::Stuck { path: self.path.clone() }));
            }
        }
    }

    /// The liveness check when due, and the names of the frames published now (what a
    /// [`MirrorTail`](super::MirrorTail) visit begins with).
    pub(super) fn refresh(&mut self) -> Result<&[FrameName], MirrorError> {
        drop(self.prepare()?);
        Ok(self.names())
    }

    /// The names read by the last [`MirrorReader::refresh`].
    pub(super) fn names(&mut self) -> &[FrameName] {
        &self.known.get_mut().names
    }

    /// A recorder's read of the link of frame `index` (below the names of the last
    /// [`MirrorReader::refresh`]): the samples since `mark` into `out`, through the same stall
    /// checks as a query.
    pub(super) fn read_tail(
        &mut self,
        index: usize,
        mark: TailMark,
        out: &mut Vec<RawSample>,
    ) -> Result<TailState, MirrorError> {
        let mut stalled_since = None;
        loop {
            let stalled = AtomicBool::new(false);
            let link = self.region.link(index, Some(&stalled)).ok_or_else(|| MirrorError::Corrupt {
                path: self.path.clone(),
                detail: format!("frame {index} is past its capacity"),
            })?;
            let state = link.read(TailRead { mark, out: std::cell::RefCell::new(&mut *out) });
            if !stalled.load(Ordering::Relaxed) {
                return Ok(state);
            }
            self.check_now()?;
            let since = *stalled_since.get_or_insert_with(monotonic_ns);
            if monotonic_ns() - since >= STALL_TIMEOUT.as_nanos() as i64 {
                out.clear();
                return Err(MirrorError::Stuck { path: self.path.clone() });
            }
        }
    }
}

impl TransformSource for MirrorReader {
    /// The buffer's own error, or the mirror cannot be read any more.
    type Error = ReadError;

    #[inline]
    fn lookup(&self, target: &str, source: &str, at: At) -> Result<StampedTransform, ReadError> {
        self.query(|g, paths| query::lookup(g, paths, target, source, at))
    }

    fn lookup_between(
        &self,
        target: &str,
        target_at: At,
        source: &str,
        source_at: At,
        fixed: &str,
    ) -> Result<StampedTransform, ReadError> {
        self.query(|g, paths| query::lookup_between(g, paths, target, target_at, source, source_at, fixed))
    }

    fn lookup_pair(&self, target: &str, source: &str, stamps: [Stamp; 2]) -> Result<[Se2; 2], ReadError> {
        self.query(|g, paths| query::lookup_pair(g, paths, target, source, stamps))
    }

    fn latest_common_time(&self, target: &str, source: &str) -> Result<Stamp, ReadError> {
        self.query(|g, _| query::latest_common_time(g, target, source))
    }

    fn chain(&self, target: &str, source: &str, at: At) -> Result<Vec<String>, ReadError> {
        self.query(|g, _| query::chain(g, target, source, at))
    }

    fn frames(&self) -> Result<Vec<String>, ReadError> {
        self.query(|g, _| Ok(query::frames(g)))
    }

    fn lookup_error(error: &ReadError) -> Option<&LookupError> {
        match error {
            ReadError::Lookup(e) => Some(e),
            ReadError::Unavailable(_) => None,
        }
    }
}

/// The mirror as one query sees it: the region, and this reader's names.
struct Snapshot<'a> {
    region: &'a Region,
    ids: &'a FxHashMap<Box<str>, FrameId>,
    names: &'a [FrameName],
    stalled: &'a AtomicBool,
}

impl Graph for Snapshot<'_> {
    type Link<'b>
        = FixedLink<'b>
    where
        Self: 'b;

    /// A reader's path cache serves its own mirror only.
    fn owner(&self) -> u64 {
        0
    }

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
        self.region.link(id.index(), Some(self.stalled))
    }

    fn max_steps(&self) -> usize {
        self.region.frames().max(self.names.len()) + 1
    }

    #[inline]
    fn uniform_history(&self) -> bool {
        load(&self.region.header().mixed_links) == 0
    }
}

#[cfg(test)]
mod tests {
    use std::sync::mpsc;

    use super::*;
    use crate::buffer::Store;
    use crate::mirror::{Capacity, MirrorBuffer, MirrorWriter};
    use crate::{BufferConfig, Se2};

    /// A mirror with one link, `odom` → `base`, whose sequence number is left odd (a writer
    /// stopped in the middle of a write), and a reader opened on it.
    fn stuck_mirror(name: &str) -> (MirrorBuffer, MirrorReader) {
        let path = std::env::temp_dir().join(format!("frametree-stall-{name}-{}.mirror", std::process::id()));
        let capacity = Capacity { frames: 4, samples_per_link: 4 };
        let buffer = MirrorWriter::create(&path, capacity).unwrap().into_buffer(BufferConfig::default());
        let t = StampedTransform::new("odom", "base", Stamp::from_nanos(10), Se2::new(1.0, 0.0, 0.0));
        buffer.insert(t).unwrap();
        let reader = MirrorReader::open(&path).unwrap();
        assert!(reader.lookup("odom", "base", At::Latest).is_ok());
        let base = reader.known.borrow().ids["base"].index();
        buffer.storage().region().link(base, None).unwrap().cells().begin_write();
        (buffer, reader)
    }

    /// The lookup's outcome, or `None` if it did not return within a minute (a hang guard
    /// only: the lookup gives up after about `STALL_TIMEOUT`).
    fn lookup_in_thread(reader: MirrorReader) -> Option<Result<StampedTransform, ReadError>> {
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(reader.lookup("odom", "base", At::Latest));
        });
        rx.recv_timeout(Duration::from_secs(60)).ok()
    }

    #[test]
    fn a_write_left_unfinished_by_a_live_daemon_fails_a_lookup_as_stuck() {
        let (_buffer, reader) = stuck_mirror("live");
        let outcome = lookup_in_thread(reader).expect("the lookup returned");
        let Err(ReadError::Unavailable(e @ MirrorError::Stuck { .. })) = outcome else {
            panic!("not stuck: {outcome:?}")
        };
        assert!(e.to_string().contains("has not ended within 1 s"), "{e}");
    }

    #[test]
    fn a_write_left_unfinished_by_a_killed_daemon_fails_a_lookup_as_dead() {
        let (buffer, reader) = stuck_mirror("killed");
        buffer.storage().unlock_as_if_killed();
        let outcome = lookup_in_thread(reader).expect("the lookup returned");
        assert!(matches!(outcome, Err(ReadError::Unavailable(MirrorError::Dead { .. }))), "{outcome:?}");
    }
}
