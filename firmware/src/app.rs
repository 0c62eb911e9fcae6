//! One control step, generic over the hardware traits.
//!
//! [`App`] owns the map, the filter, the driver, dead-reckoning odometry and
//! the filter's random generator. [`App::step`] is the whole loop body:
//!
//! 1. read the wheel encoders and integrate odometry;
//! 2. predict the particles by that motion;
//! 3. read the bearing sensor and weigh the particles by its detections
//!    (resampling when needed);
//! 4. estimate the pose;
//! 5. ask the driver for a command, steering on the estimate once the
//!    filter is confident (on odometry before that) and set the motors.
//!
//! The same `App` runs in `host-sim` (in-process), in QEMU and on a board:
//! only the trait implementations differ.
//!
//! # Examples
//!
//! ```
//! use core::convert::Infallible;
//! use firmware::app::{App, AppConfig};
//! use firmware::hal::*;
//! use firmware::map::{Bounds, Class, Landmark};
//!
//! struct Still;
//! impl ErrorType for Still { type Error = Infallible; }
//! impl WheelEncoders for Still {
//!     fn read_counts(&mut self) -> Result<EncoderCounts, Infallible> { Ok(EncoderCounts::default()) }
//! }
//! impl BearingSensor for Still {
//!     fn read_detections(&mut self, out: &mut Detections) -> Result<(), Infallible> {
//!         out.clear();
//!         Ok(())
//!     }
//! }
//! impl Motors for Still {
//!     fn set_wheel_speeds(&mut self, _: WheelSpeeds) -> Result<(), Infallible> { Ok(()) }
//! }
//!
//! let mut cfg = AppConfig::default();
//! cfg.particles = 100;
//! let mut app: App<100, 4, 4> = App::new(cfg, Bounds::square(10.0)).unwrap();
//! app.map_mut().push(Landmark::new(0, 1.0, 1.0, Class::Red)).unwrap();
//! app.reset().unwrap();
//! let out = app.step(0.1, &mut Still, &mut Still, &mut Still).unwrap();
//! assert_eq!(out.step, 1);
//! assert_eq!(out.wheels, WheelSpeeds::STOP); // no plan: idle
//! ```

use crate::driver::{Driver, DriverConfig, DriverError, Plan, Progress};
use crate::filter::{
    Arith, Estimate, FilterConfig, FilterError, Float, ParticleFilter, UpdateReport,
};
use crate::hal::{
    BearingSensor, Detections, Error as _, ErrorKind, Motors, WheelEncoders, WheelSpeeds,
};
use crate::macros::core_log;
use crate::map::{Bounds, Landmark, Map, MapError};
use crate::model::{BodyCommand, DiffDrive, ModelError, Motion, Odometry, Pose};
use rand_core::SeedableRng;
use rand_xorshift::XorShiftRng;

mod drive;
pub use drive::{guard, DriveMode, LOOK_DONE_SPREAD_M, LOOK_SPREAD_M, SCAN_TURN_RATE_RPS};

/// How the filter starts.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum InitMode {
    /// Uniform over the map, headings uniform: the robot could be anywhere.
    Global,
    /// Gaussian around a pose.
    Around {
        /// The mean.
        pose: Pose,
        /// Standard deviations `[σx, σy, σθ]` (metres, metres, radians).
        sigma: [f32; 3],
    },
}

/// Which pose the driver steers on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum SteerSource {
    /// The filter's estimate once it is confident (position σ under
    /// [`AppConfig::confident_position_m`] and heading σ under
    /// [`AppConfig::confident_heading_rad`]), odometry before that.
    #[default]
    Auto,
    /// Always the filter's estimate.
    Estimate,
    /// Always dead-reckoned odometry.
    Odometry,
}

/// Everything the control step is configured with.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AppConfig {
    /// The robot.
    pub robot: DiffDrive,
    /// The filter.
    pub filter: FilterConfig,
    /// The waypoint follower.
    pub driver: DriverConfig,
    /// Active particles (at most the capacity `N`).
    pub particles: u32,
    /// How the filter starts.
    pub init: InitMode,
    /// Where odometry starts (the robot's declared start pose).
    pub start_pose: Pose,
    /// Which pose the driver steers on.
    pub steer: SteerSource,
    /// Position σ under which the estimate counts as confident, metres.
    pub confident_position_m: f32,
    /// Heading σ under which the estimate counts as confident, radians.
    pub confident_heading_rad: f32,
    /// The motion guard keeps the estimate, grown by the cloud's position
    /// spread, this far inside the map's bounds, metres ([`DriveMode::Guarding`]).
    pub guard_margin_m: f32,
    /// Seed of the filter's random generator.
    pub seed: u64,
}

impl Default for AppConfig {
    fn default() -> Self {
        AppConfig {
            robot: DiffDrive::default(),
            filter: FilterConfig::default(),
            driver: DriverConfig::default(),
            particles: 1000,
            init: InitMode::Global,
            start_pose: Pose::ORIGIN,
            steer: SteerSource::Auto,
            confident_position_m: 1.0,
            confident_heading_rad: 0.2,
            guard_margin_m: 0.5,
            seed: 1,
        }
    }
}

/// Why a configuration, map or plan was refused. Nothing changes on error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum ConfigError {
    /// The robot description.
    Model(ModelError),
    /// The filter settings or particle count.
    Filter(FilterError),
    /// The driver settings or plan.
    Driver(DriverError),
    /// The map.
    Map(MapError),
    /// The start pose or a confidence threshold is not finite.
    NonFinite,
    /// The map has no landmarks to localise against.
    EmptyMap,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ConfigError::Model(e) => write!(f, "robot: {e}"),
            ConfigError::Filter(e) => write!(f, "filter: {e}"),
            ConfigError::Driver(e) => write!(f, "driver: {e}"),
            ConfigError::Map(e) => write!(f, "map: {e}"),
            ConfigError::NonFinite => {
                f.write_str("start pose or confidence threshold is not finite")
            }
            ConfigError::EmptyMap => f.write_str("the map has no landmarks"),
        }
    }
}

impl core::error::Error for ConfigError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            ConfigError::Model(e) => Some(e),
            ConfigError::Filter(e) => Some(e),
            ConfigError::Driver(e) => Some(e),
            ConfigError::Map(e) => Some(e),
            ConfigError::NonFinite | ConfigError::EmptyMap => None,
        }
    }
}

impl AppConfig {
    /// Checks the whole configuration against a filter capacity.
    pub fn validate(&self, capacity: usize) -> Result<(), ConfigError> {
        self.robot.validate().map_err(ConfigError::Model)?;
        self.filter.validate().map_err(ConfigError::Filter)?;
        self.driver.validate().map_err(ConfigError::Driver)?;
        let n = self.particles as usize;
        if n == 0 {
            return Err(ConfigError::Filter(FilterError::NoParticles));
        }
        if n > capacity {
            return Err(ConfigError::Filter(FilterError::Capacity {
                requested: n,
                capacity,
            }));
        }
        let finite = self.start_pose.is_finite()
            && self.confident_position_m.is_finite()
            && self.confident_heading_rad.is_finite()
            && self.guard_margin_m.is_finite()
            && self.guard_margin_m >= 0.0
            && match self.init {
                InitMode::Global => true,
                InitMode::Around { pose, sigma } => {
                    pose.is_finite() && sigma.iter().all(|s| s.is_finite() && *s >= 0.0)
                }
            };
        if finite {
            Ok(())
        } else {
            Err(ConfigError::NonFinite)
        }
    }
}

/// Why a step failed. The step changed nothing it could not finish.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum StepError<E, M> {
    /// The encoders could not be read; the motors were asked to stop.
    Encoders(E),
    /// The motors refused the set-point.
    Motors(M),
    /// `dt` is not a finite positive number of seconds.
    InvalidDt,
    /// The app has not been [`App::reset`] since it was configured.
    NotReady,
    /// The filter cannot take the step's measured motion
    /// ([`FilterError::OutOfRange`]: beyond the fixed-point filter's
    /// per-step range, `filter::fixed_point::MAX_STEP_M`; or
    /// [`FilterError::NonFinite`]). The step was refused whole: the
    /// odometry did not take the counts, nothing moved, no random number
    /// was drawn, and the motors were asked to stop.
    Motion(FilterError),
}

impl<E: crate::hal::Error, M: crate::hal::Error> StepError<E, M> {
    /// The portable kind of the error.
    pub fn kind(&self) -> ErrorKind {
        match self {
            StepError::Encoders(e) => e.kind(),
            StepError::Motors(e) => e.kind(),
            StepError::InvalidDt | StepError::NotReady | StepError::Motion(_) => ErrorKind::Other,
        }
    }
}

impl<E: core::fmt::Debug, M: core::fmt::Debug> core::fmt::Display for StepError<E, M> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            StepError::Encoders(e) => write!(f, "encoders: {e:?}"),
            StepError::Motors(e) => write!(f, "motors: {e:?}"),
            StepError::InvalidDt => f.write_str("dt is not a finite positive number of seconds"),
            StepError::Motion(e) => write!(f, "the step's motion was refused: {e}"),
            StepError::NotReady => {
                f.write_str("the app has not been reset since it was configured")
            }
        }
    }
}

impl<E: core::fmt::Debug, M: core::fmt::Debug> core::error::Error for StepError<E, M> {}

/// What one step did and decided.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct StepOutput {
    /// Steps taken since the last reset, this one included.
    pub step: u32,
    /// The filter's estimate after this step's update.
    pub estimate: Estimate,
    /// The dead-reckoned pose.
    pub odometry: Pose,
    /// The motion measured by the encoders this step.
    pub motion: Motion,
    /// What the filter update did.
    pub update: UpdateReport,
    /// The sensor's error this step, if it failed (the step went on with
    /// prediction only).
    pub sensor_error: Option<ErrorKind>,
    /// Whether the driver steered on the estimate (else on odometry).
    pub steered_on_estimate: bool,
    /// The body command (after limits).
    pub command: BodyCommand,
    /// The wheel set-points sent to the motors.
    pub wheels: WheelSpeeds,
    /// Where the driver is in its plan.
    pub progress: Progress,
    /// Whether the filter considers itself localised
    /// ([`ParticleFilter::is_localised`]).
    pub localised: bool,
    /// What the driving part of the step did.
    pub drive_mode: DriveMode,
}

/// The localization and control application: `N` particles, `L` landmarks,
/// `W` waypoints or command segments, the filter in the arithmetic `A`
/// ([`Float`] by default).
#[derive(Clone, Debug)]
pub struct App<const N: usize, const L: usize, const W: usize, A: Arith = Float> {
    config: AppConfig,
    map: Map<L>,
    filter: ParticleFilter<N, A>,
    driver: Driver<W>,
    odometry: Odometry,
    rng: XorShiftRng,
    detections: Detections,
    steps: u32,
    ready: bool,
    /// Whether the robot is turning in place to scan: the last class-only
    /// update left the filter not localised (held through steps without
    /// detections).
    scanning: bool,
    /// The caller's clock for [`Self::filter_time`] (`None`: not timed).
    filter_clock: Option<fn() -> u64>,
    /// Clock units spent in the filter (predict, update, estimate).
    filter_time: u64,
    /// Whether a step's detections have come from a view narrower than
    /// all round (a camera robot, colours or ids), since the last reset.
    camera_view: bool,
    /// Whether a localised camera robot is looking around because its
    /// cloud spread ([`drive::LOOK_SPREAD_M`]).
    looking: bool,
}

impl<const N: usize, const L: usize, const W: usize, A: Arith> App<N, L, W, A> {
    /// A configured app with an empty map of the given bounds and no plan.
    /// Add landmarks with [`Self::map_mut`], set a plan, then [`Self::reset`].
    pub fn new(config: AppConfig, bounds: Bounds) -> Result<Self, ConfigError> {
        config.validate(N)?;
        Ok(Self::with(
            config,
            Map::new(bounds).map_err(ConfigError::Map)?,
        ))
    }

    /// An app with the default configuration (its particle count clamped to
    /// the capacity), an empty map of the given bounds, no plan, not ready:
    /// for nodes that are configured later, over a link.
    pub fn unconfigured(bounds: Bounds) -> Self {
        let config = AppConfig {
            particles: N.min(1000) as u32,
            ..AppConfig::default()
        };
        let mut map = Map::empty();
        // Invalid bounds leave the unit square; the node's ClearMap sets
        // real ones.
        let _ = map.reset(bounds);
        Self::with(config, map)
    }

    fn with(config: AppConfig, map: Map<L>) -> Self {
        App {
            config,
            map,
            filter: ParticleFilter::new(config.filter),
            driver: Driver::new(config.driver),
            odometry: Odometry::new(config.start_pose),
            rng: XorShiftRng::seed_from_u64(config.seed),
            detections: Detections::new(),
            steps: 0,
            ready: false,
            scanning: false,
            filter_clock: None,
            filter_time: 0,
            camera_view: false,
            looking: false,
        }
    }

    /// Times the filter's part of every [`Self::step`] (predict, update,
    /// estimate; not the sensors, the driver or the motors) with `clock`,
    /// any monotonic counter (`None`: untimed, the default).
    pub fn set_filter_clock(&mut self, clock: Option<fn() -> u64>) {
        self.filter_clock = clock;
    }

    /// The filter's time summed over the steps since [`Self::set_filter_clock`]
    /// was given a clock, in its units.
    pub fn filter_time(&self) -> u64 {
        self.filter_time
    }

    fn clock_now(&self) -> u64 {
        self.filter_clock.map_or(0, |c| c())
    }

    /// Whether [`Self::reset`] succeeded since the last change.
    pub fn is_ready(&self) -> bool {
        self.ready
    }

    /// The configuration.
    pub fn config(&self) -> &AppConfig {
        &self.config
    }

    /// Replaces the configuration (checked; unchanged on error). Takes
    /// effect at the next [`Self::reset`].
    pub fn configure(&mut self, config: AppConfig) -> Result<(), ConfigError> {
        config.validate(N)?;
        self.filter
            .set_config(config.filter)
            .map_err(ConfigError::Filter)?;
        let plan = self.driver.plan().clone();
        self.driver = Driver::new(config.driver);
        self.driver.set_plan(plan);
        self.config = config;
        self.ready = false;
        Ok(())
    }

    /// The map.
    pub fn map(&self) -> &Map<L> {
        &self.map
    }

    /// The map, to add landmarks. Changes take effect for the filter at
    /// once; call [`Self::reset`] to restart from them.
    pub fn map_mut(&mut self) -> &mut Map<L> {
        self.ready = false;
        &mut self.map
    }

    /// Sets the driver's plan (it starts from its beginning).
    pub fn set_plan(&mut self, plan: Plan<W>) {
        self.driver.set_plan(plan);
    }

    /// The driver.
    pub fn driver(&self) -> &Driver<W> {
        &self.driver
    }

    /// The filter (for particle snapshots).
    pub fn filter(&self) -> &ParticleFilter<N, A> {
        &self.filter
    }

    /// Restarts from the configuration: reseeds the generator, initialises
    /// the particles, restarts odometry and the plan.
    pub fn reset(&mut self) -> Result<(), ConfigError> {
        if self.map.is_empty() {
            return Err(ConfigError::EmptyMap);
        }
        let mut rng = XorShiftRng::seed_from_u64(self.config.seed);
        let n = self.config.particles as usize;
        match self.config.init {
            InitMode::Global => self.filter.init_global(self.map.bounds(), n, &mut rng),
            InitMode::Around { pose, sigma } => self.filter.init_around(pose, sigma, n, &mut rng),
        }
        .map_err(ConfigError::Filter)?;
        self.rng = rng;
        self.odometry = Odometry::new(self.config.start_pose);
        let plan = self.driver.plan().clone();
        self.driver.set_plan(plan);
        self.steps = 0;
        self.scanning = false;
        self.camera_view = false;
        self.looking = false;
        self.ready = true;
        Ok(())
    }

    /// Sets the app up from scratch and starts it: the configuration, a
    /// map of `bounds` holding `landmarks`, the plan, then [`Self::reset`].
    /// The one set-up of every caller that has all four at hand (the
    /// host's direct target, the boards' standalone missions). On error the
    /// app is not ready.
    pub fn set_up(
        &mut self,
        config: AppConfig,
        bounds: Bounds,
        landmarks: &[Landmark],
        plan: Plan<W>,
    ) -> Result<(), ConfigError> {
        self.configure(config)?;
        let map = self.map_mut();
        map.reset(bounds).map_err(ConfigError::Map)?;
        for l in landmarks {
            map.push(*l).map_err(ConfigError::Map)?;
        }
        self.restart(plan)
    }

    /// Starts the app from its configuration and map on `plan`
    /// ([`Self::set_plan`], then [`Self::reset`]); with an empty map it
    /// refuses before touching the plan.
    pub fn restart(&mut self, plan: Plan<W>) -> Result<(), ConfigError> {
        if self.map.is_empty() {
            return Err(ConfigError::EmptyMap);
        }
        self.set_plan(plan);
        self.reset()
    }

    /// Runs one control step of `dt_s` seconds (see the module docs).
    pub fn step<E, S, M>(
        &mut self,
        dt_s: f32,
        encoders: &mut E,
        sensor: &mut S,
        motors: &mut M,
    ) -> Result<StepOutput, StepError<E::Error, M::Error>>
    where
        E: WheelEncoders + ?Sized,
        S: BearingSensor + ?Sized,
        M: Motors + ?Sized,
    {
        if !self.ready {
            return Err(StepError::NotReady);
        }
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(StepError::InvalidDt);
        }
        let counts = match encoders.read_counts() {
            Ok(c) => c,
            Err(e) => {
                // Without motion we cannot steer: stop, best effort.
                let _ = motors.set_wheel_speeds(WheelSpeeds::STOP);
                return Err(StepError::Encoders(e));
            }
        };
        let odometry = self.odometry;
        let motion =
            self.odometry
                .update(&self.config.robot, counts, self.config.filter.integration);
        let t0 = self.clock_now();
        // Tick differences are integers times finite constants: finite; but
        // a fixed-point filter takes only so much motion a step
        // (`FilterError::OutOfRange`, before anything moves). Then the step
        // is refused whole: the odometry forgets these counts too.
        if let Err(e) = self.filter.predict(motion, &mut self.rng) {
            self.odometry = odometry;
            let _ = motors.set_wheel_speeds(WheelSpeeds::STOP);
            core_log!(warn, "step {}: motion refused", self.steps + 1);
            return Err(StepError::Motion(e));
        }
        let t1 = self.clock_now();

        let sensor_error = match sensor.read_detections(&mut self.detections) {
            Ok(()) => None,
            Err(e) => {
                self.detections.clear();
                let kind = e.kind();
                core_log!(warn, "step {}: sensor error {}", self.steps + 1, kind);
                Some(kind)
            }
        };
        let t2 = self.clock_now();
        // Cannot fail: the filter was initialised by reset().
        let update = self
            .filter
            .update(&self.detections, &self.map, &mut self.rng)
            .unwrap_or_default();
        if update.reinitialised {
            core_log!(
                warn,
                "step {}: every weight collapsed; reinitialised",
                self.steps + 1
            );
        }
        let estimate = self.filter.estimate();
        let t3 = self.clock_now();
        self.filter_time = self
            .filter_time
            .wrapping_add(t1.wrapping_sub(t0))
            .wrapping_add(t3.wrapping_sub(t2));

        let confident = estimate.position_sigma() < self.config.confident_position_m
            && estimate.heading_sigma() < self.config.confident_heading_rad;
        let on_estimate = match self.config.steer {
            SteerSource::Auto => confident,
            SteerSource::Estimate => true,
            SteerSource::Odometry => false,
        };
        let pose = if on_estimate {
            estimate.pose
        } else {
            self.odometry.pose()
        };
        let localised = self.filter.is_localised_with(&estimate);
        let (command, drive_mode) = self.drive(&estimate, &pose, localised, dt_s);
        let wheels = self.config.robot.wheel_speeds(command);
        motors.set_wheel_speeds(wheels).map_err(StepError::Motors)?;
        self.steps = self.steps.wrapping_add(1);
        Ok(StepOutput {
            step: self.steps,
            estimate,
            odometry: self.odometry.pose(),
            motion,
            update,
            sensor_error,
            steered_on_estimate: on_estimate,
            command,
            wheels,
            progress: self.driver.progress(),
            localised,
            drive_mode,
        })
    }
}

#[cfg(test)]
mod tests;
