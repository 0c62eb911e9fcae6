//! The robot's wiring and the firmware's capacities, shared by both builds.
//!
//! [`WIRING`] says which way the encoders count and the motors turn and how
//! set-points map to duty; check it with the bring-up steps in README.md
//! before the robot drives itself. The capacities size the static app:
//! [`PARTICLES`] is the one that matters for RAM (5 arrays of 4 bytes each).

use crate::board::Wiring;
use robot_drivers::encoder::EncoderConfig;
use robot_drivers::motor::MotorConfig;

/// Particle capacity (the filter's arrays: 20 KiB at 1024).
pub const PARTICLES: usize = 1024;
/// Landmark capacity (12 bytes each).
pub const LANDMARKS_CAP: usize = 64;
/// Waypoint / command-segment capacity (8 / 12 bytes each).
pub const PLAN_CAP: usize = 64;

/// The wiring: left encoder counts up and left motor drives forward with
/// DIR high; the right (mirrored) side is inverted in both. Flip these
/// after the bring-up checks in README.md.
pub const WIRING: Wiring = Wiring {
    encoders: EncoderConfig {
        invert_left: false,
        invert_right: true,
    },
    motors: MotorConfig {
        // Rim speed at 100 % duty (measure it: full duty, read the encoders).
        max_speed_mps: 0.6,
        // Set-points under 1 cm/s stop the wheel.
        deadband_mps: 0.01,
        // Below ~8 % duty these gearmotors do not turn.
        min_duty: 0.08,
    },
    invert_left_motor: false,
    invert_right_motor: true,
};
