//! Differential-drive kinematics: wheel ticks to motion, odometry, and the
//! sampled motion model the filter predicts with.
//!
//! A differential-drive robot is described by its [`DiffDrive`] geometry.
//! Between two encoder reads each wheel rolls some distance; their mean is
//! the distance the centre travelled and their difference over the wheel
//! base is the heading change ([`Motion`]). [`Pose::advance`] integrates a
//! motion: [`Integration::Euler`] is the seed's scheme
//! (`x += d cos θ, y += d sin θ, θ += Δθ`), [`Integration::Midpoint`] uses the
//! heading half-way through the step, which is exact to second order on arcs.
//!
//! # Examples
//!
//! ```
//! use firmware::model::{DiffDrive, Integration, Odometry, Pose};
//! use firmware::hal::EncoderCounts;
//!
//! let robot = DiffDrive::default();
//! let ticks = robot.ticks_for_distance(1.0);
//! let mut odo = Odometry::new(Pose::ORIGIN);
//! odo.update(&robot, EncoderCounts { left: 0, right: 0 }, Integration::Euler);
//! odo.update(&robot, EncoderCounts { left: ticks, right: ticks }, Integration::Euler);
//! assert!((odo.pose().x - 1.0).abs() < 1e-3);
//! ```

use crate::geometry::{self, wrap};
use crate::hal::{EncoderCounts, WheelSpeeds};
use crate::math::{self, TAU};

/// A planar pose: position in metres, heading in radians from the x axis,
/// counter-clockwise, kept in `[-π, π]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Pose {
    /// x, metres.
    pub x: f32,
    /// y, metres.
    pub y: f32,
    /// Heading, radians.
    pub theta: f32,
}

impl Pose {
    /// The origin, facing +x.
    pub const ORIGIN: Pose = Pose {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
    };

    /// A pose; the heading is wrapped to `[-π, π]`.
    pub fn new(x: f32, y: f32, theta: f32) -> Self {
        Pose {
            x,
            y,
            theta: wrap(theta),
        }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }

    /// Integrates one motion from this pose.
    pub fn advance(&self, m: Motion, scheme: Integration) -> Pose {
        let heading = match scheme {
            Integration::Euler => self.theta,
            Integration::Midpoint => self.theta + 0.5 * m.heading_change_rad,
        };
        Pose {
            x: self.x + m.distance_m * math::cos(heading),
            y: self.y + m.distance_m * math::sin(heading),
            theta: wrap(self.theta + m.heading_change_rad),
        }
    }

    /// The bearing of the point `(x, y)` relative to this pose's heading,
    /// radians in `[-π, π]` ([`geometry::bearing`]).
    pub fn bearing_to(&self, x: f32, y: f32) -> f32 {
        geometry::bearing([self.x, self.y, self.theta], [x, y])
    }

    /// Euclidean distance to another pose's position, metres.
    pub fn distance_to(&self, other: &Pose) -> f32 {
        let (dx, dy) = (other.x - self.x, other.y - self.y);
        math::sqrt(dx * dx + dy * dy)
    }
}

/// How [`Pose::advance`] integrates a motion.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Integration {
    /// The seed's Euler step: translate along the heading at the start of
    /// the step, then turn.
    Euler,
    /// Translate along the heading half-way through the turn (second-order
    /// accurate on arcs).
    #[default]
    Midpoint,
}

/// The motion of the robot centre over one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Motion {
    /// Distance travelled by the centre, metres (negative backwards).
    pub distance_m: f32,
    /// Heading change, radians (counter-clockwise positive).
    pub heading_change_rad: f32,
}

impl Motion {
    /// No motion.
    pub const ZERO: Motion = Motion {
        distance_m: 0.0,
        heading_change_rad: 0.0,
    };
}

/// Why a robot description was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum ModelError {
    /// A length, limit or count is zero, negative or not finite.
    InvalidGeometry,
    /// A noise parameter is negative or not finite.
    InvalidNoise,
}

impl core::fmt::Display for ModelError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ModelError::InvalidGeometry => "robot geometry and limits must be finite and positive",
            ModelError::InvalidNoise => "motion noise must be finite and non-negative",
        })
    }
}

impl core::error::Error for ModelError {}

/// A differential-drive robot: geometry, encoder resolution and limits.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct DiffDrive {
    /// Wheel radius, metres.
    pub wheel_radius_m: f32,
    /// Distance between the wheel contact points, metres.
    pub wheel_base_m: f32,
    /// Encoder ticks per wheel revolution.
    pub ticks_per_rev: u32,
    /// Largest forward speed of the centre, m/s.
    pub max_speed_mps: f32,
    /// Largest turn rate, rad/s.
    pub max_turn_rate_rps: f32,
}

impl Default for DiffDrive {
    /// A small robot: 5 cm wheels, 30 cm track, 1024-tick encoders,
    /// 1.5 m/s and 2 rad/s.
    fn default() -> Self {
        DiffDrive {
            wheel_radius_m: 0.05,
            wheel_base_m: 0.3,
            ticks_per_rev: 1024,
            max_speed_mps: 1.5,
            max_turn_rate_rps: 2.0,
        }
    }
}

impl DiffDrive {
    /// Checks that every quantity is finite and positive.
    pub fn validate(&self) -> Result<(), ModelError> {
        let positive = |v: f32| v.is_finite() && v > 0.0;
        if positive(self.wheel_radius_m)
            && positive(self.wheel_base_m)
            && self.ticks_per_rev > 0
            && positive(self.max_speed_mps)
            && positive(self.max_turn_rate_rps)
        {
            Ok(())
        } else {
            Err(ModelError::InvalidGeometry)
        }
    }

    /// Rim distance per encoder tick, metres.
    pub fn metres_per_tick(&self) -> f32 {
        TAU * self.wheel_radius_m / self.ticks_per_rev as f32
    }

    /// The (rounded) tick count for a rim distance.
    pub fn ticks_for_distance(&self, distance_m: f32) -> i32 {
        libm::roundf(distance_m / self.metres_per_tick()) as i32
    }

    /// The centre's motion for wheel tick increments.
    pub fn ticks_to_motion(&self, left_ticks: i32, right_ticks: i32) -> Motion {
        let k = self.metres_per_tick();
        self.wheels_to_motion(left_ticks as f32 * k, right_ticks as f32 * k)
    }

    /// The centre's motion for wheel rim distances.
    pub fn wheels_to_motion(&self, left_m: f32, right_m: f32) -> Motion {
        Motion {
            distance_m: 0.5 * (left_m + right_m),
            heading_change_rad: (right_m - left_m) / self.wheel_base_m,
        }
    }

    /// Clamps a body command to the speed and turn-rate limits.
    pub fn limit(&self, cmd: BodyCommand) -> BodyCommand {
        BodyCommand {
            speed_mps: clamp(cmd.speed_mps, self.max_speed_mps),
            turn_rate_rps: clamp(cmd.turn_rate_rps, self.max_turn_rate_rps),
        }
    }

    /// Wheel speeds that realise a body command (after [`Self::limit`]).
    pub fn wheel_speeds(&self, cmd: BodyCommand) -> WheelSpeeds {
        let cmd = self.limit(cmd);
        let half = 0.5 * self.wheel_base_m * cmd.turn_rate_rps;
        WheelSpeeds {
            left_mps: cmd.speed_mps - half,
            right_mps: cmd.speed_mps + half,
        }
    }
}

fn clamp(v: f32, limit: f32) -> f32 {
    if v.is_nan() {
        0.0
    } else {
        v.clamp(-limit, limit)
    }
}

/// A body-frame velocity command.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct BodyCommand {
    /// Forward speed of the centre, m/s.
    pub speed_mps: f32,
    /// Turn rate, rad/s (counter-clockwise positive).
    pub turn_rate_rps: f32,
}

impl BodyCommand {
    /// Stand still.
    pub const STOP: BodyCommand = BodyCommand {
        speed_mps: 0.0,
        turn_rate_rps: 0.0,
    };
}

/// Dead reckoning from cumulative encoder counts.
#[derive(Clone, Copy, Debug)]
pub struct Odometry {
    pose: Pose,
    last: Option<EncoderCounts>,
}

impl Odometry {
    /// Odometry starting at `start`; the first [`Self::update`] only records
    /// the counts.
    pub const fn new(start: Pose) -> Self {
        Odometry {
            pose: start,
            last: None,
        }
    }

    /// Takes new cumulative counts, integrates the motion since the last
    /// counts and returns it.
    ///
    /// Differences use wrapping arithmetic, so a counter that wraps between
    /// two reads gives the right increment.
    pub fn update(
        &mut self,
        robot: &DiffDrive,
        counts: EncoderCounts,
        scheme: Integration,
    ) -> Motion {
        let motion = match self.last {
            Some(prev) => robot.ticks_to_motion(
                counts.left.wrapping_sub(prev.left),
                counts.right.wrapping_sub(prev.right),
            ),
            None => Motion::ZERO,
        };
        self.last = Some(counts);
        self.pose = self.pose.advance(motion, scheme);
        motion
    }

    /// The dead-reckoned pose.
    pub fn pose(&self) -> Pose {
        self.pose
    }
}

/// Noise of the sampled odometry motion model (Thrun et al., *Probabilistic
/// Robotics*, table 5.6, in distance/turn form).
///
/// For a measured motion `(d, Δθ)` the filter draws
/// `d' = d + N(0, σ_d)` and `Δθ' = Δθ + N(0, σ_θ)` with
/// `σ_d = floor_d + d_per_d·|d| + d_per_rad·|Δθ|` and
/// `σ_θ = floor_θ + rad_per_rad·|Δθ| + rad_per_m·|d|`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct MotionNoise {
    /// Distance noise per metre travelled (m/m).
    pub d_per_m: f32,
    /// Distance noise per radian turned (m/rad).
    pub d_per_rad: f32,
    /// Turn noise per radian turned (rad/rad).
    pub rad_per_rad: f32,
    /// Turn noise per metre travelled (rad/m).
    pub rad_per_m: f32,
    /// Distance noise every step, even standing still (m).
    pub floor_m: f32,
    /// Turn noise every step, even standing still (rad).
    pub floor_rad: f32,
}

impl Default for MotionNoise {
    /// What host-sim's default world implies (2 % wheel slip on a 0.3 m
    /// track, 0.5-tick miscounts), by [`MotionNoise::from_encoder_model`]:
    /// 0.0142 m/m, 0.00213 m/rad, 0.0142 rad/rad, 0.0943 rad/m and floors
    /// of 0.11 mm and 0.72 mrad, each rounded up, the distance floor doubled
    /// to cover the counts' rounding (which that model leaves out).
    /// host-sim's test holds them at least as wide as the model in every
    /// term. (They were 0.02, 0.005, 0.03, 0.12, 2 mm and 1 mrad, wider on
    /// purpose so the particles kept their diversity; with the estimate
    /// refined once the cloud is concentrated, the noise the refinement
    /// predicts with has to be the real one, and at the model's values the
    /// default scenario's position error went from 1.6 to 1.4 times the
    /// bound before the refinement, to 0.9 with it: docs/ACCURACY.md.)
    fn default() -> Self {
        MotionNoise {
            d_per_m: 0.0142,
            d_per_rad: 0.00213,
            rad_per_rad: 0.0142,
            rad_per_m: 0.0943,
            floor_m: 0.0002,
            floor_rad: 0.00073,
        }
    }
}

impl MotionNoise {
    /// Checks that every parameter is finite and non-negative.
    pub fn validate(&self) -> Result<(), ModelError> {
        let ok = [
            self.d_per_m,
            self.d_per_rad,
            self.rad_per_rad,
            self.rad_per_m,
            self.floor_m,
            self.floor_rad,
        ]
        .iter()
        .all(|v| v.is_finite() && *v >= 0.0);
        if ok {
            Ok(())
        } else {
            Err(ModelError::InvalidNoise)
        }
    }

    /// The standard deviations `(σ_d, σ_θ)` for a measured motion.
    pub fn sigmas(&self, m: Motion) -> (f32, f32) {
        let d = math::abs(m.distance_m);
        let r = math::abs(m.heading_change_rad);
        (
            self.floor_m + self.d_per_m * d + self.d_per_rad * r,
            self.floor_rad + self.rad_per_rad * r + self.rad_per_m * d,
        )
    }

    /// The noise an encoder and slip model implies, in this linear form:
    /// each wheel's ground travel `g` differs from what its encoder counted
    /// by slip (standard deviation `slip_sigma · |g|`) and a miscount of
    /// `tick_sigma` ticks, independently per wheel and step (the model of
    /// host-sim's world; its `pcrb` module derives it). Through
    /// `d = (g_L + g_R)/2`, `Δθ = (g_R − g_L)/b` that gives
    /// `σ_d = √((s d)² + (m n)²)/√2` for a straight step (`s` the slip σ,
    /// `m` metres per tick, `n` the miscount σ) and `σ_θ = √2 · √((s d)² +
    /// (m n)²)/b`; the linear form `floor + k·|d|` bounds each from above.
    /// A pure turn of `Δθ` rolls each wheel `bΔθ/2`, which gives the
    /// per-radian terms the same way.
    ///
    /// [`MotionNoise::default`] is wider than this on purpose (see there).
    pub fn from_encoder_model(robot: &DiffDrive, tick_sigma: f32, slip_sigma: f32) -> MotionNoise {
        let r2 = core::f32::consts::SQRT_2;
        let b = robot.wheel_base_m;
        let tick_m = robot.metres_per_tick() * tick_sigma;
        MotionNoise {
            d_per_m: slip_sigma / r2,
            d_per_rad: 0.5 * b * slip_sigma / r2,
            rad_per_rad: slip_sigma / r2,
            rad_per_m: r2 * slip_sigma / b,
            floor_m: tick_m / r2,
            floor_rad: r2 * tick_m / b,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drive(robot: &DiffDrive, steps: usize, left: f32, right: f32, scheme: Integration) -> Pose {
        // Feed exact fractional rim distances through the motion function,
        // as an ideal encoder of infinite resolution would.
        let mut pose = Pose::ORIGIN;
        for _ in 0..steps {
            pose = pose.advance(robot.wheels_to_motion(left, right), scheme);
        }
        pose
    }

    #[test]
    fn straight_line_integrates_exactly() {
        let robot = DiffDrive::default();
        for scheme in [Integration::Euler, Integration::Midpoint] {
            let p = drive(&robot, 100, 0.01, 0.01, scheme);
            assert!((p.x - 1.0).abs() < 1e-5, "{scheme:?}: {p:?}");
            assert_eq!(p.y, 0.0);
            assert_eq!(p.theta, 0.0);
        }
    }

    #[test]
    fn full_circle_returns_to_start() {
        // Radius 1 m circle at 1 m/s, in 1000 steps: wheels at r ∓ b/2.
        let robot = DiffDrive::default();
        let n = 1000;
        let arc = TAU / n as f32; // radians per step, radius 1
        let left = arc * (1.0 - robot.wheel_base_m / 2.0);
        let right = arc * (1.0 + robot.wheel_base_m / 2.0);
        let mid = drive(&robot, n, left, right, Integration::Midpoint);
        assert!(mid.x.abs() < 1e-3 && mid.y.abs() < 1e-3, "{mid:?}");
        assert!(mid.theta.abs() < 1e-3, "{mid:?}");
        // Euler drifts outward by O(step); it still closes within 1 cm here.
        let eul = drive(&robot, n, left, right, Integration::Euler);
        assert!(eul.x.abs() < 1e-2 && eul.y.abs() < 1e-2, "{eul:?}");
        // And midpoint is the better of the two.
        assert!(mid.x.hypot(mid.y) < eul.x.hypot(eul.y));
        // Half way round we are at (0, 2) facing -x.
        let half = drive(&robot, n / 2, left, right, Integration::Midpoint);
        assert!(
            half.x.abs() < 1e-3 && (half.y - 2.0).abs() < 1e-3,
            "{half:?}"
        );
        assert!((half.theta.abs() - core::f32::consts::PI).abs() < 1e-3);
    }

    #[test]
    fn odometry_handles_counter_wrap() {
        let robot = DiffDrive::default();
        let mut odo = Odometry::new(Pose::ORIGIN);
        let start = EncoderCounts {
            left: i32::MAX - 5,
            right: i32::MAX - 5,
        };
        odo.update(&robot, start, Integration::Euler);
        let wrapped = EncoderCounts {
            left: start.left.wrapping_add(100),
            right: start.right.wrapping_add(100),
        };
        let m = odo.update(&robot, wrapped, Integration::Euler);
        assert!((m.distance_m - 100.0 * robot.metres_per_tick()).abs() < 1e-6);
        assert_eq!(m.heading_change_rad, 0.0);
    }

    #[test]
    fn wheel_speeds_respect_limits() {
        let robot = DiffDrive::default();
        let w = robot.wheel_speeds(BodyCommand {
            speed_mps: 10.0,
            turn_rate_rps: -10.0,
        });
        let back = robot.wheels_to_motion(w.left_mps, w.right_mps);
        assert!((back.distance_m - robot.max_speed_mps).abs() < 1e-6);
        assert!((back.heading_change_rad + robot.max_turn_rate_rps).abs() < 1e-5);
        let stop = robot.wheel_speeds(BodyCommand {
            speed_mps: f32::NAN,
            turn_rate_rps: 0.0,
        });
        assert_eq!(stop, WheelSpeeds::STOP);
    }

    #[test]
    fn validation_rejects_bad_geometry() {
        let mut r = DiffDrive::default();
        assert!(r.validate().is_ok());
        r.wheel_base_m = 0.0;
        assert_eq!(r.validate(), Err(ModelError::InvalidGeometry));
        let n = MotionNoise {
            d_per_m: f32::NAN,
            ..MotionNoise::default()
        };
        assert_eq!(n.validate(), Err(ModelError::InvalidNoise));
    }
}
