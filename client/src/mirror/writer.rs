//! [`MirrorWriter`]: the daemon's side of the mirror. It creates the file (under a temporary
//! name, locked, sized with `posix_fallocate` so that a full tmpfs is an error now rather than
//! a SIGBUS later, initialised, then renamed into place so that a reader never sees it half
//! made), holds an exclusive lock on it for its whole life (a reader that can take a shared
//! lock knows the daemon is gone), and on drop marks it stopped and unlinks it.
//!
//! It is the [`Storage`] of the daemon's buffer ([`MirrorWriter::into_buffer`]): every link of
//! that buffer lives in the region, so what the buffer holds is what readers read.
//!
//! The file sits on a tmpfs that any process of the same user may write, so the daemon never
//! trusts what it reads back from it: the frame table, each link's cells (ring head, length,
//! capacity, kind, parent tracking, static sample) and the counts are kept in its own memory
//! and published to the file; of the file it reads only the rings' samples, whose garbage can
//! make its own answers wrong but never makes it panic, hang or index out of bounds.

use std::fs::{File, OpenOptions};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use super::MirrorError;
use super::layout::{
    HEARTBEAT_PERIOD_NS, LAYOUT_VERSION, Layout, MAGIC, Region, STATE_SERVING, STATE_STOPPED,
};
use crate::buffer::{Buffer, BufferConfig, FixedLink, LinkCells, Sealed, Storage};
use crate::frame::FrameId;
use crate::host::{monotonic_ns, random_id};

/// How large a mirror is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Capacity {
    /// The most frames the tree may hold.
    pub frames: usize,
    /// The most samples one link holds (rounded up to a power of two in the region; the
    /// buffer keeps exactly this many).
    pub samples_per_link: usize,
}

impl Default for Capacity {
    /// 1,024 frames of 2,048 samples (10 s at 200 Hz): a 112 MiB file on tmpfs, of which a
    /// link's pages are touched only as its ring fills.
    fn default() -> Capacity {
        Capacity { frames: 1024, samples_per_link: 2048 }
    }
}

impl Capacity {
    /// The bytes a mirror of this capacity takes.
    pub fn bytes(&self) -> Option<usize> {
        Layout::new(self.frames, self.samples_per_link.max(1).checked_next_power_of_two()?)
            .map(|l| l.total_len)
    }
}

/// The writable mirror of one daemon. Hand it to [`MirrorWriter::into_buffer`].
pub struct MirrorWriter {
    region: Arc<Region>,
    samples_per_link: usize,
    path: PathBuf,
    file: File,
    heartbeat: Option<(Arc<AtomicBool>, std::thread::JoinHandle<()>)>,
    /// The links with mixed histories and the changes so far, kept here and published to the
    /// file's header (never read back from it).
    mixed_links: std::sync::atomic::AtomicU64,
    changes: std::sync::atomic::AtomicU64,
}

impl std::fmt::Debug for MirrorWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MirrorWriter")
            .field("path", &self.path)
            .field("layout", self.region.layout())
            .finish()
    }
}

impl MirrorWriter {
    /// Creates the mirror at `path`, replacing whatever file is there (the caller is the one
    /// daemon of its root, so a file there is a dead predecessor's).
    ///
    /// # Errors
    /// [`MirrorError`]: a capacity that does not fit, no room on the file system, or I/O.
    pub fn create(path: &Path, capacity: Capacity) -> Result<MirrorWriter, MirrorError> {
        let bad =
            || MirrorError::Capacity { frames: capacity.frames, samples_per_link: capacity.samples_per_link };
        if capacity.samples_per_link == 0 {
            return Err(bad());
        }
        let ring = capacity.samples_per_link.checked_next_power_of_two().ok_or_else(bad)?;
        let layout = Layout::new(capacity.frames, ring).ok_or_else(bad)?;
        let io = |what: &'static str| {
            let path = path.to_owned();
            move |e: std::io::Error| MirrorError::Io { path: path.clone(), what, detail: e.to_string() }
        };

        let temporary = path.with_extension(format!("new.{}", std::process::id()));
        let _ = std::fs::remove_file(&temporary);
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(&temporary)
            .map_err(io("cannot create"))?;
        let made = (|| {
            file.lock().map_err(io("cannot lock"))?;
            // SAFETY: a valid descriptor of a file opened for writing.
            let err = unsafe { libc::posix_fallocate(file.as_raw_fd(), 0, layout.total_len as libc::off_t) };
            if err != 0 {
                return Err(match err {
                    libc::ENOSPC => MirrorError::NoRoom { path: path.to_owned(), bytes: layout.total_len },
                    e => io("cannot size")(std::io::Error::from_raw_os_error(e)),
                });
            }
            // SAFETY: a fresh shared mapping of the whole (now allocated) file.
            let ptr = unsafe {
                libc::mmap(
                    std::ptr::null_mut(),
                    layout.total_len,
                    libc::PROT_READ | libc::PROT_WRITE,
                    libc::MAP_SHARED,
                    file.as_raw_fd(),
                    0,
                )
            };
            if ptr == libc::MAP_FAILED {
                return Err(io("cannot map")(std::io::Error::last_os_error()));
            }
            // SAFETY: mapped above with this length; the region unmaps it.
            let region = unsafe { Region::new(ptr.cast(), layout) };
            let h = region.header();
            for (cell, v) in [
                (&h.magic, MAGIC),
                (&h.version, LAYOUT_VERSION),
                (&h.max_frames, layout.max_frames as u64),
                (&h.ring_capacity, layout.ring_capacity as u64),
                (&h.generation, random_id()),
                (&h.pid, u64::from(std::process::id())),
                (&h.total_len, layout.total_len as u64),
                (&h.frames, 0),
                (&h.changes, 0),
                (&h.heartbeat_ns, monotonic_ns() as u64),
                (&h.mixed_links, 0),
            ] {
                cell.store(v, Ordering::Relaxed);
            }
            h.state.store(STATE_SERVING, Ordering::Release);
            std::fs::rename(&temporary, path).map_err(io("cannot move into place"))?;
            Ok(region)
        })();
        match made {
            Ok(region) => {
                let region = Arc::new(region);
                let heartbeat = beat(&region).map_err(io("cannot start the heartbeat of"))?;
                Ok(MirrorWriter {
                    region,
                    samples_per_link: capacity.samples_per_link,
                    path: path.to_owned(),
                    file,
                    heartbeat: Some(heartbeat),
                    mixed_links: std::sync::atomic::AtomicU64::new(0),
                    changes: std::sync::atomic::AtomicU64::new(0),
                })
            }
            Err(e) => {
                let _ = std::fs::remove_file(&temporary);
                Err(e)
            }
        }
    }

    /// Where it lives.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The bytes it maps.
    pub fn bytes(&self) -> usize {
        self.region.layout().total_len
    }

    /// The buffer whose links live in this mirror: every accepted change is written once,
    /// into the region readers map. Its count bound becomes the mirror's samples per link, and
    /// a frame past the mirror's capacity is refused
    /// ([`InsertError::TooManyFrames`](crate::InsertError::TooManyFrames)).
    pub fn into_buffer(self, config: BufferConfig) -> Buffer<MirrorWriter> {
        Buffer::with_storage(config, self)
    }
}

/// A thread that writes the heartbeat until told to stop (it dies with the process, which is
/// what readers need to notice).
fn beat(region: &Arc<Region>) -> std::io::Result<(Arc<AtomicBool>, std::thread::JoinHandle<()>)> {
    let (stop, region) = (Arc::new(AtomicBool::new(false)), Arc::clone(region));
    let flag = Arc::clone(&stop);
    let thread = std::thread::Builder::new().name("frametree-mirror-heartbeat".into()).spawn(move || {
        while !flag.load(Ordering::Relaxed) {
            region.header().heartbeat_ns.store(monotonic_ns() as u64, Ordering::Release);
            std::thread::park_timeout(Duration::from_nanos(HEARTBEAT_PERIOD_NS));
        }
    })?;
    Ok((stop, thread))
}

#[cfg(test)]
impl MirrorWriter {
    /// The region, for tests that break it.
    pub(crate) fn region(&self) -> &Region {
        &self.region
    }

    /// Lets go of the lock, as a killed daemon does.
    pub(crate) fn unlock_as_if_killed(&self) {
        self.file.unlock().expect("unlock");
    }
}

impl Sealed for MirrorWriter {}

impl Storage for MirrorWriter {
    /// The link's cells, in the daemon's own memory: what its writes trust (the file's copy
    /// is only published to, never read back: a same-user process can write the file).
    type Entry = LinkCells;
    type Link<'g> = FixedLink<'g>;

    #[inline(always)]
    fn link<'g>(&'g self, id: FrameId, cells: &'g LinkCells, _: &'g crossbeam_epoch::Guard) -> FixedLink<'g> {
        // The buffer refuses frames past the region's capacity (`max_frames`), so every id of
        // its own frame table is inside.
        self.region.owned_link(id.index(), cells).expect("a frame of the buffer has a link in its mirror")
    }

    fn max_frames(&self) -> Option<usize> {
        Some(self.region.layout().max_frames)
    }

    fn max_samples(&self) -> Option<usize> {
        Some(self.samples_per_link)
    }

    fn name_frame(&self, id: FrameId, name: &str) {
        self.region.write_name(id.index(), name);
        self.region.header().frames.store(id.index() as u64 + 1, Ordering::Release);
    }

    fn mixed_links(&self) -> &std::sync::atomic::AtomicU64 {
        // Counted privately (a same-user process can write the file: a count read back from
        // it could underflow), published by `changed`, which follows every write.
        &self.mixed_links
    }

    fn changed(&self) {
        let h = self.region.header();
        h.mixed_links.store(self.mixed_links.load(Ordering::Relaxed), Ordering::Release);
        self.changes.store(self.changes.load(Ordering::Relaxed).wrapping_add(1), Ordering::Relaxed);
        h.changes.store(self.changes.load(Ordering::Relaxed), Ordering::Release);
    }
}

impl Drop for MirrorWriter {
    fn drop(&mut self) {
        if let Some((stop, thread)) = self.heartbeat.take() {
            stop.store(true, Ordering::Relaxed);
            thread.thread().unpark();
            let _ = thread.join();
        }
        self.region.header().state.store(STATE_STOPPED, Ordering::Release);
        // Unlink only our own file: never a successor's that replaced it.
        let ours = match (std::fs::metadata(&self.path), self.file.metadata()) {
            (Ok(there), Ok(mine)) => there.ino() == mine.ino() && there.dev() == mine.dev(),
            _ => false,
        };
        if ours {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

// The workspace's deterministic generator (xorshift64*), as the daemon's tests use it.
#[cfg(test)]
#[path = "../../../tests/support/rng.rs"]
#[allow(dead_code)] // only part of it is used here
mod rng;

#[cfg(test)]
mod tests {
    use std::os::unix::fs::FileExt;

    use super::*;
    use crate::buffer::Slot;
    use crate::mirror::layout::CELLS_STRIDE;
    use crate::{At, LinkKind, Se2, Stamp, StampedTransform, TransformSource};

    use super::rng::Rng;

    fn below(rng: &mut Rng, n: usize) -> usize {
        rng.below(n as u64) as usize
    }

    /// Another process's `write(2)` into the mirror: garbage anywhere, and in the places the
    /// writer must not trust (every cell of a link, the parent ids of the ring's samples).
    /// Whatever it writes, the writer's inserts, statics, re-parents, clears and removals
    /// never panic, and what it keeps of its own (the statics, every link's structure) stays
    /// its own: after the garbage stops, every link answers from what the writer wrote.
    #[test]
    fn garbage_written_into_the_file_never_panics_the_writer_and_its_links_stay_its_own() {
        let path = std::env::temp_dir().join(format!("frametree-scribble-{}.mirror", std::process::id()));
        let buffer = MirrorWriter::create(&path, Capacity { frames: 8, samples_per_link: 16 })
            .unwrap()
            .into_buffer(BufferConfig::default());
        let layout = *buffer.storage().region().layout();
        let file = OpenOptions::new().write(true).open(&path).unwrap();
        let mut garbage = Rng(0x9e37_79b9_7f4a_7c15);
        let ms = |k: usize| Stamp::from_nanos(1_000_000 * k as i64);
        let dynamic = |parent: &str, k: usize| {
            StampedTransform::new(parent, "base", ms(k), Se2::new(k as f64, 0.0, 0.0))
        };
        let laser = StampedTransform::new("base", "laser", Stamp::ZERO, Se2::new(0.2, 0.0, 0.0));
        buffer
            .insert_static(StampedTransform::new("map", "odom", Stamp::ZERO, Se2::new(5.0, 0.0, 0.0)))
            .unwrap();
        buffer.insert_static(laser.clone()).unwrap();

        for k in 1..4_000 {
            let at = match k % 3 {
                0 => below(&mut garbage, layout.total_len - 16),
                1 => {
                    layout.cells_offset
                        + below(&mut garbage, 4) * CELLS_STRIDE
                        + below(&mut garbage, CELLS_STRIDE)
                }
                _ => {
                    let sample = below(&mut garbage, layout.ring_capacity) * std::mem::size_of::<Slot>();
                    layout.rings_offset + below(&mut garbage, 4) * layout.ring_stride + sample + 8
                }
            };
            let bytes = garbage.next().to_le_bytes();
            file.write_at(&bytes[..1 + below(&mut garbage, 8)], at as u64).unwrap();

            // The writer's changes: accepted or refused with an error, never a panic.
            let parent = if k % 500 < 250 { "odom" } else { "map" };
            let _ = buffer.insert(dynamic(parent, k));
            match k % 97 {
                0 => drop(buffer.clear_link("base")),
                1 => drop(buffer.remove_link("laser")),
                2 => drop(buffer.insert_static(laser.clone())),
                3 => buffer.clear(),
                _ => {}
            }
            // Its own reads: any answer or error, never a panic.
            let _ = buffer.lookup("map", "laser", At::Latest);
            let _ = buffer.lookup("map", "base", At::Stamp(ms(k)));
            let _ = buffer.chain("map", "laser", At::Latest);
            let _ = buffer.latest_common_time("map", "base");
            let _ = (buffer.links(), buffer.frames());
        }

        // The garbage stops: the links answer from what the writer wrote since.
        buffer.insert_static(laser).unwrap();
        for k in 5_000..5_020 {
            buffer.insert(dynamic("odom", k)).unwrap();
        }
        let base = buffer.lookup("odom", "base", At::Stamp(ms(5_019))).unwrap();
        assert!(base.transform.approx_eq(&Se2::new(5_019.0, 0.0, 0.0), 1e-9));
        let links = buffer.links();
        let odom = links.iter().find(|l| l.child == "odom").unwrap();
        assert_eq!(
            (odom.parent.as_str(), odom.kind, odom.value),
            ("map", LinkKind::Static, Se2::new(5.0, 0.0, 0.0))
        );
        let laser = links.iter().find(|l| l.child == "laser").unwrap();
        assert_eq!((laser.parent.as_str(), laser.kind), ("base", LinkKind::Static));
        let map_from_laser = buffer.lookup("map", "laser", At::Stamp(ms(5_019))).unwrap();
        assert!(map_from_laser.transform.approx_eq(&Se2::new(5_024.2, 0.0, 0.0), 1e-9));
    }
}
