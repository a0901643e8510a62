//! Velocity lookups, tf2's `lookupVelocity` for SE(2): the finite difference of two lookups of
//! `observation ← tracking` over a window around the requested time, written once over
//! [`TransformSource`] so a [`Buffer`](crate::Buffer), a [`Client`](crate::ipc::Client) and
//! anything else that answers lookups give the same answer.
//!
//! # What is computed
//! The velocity of a point fixed on the tracking frame (by default its origin), as seen from
//! the observation frame, with its components expressed in the reference frame (by default
//! the observation frame), and the turn rate ω of the tracking frame. Over the window
//! `[start, end]`:
//! - `(vx, vy) = R(reference ← observation at the centre) · (p(end) − p(start)) / (end − start)`,
//!   where `p(t) = observation_from_tracking(t) · point`;
//! - `ω = angle(R(start)⁻¹ · R(end)) / (end − start)`: the angle of the relative rotation, so
//!   a turn across ±π has no seam. In the plane ω is the same seen from any frame.
//!
//! # The window
//! tf2 clamps the end of its window to the latest common time and shifts the start with it
//! (and says in its code that this is not right). Here the window is `interval` long and:
//! - centred on the requested stamp when the path has data over all of it;
//! - otherwise shifted, keeping its length, to lie inside the data (its start at the oldest
//!   stamp every link holds, or its end at the newest), as long as it still contains the
//!   requested stamp;
//! - for [`At::Latest`], it ends at the path's latest common time;
//! - an error when the data around the stamp spans less than `interval`
//!   ([`VelocityError::ShortData`]), or when the stamp itself is outside the data (the
//!   lookup's own extrapolation error, as [`TransformSource::lookup`] gives it).
//!
//! The result's stamp is the window's centre. A path of static links only has velocity zero.
//!
//! ```
//! use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource};
//! use std::time::Duration;
//! let buffer = Buffer::new();
//! for i in 0..=10 {
//!     // 1 m/s along x, sampled every 0.1 s.
//!     let t = Stamp::from_secs_f64(i as f64 * 0.1);
//!     buffer.insert(StampedTransform::new("odom", "base", t, Se2::new(i as f64 * 0.1, 0.0, 0.0)))?;
//! }
//! let v = buffer.lookup_velocity("base", "odom", At::Stamp(Stamp::from_secs_f64(0.5)), Duration::from_millis(200))?;
//! assert!((v.velocity.vx - 1.0).abs() < 1e-9 && v.velocity.vy.abs() < 1e-9);
//! assert_eq!(v.stamp, Stamp::from_secs_f64(0.5));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::time::Duration;

use nalgebra::{Point2, Vector2};

use crate::error::{Extrapolation, LookupError};
use crate::frame::FrameName;
use crate::se2::Se2;
use crate::source::TransformSource;
use crate::time::{At, Stamp};

/// A planar velocity: the linear velocity `(vx, vy)` in m/s and the turn rate `omega` in rad/s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Velocity {
    /// Linear velocity along the reference frame's x axis.
    pub vx: f64,
    /// Linear velocity along the reference frame's y axis.
    pub vy: f64,
    /// Turn rate, counter-clockwise positive.
    pub omega: f64,
}

/// The answer of a velocity lookup: the velocity of `tracking` seen from `observation`,
/// expressed in `reference`, over the window `[start, end]` centred on `stamp`.
#[derive(Clone, Debug, PartialEq)]
pub struct StampedVelocity {
    /// The frame whose motion is measured.
    pub tracking: FrameName,
    /// The frame it is seen from.
    pub observation: FrameName,
    /// The frame whose axes the components are given in.
    pub reference: FrameName,
    /// The window's centre.
    pub stamp: Stamp,
    /// The window's start.
    pub start: Stamp,
    /// The window's end.
    pub end: Stamp,
    /// The velocity.
    pub velocity: Velocity,
}

/// A velocity lookup with all of tf2's options: which frame the answer is expressed in and
/// which point of the tracking frame it is the velocity of.
///
/// ```
/// use frametree::{At, VelocityQuery};
/// use std::time::Duration;
/// let q = VelocityQuery::new("base_link", "odom", At::Latest, Duration::from_millis(100))
///     .reference("base_link")
///     .point(0.3, 0.0, "base_link");
/// assert_eq!(q.reference_frame(), "base_link");
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocityQuery<'a> {
    tracking: &'a str,
    observation: &'a str,
    at: At,
    interval: Duration,
    reference: Option<&'a str>,
    point: Point2<f64>,
    point_frame: Option<&'a str>,
}

impl<'a> VelocityQuery<'a> {
    /// The velocity of `tracking`'s origin seen from `observation` and expressed in it, over a
    /// window of `interval` at `at`.
    pub fn new(tracking: &'a str, observation: &'a str, at: At, interval: Duration) -> VelocityQuery<'a> {
        VelocityQuery {
            tracking,
            observation,
            at,
            interval,
            reference: None,
            point: Point2::origin(),
            point_frame: None,
        }
    }

    /// Express the answer in `frame`'s axes (its orientation at the window's centre).
    pub fn reference(mut self, frame: &'a str) -> VelocityQuery<'a> {
        self.reference = Some(frame);
        self
    }

    /// Measure the velocity of the point `(x, y)` of `frame` (where it is at the window's
    /// centre), carried along with the tracking frame, instead of the tracking frame's origin.
    pub fn point(mut self, x: f64, y: f64, frame: &'a str) -> VelocityQuery<'a> {
        (self.point, self.point_frame) = (Point2::new(x, y), Some(frame));
        self
    }

    /// The frame the answer is expressed in.
    pub fn reference_frame(&self) -> &'a str {
        self.reference.unwrap_or(self.observation)
    }
}

/// Why a velocity lookup failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum VelocityError<E: std::error::Error> {
    /// One of the lookups failed: an unknown frame, frames not connected, or the requested
    /// stamp outside the data (the lookup's extrapolation error).
    #[error(transparent)]
    Lookup(E),
    /// The interval is zero, or longer than 292 years.
    #[error("the averaging interval must be positive (got {interval:?})")]
    BadInterval {
        /// The interval given.
        interval: Duration,
    },
    /// The path's data around the requested stamp spans less than the interval.
    #[error(
        "the data between the frames spans {oldest} to {newest}, less than the averaging interval of {interval:?}"
    )]
    ShortData {
        /// The interval asked for.
        interval: Duration,
        /// The oldest stamp every link of the path holds (as far as the lookups found).
        oldest: Stamp,
        /// The newest stamp every link of the path holds (as far as the lookups found).
        newest: Stamp,
    },
}

impl<E: std::error::Error> VelocityError<E> {
    /// The lookup error inside, if the failure was a lookup's.
    pub fn lookup_error(&self) -> Option<&E> {
        match self {
            VelocityError::Lookup(e) => Some(e),
            _ => None,
        }
    }
}

/// How many times the window may move before the lookup gives up: each move is forced by one
/// link's bound, so a path would need more links than this to exhaust it.
const MAX_SHIFTS: usize = 64;

/// The velocity lookup of `query` on `source`; see the [module docs](self).
///
/// # Errors
/// As [`VelocityError`].
pub fn lookup_velocity<S: TransformSource + ?Sized>(
    source: &S,
    query: &VelocityQuery<'_>,
) -> Result<StampedVelocity, VelocityError<S::Error>> {
    let length = i64::try_from(query.interval.as_nanos())
        .ok()
        .filter(|n| *n > 0)
        .ok_or(VelocityError::BadInterval { interval: query.interval })?;
    let (obs, track) = (query.observation, query.tracking);
    let (start, end, [first, last]) = window(source, query, length)?;
    let dt = end.nanos_since(start) as f64 * 1e-9;
    let centre = Stamp::from_nanos(start.as_nanos() + end.nanos_since(start) / 2);
    let at_centre = |target: &str, from: &str| {
        source.lookup(target, from, At::Stamp(centre)).map(|s| s.transform).map_err(VelocityError::Lookup)
    };
    // The point, in the tracking frame, carried along with it.
    let point = match query.point_frame {
        Some(frame) if frame != track => at_centre(track, frame)? * query.point,
        _ => query.point,
    };
    let moved: Vector2<f64> = (last * point - first * point) / dt;
    let omega = first.inv_mul(&last).theta() / dt;
    let observation = FrameName::new(obs);
    let (reference, moved) = match query.reference {
        Some(reference) if reference != obs => {
            (FrameName::new(reference), at_centre(reference, obs)?.transform_vector(moved))
        }
        _ => (observation.clone(), moved),
    };
    Ok(StampedVelocity {
        tracking: FrameName::new(track),
        observation,
        reference,
        stamp: centre,
        start,
        end,
        velocity: Velocity { vx: moved.x, vy: moved.y, omega },
    })
}

/// The bound of the data that a failed lookup reports, if it failed for lack of data.
enum Edge {
    /// The path's data starts after this stamp.
    Oldest(Stamp),
    /// The path's data ends before this stamp.
    Newest(Stamp),
}

fn edge(error: Option<&LookupError>) -> Option<Edge> {
    match error? {
        LookupError::Extrapolation { kind: Extrapolation::Past, oldest, .. } => Some(Edge::Oldest(*oldest)),
        LookupError::Extrapolation { kind: Extrapolation::Future, newest, .. } => Some(Edge::Newest(*newest)),
        _ => None,
    }
}

/// The window of the lookup and the two transforms at its ends: centred on the requested
/// stamp, then moved inside the data as the lookups report its edges.
fn window<S: TransformSource + ?Sized>(
    source: &S,
    query: &VelocityQuery<'_>,
    length: i64,
) -> Result<(Stamp, Stamp, [Se2; 2]), VelocityError<S::Error>> {
    let (wanted, mut start) = match query.at {
        At::Stamp(t) => (t, t.as_nanos().saturating_sub(length / 2)),
        At::Latest => {
            let latest = source
                .lookup(query.observation, query.tracking, At::Latest)
                .map_err(VelocityError::Lookup)?
                .stamp;
            (latest, latest.as_nanos().saturating_sub(length))
        }
    };
    // What the lookups have shown of the data: it lies within [oldest, newest].
    let (mut oldest, mut newest) = (i64::MIN, i64::MAX);
    for _ in 0..MAX_SHIFTS {
        let end = start.saturating_add(length);
        let (start_at, end_at) = (Stamp::from_nanos(start), Stamp::from_nanos(end));
        let error = match source.lookup_pair(query.observation, query.tracking, [end_at, start_at]) {
            Ok([last, first]) => return Ok((start_at, end_at, [first, last])),
            Err(e) => e,
        };
        match edge(S::lookup_error(&error)) {
            // The requested stamp itself has no data: the lookup's own answer.
            Some(Edge::Oldest(o)) if o > wanted => return Err(VelocityError::Lookup(error)),
            Some(Edge::Newest(n)) if n < wanted => return Err(VelocityError::Lookup(error)),
            Some(Edge::Oldest(o)) => {
                oldest = oldest.max(o.as_nanos());
                start = oldest;
            }
            Some(Edge::Newest(n)) => {
                newest = newest.min(n.as_nanos());
                start = newest.saturating_sub(length);
            }
            None => return Err(VelocityError::Lookup(error)),
        }
        if newest.saturating_sub(oldest) < length {
            return Err(VelocityError::ShortData {
                interval: query.interval,
                oldest: Stamp::from_nanos(oldest),
                newest: Stamp::from_nanos(newest),
            });
        }
    }
    Err(VelocityError::ShortData {
        interval: query.interval,
        oldest: Stamp::from_nanos(oldest),
        newest: Stamp::from_nanos(newest),
    })
}
