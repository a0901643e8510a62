//! Differential-drive odometry: the kinematics of a two-wheeled robot ([`DiffDrive`]) and an
//! integrator ([`Odometry`]) that turns wheel motion into the pose `odom_from_base`.
//!
//! With wheel radius r and wheel base L (the distance between the wheels):
//! `v = r/2 (φ̇R + φ̇L)`, `ω = r/L (φ̇R − φ̇L)`, and back, `φ̇R = ωL/(2r) + v/r`,
//! `φ̇L = −ωL/(2r) + v/r`; the body moves by `ẋ = v cos θ`, `ẏ = v sin θ`, `θ̇ = ω`.
//!
//! Integration is exact for a constant twist over a step of any length: the robot drives the
//! arc `odom_from_base · exp(Δs, 0, Δθ)` of the SE(2) exponential, the chord `Δs·sinc(Δθ/2)`
//! along the heading `θ + Δθ/2`. There is no small-angle branch or threshold (ROS's
//! diff_drive_controller switches between Runge–Kutta 2 and the arc): `sin(x)/x` is exact in
//! floating point for every `x ≠ 0`, and 1 at 0.
//!
//! ```
//! use frametree::odometry::{DiffDrive, Odometry};
//! use frametree::Se2;
//! use std::f64::consts::PI;
//! let mut odometry = Odometry::new(DiffDrive::new(0.1, 0.5)?);
//! // the right wheel turns 5π/2 rad, the left stands: a quarter circle of radius L/2
//! odometry.update_wheels(0.0, 5.0 * PI / 2.0)?;
//! assert!(odometry.pose().approx_eq(&Se2::new(0.25, 0.25, PI / 2.0), 1e-12));
//! # Ok::<(), frametree::odometry::OdometryError>(())
//! ```

use nalgebra::Vector3;

use crate::se2::Se2;

/// Why an odometry input was refused. A refused input leaves the pose unchanged.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum OdometryError {
    /// A wheel radius or wheel base that is not a positive finite number.
    #[error("the {what} must be a positive finite number of metres, not {value}")]
    BadGeometry {
        /// `wheel radius` or `wheel base`.
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// A wheel increment, a velocity or a pose that is NaN or infinite.
    #[error("the {what} is not a finite number ({value})")]
    NonFinite {
        /// What it is.
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// A time step that is not positive and finite.
    #[error("the time step must be a positive finite number of seconds, not {dt}")]
    BadStep {
        /// The step given.
        dt: f64,
    },
    /// Encoder settings that cannot work.
    #[error("encoders need a positive number of ticks per revolution and a counter of 2 to 64 bits")]
    BadEncoder,
}

/// The geometry of a differential-drive robot. `Copy`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiffDrive {
    wheel_radius: f64,
    wheel_base: f64,
}

fn finite(what: &'static str, value: f64) -> Result<f64, OdometryError> {
    if value.is_finite() { Ok(value) } else { Err(OdometryError::NonFinite { what, value }) }
}

impl DiffDrive {
    /// A robot with wheels of radius `wheel_radius` set `wheel_base` apart (metres).
    ///
    /// # Errors
    /// [`OdometryError::BadGeometry`] unless both are positive and finite.
    pub fn new(wheel_radius: f64, wheel_base: f64) -> Result<DiffDrive, OdometryError> {
        for (what, value) in [("wheel radius", wheel_radius), ("wheel base", wheel_base)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(OdometryError::BadGeometry { what, value });
            }
        }
        Ok(DiffDrive { wheel_radius, wheel_base })
    }

    /// The wheel radius r.
    pub fn wheel_radius(&self) -> f64 {
        self.wheel_radius
    }

    /// The wheel base L.
    pub fn wheel_base(&self) -> f64 {
        self.wheel_base
    }

    /// The wheel rates `(φ̇L, φ̇R)` in rad/s that drive the body twist `(v, ω)`.
    ///
    /// ```
    /// use frametree::odometry::DiffDrive;
    /// let drive = DiffDrive::new(0.1, 0.5)?;
    /// let (left, right) = drive.wheel_speeds(1.0, 2.0);
    /// assert_eq!((left, right), (5.0, 15.0));
    /// # Ok::<(), frametree::odometry::OdometryError>(())
    /// ```
    pub fn wheel_speeds(&self, v: f64, omega: f64) -> (f64, f64) {
        let (r, l) = (self.wheel_radius, self.wheel_base);
        let turn = omega * l / (2.0 * r);
        (v / r - turn, v / r + turn)
    }

    /// The body twist `(v, ω)` of the wheel rates `(φ̇L, φ̇R)`.
    ///
    /// ```
    /// use frametree::odometry::DiffDrive;
    /// let drive = DiffDrive::new(0.1, 0.5)?;
    /// assert_eq!(drive.body_velocity(5.0, 15.0), (1.0, 2.0));
    /// # Ok::<(), frametree::odometry::OdometryError>(())
    /// ```
    pub fn body_velocity(&self, left: f64, right: f64) -> (f64, f64) {
        let r = self.wheel_radius;
        (r / 2.0 * (right + left), r / self.wheel_base * (right - left))
    }
}

/// Wheel encoders: how many ticks a revolution and how wide the counters are, so that a counter
/// wrapping around is read as the small step it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Encoders {
    ticks_per_revolution: u64,
    counter_bits: u32,
}

impl Encoders {
    /// Encoders of `ticks_per_revolution` ticks with `counter_bits`-bit counters (2 to 64).
    ///
    /// # Errors
    /// [`OdometryError::BadEncoder`].
    pub fn new(ticks_per_revolution: u64, counter_bits: u32) -> Result<Encoders, OdometryError> {
        if ticks_per_revolution == 0 || !(2..=64).contains(&counter_bits) {
            return Err(OdometryError::BadEncoder);
        }
        Ok(Encoders { ticks_per_revolution, counter_bits })
    }

    /// The signed step from counter reading `from` to `to`, the shorter way round the counter.
    ///
    /// ```
    /// use frametree::odometry::Encoders;
    /// let e = Encoders::new(1024, 16)?;
    /// assert_eq!(e.step(65_530, 4), 10);   // wrapped forwards
    /// assert_eq!(e.step(4, 65_530), -10);  // and backwards
    /// # Ok::<(), frametree::odometry::OdometryError>(())
    /// ```
    pub fn step(&self, from: u64, to: u64) -> i64 {
        let bits = self.counter_bits;
        let mask = if bits == 64 { u64::MAX } else { (1u64 << bits) - 1 };
        let raw = to.wrapping_sub(from) & mask;
        // Shift the difference into the top bits, then back, to sign-extend it.
        ((raw << (64 - bits)) as i64) >> (64 - bits)
    }

    /// The wheel angle, in radians, of `ticks` ticks.
    pub fn radians(&self, ticks: i64) -> f64 {
        ticks as f64 * std::f64::consts::TAU / self.ticks_per_revolution as f64
    }
}

/// Integrates wheel motion into `odom_from_base`.
///
/// A robot on an arc (0.5 m/s, 0.3 rad/s) publishing its odometry at 100 Hz into a buffer: a
/// velocity lookup gives back the twist, in the robot's own axes.
///
/// ```
/// use frametree::odometry::{DiffDrive, Odometry};
/// use frametree::{At, Buffer, Stamp, StampedTransform, TransformSource, VelocityQuery};
/// use std::time::Duration;
/// let (buffer, mut odometry) = (Buffer::new(), Odometry::new(DiffDrive::new(0.05, 0.4)?));
/// for i in 1..=100 {
///     odometry.integrate(0.5, 0.3, 0.01)?;
///     let stamp = Stamp::from_nanos(i * 10_000_000);
///     buffer.insert(StampedTransform::new("odom", "base_link", stamp, odometry.pose()))?;
/// }
/// let at = At::Stamp(Stamp::from_nanos(500_000_000));
/// let query = VelocityQuery::new("base_link", "odom", at, Duration::from_millis(100)).reference("base_link");
/// let v = buffer.lookup_velocity_with(&query)?.velocity;
/// assert!((v.vx - 0.5).abs() < 1e-3 && v.vy.abs() < 1e-9 && (v.omega - 0.3).abs() < 1e-9);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Debug)]
pub struct Odometry {
    drive: DiffDrive,
    pose: Se2,
    velocity: Option<(f64, f64)>,
    ticks: Option<(u64, u64)>,
}

impl Odometry {
    /// An integrator at the origin.
    pub fn new(drive: DiffDrive) -> Odometry {
        Odometry { drive, pose: Se2::identity(), velocity: None, ticks: None }
    }

    /// The robot's geometry.
    pub fn drive(&self) -> DiffDrive {
        self.drive
    }

    /// `odom_from_base`: the pose of the robot in the odometry frame.
    pub fn pose(&self) -> Se2 {
        self.pose
    }

    /// The body twist `(v, ω)` of the latest step, when its duration is known
    /// ([`Odometry::integrate`], [`Odometry::update_wheels_over`]).
    pub fn velocity(&self) -> Option<(f64, f64)> {
        self.velocity
    }

    /// Starts again from `pose` (and forgets the encoder readings).
    ///
    /// # Errors
    /// [`OdometryError::NonFinite`] for a pose with a NaN or infinite number.
    pub fn reset(&mut self, pose: Se2) -> Result<(), OdometryError> {
        if !pose.is_finite() {
            return Err(OdometryError::NonFinite { what: "pose", value: f64::NAN });
        }
        self.pose = pose;
        self.velocity = None;
        self.ticks = None;
        Ok(())
    }

    /// The wheels turned by `d_left` and `d_right` radians (at a constant rate).
    ///
    /// # Errors
    /// [`OdometryError::NonFinite`]; the pose is then unchanged.
    pub fn update_wheels(&mut self, d_left: f64, d_right: f64) -> Result<(), OdometryError> {
        let (d_left, d_right) =
            (finite("left wheel increment", d_left)?, finite("right wheel increment", d_right)?);
        let (ds, dtheta) = self.drive.body_velocity(d_left, d_right);
        self.step(ds, dtheta);
        self.velocity = None;
        Ok(())
    }

    /// As [`Odometry::update_wheels`], over `dt` seconds, which also estimates the velocity.
    ///
    /// # Errors
    /// [`OdometryError::NonFinite`], [`OdometryError::BadStep`]; the pose is then unchanged.
    pub fn update_wheels_over(&mut self, d_left: f64, d_right: f64, dt: f64) -> Result<(), OdometryError> {
        let dt = positive_step(dt)?;
        self.update_wheels(d_left, d_right)?;
        let (ds, dtheta) = self.drive.body_velocity(d_left, d_right);
        self.velocity = Some((ds / dt, dtheta / dt));
        Ok(())
    }

    /// New encoder counter readings; the first reading only sets the reference.
    ///
    /// # Errors
    /// As [`Odometry::update_wheels`].
    pub fn update_ticks(&mut self, encoders: &Encoders, left: u64, right: u64) -> Result<(), OdometryError> {
        let Some((last_left, last_right)) = self.ticks.replace((left, right)) else { return Ok(()) };
        let d_left = encoders.radians(encoders.step(last_left, left));
        let d_right = encoders.radians(encoders.step(last_right, right));
        self.update_wheels(d_left, d_right)
    }

    /// One step of `dt` seconds at the constant body twist `(v, ω)`.
    ///
    /// ```
    /// use frametree::odometry::{DiffDrive, Odometry};
    /// use frametree::Se2;
    /// use std::f64::consts::PI;
    /// let mut o = Odometry::new(DiffDrive::new(0.1, 0.5)?);
    /// o.integrate(1.0, PI, 1.0)?; // half a circle of radius 1/π
    /// assert!(o.pose().approx_eq(&Se2::new(0.0, 2.0 / PI, PI), 1e-12));
    /// # Ok::<(), frametree::odometry::OdometryError>(())
    /// ```
    ///
    /// # Errors
    /// [`OdometryError::NonFinite`], [`OdometryError::BadStep`]; the pose is then unchanged.
    pub fn integrate(&mut self, v: f64, omega: f64, dt: f64) -> Result<(), OdometryError> {
        let (v, omega) = (finite("linear velocity", v)?, finite("angular velocity", omega)?);
        let dt = positive_step(dt)?;
        self.step(v * dt, omega * dt);
        self.velocity = Some((v, omega));
        Ok(())
    }

    /// Drives the arc of length `ds` turning by `dtheta`: exact for a constant twist.
    fn step(&mut self, ds: f64, dtheta: f64) {
        let next = self.pose * Se2::exp(Vector3::new(ds, 0.0, dtheta));
        // Finite inputs can still overflow (1e308 m): keep the last good pose then.
        if next.is_finite() {
            self.pose = next;
        }
    }
}

fn positive_step(dt: f64) -> Result<f64, OdometryError> {
    if dt.is_finite() && dt > 0.0 { Ok(dt) } else { Err(OdometryError::BadStep { dt }) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_inputs_change_nothing() {
        assert!(matches!(
            DiffDrive::new(0.0, 1.0),
            Err(OdometryError::BadGeometry { what: "wheel radius", .. })
        ));
        assert!(DiffDrive::new(0.1, f64::NAN).is_err());
        assert!(DiffDrive::new(-0.1, 0.5).is_err());
        let mut o = Odometry::new(DiffDrive::new(0.1, 0.5).unwrap());
        o.integrate(1.0, 0.5, 0.1).unwrap();
        let before = o.pose();
        assert!(o.update_wheels(f64::NAN, 1.0).is_err());
        assert!(o.integrate(1.0, 0.0, 0.0).is_err());
        assert!(o.integrate(1.0, 0.0, -1.0).is_err());
        assert!(o.integrate(f64::INFINITY, 0.0, 1.0).is_err());
        assert!(o.update_wheels_over(1.0, 1.0, f64::NAN).is_err());
        assert!(o.reset(Se2::new(f64::NAN, 0.0, 0.0)).is_err());
        assert_eq!(o.pose(), before);
        assert!(
            Encoders::new(0, 16).is_err()
                && Encoders::new(100, 1).is_err()
                && Encoders::new(100, 65).is_err()
        );
    }

    #[test]
    fn ticks_wrap_around_the_counter() {
        let e = Encoders::new(1000, 16).unwrap();
        let mut o = Odometry::new(DiffDrive::new(0.1, 0.5).unwrap());
        o.update_ticks(&e, 65_000, 65_000).unwrap();
        assert_eq!(o.pose(), Se2::identity(), "the first reading is the reference");
        o.update_ticks(&e, 464, 464).unwrap(); // +1000 ticks each: one revolution, wrapped
        assert!(o.pose().approx_eq(&Se2::new(0.2 * std::f64::consts::PI, 0.0, 0.0), 1e-12));
        assert_eq!(Encoders::new(10, 64).unwrap().step(u64::MAX, 1), 2);
    }

    #[test]
    fn velocity_is_known_only_with_a_duration() {
        let mut o = Odometry::new(DiffDrive::new(0.1, 0.5).unwrap());
        o.update_wheels(1.0, 1.0).unwrap();
        assert_eq!(o.velocity(), None);
        o.update_wheels_over(1.0, 3.0, 0.5).unwrap();
        assert_eq!(o.velocity(), Some((0.4, 0.8)));
        o.integrate(0.3, -0.2, 0.1).unwrap();
        assert_eq!(o.velocity(), Some((0.3, -0.2)));
    }
}
