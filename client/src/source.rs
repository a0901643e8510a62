//! [`TransformSource`]: the one lookup API. The in-process [`Buffer`](crate::Buffer), the
//! daemon's [`Client`](crate::ipc::Client) and the [`MirrorReader`](crate::mirror::MirrorReader)
//! of a daemon's mirror implement it, and none of them has lookups of its own: a lookup is
//! this trait's call (`use frametree::TransformSource;`). Code is written once against any of
//! them: the velocity lookup ([`TransformSource::lookup_velocity`]), the
//! [`MessageFilter`](crate::MessageFilter) and the daemon's answers to read-only requests are.

use std::sync::Arc;
use std::time::Duration;

use crate::error::LookupError;
use crate::filter::ChangeSignal;
use crate::se2::Se2;
use crate::stamped::StampedTransform;
use crate::time::{At, Stamp};
use crate::velocity::{self, StampedVelocity, VelocityError, VelocityQuery};

/// Something that answers lookups in a frame tree.
///
/// Every method takes `&self`: a [`Buffer`](crate::Buffer) is read by many threads at once
/// (behind an `Arc`), and a filter or a helper borrows its source. The one source that learns
/// as it reads, the [`MirrorReader`](crate::mirror::MirrorReader) (the frame names published so
/// far, its path cache), keeps that in a `RefCell`: one borrow flag set and cleared per query,
/// under 1 % of a lookup's instructions (BENCHMARKS.md, "In process"). `&mut self` everywhere
/// would forbid sharing a buffer between readers.
///
/// The three give the same answers on one tree:
///
/// ```
/// use frametree::mirror::{Capacity, MirrorReader, MirrorWriter};
/// use frametree::{At, BufferConfig, Se2, Stamp, StampedTransform, TransformSource};
/// fn chain_and_pose<S: TransformSource>(s: &S) -> Result<(Vec<String>, Se2), S::Error> {
///     Ok((s.chain("odom", "laser", At::Latest)?, s.lookup("odom", "laser", At::Latest)?.transform))
/// }
/// let path = std::env::temp_dir().join(format!("frametree-source-{}.mirror", std::process::id()));
/// let buffer = MirrorWriter::create(&path, Capacity { frames: 8, samples_per_link: 8 })?
///     .into_buffer(BufferConfig::default());
/// buffer.insert(StampedTransform::new("odom", "base", Stamp::from_nanos(5), Se2::new(1.0, 0.0, 0.0)))?;
/// buffer.insert_static(StampedTransform::new("base", "laser", Stamp::ZERO, Se2::new(0.5, 0.0, 0.0)))?;
/// let reader = MirrorReader::open(&path)?;
/// let expected = (vec!["laser".to_owned(), "base".into(), "odom".into()], Se2::new(1.5, 0.0, 0.0));
/// assert_eq!(chain_and_pose(&buffer)?, expected);
/// assert_eq!(chain_and_pose(&reader)?, expected);
/// assert_eq!(reader.latest_common_time("odom", "laser")?, Stamp::from_nanos(5));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// A helper written once over it:
///
/// ```
/// use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource};
/// fn laser_in_map<S: TransformSource>(source: &S) -> Result<Se2, S::Error> {
///     Ok(source.lookup("map", "laser", At::Latest)?.transform)
/// }
/// let buffer = Buffer::new();
/// buffer.insert_static(StampedTransform::new("map", "laser", Stamp::ZERO, Se2::new(1.0, 2.0, 0.0))).unwrap();
/// assert_eq!(laser_in_map(&buffer).unwrap(), Se2::new(1.0, 2.0, 0.0));
/// ```
pub trait TransformSource {
    /// The error of a call: [`LookupError`] in process; `ClientError` and `ReadError`, which
    /// wrap it beside their transport's own errors, for a client and a mirror reader.
    type Error: std::error::Error + From<LookupError>;

    /// The pose of `source` in `target` at `at`: `target_from_source`, as tf2's
    /// `lookupTransform(target, source, time)`.
    ///
    /// The result has `parent == target`, `child == source` and the stamp actually used
    /// ([`At::Latest`] resolved to the latest common time of the path).
    ///
    /// # Errors
    /// [`LookupError`] (inside `Self::Error`): an invalid or unknown frame, frames in
    /// different trees, a link on the path without data at the time (never extrapolated), or
    /// a loop in old history; or the source's own transport error.
    fn lookup(&self, target: &str, source: &str, at: At) -> Result<StampedTransform, Self::Error>;

    /// tf2's time-travel lookup: the pose at `source_at` of `source`, in `target` as it was at
    /// `target_at`, assuming `fixed` does not move between the two times:
    /// `target_from_fixed(target_at) * fixed_from_source(source_at)`. The result carries the
    /// target's time.
    ///
    /// ```
    /// use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource};
    /// let buffer = Buffer::new();
    /// let s = Stamp::from_secs_f64;
    /// for (t, x) in [(1.0, 0.0), (2.0, 1.0)] {
    ///     buffer.insert(StampedTransform::new("odom", "base", s(t), Se2::new(x, 0.0, 0.0)))?;
    /// }
    /// // Where was the robot at t = 1, seen from where it is at t = 2? One metre behind.
    /// let r = buffer.lookup_between("base", At::Stamp(s(2.0)), "base", At::Stamp(s(1.0)), "odom")?;
    /// assert!(r.transform.approx_eq(&Se2::new(-1.0, 0.0, 0.0), 1e-12));
    /// assert_eq!(r.stamp, s(2.0));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// As [`TransformSource::lookup`], for either of the two lookups.
    fn lookup_between(
        &self,
        target: &str,
        target_at: At,
        source: &str,
        source_at: At,
        fixed: &str,
    ) -> Result<StampedTransform, Self::Error>;

    /// `target_from_source` at each of two stamps: the transforms two
    /// [`TransformSource::lookup`]s answer, or the first failing one's error. A
    /// [`Buffer`](crate::Buffer) finds the pair's path once for both (the velocity lookup makes
    /// this call).
    fn lookup_pair(&self, target: &str, source: &str, stamps: [Stamp; 2]) -> Result<[Se2; 2], Self::Error> {
        let [first, second] = stamps.map(At::Stamp);
        Ok([self.lookup(target, source, first)?.transform, self.lookup(target, source, second)?.transform])
    }

    /// Whether `lookup` would succeed now: a lookup error is `Ok(false)`, any other error
    /// (the tree cannot be read) is the error.
    fn can_lookup(&self, target: &str, source: &str, at: At) -> Result<bool, Self::Error> {
        match self.lookup(target, source, at) {
            Ok(_) => Ok(true),
            Err(e) if Self::lookup_error(&e).is_some() => Ok(false),
            Err(e) => Err(e),
        }
    }

    /// The latest common time of the path between the two frames: the minimum over its
    /// dynamic links of each one's newest stamp ([`Stamp::ZERO`] for static links only).
    ///
    /// # Errors
    /// An invalid or unknown frame, frames not connected, or the source's transport error.
    fn latest_common_time(&self, target: &str, source: &str) -> Result<Stamp, Self::Error>;

    /// The frames the lookup from `source` to `target` at `at` passes through, from `source`
    /// up to the common ancestor and down to `target`, both included.
    ///
    /// ```
    /// use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource};
    /// let buffer = Buffer::new();
    /// for (parent, child) in [("map", "odom"), ("odom", "base"), ("map", "dock")] {
    ///     buffer.insert_static(StampedTransform::new(parent, child, Stamp::ZERO, Se2::identity()))?;
    /// }
    /// assert_eq!(buffer.chain("dock", "base", At::Latest)?, ["base", "odom", "map", "dock"]);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// As [`TransformSource::lookup`].
    fn chain(&self, target: &str, source: &str, at: At) -> Result<Vec<String>, Self::Error>;

    /// The frames in the tree (those with a link, or the parent of one), sorted.
    ///
    /// # Errors
    /// Only the source's transport error: a [`Buffer`](crate::Buffer)'s never fails.
    fn frames(&self) -> Result<Vec<String>, Self::Error>;

    /// The buffer's own error inside `error`, when it is one (and not, say, a transport error).
    fn lookup_error(error: &Self::Error) -> Option<&LookupError>;

    /// A signal raised whenever the tree may have changed, if the source has one: a
    /// [`Client`](crate::ipc::Client) hears the daemon's change announcements. Without one,
    /// waiting code looks again every few milliseconds.
    fn changes(&self) -> Option<ChangeSignal> {
        None
    }

    /// The velocity of `tracking` seen from `observation` and expressed in it, over a window
    /// of `interval` at `at`: tf2's `lookupVelocity`; see [`velocity`](crate::velocity) for the
    /// window and the formulas.
    ///
    /// ```
    /// use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource};
    /// use std::time::Duration;
    /// let buffer = Buffer::new();
    /// for i in 0..=10 {
    ///     // Turning at 0.5 rad/s on the spot, sampled every 0.1 s.
    ///     let t = Stamp::from_secs_f64(i as f64 * 0.1);
    ///     buffer.insert(StampedTransform::new("odom", "base", t, Se2::new(0.0, 0.0, i as f64 * 0.05)))?;
    /// }
    /// let at = At::Stamp(Stamp::from_secs_f64(0.5));
    /// let v = buffer.lookup_velocity("base", "odom", at, Duration::from_millis(400))?;
    /// assert!((v.velocity.omega - 0.5).abs() < 1e-9 && v.velocity.vx.abs() < 1e-9);
    /// assert_eq!((v.start, v.end), (Stamp::from_secs_f64(0.3), Stamp::from_secs_f64(0.7)));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// As [`VelocityError`].
    fn lookup_velocity(
        &self,
        tracking: &str,
        observation: &str,
        at: At,
        interval: Duration,
    ) -> Result<StampedVelocity, VelocityError<Self::Error>> {
        velocity::lookup_velocity(self, &VelocityQuery::new(tracking, observation, at, interval))
    }

    /// [`TransformSource::lookup_velocity`] with tf2's options: another reference frame, the
    /// velocity of another point.
    ///
    /// ```
    /// use frametree::{At, Buffer, Se2, Stamp, StampedTransform, TransformSource, VelocityQuery};
    /// use std::time::Duration;
    /// let buffer = Buffer::new();
    /// for i in 0..=10 {
    ///     // Turning at 1 rad/s on the spot.
    ///     let t = Stamp::from_secs_f64(i as f64 * 0.1);
    ///     buffer.insert(StampedTransform::new("odom", "base", t, Se2::new(0.0, 0.0, i as f64 * 0.1)))?;
    /// }
    /// // A point 2 m ahead of the base moves sideways at 2 m/s, seen in the base's own axes.
    /// let q = VelocityQuery::new("base", "odom", At::Stamp(Stamp::from_secs_f64(0.5)), Duration::from_millis(200))
    ///     .reference("base")
    ///     .point(2.0, 0.0, "base");
    /// let v = buffer.lookup_velocity_with(&q)?.velocity;
    /// assert!(v.vx.abs() < 1e-2 && (v.vy - 2.0).abs() < 1e-2 && (v.omega - 1.0).abs() < 1e-9);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// As [`VelocityError`].
    fn lookup_velocity_with(
        &self,
        query: &VelocityQuery<'_>,
    ) -> Result<StampedVelocity, VelocityError<Self::Error>> {
        velocity::lookup_velocity(self, query)
    }
}

/// Forwards every call, so a filter or a helper can borrow a source or share it.
macro_rules! forward_source {
    ($($ty:ty),*) => {$(
        impl<T: TransformSource + ?Sized> TransformSource for $ty {
            type Error = T::Error;

            fn lookup(&self, target: &str, source: &str, at: At) -> Result<StampedTransform, T::Error> {
                (**self).lookup(target, source, at)
            }

            fn lookup_between(
                &self,
                target: &str,
                target_at: At,
                source: &str,
                source_at: At,
                fixed: &str,
            ) -> Result<StampedTransform, T::Error> {
                (**self).lookup_between(target, target_at, source, source_at, fixed)
            }

            fn lookup_pair(
                &self,
                target: &str,
                source: &str,
                stamps: [Stamp; 2],
            ) -> Result<[Se2; 2], T::Error> {
                (**self).lookup_pair(target, source, stamps)
            }

            fn can_lookup(&self, target: &str, source: &str, at: At) -> Result<bool, T::Error> {
                (**self).can_lookup(target, source, at)
            }

            fn latest_common_time(&self, target: &str, source: &str) -> Result<Stamp, T::Error> {
                (**self).latest_common_time(target, source)
            }

            fn chain(&self, target: &str, source: &str, at: At) -> Result<Vec<String>, T::Error> {
                (**self).chain(target, source, at)
            }

            fn frames(&self) -> Result<Vec<String>, T::Error> {
                (**self).frames()
            }

            fn lookup_error(error: &T::Error) -> Option<&LookupError> {
                T::lookup_error(error)
            }

            fn changes(&self) -> Option<ChangeSignal> {
                (**self).changes()
            }
        }
    )*};
}

forward_source!(&T, Arc<T>, std::rc::Rc<T>);
