//! The in-process baseline `frametree bench` compares the `Buffer` with: the `transforms`
//! crate's registry, fed frametree's transforms (z = 0, the yaw as a quaternion).
//!
//! A baseline belongs to the bench, not to what users install: it is linked only with the
//! daemon crate's `baselines` feature (`cargo run --release -p frametree-daemon --features
//! baselines -- bench …`; the workspace's tests turn it on). Without it [`Registry::new`] says
//! so, and the scenarios report the `Buffer` alone.

use frametree::{Stamp, StampedTransform};

/// The `transforms` registry, or the reason there is none in this build.
pub struct Registry {
    #[cfg(feature = "baselines")]
    inner: transforms::Registry,
    /// Without the feature no registry can be made, so its methods cannot be reached.
    #[cfg(not(feature = "baselines"))]
    none: std::convert::Infallible,
}

/// The name of the baseline's rows and curves.
pub const LABEL: &str = "transforms Registry";

impl Registry {
    /// An empty registry.
    ///
    /// # Errors
    /// This build has no baseline (the `baselines` feature is off).
    pub fn new() -> anyhow::Result<Registry> {
        #[cfg(feature = "baselines")]
        return Ok(Registry { inner: transforms::Registry::new() });
        #[cfg(not(feature = "baselines"))]
        anyhow::bail!(
            "the {LABEL} baseline is not in this build (build frametree-daemon with `--features baselines`)"
        )
    }

    /// Adds `t` (a static link when `is_static`).
    ///
    /// # Errors
    /// The registry refused it.
    #[cfg_attr(not(feature = "baselines"), allow(unused_variables))]
    pub fn add(&mut self, t: &StampedTransform, is_static: bool) -> anyhow::Result<()> {
        #[cfg(feature = "baselines")]
        {
            use transforms::geometry::{Quaternion, Transform, Vector3};
            use transforms::time::{Stamp as TfStamp, Timestamp};
            let p = &t.transform;
            let half = p.theta() / 2.0;
            let stamp = match is_static {
                true => TfStamp::Static,
                false => TfStamp::At(Timestamp::from_nanos(t.stamp.as_nanos() as u64)),
            };
            let tf = Transform::new(
                &t.parent,
                &t.child,
                Vector3::new(p.x(), p.y(), 0.0),
                Quaternion::from_wxyz(half.cos(), 0.0, 0.0, half.sin()),
                stamp,
            )
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
            self.inner.add_transform(tf).map_err(|e| anyhow::anyhow!("{e:?}"))?;
            Ok(())
        }
        #[cfg(not(feature = "baselines"))]
        match self.none {}
    }

    /// Looks up `target ← source` at `at`, dropping the answer (the bench times it).
    ///
    /// # Errors
    /// The registry could not answer.
    #[cfg_attr(not(feature = "baselines"), allow(unused_variables))]
    pub fn lookup(&self, target: &str, source: &str, at: Stamp) -> anyhow::Result<()> {
        #[cfg(feature = "baselines")]
        {
            let at = transforms::time::Timestamp::from_nanos(at.as_nanos() as u64);
            self.inner.get_transform(target, source, at).map(drop).map_err(|e| anyhow::anyhow!("{e:?}"))
        }
        #[cfg(not(feature = "baselines"))]
        match self.none {}
    }
}
