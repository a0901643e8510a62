//! The daemon's shared-memory mirror: made once the daemon is the one server of its root
//! (so a file already at the root's mirror path is a dead predecessor's, and is replaced), and
//! handed to the daemon's [`Buffer`](frametree::Buffer), which writes every accepted change through to it. The
//! mirror is marked stopped and removed when the buffer (with the server) is dropped.

use frametree::BufferConfig;
use frametree::ipc::names::Names;
use frametree::mirror::{Capacity, MirrorBuffer, MirrorError, MirrorWriter};
use tracing::info;

/// The default `--max-frames`: room for a large robot's tree (a PR2 has about 100 frames, a
/// mobile manipulator with its sensors 30 to 60) or a few robots in one tree. Each frame
/// costs its link's ring in the mirror, 112 KiB at the default `--max-samples`, so 256 make a
/// 28 MiB mirror; a tree that outgrows it is refused frame by frame
/// ([`InsertError::TooManyFrames`](frametree::InsertError::TooManyFrames), whose message
/// names `serve --max-frames`).
///
/// ```
/// use frametree::mirror::Capacity;
/// use frametree_daemon::mirror::{DEFAULT_MAX_FRAMES, DEFAULT_MAX_SAMPLES};
/// let capacity = Capacity { frames: DEFAULT_MAX_FRAMES, samples_per_link: DEFAULT_MAX_SAMPLES };
/// assert!(capacity.bytes().unwrap() < 29 << 20);
/// let refusal = frametree::InsertError::TooManyFrames { frame: "f256".into(), limit: DEFAULT_MAX_FRAMES };
/// assert!(refusal.to_string().contains("serve --max-frames"));
/// ```
pub const DEFAULT_MAX_FRAMES: usize = 256;

/// The default `--max-samples` of the daemon (each link's ring in the mirror is this large).
pub const DEFAULT_MAX_SAMPLES: usize = 2048;

/// The daemon's buffer, mirrored at the root's mirror path, holding at most `max_frames`
/// frames and `config.max_samples_per_link` samples per link.
///
/// # Errors
/// [`MirrorError`]: capacities that make no mirror, no room in shared memory, or I/O.
pub fn mirrored_buffer(
    names: &Names,
    config: BufferConfig,
    max_frames: usize,
) -> Result<MirrorBuffer, MirrorError> {
    let path = names.mirror_path();
    let replaced = path.exists();
    let capacity = Capacity { frames: max_frames, samples_per_link: config.max_samples_per_link };
    let writer = MirrorWriter::create(&path, capacity)?;
    info!(
        path = %path.display(),
        bytes = writer.bytes(),
        max_frames,
        max_samples = config.max_samples_per_link,
        replaced_leftover = replaced,
        "mirror created"
    );
    Ok(writer.into_buffer(config))
}
