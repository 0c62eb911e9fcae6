//! The standalone mission, as constants: edit this file for your robot,
//! arena and route, rebuild, flash. (The wiring and the capacities, shared
//! with the HIL build, are in [`crate::robot`]; a HIL build receives all of
//! this from the host instead.)
//!
//! - [`ROBOT`]: the geometry (the core's `DiffDrive`, from `robot.toml`
//!   through [`crate::robot::ROBOT`]).
//! - [`BOUNDS`], [`LANDMARKS`], [`WAYPOINTS`], [`START`], [`config`]: what
//!   the standalone build localises against and drives.
//!
//! The example is a 4 m × 3 m arena with eight coloured posts on its walls
//! and a rectangular patrol route; the robot starts at the origin facing +x.

use firmware::app::{AppConfig, InitMode, SteerSource};
use firmware::driver::DriverConfig;
use firmware::filter::FilterConfig;
use firmware::map::{Bounds, Class, Landmark};
use firmware::model::{DiffDrive, Pose};

/// Particles in use (of [`crate::robot::PARTICLES`]).
pub const ACTIVE_PARTICLES: u32 = 1000;

/// The robot of `robot.toml`: 70 mm wheels, 160 mm track, 48-line encoders
/// on 30:1 gearmotors counted on every edge (48 · 30 = 1440 ticks per wheel
/// revolution), 0.5 m/s.
///
/// With a rim speed of at most 0.6 m/s the encoders make
/// 0.6 / (2π · 0.035) · 1440 ≈ 3,930 ticks/s: the 16-bit counters must be
/// read at least every 8.3 s (`robot_drivers::encoder::min_read_rate_hz`),
/// the 100 Hz wheel-speed loop reads them 830 times as often.
pub const ROBOT: DiffDrive = crate::robot::ROBOT;

/// The arena, metres.
pub const BOUNDS: Bounds = Bounds {
    min_x: -2.0,
    max_x: 2.0,
    min_y: -1.5,
    max_y: 1.5,
};

/// Eight posts on the walls (ids are what a recognising camera reports).
pub const LANDMARKS: [Landmark; 8] = [
    Landmark::new(0, 2.0, 0.0, Class::Red),
    Landmark::new(1, 2.0, 1.5, Class::Blue),
    Landmark::new(2, 0.0, 1.5, Class::Cyan),
    Landmark::new(3, -2.0, 1.5, Class::Red),
    Landmark::new(4, -2.0, 0.0, Class::Blue),
    Landmark::new(5, -2.0, -1.5, Class::Cyan),
    Landmark::new(6, 0.0, -1.5, Class::Red),
    Landmark::new(7, 2.0, -1.5, Class::Blue),
];

/// The patrol route, metres (the driver stops at the last one).
pub const WAYPOINTS: [(f32, f32); 5] = [
    (1.2, 0.0),
    (1.2, 0.8),
    (-1.2, 0.8),
    (-1.2, -0.8),
    (0.0, -0.8),
];

/// Where the robot is put down.
pub const START: Pose = Pose {
    x: 0.0,
    y: 0.0,
    theta: 0.0,
};

/// The standalone configuration.
pub fn config() -> AppConfig {
    AppConfig {
        robot: ROBOT,
        filter: FilterConfig {
            // A camera with a ~70° horizontal field of view and about
            // 1° of bearing noise.
            bearing_sigma_rad: 0.02,
            fov_half_rad: 0.6,
            ..FilterConfig::default()
        },
        driver: DriverConfig {
            speed_mps: 0.3,
            proximity_m: 0.15,
            stop_radius_m: 0.05,
            max_turn_rate_rps: 1.5,
            ..DriverConfig::default()
        },
        particles: ACTIVE_PARTICLES,
        init: InitMode::Around {
            pose: START,
            sigma: [0.2, 0.2, 0.2],
        },
        start_pose: START,
        steer: SteerSource::Auto,
        confident_position_m: 0.3,
        confident_heading_rad: 0.15,
        guard_margin_m: 0.1,
        seed: 0x5EED,
    }
}
