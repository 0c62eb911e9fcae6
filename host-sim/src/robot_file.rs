//! `robot.toml`: the robot's geometry, motor, wheel-speed loop and safety
//! timeouts as data, read here exactly as the NUCLEO board's build script
//! reads it into constants (`firmware/boards/nucleo-f401re/robot_gen.rs`).
//!
//! The repository's file is compiled in ([`RobotFile::builtin`]), so the
//! simulator needs no path at run time; `tests/tests/robot_toml.rs` checks
//! that this reading and the board's constants agree to the bit.
//!
//! # Examples
//!
//! ```
//! use host_sim::robot_file::RobotFile;
//!
//! let robot = RobotFile::builtin();
//! assert_eq!(robot.diff_drive().ticks_per_rev, robot.geometry.ticks_per_rev);
//! assert!(robot.speed_loop_config().validate().is_ok());
//! ```

use crate::world::motor::MotorParams;
use firmware::model::DiffDrive;
use robot_drivers::speed::{SpeedGains, SpeedLoopConfig};
use serde::Deserialize;

/// The repository's `robot.toml`, as compiled in.
pub const ROBOT_TOML: &str = include_str!("../../robot.toml");

/// `[geometry]`: the core's `DiffDrive`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)] // The keys are the core's `DiffDrive` fields.
pub struct Geometry {
    pub wheel_radius_m: f32,
    pub wheel_base_m: f32,
    pub ticks_per_rev: u32,
    pub max_speed_mps: f32,
    pub max_turn_rate_rps: f32,
}

/// `[encoder]`: which counters count down forward.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Encoder {
    /// The left counter counts down when its wheel turns forward.
    pub invert_left: bool,
    /// The right counter counts down when its wheel turns forward.
    pub invert_right: bool,
}

/// `[motor]`: the gearmotor behind its bridge.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    /// Rim speed at full duty, unloaded, m/s.
    pub no_load_speed_mps: f32,
    /// The smallest duty that turns the wheel.
    pub deadband_duty: f32,
    /// First-order lag of speed to duty, s.
    pub time_constant_s: f32,
    /// The left bridge drives backward with DIR high.
    pub invert_left: bool,
    /// The right bridge drives backward with DIR high.
    pub invert_right: bool,
}

/// `[speed_control]`: the wheel-speed PI (`robot_drivers::speed`).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)] // The keys are `SpeedLoopConfig`'s and `SpeedGains`'.
pub struct SpeedControl {
    pub rate_hz: f32,
    pub kp: f32,
    pub ki: f32,
    pub ff_slope: f32,
    pub ff_offset: f32,
    pub max_duty: f32,
    pub stop_below_mps: f32,
    pub speed_filter: f32,
    pub reference_time_constant_s: f32,
}

/// `[safety]`: timeouts, ms.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Safety {
    /// The independent watchdog's timeout.
    pub watchdog_ms: u32,
    /// Motors stop after this long without a host-link frame.
    pub link_silence_ms: u32,
    /// Motors stop after this long without a camera frame.
    pub camera_silence_ms: u32,
}

/// The whole file.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)] // One field per section, named as the section.
pub struct RobotFile {
    pub geometry: Geometry,
    pub encoder: Encoder,
    pub motor: Motor,
    pub speed_control: SpeedControl,
    pub safety: Safety,
}

impl RobotFile {
    /// Parses a `robot.toml`.
    pub fn parse(text: &str) -> Result<Self, Box<toml::de::Error>> {
        toml::from_str(text).map_err(Box::new)
    }

    /// The repository's `robot.toml` (compiled in; a test holds it valid).
    pub fn builtin() -> Self {
        match Self::parse(ROBOT_TOML) {
            Ok(r) => r,
            // Unreachable for the committed file: `builtin_file_is_valid`.
            Err(e) => panic!("robot.toml: {e}"),
        }
    }

    /// The core's robot.
    pub fn diff_drive(&self) -> DiffDrive {
        let g = &self.geometry;
        DiffDrive {
            wheel_radius_m: g.wheel_radius_m,
            wheel_base_m: g.wheel_base_m,
            ticks_per_rev: g.ticks_per_rev,
            max_speed_mps: g.max_speed_mps,
            max_turn_rate_rps: g.max_turn_rate_rps,
        }
    }

    /// The wheel-speed loop for a robot whose encoders give
    /// `metres_per_tick`.
    pub fn speed_loop_config_for(&self, metres_per_tick: f32) -> SpeedLoopConfig {
        let s = &self.speed_control;
        SpeedLoopConfig {
            rate_hz: s.rate_hz,
            metres_per_tick,
            gains: SpeedGains {
                kp: s.kp,
                ki: s.ki,
                ff_slope: s.ff_slope,
                ff_offset: s.ff_offset,
                max_duty: s.max_duty,
            },
            stop_below_mps: s.stop_below_mps,
            speed_filter: s.speed_filter,
            reference_time_constant_s: s.reference_time_constant_s,
        }
    }

    /// The wheel-speed loop of this robot.
    pub fn speed_loop_config(&self) -> SpeedLoopConfig {
        self.speed_loop_config_for(self.diff_drive().metres_per_tick())
    }

    /// The motor model's parameters.
    pub fn motor_params(&self) -> MotorParams {
        let m = &self.motor;
        MotorParams {
            no_load_speed_mps: f64::from(m.no_load_speed_mps),
            deadband_duty: f64::from(m.deadband_duty),
            time_constant_s: f64::from(m.time_constant_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_file_is_valid() {
        let r = RobotFile::parse(ROBOT_TOML).unwrap();
        r.diff_drive().validate().unwrap();
        r.speed_loop_config().validate().unwrap();
        assert!(r.motor_params().validate().is_ok());
        // The feed-forward is the motor's own duty-to-speed line.
        let slope = (1.0 - r.motor.deadband_duty) / r.motor.no_load_speed_mps;
        assert!((r.speed_control.ff_slope - slope).abs() < 1e-3);
        assert_eq!(r.speed_control.ff_offset, r.motor.deadband_duty);
    }

    #[test]
    fn unknown_keys_are_refused() {
        let bad = ROBOT_TOML.replace("[safety]", "[safety]\nwatchdgo_ms = 3");
        assert!(RobotFile::parse(&bad).is_err());
    }
}
