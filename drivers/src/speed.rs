//! Closed-loop wheel speeds: a PI controller per wheel on the encoder rate.
//!
//! The core commands wheel rim speeds ([`WheelSpeeds`], m/s) ten times a
//! second; a DC gearmotor does not hold a speed from a fixed duty (load,
//! battery sag, friction), so a [`SpeedLoop`] closes the loop at a faster
//! fixed rate (a timer interrupt, [`SpeedLoopConfig::rate_hz`]): each tick
//! it reads the cumulative encoder counts, turns the tick change into a
//! measured speed, and sets each motor's duty from its [`WheelPi`]:
//!
//! ```text
//! duty = ff(target) + kp · e + ∫ ki · e dt      e = reference − measured
//! ff(v) = sign(v) · (ff_offset + ff_slope · |v|)   (0 for a stopped wheel)
//! reference: the target through a first-order lag of reference_time_constant_s
//! ```
//!
//! - **Feed-forward** from a measured duty-to-speed line: `ff_slope` is
//!   duty per m/s (drive a few duties on the bench, read the encoders, fit a
//!   line), `ff_offset` the duty where the wheel starts turning (the
//!   motor's dead band). The PI terms only correct what the line gets wrong,
//!   so the loop is fast with small gains.
//! - **A reference model** (two degrees of freedom): the feed-forward
//!   drives the motor with the new set-point at once, and the PI compares
//!   the measured speed with the set-point through a lag as long as the
//!   motor's own (`reference_time_constant_s`), i.e. with what the motor
//!   can do. Without it the integral charges during every rise (the
//!   measured speed lags the target although the feed-forward is right) and
//!   the wheel overshoots; with it a step settles in about the motor's time
//!   constant with no overshoot, and the PI's whole effort goes to load,
//!   battery and friction.
//! - **Saturation**: the duty is clamped to `±max_duty`.
//! - **Anti-windup** by conditional integration: while the output is
//!   saturated, the integral only takes steps that move the output back
//!   inside; it is also clamped to `±max_duty`. A stall or a set-point
//!   beyond the motor's reach cannot wind it up.
//! - **Stop**: a set-point of at most `stop_below_mps` (or NaN) gives duty 0
//!   and clears the integral, so a stopped robot does not creep.
//!
//! Time and measurements are passed in: [`SpeedLoop::update`] is a pure
//! function of the counts, so the host simulator runs the same loop on its
//! simulated encoders that the board runs in its timer interrupt
//! ([`SpeedLoop::run`], generic over the core's [`WheelEncoders`] and a
//! [`DutyMotors`] output).
//!
//! # Examples
//!
//! ```
//! use firmware::hal::{EncoderCounts, WheelSpeeds};
//! use robot_drivers::speed::{SpeedGains, SpeedLoop, SpeedLoopConfig};
//!
//! let config = SpeedLoopConfig {
//!     rate_hz: 100.0,
//!     metres_per_tick: 0.001,
//!     gains: SpeedGains { kp: 0.5, ki: 5.0, ff_slope: 1.0, ff_offset: 0.1, max_duty: 1.0 },
//!     stop_below_mps: 0.005,
//!     speed_filter: 1.0,
//!     reference_time_constant_s: 0.05,
//! };
//! let mut lp = SpeedLoop::new(config).unwrap();
//! lp.update(EncoderCounts { left: 0, right: 0 }); // first tick: the reference
//! lp.set_targets(WheelSpeeds { left_mps: 0.5, right_mps: 0.0 });
//! // The left wheel is still: feed-forward 0.1 + 0.5 plus the PI's push.
//! let d = lp.update(EncoderCounts { left: 0, right: 0 });
//! assert!(d.left > 0.6 && d.right == 0.0);
//! ```

use firmware::hal::{self, EncoderCounts, ErrorType, WheelEncoders, WheelSpeeds};

/// The gains and limits of one wheel's controller (the same for both).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SpeedGains {
    /// Proportional gain, duty per m/s of error.
    pub kp: f32,
    /// Integral gain, duty per m/s of error per second.
    pub ki: f32,
    /// Feed-forward slope: duty per m/s of set-point (the inverse of the
    /// measured speed-per-duty slope above the dead band).
    pub ff_slope: f32,
    /// Feed-forward offset: the duty at which the wheel starts to turn.
    pub ff_offset: f32,
    /// Output saturation: the largest duty magnitude, in `(0, 1]`.
    pub max_duty: f32,
}

/// A speed loop's configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SpeedLoopConfig {
    /// How often [`SpeedLoop::update`] is called, Hz.
    pub rate_hz: f32,
    /// Rim travel per encoder tick, metres (`DiffDrive::metres_per_tick`).
    pub metres_per_tick: f32,
    /// The controller.
    pub gains: SpeedGains,
    /// Set-points of at most this magnitude stop the wheel, m/s.
    pub stop_below_mps: f32,
    /// Weight of a new speed sample in the measured speed's low-pass, in
    /// `(0, 1]` (1: no filtering). One tick of quantisation is
    /// `metres_per_tick · rate_hz` m/s, which the filter smooths.
    pub speed_filter: f32,
    /// Time constant of the reference model the PI tracks, s (about the
    /// motor's own; 0: the PI tracks the set-point itself).
    pub reference_time_constant_s: f32,
}

/// Why a [`SpeedLoopConfig`] was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum SpeedConfigError {
    /// `rate_hz` is not finite and positive.
    Rate,
    /// `metres_per_tick` is not finite and positive.
    MetresPerTick,
    /// A gain is negative or not finite.
    Gain,
    /// `max_duty` is not in `(0, 1]`, or `ff_offset` not in `[0, max_duty)`.
    Limit,
    /// `stop_below_mps` is negative or not finite.
    Stop,
    /// `speed_filter` is not in `(0, 1]`.
    Filter,
    /// `reference_time_constant_s` is negative or not finite.
    Reference,
}

impl core::fmt::Display for SpeedConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            SpeedConfigError::Rate => "rate_hz must be finite and positive",
            SpeedConfigError::MetresPerTick => "metres_per_tick must be finite and positive",
            SpeedConfigError::Gain => "kp, ki and ff_slope must be finite and non-negative",
            SpeedConfigError::Limit => "max_duty must be in (0, 1] and ff_offset in [0, max_duty)",
            SpeedConfigError::Stop => "stop_below_mps must be finite and non-negative",
            SpeedConfigError::Filter => "speed_filter must be in (0, 1]",
            SpeedConfigError::Reference => {
                "reference_time_constant_s must be finite and non-negative"
            }
        })
    }
}

impl SpeedLoopConfig {
    /// Checks the configuration.
    pub fn validate(&self) -> Result<(), SpeedConfigError> {
        let pos = |v: f32| v.is_finite() && v > 0.0;
        let nonneg = |v: f32| v.is_finite() && v >= 0.0;
        let g = &self.gains;
        if !pos(self.rate_hz) {
            return Err(SpeedConfigError::Rate);
        }
        if !pos(self.metres_per_tick) {
            return Err(SpeedConfigError::MetresPerTick);
        }
        if !(nonneg(g.kp) && nonneg(g.ki) && nonneg(g.ff_slope)) {
            return Err(SpeedConfigError::Gain);
        }
        if !(pos(g.max_duty)
            && g.max_duty <= 1.0
            && nonneg(g.ff_offset)
            && g.ff_offset < g.max_duty)
        {
            return Err(SpeedConfigError::Limit);
        }
        if !nonneg(self.stop_below_mps) {
            return Err(SpeedConfigError::Stop);
        }
        if !(pos(self.speed_filter) && self.speed_filter <= 1.0) {
            return Err(SpeedConfigError::Filter);
        }
        if !nonneg(self.reference_time_constant_s) {
            return Err(SpeedConfigError::Reference);
        }
        Ok(())
    }
}

/// One wheel's PI controller with feed-forward, saturation and
/// anti-windup (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct WheelPi {
    gains: SpeedGains,
    stop_below_mps: f32,
    integral: f32,
    saturated: bool,
}

impl WheelPi {
    /// A controller at rest (integral 0).
    pub fn new(gains: SpeedGains, stop_below_mps: f32) -> Self {
        WheelPi {
            gains,
            stop_below_mps,
            integral: 0.0,
            saturated: false,
        }
    }

    /// The integral term, duty.
    pub fn integral(&self) -> f32 {
        self.integral
    }

    /// Whether the last output was clamped to `±max_duty`.
    pub fn is_saturated(&self) -> bool {
        self.saturated
    }

    /// Clears the integral.
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.saturated = false;
    }

    /// The feed-forward duty of a set-point (0 for a stop).
    pub fn feed_forward(&self, target_mps: f32) -> f32 {
        let g = &self.gains;
        let mag = abs(target_mps);
        if mag.is_nan() || mag <= self.stop_below_mps {
            return 0.0;
        }
        let ff = (g.ff_offset + g.ff_slope * mag).min(g.max_duty);
        if target_mps > 0.0 {
            ff
        } else {
            -ff
        }
    }

    /// One control period of `dt_s`: the signed duty in
    /// `[-max_duty, max_duty]` for the set-point and the measured speed.
    /// A stop set-point (or a non-finite input) gives 0 and clears the
    /// integral.
    pub fn update(&mut self, target_mps: f32, measured_mps: f32, dt_s: f32) -> f32 {
        self.update_with_reference(target_mps, target_mps, measured_mps, dt_s)
    }

    /// [`Self::update`] with the error taken from `reference_mps` (the
    /// target through the reference model) rather than the target; the
    /// feed-forward and the stop still follow the target.
    pub fn update_with_reference(
        &mut self,
        target_mps: f32,
        reference_mps: f32,
        measured_mps: f32,
        dt_s: f32,
    ) -> f32 {
        let g = self.gains;
        if !(target_mps.is_finite()
            && reference_mps.is_finite()
            && measured_mps.is_finite()
            && dt_s.is_finite())
            || abs(target_mps) <= self.stop_below_mps
        {
            self.reset();
            return 0.0;
        }
        let e = reference_mps - measured_mps;
        let ff = self.feed_forward(target_mps);
        let p = g.kp * e;
        let limit = g.max_duty;
        let candidate = clamp(self.integral + g.ki * e * dt_s, limit);
        let u = ff + p + candidate;
        if abs(u) <= limit {
            self.integral = candidate;
            self.saturated = false;
            return u;
        }
        // Saturated: integrate only if that moves the output back inside.
        if (candidate - self.integral) * u < 0.0 {
            self.integral = candidate;
        }
        self.saturated = true;
        clamp(ff + p + self.integral, limit)
    }
}

fn abs(v: f32) -> f32 {
    if v < 0.0 {
        -v
    } else {
        v
    }
}

fn clamp(v: f32, limit: f32) -> f32 {
    v.clamp(-limit, limit)
}

/// Signed duty fractions of the two motors, in `[-1, 1]` (negative
/// backward).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Duties {
    /// The left motor.
    pub left: f32,
    /// The right motor.
    pub right: f32,
}

impl Duties {
    /// Both motors at duty 0.
    pub const STOP: Duties = Duties {
        left: 0.0,
        right: 0.0,
    };
}

/// Two motors that take a signed duty each: what a [`SpeedLoop`] drives
/// (the board's H-bridges, [`crate::motor::DriveMotors`], and the host
/// simulator's motor model).
pub trait DutyMotors: ErrorType {
    /// Applies both duties (signed fractions of full, clamped to
    /// `[-1, 1]`); both motors are attempted.
    fn set_duties(&mut self, duties: Duties) -> Result<(), Self::Error>;

    /// Both duties to 0.
    fn stop_motors(&mut self) -> Result<(), Self::Error> {
        self.set_duties(Duties::STOP)
    }
}

impl<T: DutyMotors + ?Sized> DutyMotors for &mut T {
    fn set_duties(&mut self, duties: Duties) -> Result<(), Self::Error> {
        T::set_duties(self, duties)
    }
}

/// A [`SpeedLoop::run`] failed: which side, with its error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SpeedLoopError<E, M> {
    /// Reading the encoders failed (the motors were then stopped).
    Encoders(E),
    /// Setting the duties failed.
    Motors(M),
}

impl<E: hal::Error, M: hal::Error> hal::Error for SpeedLoopError<E, M> {
    fn kind(&self) -> hal::ErrorKind {
        match self {
            SpeedLoopError::Encoders(e) => e.kind(),
            SpeedLoopError::Motors(m) => m.kind(),
        }
    }
}

/// Both wheels' speed control at a fixed rate (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SpeedLoop {
    config: SpeedLoopConfig,
    left: WheelPi,
    right: WheelPi,
    last: Option<EncoderCounts>,
    targets: WheelSpeeds,
    reference: WheelSpeeds,
    /// The reference model's step per period, `1 − exp(−dt / τ)`.
    reference_step: f32,
    measured: WheelSpeeds,
    duties: Duties,
}

impl SpeedLoop {
    /// A loop at rest with stop set-points.
    pub fn new(config: SpeedLoopConfig) -> Result<Self, SpeedConfigError> {
        config.validate()?;
        Ok(SpeedLoop {
            config,
            left: WheelPi::new(config.gains, config.stop_below_mps),
            right: WheelPi::new(config.gains, config.stop_below_mps),
            last: None,
            targets: WheelSpeeds::STOP,
            reference: WheelSpeeds::STOP,
            reference_step: if config.reference_time_constant_s > 0.0 {
                1.0 - libm::expf(-1.0 / (config.rate_hz * config.reference_time_constant_s))
            } else {
                1.0
            },
            measured: WheelSpeeds::STOP,
            duties: Duties::STOP,
        })
    }

    /// The reference model's speeds (what the PIs track), m/s.
    pub fn reference(&self) -> WheelSpeeds {
        self.reference
    }

    /// The configuration.
    pub fn config(&self) -> &SpeedLoopConfig {
        &self.config
    }

    /// Sets the wheel speed set-points (non-finite ones stop the wheel).
    pub fn set_targets(&mut self, targets: WheelSpeeds) {
        let f = |v: f32| if v.is_finite() { v } else { 0.0 };
        self.targets = WheelSpeeds {
            left_mps: f(targets.left_mps),
            right_mps: f(targets.right_mps),
        };
    }

    /// The set-points.
    pub fn targets(&self) -> WheelSpeeds {
        self.targets
    }

    /// The measured (filtered) wheel speeds at the last update.
    pub fn measured(&self) -> WheelSpeeds {
        self.measured
    }

    /// The duties of the last update.
    pub fn duties(&self) -> Duties {
        self.duties
    }

    /// The two controllers `(left, right)`.
    pub fn controllers(&self) -> (&WheelPi, &WheelPi) {
        (&self.left, &self.right)
    }

    /// Stop set-points, integrals cleared, the speed measurement restarted
    /// at the next update.
    pub fn reset(&mut self) {
        self.left.reset();
        self.right.reset();
        self.last = None;
        self.targets = WheelSpeeds::STOP;
        self.reference = WheelSpeeds::STOP;
        self.measured = WheelSpeeds::STOP;
        self.duties = Duties::STOP;
    }

    /// One period: the counts now (cumulative, wrapping `i32`) to the
    /// duties. The first call after [`Self::new`] or [`Self::reset`] only
    /// takes the reference counts and gives the feed-forward alone.
    pub fn update(&mut self, counts: EncoderCounts) -> Duties {
        let c = &self.config;
        let dt = 1.0 / c.rate_hz;
        if let Some(last) = self.last {
            let rate = c.metres_per_tick * c.rate_hz;
            let raw_l = counts.left.wrapping_sub(last.left) as f32 * rate;
            let raw_r = counts.right.wrapping_sub(last.right) as f32 * rate;
            let a = c.speed_filter;
            self.measured = WheelSpeeds {
                left_mps: self.measured.left_mps + a * (raw_l - self.measured.left_mps),
                right_mps: self.measured.right_mps + a * (raw_r - self.measured.right_mps),
            };
            let (t, b, stop) = (self.targets, self.reference_step, c.stop_below_mps);
            // A stopped wheel's reference restarts from rest.
            let follow = |r: f32, t: f32| if abs(t) <= stop { 0.0 } else { r + b * (t - r) };
            self.reference = WheelSpeeds {
                left_mps: follow(self.reference.left_mps, t.left_mps),
                right_mps: follow(self.reference.right_mps, t.right_mps),
            };
            let r = self.reference;
            let m = self.measured;
            self.duties = Duties {
                left: self
                    .left
                    .update_with_reference(t.left_mps, r.left_mps, m.left_mps, dt),
                right: self
                    .right
                    .update_with_reference(t.right_mps, r.right_mps, m.right_mps, dt),
            };
        } else {
            self.duties = Duties {
                left: self.left.feed_forward(self.targets.left_mps),
                right: self.right.feed_forward(self.targets.right_mps),
            };
        }
        self.last = Some(counts);
        self.duties
    }

    /// One period on hardware: reads the encoders, [`Self::update`]s and
    /// sets the duties. If the encoders fail the motors are stopped (best
    /// effort) and the loop is [`Self::reset`].
    pub fn run<E, M>(
        &mut self,
        encoders: &mut E,
        motors: &mut M,
    ) -> Result<Duties, SpeedLoopError<E::Error, M::Error>>
    where
        E: WheelEncoders,
        M: DutyMotors,
    {
        let counts = match encoders.read_counts() {
            Ok(c) => c,
            Err(e) => {
                self.reset();
                let _ = motors.stop_motors();
                return Err(SpeedLoopError::Encoders(e));
            }
        };
        let duties = self.update(counts);
        motors.set_duties(duties).map_err(SpeedLoopError::Motors)?;
        Ok(duties)
    }
}
