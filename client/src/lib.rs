//! # frametree
//!
//! A tf-like frame tree for planar robots: a time-stamped tree of SE(2) transforms that
//! answers "the pose of frame A in frame B at time t" by composing and inverting the
//! transforms along the path between them, interpolating between stamps and never
//! extrapolating.
//!
//! - [`Se2`]: rigid motions of the plane, with `a_from_b` naming (`a_from_c = a_from_b * b_from_c`).
//! - [`Stamp`] and [`At`]: time in nanoseconds, and what a lookup asks for (`At::Latest` is
//!   tf2's "time 0").
//! - [`Buffer`]: the frame tree, `Send + Sync`; readers take no lock and never block each
//!   other (a read waits only for a write in progress on a link it reads).
//! - [`odometry`]: differential-drive kinematics and an exact odometry integrator.
//! - [`ipc`]: the daemon's [`ipc::Client`] and [`ipc::Publisher`] over iceoryx2 shared memory.
//! - [`TransformSource`]: the one lookup API (`lookup`, `chain`, `frames`, ...), which a
//!   `Buffer`, a `Client` and a [`mirror::MirrorReader`] implement: `use
//!   frametree::TransformSource;` wherever they are looked up in.
//! - [`velocity`]: tf2's velocity lookup, and [`filter`]: tf2's message filter, both written
//!   once over [`TransformSource`].
//! - [`mirror`]: the daemon's tree in read-only shared memory, where a `Client`'s lookups run.
//! - [`planar`]: 3-D transforms (ROS 2, URDF, bags) made planar.
//! - `bag` (cargo feature `mcap`): the tree read from and written to MCAP files (ROS 2 bags).
//!
//! ```
//! use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource};
//! use std::f64::consts::FRAC_PI_2;
//!
//! let buffer = Buffer::new();
//! let t = Stamp::from_secs_f64(1.0);
//! // The robot stands at (2, 1) in odom, turned to face +y; its laser is 0.5 m ahead of it.
//! buffer.insert(StampedTransform::new("odom", "base_link", t, Se2::new(2.0, 1.0, FRAC_PI_2)))?;
//! buffer.insert_static(StampedTransform::new("base_link", "laser", t, Se2::new(0.5, 0.0, 0.0)))?;
//!
//! // lookup(target, source, time) returns target_from_source: the laser's pose in odom.
//! let odom_from_laser = buffer.lookup("odom", "laser", At::Latest)?;
//! assert_eq!(odom_from_laser.stamp, t);
//! assert!(odom_from_laser.transform.approx_eq(&Se2::new(2.0, 1.5, FRAC_PI_2), 1e-12));
//!
//! // And the other way round: where odom's origin is, seen from the laser.
//! let laser_from_odom = buffer.lookup("laser", "odom", At::Stamp(t))?;
//! assert!((laser_from_odom.transform * odom_from_laser.transform).approx_eq(&Se2::identity(), 1e-12));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

#[cfg(feature = "mcap")]
pub mod bag;
mod buffer;
mod error;
pub mod filter;
pub mod frame;
mod host;
pub mod ipc;
pub mod mirror;
pub mod odometry;
pub mod planar;
mod se2;
mod source;
mod stamped;
mod time;
pub mod velocity;
pub mod wire;

pub use buffer::{Buffer, BufferConfig, Heap, LinkInfo, LinkKind, Storage};
pub use error::{Extrapolation, InsertError, LookupError};
pub use filter::{
    ChangeSignal, Failure, FailureReason, FilterCounters, MessageFilter, MessageFilterBuilder, Ready,
};
pub use frame::{FrameId, FrameIdError, FrameName, MAX_FRAME_LEN};
pub use nalgebra;
pub use se2::Se2;
pub use source::TransformSource;
pub use stamped::StampedTransform;
pub use time::{At, Stamp};
pub use velocity::{StampedVelocity, Velocity, VelocityError, VelocityQuery};
