//! Drive motors behind DIR+PWM H-bridges.
//!
//! The common small-robot motor driver (DRV8838/DRV8876 in PH/EN mode,
//! Cytron MDD10A, Pololu's "DIR/PWM" carriers) takes per motor one PWM input
//! whose duty is the drive strength and one direction input. [`HBridge`] is
//! one such motor over an [`embedded_hal::pwm::SetDutyCycle`] channel and an
//! [`embedded_hal::digital::OutputPin`]. [`DutyMap`] turns a wheel speed
//! set-point (m/s) into a [`Drive`], open loop: the set-point over the speed
//! at full duty, with an optional dead-band (small set-points stop) and
//! minimum duty (moving set-points start where the motor overcomes friction),
//! saturated at full duty; NaN stops. [`DriveMotors`] pairs two bridges and
//! implements the core's [`Motors`].
//!
//! The mapping, for a set-point `v`, `f = min(|v| / max_speed_mps, 1)`:
//!
//! | set-point | duty (fraction of full) | direction pin |
//! |---|---|---|
//! | NaN, or `|v| <= deadband_mps` | 0 | unchanged |
//! | otherwise | `min_duty + (1 - min_duty) · f` | high forward, low backward (swapped on an inverted bridge) |
//!
//! Duty fractions become counts by rounding `fraction · max_duty_cycle()`
//! to the nearest integer.
//!
//! # Examples
//!
//! ```
//! use firmware::hal::{Motors, WheelSpeeds};
//! use robot_drivers::motor::{Drive, DriveMotors, DutyMap, HBridge, MotorConfig};
//! # use core::convert::Infallible;
//! # struct Pwm(u16);
//! # impl embedded_hal::pwm::ErrorType for Pwm { type Error = Infallible; }
//! # impl embedded_hal::pwm::SetDutyCycle for Pwm {
//! #     fn max_duty_cycle(&self) -> u16 { 1000 }
//! #     fn set_duty_cycle(&mut self, d: u16) -> Result<(), Infallible> { self.0 = d; Ok(()) }
//! # }
//! # struct Pin(bool);
//! # impl embedded_hal::digital::ErrorType for Pin { type Error = Infallible; }
//! # impl embedded_hal::digital::OutputPin for Pin {
//! #     fn set_low(&mut self) -> Result<(), Infallible> { self.0 = false; Ok(()) }
//! #     fn set_high(&mut self) -> Result<(), Infallible> { self.0 = true; Ok(()) }
//! # }
//!
//! let map = DutyMap::new(MotorConfig { max_speed_mps: 2.0, ..MotorConfig::default() }).unwrap();
//! assert_eq!(map.drive(0.5), Drive::Forward(0.25));
//! assert_eq!(map.drive(-9.0), Drive::Reverse(1.0)); // saturated
//! assert_eq!(map.drive(f32::NAN), Drive::Stop);
//!
//! let left = HBridge::new(Pwm(0), Pin(false), false);
//! let right = HBridge::new(Pwm(0), Pin(false), true); // mirrored motor
//! let mut motors = DriveMotors::new(map, left, right);
//! motors.set_wheel_speeds(WheelSpeeds { left_mps: 1.0, right_mps: 1.0 }).unwrap();
//! assert_eq!(motors.signed_duties(), (500, 500));
//! ```

use embedded_hal::digital::{self, OutputPin};
use embedded_hal::pwm::{self, SetDutyCycle};
use firmware::hal::{self, ErrorKind, ErrorType, Motors, WheelSpeeds};

/// How the set-points map to duty.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MotorConfig {
    /// The wheel rim speed at 100 % duty, m/s (from the motor's no-load
    /// speed under load, or measured: drive at full duty, read the
    /// encoders).
    pub max_speed_mps: f32,
    /// Set-points of at most this magnitude stop the wheel, m/s.
    pub deadband_mps: f32,
    /// The smallest duty, as a fraction of full, that turns the wheel: a
    /// set-point outside the dead-band gets at least this (0 disables).
    pub min_duty: f32,
}

impl Default for MotorConfig {
    /// 1.5 m/s at full duty (the core's default robot), no dead-band, no
    /// minimum duty.
    fn default() -> Self {
        MotorConfig {
            max_speed_mps: 1.5,
            deadband_mps: 0.0,
            min_duty: 0.0,
        }
    }
}

/// Why a [`MotorConfig`] was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum MotorConfigError {
    /// `max_speed_mps` is not a finite positive number.
    MaxSpeed,
    /// `deadband_mps` is not finite, negative, or not below `max_speed_mps`.
    Deadband,
    /// `min_duty` is not in `[0, 1)`.
    MinDuty,
}

impl core::fmt::Display for MotorConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            MotorConfigError::MaxSpeed => "max_speed_mps must be finite and positive",
            MotorConfigError::Deadband => {
                "deadband_mps must be finite, non-negative and below max_speed_mps"
            }
            MotorConfigError::MinDuty => "min_duty must be in [0, 1)",
        })
    }
}

/// What one motor is told to do: a duty fraction in `(0, 1]` and a
/// direction, or stop.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Drive {
    /// Duty 0 (the bridge coasts or brakes, as it is wired).
    Stop,
    /// Forward at this fraction of full duty.
    Forward(f32),
    /// Backward at this fraction of full duty.
    Reverse(f32),
}

/// A checked [`MotorConfig`]: set-points to [`Drive`]s.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct DutyMap {
    config: MotorConfig,
}

impl DutyMap {
    /// Checks the configuration.
    pub fn new(config: MotorConfig) -> Result<Self, MotorConfigError> {
        let MotorConfig {
            max_speed_mps,
            deadband_mps,
            min_duty,
        } = config;
        if !(max_speed_mps.is_finite() && max_speed_mps > 0.0) {
            return Err(MotorConfigError::MaxSpeed);
        }
        if !(deadband_mps.is_finite() && deadband_mps >= 0.0 && deadband_mps < max_speed_mps) {
            return Err(MotorConfigError::Deadband);
        }
        if !(min_duty.is_finite() && (0.0..1.0).contains(&min_duty)) {
            return Err(MotorConfigError::MinDuty);
        }
        Ok(DutyMap { config })
    }

    /// The configuration.
    pub fn config(&self) -> &MotorConfig {
        &self.config
    }

    /// The drive for a set-point of `speed_mps` (see the module docs).
    pub fn drive(&self, speed_mps: f32) -> Drive {
        let c = &self.config;
        let magnitude = if speed_mps < 0.0 {
            -speed_mps
        } else {
            speed_mps
        };
        if magnitude.is_nan() || magnitude <= c.deadband_mps {
            return Drive::Stop;
        }
        let f = (magnitude / c.max_speed_mps).min(1.0);
        let duty = (c.min_duty + (1.0 - c.min_duty) * f).min(1.0);
        if speed_mps > 0.0 {
            Drive::Forward(duty)
        } else {
            Drive::Reverse(duty)
        }
    }
}

/// Which pin of a bridge failed, with embedded-hal's kind of the error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum PinFault {
    /// Setting the PWM duty failed.
    Pwm(pwm::ErrorKind),
    /// Setting the direction pin failed (the bridge was then asked for duty
    /// 0, so it does not drive in an unknown direction).
    Direction(digital::ErrorKind),
}

#[cfg(feature = "defmt")]
impl defmt::Format for PinFault {
    fn format(&self, f: defmt::Formatter<'_>) {
        // embedded-hal 1.0's kinds carry no defmt 1 support (and name no
        // cause beyond `Other`): the part is what matters.
        match self {
            PinFault::Pwm(_) => defmt::write!(f, "PWM duty"),
            PinFault::Direction(_) => defmt::write!(f, "direction pin"),
        }
    }
}

/// A wheel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Wheel {
    /// The left wheel.
    Left,
    /// The right wheel.
    Right,
}

/// A motor output failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MotorError {
    /// The wheel whose bridge failed (the first, if both did).
    pub wheel: Wheel,
    /// What failed.
    pub fault: PinFault,
}

impl hal::Error for MotorError {
    /// embedded-hal 1.0's digital and PWM errors name no cause (their only
    /// kind is `Other`), so a pin error is [`ErrorKind::Other`].
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}

/// One motor on a DIR+PWM H-bridge.
#[derive(Debug)]
pub struct HBridge<P, D> {
    pwm: P,
    dir: D,
    max_duty: u16,
    inverted: bool,
    /// The last duty applied, counts, negative backward (logical direction).
    applied: i32,
}

impl<P: SetDutyCycle, D: OutputPin> HBridge<P, D> {
    /// A bridge on `pwm` (its `max_duty_cycle()` is read once, here) and the
    /// direction pin `dir`: high drives forward, or backward when
    /// `inverted` (a mirrored motor). Outputs are not touched until the
    /// first [`Self::drive`].
    pub fn new(pwm: P, dir: D, inverted: bool) -> Self {
        let max_duty = pwm.max_duty_cycle();
        HBridge {
            pwm,
            dir,
            max_duty,
            inverted,
            applied: 0,
        }
    }

    /// The PWM's full-duty count.
    pub fn max_duty(&self) -> u16 {
        self.max_duty
    }

    /// The duty count for a fraction of full duty (clamped to `[0, 1]`).
    pub fn duty_counts(&self, fraction: f32) -> u16 {
        let fraction = if fraction > 0.0 {
            fraction.min(1.0)
        } else {
            0.0
        };
        // Rounded to nearest; cannot exceed max_duty as fraction <= 1.
        let counts = fraction * f32::from(self.max_duty) + 0.5;
        (counts as u16).min(self.max_duty)
    }

    /// Applies a drive: sets the direction pin (unless stopping), then the
    /// duty. If the direction pin fails, duty 0 is set instead.
    pub fn drive(&mut self, drive: Drive) -> Result<(), PinFault> {
        let (forward, duty) = match drive {
            Drive::Stop => {
                self.applied = 0;
                return self
                    .pwm
                    .set_duty_cycle(0)
                    .map_err(|e| PinFault::Pwm(pwm::Error::kind(&e)));
            }
            Drive::Forward(f) => (true, self.duty_counts(f)),
            Drive::Reverse(f) => (false, self.duty_counts(f)),
        };
        let high = forward != self.inverted;
        let dir = if high {
            self.dir.set_high()
        } else {
            self.dir.set_low()
        };
        if let Err(e) = dir {
            self.applied = 0;
            // Best effort: do not drive in a direction we could not set.
            let _ = self.pwm.set_duty_cycle(0);
            return Err(PinFault::Direction(digital::Error::kind(&e)));
        }
        match self.pwm.set_duty_cycle(duty) {
            Ok(()) => {
                self.applied = if forward {
                    i32::from(duty)
                } else {
                    -i32::from(duty)
                };
                Ok(())
            }
            Err(e) => Err(PinFault::Pwm(pwm::Error::kind(&e))),
        }
    }
}

impl<P, D> HBridge<P, D> {
    /// The last duty applied, counts, negative backward.
    pub fn signed_duty(&self) -> i32 {
        self.applied
    }

    /// Gives the PWM channel and the direction pin back.
    pub fn release(self) -> (P, D) {
        (self.pwm, self.dir)
    }
}

/// Both drive motors: the core's [`Motors`] over two [`HBridge`]s.
#[derive(Debug)]
pub struct DriveMotors<LP, LD, RP, RD> {
    map: DutyMap,
    left: HBridge<LP, LD>,
    right: HBridge<RP, RD>,
}

impl<LP, LD, RP, RD> DriveMotors<LP, LD, RP, RD>
where
    LP: SetDutyCycle,
    LD: OutputPin,
    RP: SetDutyCycle,
    RD: OutputPin,
{
    /// Two bridges driven through `map`.
    pub fn new(map: DutyMap, left: HBridge<LP, LD>, right: HBridge<RP, RD>) -> Self {
        DriveMotors { map, left, right }
    }

    /// Sets both duties to 0 (both are attempted; the first error is
    /// returned).
    pub fn stop(&mut self) -> Result<(), MotorError> {
        self.apply(Drive::Stop, Drive::Stop)
    }

    fn apply(&mut self, left: Drive, right: Drive) -> Result<(), MotorError> {
        let l = self.left.drive(left).map_err(|fault| MotorError {
            wheel: Wheel::Left,
            fault,
        });
        let r = self.right.drive(right).map_err(|fault| MotorError {
            wheel: Wheel::Right,
            fault,
        });
        l.and(r)
    }
}

impl<LP, LD, RP, RD> DriveMotors<LP, LD, RP, RD> {
    /// The duty map.
    pub fn map(&self) -> &DutyMap {
        &self.map
    }

    /// The duties last applied, counts, negative backward: `(left, right)`.
    pub fn signed_duties(&self) -> (i32, i32) {
        (self.left.signed_duty(), self.right.signed_duty())
    }

    /// Gives the bridges back.
    pub fn release(self) -> (HBridge<LP, LD>, HBridge<RP, RD>) {
        (self.left, self.right)
    }
}

impl<LP, LD, RP, RD> ErrorType for DriveMotors<LP, LD, RP, RD> {
    type Error = MotorError;
}

impl<LP, LD, RP, RD> Motors for DriveMotors<LP, LD, RP, RD>
where
    LP: SetDutyCycle,
    LD: OutputPin,
    RP: SetDutyCycle,
    RD: OutputPin,
{
    /// Maps each set-point through the [`DutyMap`] and applies it. Both
    /// wheels are attempted even if the first fails; the first error is
    /// returned.
    fn set_wheel_speeds(&mut self, speeds: WheelSpeeds) -> Result<(), MotorError> {
        let left = self.map.drive(speeds.left_mps);
        let right = self.map.drive(speeds.right_mps);
        self.apply(left, right)
    }
}

impl<LP, LD, RP, RD> crate::speed::DutyMotors for DriveMotors<LP, LD, RP, RD>
where
    LP: SetDutyCycle,
    LD: OutputPin,
    RP: SetDutyCycle,
    RD: OutputPin,
{
    /// Each signed duty straight to its bridge (no [`DutyMap`]: the speed
    /// loop has its own feed-forward): positive forward, negative backward,
    /// 0 (or NaN) stop; magnitudes clamped to 1.
    fn set_duties(&mut self, duties: crate::speed::Duties) -> Result<(), MotorError> {
        self.apply(signed_drive(duties.left), signed_drive(duties.right))
    }
}

/// The [`Drive`] of a signed duty fraction.
pub fn signed_drive(duty: f32) -> Drive {
    if duty > 0.0 {
        Drive::Forward(duty.min(1.0))
    } else if duty < 0.0 {
        Drive::Reverse((-duty).min(1.0))
    } else {
        Drive::Stop
    }
}
