//! The daemon's tree mirrored into shared memory that clients map read-only, so that lookups
//! run in the client's own process and never wait for the daemon.
//!
//! - [`MirrorWriter`] (daemon): creates the region and becomes the storage of the daemon's
//!   [`Buffer`](crate::Buffer) ([`MirrorWriter::into_buffer`]): the buffer's links live in the
//!   region, so each accepted change is written once, where readers read it.
//! - [`MirrorReader`] (client): maps it read-only and answers `lookup`, `lookup_between`,
//!   `latest_common_time`, `chain` and `frames` with the buffer's own query code.
//! - [`MirrorTail`] (a recorder): takes every sample written since its last visit, and counts
//!   those the rings dropped before it got to them.
//!
//! The file lives on tmpfs at [`Names::mirror_path`](crate::ipc::names::Names::mirror_path),
//! one per root. Its layout is versioned ([`LAYOUT_VERSION`]).
//!
//! ```
//! use frametree::mirror::{Capacity, MirrorReader, MirrorWriter};
//! use frametree::{At, BufferConfig, Se2, Stamp, StampedTransform, TransformSource};
//! let path = std::env::temp_dir().join(format!("frametree-doc-{}.mirror", std::process::id()));
//! let buffer = MirrorWriter::create(&path, Capacity { frames: 8, samples_per_link: 16 })?
//!     .into_buffer(BufferConfig::default());
//! buffer.insert(StampedTransform::new("odom", "base", Stamp::from_secs_f64(1.0), Se2::new(1.0, 0.0, 0.0)))?;
//! let reader = MirrorReader::open(&path)?;
//! assert_eq!(reader.lookup("odom", "base", At::Latest)?, buffer.lookup("odom", "base", At::Latest)?);
//! drop(buffer); // stops the mirror and removes the file
//! assert!(reader.lookup("odom", "base", At::Latest).is_err());
//! assert!(!path.exists());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod layout;
mod reader;
mod tail;
mod writer;

use std::path::PathBuf;

pub use layout::LAYOUT_VERSION;
pub use reader::{LIVENESS_PERIOD, MirrorReader, ReadError, STALL_TIMEOUT};
pub use tail::{MirrorTail, TailFrom, Visit};
pub use writer::{Capacity, MirrorWriter};

/// The daemon's buffer: its links live in the mirror.
pub type MirrorBuffer = crate::Buffer<MirrorWriter>;

/// Why a mirror could not be made, opened or read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MirrorError {
    /// No mirror at the path: no daemon serves the root.
    #[error("no mirror at {path:?} (no daemon serves this root)")]
    Missing {
        /// Where it was looked for.
        path: PathBuf,
    },
    /// This user may not read it (or enter its directory).
    #[error("no permission to read the mirror {path:?}")]
    Forbidden {
        /// The mirror.
        path: PathBuf,
    },
    /// Its daemon stopped.
    #[error("the daemon of the mirror {path:?} stopped")]
    Stopped {
        /// The mirror.
        path: PathBuf,
    },
    /// Its daemon died (nobody holds the mirror's lock any more).
    #[error("the daemon of the mirror {path:?} is gone")]
    Dead {
        /// The mirror.
        path: PathBuf,
    },
    /// Its daemon lives, but a write to a link of it has not ended within
    /// [`STALL_TIMEOUT`] (a daemon stopped by a debugger or `SIGSTOP`, or a broken one).
    #[error("a write to the mirror {path:?} has not ended within {} s: its daemon is stuck", STALL_TIMEOUT.as_secs_f64())]
    Stuck {
        /// The mirror.
        path: PathBuf,
    },
    /// It was made by a build with another layout.
    #[error("the mirror {path:?} has layout version {found}, this build reads version {expected}")]
    Layout {
        /// The mirror.
        path: PathBuf,
        /// Its version.
        found: u64,
        /// This build's.
        expected: u64,
    },
    /// It is not a mirror, or not a consistent one.
    #[error("{path:?} is not a valid frametree mirror: {detail}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// The capacities asked for do not make a mirror (zero, or too large to map).
    #[error("a mirror of {frames} frames × {samples_per_link} samples per link cannot be made")]
    Capacity {
        /// Frames asked for.
        frames: usize,
        /// Samples per link asked for.
        samples_per_link: usize,
    },
    /// The file system has no room for it.
    #[error(
        "no room for the mirror {path:?} ({bytes} bytes): free some shared memory or lower --max-frames / --max-samples"
    )]
    NoRoom {
        /// The mirror.
        path: PathBuf,
        /// Its size.
        bytes: usize,
    },
    /// The operating system refused.
    #[error("{what} the mirror {path:?}: {detail}")]
    Io {
        /// The mirror.
        path: PathBuf,
        /// What was being done.
        what: &'static str,
        /// The OS error.
        detail: String,
    },
}

impl MirrorError {
    /// Whether it means "no live daemon" (rather than a broken or foreign mirror).
    pub fn is_unavailable(&self) -> bool {
        matches!(self, MirrorError::Missing { .. } | MirrorError::Stopped { .. } | MirrorError::Dead { .. })
    }
}
