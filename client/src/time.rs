//! Time: [`Stamp`], a point in time in integer nanoseconds, and [`At`], the time a lookup asks
//! for (a stamp, or the latest time the whole path has data for: tf2's "time 0").
//!
//! Stamps are plain `i64` nanoseconds on whatever clock the publishers use (the system clock,
//! a robot's monotonic clock, a simulation clock); frametree never reads a clock itself to
//! answer a lookup, so a bag replay or a simulation works the same as a live robot.

use std::fmt;
use std::time::Duration;

/// A point in time: signed nanoseconds since the epoch of the publishers' clock.
///
/// ```
/// use frametree::Stamp;
/// let t = Stamp::from_secs_f64(1.5);
/// assert_eq!(t.as_nanos(), 1_500_000_000);
/// assert_eq!(t.to_string(), "1.500000000");
/// assert!(Stamp::from_nanos(1) < t);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Stamp(i64);

impl Stamp {
    /// The earliest representable stamp.
    pub const MIN: Stamp = Stamp(i64::MIN);
    /// The latest representable stamp.
    pub const MAX: Stamp = Stamp(i64::MAX);
    /// Stamp zero: the epoch of the clock.
    pub const ZERO: Stamp = Stamp(0);

    /// A stamp `nanos` nanoseconds after the epoch.
    pub const fn from_nanos(nanos: i64) -> Stamp {
        Stamp(nanos)
    }

    /// A stamp `secs` seconds after the epoch, rounded to the nearest nanosecond.
    ///
    /// Values beyond the `i64` range saturate to [`Stamp::MIN`] / [`Stamp::MAX`] and NaN gives
    /// [`Stamp::ZERO`]; use [`Stamp::try_from_secs_f64`] to refuse them instead.
    ///
    /// ```
    /// use frametree::Stamp;
    /// assert_eq!(Stamp::from_secs_f64(0.000_000_000_6).as_nanos(), 1);
    /// assert_eq!(Stamp::from_secs_f64(-2.0).as_nanos(), -2_000_000_000);
    /// ```
    pub fn from_secs_f64(secs: f64) -> Stamp {
        Stamp((secs * 1e9).round() as i64)
    }

    /// Like [`Stamp::from_secs_f64`], but `None` for NaN, infinities and values out of range.
    ///
    /// ```
    /// use frametree::Stamp;
    /// assert_eq!(Stamp::try_from_secs_f64(2.0), Some(Stamp::from_nanos(2_000_000_000)));
    /// assert_eq!(Stamp::try_from_secs_f64(f64::NAN), None);
    /// assert_eq!(Stamp::try_from_secs_f64(1e12), None);
    /// ```
    pub fn try_from_secs_f64(secs: f64) -> Option<Stamp> {
        let nanos = (secs * 1e9).round();
        // i64::MAX as f64 rounds up to 2^63, which is already out of range.
        (nanos.is_finite() && nanos >= i64::MIN as f64 && nanos < i64::MAX as f64)
            .then_some(Stamp(nanos as i64))
    }

    /// The stamp of the system clock now (nanoseconds since the Unix epoch).
    pub fn now() -> Stamp {
        let since_epoch =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        Stamp(i64::try_from(since_epoch.as_nanos()).unwrap_or(i64::MAX))
    }

    /// Nanoseconds since the epoch.
    pub const fn as_nanos(self) -> i64 {
        self.0
    }

    /// Seconds since the epoch (rounded to the nearest `f64`).
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }

    /// `self - d`, saturating at [`Stamp::MIN`].
    ///
    /// ```
    /// use frametree::Stamp;
    /// use std::time::Duration;
    /// assert_eq!(Stamp::from_nanos(10).saturating_sub(Duration::from_nanos(3)), Stamp::from_nanos(7));
    /// assert_eq!(Stamp::MIN.saturating_sub(Duration::from_secs(1)), Stamp::MIN);
    /// ```
    pub fn saturating_sub(self, d: Duration) -> Stamp {
        let d = i64::try_from(d.as_nanos()).unwrap_or(i64::MAX);
        Stamp(self.0.saturating_sub(d))
    }

    /// `self + d`, saturating at [`Stamp::MAX`].
    pub fn saturating_add(self, d: Duration) -> Stamp {
        let d = i64::try_from(d.as_nanos()).unwrap_or(i64::MAX);
        Stamp(self.0.saturating_add(d))
    }

    /// The signed time from `earlier` to `self`, in nanoseconds (saturating).
    pub fn nanos_since(self, earlier: Stamp) -> i64 {
        self.0.saturating_sub(earlier.0)
    }
}

impl fmt::Display for Stamp {
    /// Seconds with nine decimals: `12.000000500`, `-0.250000000`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sign = if self.0 < 0 { "-" } else { "" };
        let abs = self.0.unsigned_abs();
        write!(f, "{sign}{}.{:09}", abs / 1_000_000_000, abs % 1_000_000_000)
    }
}

/// The time a lookup asks for.
///
/// ```
/// use frametree::{At, Stamp};
/// let at: At = Stamp::from_nanos(5).into();
/// assert!(matches!(at, At::Stamp(s) if s.as_nanos() == 5));
/// assert!(matches!(At::default(), At::Latest));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum At {
    /// The latest time at which every dynamic link on the path has data: the minimum over the
    /// path's dynamic links of each one's newest stamp (tf2's "time 0"). A path of static links
    /// only resolves to [`Stamp::ZERO`].
    #[default]
    Latest,
    /// Exactly this stamp, interpolated between the samples around it.
    Stamp(Stamp),
}

impl From<Stamp> for At {
    fn from(stamp: Stamp) -> At {
        At::Stamp(stamp)
    }
}

impl fmt::Display for At {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            At::Latest => f.write_str("latest"),
            At::Stamp(s) => s.fmt(f),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_of_negative_and_fractional_stamps() {
        assert_eq!(Stamp::from_nanos(-250_000_000).to_string(), "-0.250000000");
        assert_eq!(Stamp::from_nanos(12_000_000_500).to_string(), "12.000000500");
        assert_eq!(Stamp::MIN.to_string(), "-9223372036.854775808");
    }

    #[test]
    fn from_secs_saturates_and_maps_nan_to_zero() {
        assert_eq!(Stamp::from_secs_f64(f64::INFINITY), Stamp::MAX);
        assert_eq!(Stamp::from_secs_f64(f64::NEG_INFINITY), Stamp::MIN);
        assert_eq!(Stamp::from_secs_f64(f64::NAN), Stamp::ZERO);
    }
}
