//! Odometry sources, the pure part: wheel positions read from CSV (`stamp_s,left_rad,right_rad`,
//! what real encoders give), or a simulated robot driving a commanded (v, ω) profile; both turned
//! into `odom_from_base` poses at a bounded rate.

use frametree::odometry::{DiffDrive, Odometry, OdometryError};
use frametree::{Se2, Stamp};

/// Why a CSV line was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CsvError {
    /// Not three comma-separated numbers.
    #[error("line {line}: expected `stamp_s,left_rad,right_rad`, got {text:?}")]
    Malformed {
        /// 1-based line number.
        line: usize,
        /// The line.
        text: String,
    },
    /// A stamp not after the previous one.
    #[error("line {line}: stamp {stamp} s is not after the previous one ({previous} s)")]
    NotIncreasing {
        /// 1-based line number.
        line: usize,
        /// This stamp.
        stamp: f64,
        /// The previous stamp.
        previous: f64,
    },
    /// The integrator refused the increments.
    #[error("line {line}: {error}")]
    Odometry {
        /// 1-based line number.
        line: usize,
        /// Why.
        error: OdometryError,
    },
}

/// One sample of wheel positions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelSample {
    /// When, in seconds.
    pub stamp_s: f64,
    /// Left wheel angle, radians.
    pub left: f64,
    /// Right wheel angle, radians.
    pub right: f64,
}

/// Parses one CSV line; `None` for blank lines, `#` comments and a header.
///
/// # Errors
/// [`CsvError::Malformed`].
pub fn parse_line(line_no: usize, text: &str) -> Result<Option<WheelSample>, CsvError> {
    let trimmed = text.trim();
    if trimmed.is_empty() || trimmed.starts_with('#') || (line_no == 1 && trimmed.starts_with("stamp")) {
        return Ok(None);
    }
    let malformed = || CsvError::Malformed { line: line_no, text: text.to_owned() };
    let fields: Vec<f64> = trimmed
        .split(',')
        .map(|f| f.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(malformed)?;
    match fields[..] {
        [stamp_s, left, right] => Ok(Some(WheelSample { stamp_s, left, right })),
        _ => Err(malformed()),
    }
}

/// Integrates wheel positions into poses, emitting at most `rate_hz` poses a second of input
/// time (the last sample's pose always counts when it is due).
#[derive(Debug)]
pub struct WheelFeed {
    odometry: Odometry,
    last: Option<WheelSample>,
    period_s: f64,
    next_due_s: f64,
}

impl WheelFeed {
    /// A feed for the robot `drive`, emitting at most `rate_hz` poses a second.
    pub fn new(drive: DiffDrive, rate_hz: f64) -> WheelFeed {
        WheelFeed {
            odometry: Odometry::new(drive),
            last: None,
            period_s: 1.0 / rate_hz,
            next_due_s: f64::MIN,
        }
    }

    /// Takes a sample; the pose to publish when one is due.
    ///
    /// # Errors
    /// [`CsvError::NotIncreasing`], [`CsvError::Odometry`]; the state is then unchanged.
    pub fn push(&mut self, line: usize, s: WheelSample) -> Result<Option<(Stamp, Se2)>, CsvError> {
        if let Some(last) = self.last {
            if s.stamp_s <= last.stamp_s {
                return Err(CsvError::NotIncreasing { line, stamp: s.stamp_s, previous: last.stamp_s });
            }
            self.odometry
                .update_wheels_over(s.left - last.left, s.right - last.right, s.stamp_s - last.stamp_s)
                .map_err(|error| CsvError::Odometry { line, error })?;
        }
        self.last = Some(s);
        if s.stamp_s + 1e-12 < self.next_due_s {
            return Ok(None);
        }
        self.next_due_s = s.stamp_s + self.period_s;
        Ok(Some((Stamp::from_secs_f64(s.stamp_s), self.odometry.pose())))
    }
}

/// A commanded motion for the simulated robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Profile {
    /// A constant twist.
    Constant {
        /// m/s.
        v: f64,
        /// rad/s.
        omega: f64,
    },
    /// A figure eight: circles of `radius` driven at `speed`, turning left then right.
    FigureEight {
        /// m/s.
        speed: f64,
        /// m.
        radius: f64,
    },
}

impl Profile {
    /// The commanded (v, ω) at `t` seconds.
    ///
    /// ```
    /// use frametree_daemon::feed::Profile;
    /// let eight = Profile::FigureEight { speed: 1.0, radius: 1.0 };
    /// assert_eq!(eight.twist(0.1), (1.0, 1.0));                       // first circle: left
    /// assert_eq!(eight.twist(2.0 * std::f64::consts::PI + 0.1), (1.0, -1.0)); // then right
    /// ```
    pub fn twist(&self, t: f64) -> (f64, f64) {
        match *self {
            Profile::Constant { v, omega } => (v, omega),
            Profile::FigureEight { speed, radius } => {
                let lap = std::f64::consts::TAU * radius / speed;
                let left = (t / lap).floor() as i64 % 2 == 0;
                (speed, if left { speed / radius } else { -speed / radius })
            }
        }
    }
}

/// The simulated robot: integrates the profile with exact arcs, one step per tick.
#[derive(Debug)]
pub struct Simulation {
    profile: Profile,
    odometry: Odometry,
    t: f64,
}

impl Simulation {
    /// A robot of geometry `drive` at the origin, driving `profile`.
    pub fn new(drive: DiffDrive, profile: Profile) -> Simulation {
        Simulation { profile, odometry: Odometry::new(drive), t: 0.0 }
    }

    /// Advances by `dt` seconds; the new pose. The command is the profile's at the middle of
    /// the step (so a figure eight switches turn at the tick nearest its lap).
    ///
    /// # Errors
    /// [`OdometryError::BadStep`] for a bad `dt`.
    pub fn step(&mut self, dt: f64) -> Result<Se2, OdometryError> {
        let (v, omega) = self.profile.twist(self.t + dt / 2.0);
        // The wheels are what really turns: go through them, as a real robot's odometry does.
        let drive = self.odometry.drive();
        let (left, right) = drive.wheel_speeds(v, omega);
        self.odometry.update_wheels_over(left * dt, right * dt, dt)?;
        self.t += dt;
        Ok(self.odometry.pose())
    }

    /// Seconds simulated so far.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The latest velocity estimate.
    pub fn velocity(&self) -> Option<(f64, f64)> {
        self.odometry.velocity()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drive() -> DiffDrive {
        DiffDrive::new(0.1, 0.5).unwrap()
    }

    #[test]
    fn csv_lines_parse_or_say_why_not() {
        assert_eq!(parse_line(1, "stamp_s,left_rad,right_rad"), Ok(None));
        assert_eq!(parse_line(2, "  # comment"), Ok(None));
        assert_eq!(parse_line(3, ""), Ok(None));
        assert_eq!(parse_line(4, "0.5, 1, 2"), Ok(Some(WheelSample { stamp_s: 0.5, left: 1.0, right: 2.0 })));
        for bad in ["1,2", "1,2,3,4", "a,b,c", "1,NaN,2", "1,inf,2"] {
            assert!(matches!(parse_line(5, bad), Err(CsvError::Malformed { line: 5, .. })), "{bad}");
        }
    }

    #[test]
    fn the_wheel_feed_integrates_and_decimates() {
        let mut feed = WheelFeed::new(drive(), 10.0);
        let mut published = Vec::new();
        for i in 0..=100 {
            // 100 Hz input, both wheels at 10 rad/s: 1 m/s straight
            let s = WheelSample { stamp_s: i as f64 * 0.01, left: i as f64 * 0.1, right: i as f64 * 0.1 };
            if let Some(p) = feed.push(i + 1, s).unwrap() {
                published.push(p);
            }
        }
        assert_eq!(published.len(), 11, "10 Hz out of 100 Hz over 1 s");
        let (stamp, pose) = published.last().unwrap();
        assert_eq!(*stamp, Stamp::from_secs_f64(1.0));
        assert!(pose.approx_eq(&Se2::new(1.0, 0.0, 0.0), 1e-12));
        let stale = WheelSample { stamp_s: 0.5, left: 0.0, right: 0.0 };
        assert!(matches!(feed.push(200, stale), Err(CsvError::NotIncreasing { line: 200, .. })));
    }

    #[test]
    fn the_figure_eight_comes_back_to_the_start() {
        let profile = Profile::FigureEight { speed: 0.5, radius: 1.0 };
        let mut sim = Simulation::new(drive(), profile);
        let lap = std::f64::consts::TAU * 1.0 / 0.5;
        let steps = 1000;
        let mut pose = Se2::identity();
        for _ in 0..2 * steps {
            pose = sim.step(lap / steps as f64).unwrap();
        }
        assert!(pose.approx_eq(&Se2::identity(), 1e-9), "{pose:?}");
        assert!((sim.time() - 2.0 * lap).abs() < 1e-9);
    }
}
