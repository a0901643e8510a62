//! The frame tree in MCAP files (cargo feature `mcap`): ROS 2 bags (`/tf` and `/tf_static`,
//! `tf2_msgs/msg/TFMessage` in CDR) and what Foxglove opens.
//!
//! - [`BagWriter`]: writes a ROS 2 bag (profile `ros2`, the full message definition,
//!   `offered_qos_profiles`, zstd, lz4 or uncompressed chunks with an index).
//! - [`BagReader`]: reads the `TFMessage`s of a bag written by anyone, each made planar by the
//!   [`planar`](crate::planar) rule; every problem names the file and the offset.
//! - [`metadata_yaml`]: the `metadata.yaml` of a ROS 2 bag directory around a bag.
//! - [`load`]: a whole bag into a [`Buffer`] that keeps all of it, to ask lookups at any stamp.
//!
//! ```
//! use frametree::bag::{self, BagWriter, ReadOptions};
//! use frametree::{At, Se2, Stamp, StampedTransform, TransformSource};
//! let path = std::env::temp_dir().join(format!("frametree-bag-doc-{}.mcap", std::process::id()));
//! let mut writer = BagWriter::create(&path)?;
//! for i in 0..=10 {
//!     let t = Stamp::from_secs_f64(100.0 + i as f64);
//!     writer.write_dynamic(t, &[StampedTransform::new("odom", "base_link", t, Se2::new(i as f64, 0.0, 0.0))])?;
//! }
//! writer.finish()?;
//!
//! let (buffer, loaded) = bag::load(&path, &ReadOptions::default())?;
//! assert_eq!((loaded.stored, loaded.errors.len()), (11, 0));
//! let odom_from_base = buffer.lookup("odom", "base_link", At::Stamp(Stamp::from_secs_f64(102.5)))?;
//! assert!(odom_from_base.transform.approx_eq(&Se2::new(2.5, 0.0, 0.0), 1e-12));
//! # std::fs::remove_file(&path)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod chunk;
mod in_place;
mod metadata;
pub mod msgs;
mod reader;
mod writer;

use std::path::Path;
use std::time::Duration;

pub use metadata::metadata_yaml;
pub use reader::{
    BagInfo, BagMessage, BagReader, MessageError, Messages, Place, ReadError, ReadOptions, ReadStats,
};
pub use writer::{BagWriter, Channel, Compression, TF, TF_STATIC, WriteError, WriteSummary};

use crate::{Buffer, BufferConfig, InsertError, LinkKind};

/// What [`load`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Loaded {
    /// What the read went through.
    pub read: ReadStats,
    /// Links stored.
    pub stored: u64,
    /// Links the buffer refused (a loop, a dynamic sample over a static), and the last reason.
    pub refused: u64,
    /// The last refusal.
    pub last_refusal: Option<InsertError>,
    /// The problems of the file (each names the file and offset); the rest was loaded.
    pub errors: Vec<ReadError>,
}

/// Reads a whole bag into a new [`Buffer`] that keeps every sample of it (its cache spans the
/// bag, however long), so that lookups at any stamp of the recording answer as they did live.
///
/// # Errors
/// [`ReadError::Io`] or [`ReadError::NotMcap`] when nothing can be read; the problems met
/// after that are in [`Loaded::errors`].
pub fn load(path: &Path, options: &ReadOptions) -> Result<(Buffer, Loaded), ReadError> {
    let reader = BagReader::open(path)?;
    let config = BufferConfig {
        cache_duration: Duration::from_secs(100 * 365 * 24 * 3600),
        max_samples_per_link: usize::MAX,
    };
    let buffer = Buffer::with_config(config);
    let loaded = load_into(&reader, options, &buffer);
    Ok((buffer, loaded))
}

/// Reads the bag's links into `buffer` (statics as statics), as far as the buffer's cache
/// keeps them.
pub fn load_into(reader: &BagReader, options: &ReadOptions, buffer: &Buffer) -> Loaded {
    let mut loaded = Loaded::default();
    let mut messages = reader.messages(options);
    for item in messages.by_ref() {
        let msg = match item {
            Ok(msg) => msg,
            Err(e) => {
                loaded.errors.push(e);
                continue;
            }
        };
        for link in msg.links {
            let stored = match msg.kind {
                LinkKind::Static => buffer.insert_static(link),
                LinkKind::Dynamic => buffer.insert(link),
            };
            match stored {
                Ok(()) => loaded.stored += 1,
                Err(e) => {
                    loaded.refused += 1;
                    loaded.last_refusal = Some(e);
                }
            }
        }
    }
    loaded.read = messages.stats();
    loaded
}
