//! A fixed, deterministic localization run: the first bit-exactness check
//! between the Cortex-M4F build of the core and the host build.
//!
//! [`selftest_estimate`] runs the core's [`App`] for [`STEPS`] control steps
//! with [`PARTICLES`] particles from a global start, on a ring of
//! [`LANDMARKS`] landmarks, while a scripted robot drives straight ahead;
//! it returns the final estimate's `x`, `y`, `θ` as `f32` bit patterns.
//! The board prints them over UART0 at boot as `XXXXXXXX YYYYYYYY TTTTTTTT\n`
//! (lower-case hex, see [`format_line`]), and `tests/tests/qemu_board.rs`
//! compiles this very file (`#[path]`) to compute the same run on the host
//! and demand identical bits.
//!
//! It uses nothing but `firmware` and `core`, so it builds in both places;
//! the robot and its sensors are tiny scripted implementations of the
//! core's hardware traits.

use core::convert::Infallible;
use firmware::app::{App, AppConfig, ConfigError, StepError};
use firmware::hal::{
    BearingSensor, Detection, Detections, EncoderCounts, ErrorType, Motors, WheelEncoders,
    WheelSpeeds,
};
use firmware::map::{Bounds, Class, Landmark};
use firmware::math::{self, TAU};
use firmware::model::{DiffDrive, Integration, Motion, Pose};

/// Particles (the filter's capacity and its active count).
pub const PARTICLES: usize = 256;
/// Landmarks on the ring.
pub const LANDMARKS: usize = 12;
/// Control steps run.
pub const STEPS: u32 = 8;
/// Seed of the filter's generator.
pub const SEED: u64 = 0x5eed_2024;
/// Radius of the landmark ring, metres.
const RING_RADIUS_M: f32 = 20.0;
/// Half-width of the square map, metres.
const MAP_HALF_M: f32 = 25.0;
/// Where the robot truly starts.
const START: Pose = Pose {
    x: 3.0,
    y: -4.0,
    theta: 1.0,
};
/// Encoder ticks per wheel per step (about 0.1 m with the default robot).
const TICKS_PER_STEP: i32 = 326;
/// Step length, seconds.
const DT_S: f32 = 0.1;

/// The filter capacity, map capacity and plan capacity of the run.
type SelftestApp = App<PARTICLES, 16, 4>;

/// Why the self-test could not run (only a broken build gets here: the
/// scenario is fixed).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SelftestError {
    /// The configuration or map was refused.
    Config(ConfigError),
    /// A step failed.
    Step(StepError<Infallible, Infallible>),
}

/// Wheel encoders of a robot that drives straight: both wheels advance
/// [`TICKS_PER_STEP`] per read.
struct Encoders {
    reads: i32,
}

impl ErrorType for Encoders {
    type Error = Infallible;
}

impl WheelEncoders for Encoders {
    fn read_counts(&mut self) -> Result<EncoderCounts, Infallible> {
        let ticks = self.reads * TICKS_PER_STEP;
        self.reads += 1;
        Ok(EncoderCounts {
            left: ticks,
            right: ticks,
        })
    }
}

/// A perfect all-around bearing sensor that knows landmark ids; the true
/// pose advances by the encoders' motion each read.
struct Sensor {
    truth: Pose,
    reads: u32,
    motion: Motion,
    landmarks: [Landmark; LANDMARKS],
}

impl ErrorType for Sensor {
    type Error = Infallible;
}

impl BearingSensor for Sensor {
    fn read_detections(&mut self, out: &mut Detections) -> Result<(), Infallible> {
        if self.reads > 0 {
            self.truth = self.truth.advance(self.motion, Integration::Midpoint);
        }
        self.reads += 1;
        out.clear();
        for l in &self.landmarks {
            // At most MAX_DETECTIONS (64) > LANDMARKS: never full.
            let _ = out.push(Detection::with_id(
                self.truth.bearing_to(l.x, l.y),
                l.class,
                l.id,
            ));
        }
        Ok(())
    }
}

/// Motors that go nowhere (the script drives the robot).
struct NoMotors;

impl ErrorType for NoMotors {
    type Error = Infallible;
}

impl Motors for NoMotors {
    fn set_wheel_speeds(&mut self, _: WheelSpeeds) -> Result<(), Infallible> {
        Ok(())
    }
}

/// The landmark ring: evenly spaced, colours cycling.
fn ring() -> [Landmark; LANDMARKS] {
    core::array::from_fn(|i| {
        let a = TAU * i as f32 / LANDMARKS as f32;
        Landmark::new(
            i as u16,
            RING_RADIUS_M * math::cos(a),
            RING_RADIUS_M * math::sin(a),
            Class::ALL[i % Class::COUNT],
        )
    })
}

/// Runs the fixed scenario and returns the final estimate's
/// `[x, y, θ]` as `f32::to_bits`.
///
/// The app (about 6 KiB) lives on the caller's stack.
pub fn selftest_estimate() -> Result<[u32; 3], SelftestError> {
    let robot = DiffDrive::default();
    let config = AppConfig {
        robot,
        particles: PARTICLES as u32,
        seed: SEED,
        ..AppConfig::default()
    };
    let landmarks = ring();
    let mut app =
        SelftestApp::new(config, Bounds::square(MAP_HALF_M)).map_err(SelftestError::Config)?;
    for l in landmarks {
        app.map_mut()
            .push(l)
            .map_err(|e| SelftestError::Config(ConfigError::Map(e)))?;
    }
    app.reset().map_err(SelftestError::Config)?;

    let mut encoders = Encoders { reads: 0 };
    let mut sensor = Sensor {
        truth: START,
        reads: 0,
        motion: robot.ticks_to_motion(TICKS_PER_STEP, TICKS_PER_STEP),
        landmarks,
    };
    let mut est = app.filter().estimate();
    for _ in 0..STEPS {
        let out = app
            .step(DT_S, &mut encoders, &mut sensor, &mut NoMotors)
            .map_err(SelftestError::Step)?;
        est = out.estimate;
    }
    Ok([
        est.pose.x.to_bits(),
        est.pose.y.to_bits(),
        est.pose.theta.to_bits(),
    ])
}

/// Length of the self-test line: three 8-digit words, two spaces, `\n`.
pub const LINE_LEN: usize = 3 * 8 + 2 + 1;

/// The self-test line for `bits`: `XXXXXXXX YYYYYYYY TTTTTTTT\n`, lower-case
/// hex, most significant digit first.
pub fn format_line(bits: [u32; 3]) -> [u8; LINE_LEN] {
    const HEX: &[u8; 16] = b"0123456789abcdef";
    let mut line = [b' '; LINE_LEN];
    for (w, word) in bits.iter().enumerate() {
        for d in 0..8 {
            let nibble = (word >> (28 - 4 * d)) & 0xf;
            line[w * 9 + d] = HEX[nibble as usize];
        }
    }
    line[LINE_LEN - 1] = b'\n';
    line
}
