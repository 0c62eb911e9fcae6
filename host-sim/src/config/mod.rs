//! The simulation's configuration: defaults, a TOML file, command-line
//! overrides, and one validation that names the first problem.
//!
//! Every key of the TOML file has the name of its command-line flag with
//! `-` spelled `_` (`--map-half` is `map_half`); the advanced sections
//! `[world]`, `[robot]`, `[filter]` and `[driver]` have no flags. Unknown
//! keys are errors, so a typo cannot silently fall back to a default. The
//! run writes the configuration it used, every noise value included, as
//! `config.toml`, which can be passed back with `--config` to reproduce it.

use firmware::driver::{DriverConfig, Segment};
use firmware::filter::FilterConfig;
use firmware::model::DiffDrive;
use serde::{Deserialize, Serialize};
use std::path::Path;

mod error;
mod lists;

pub use error::{ConfigError, ListError, ListKind};
pub use lists::{list_argument, parse_commands, parse_waypoints};

/// Most particles the simulator can run (its largest filter capacity).
pub const MAX_PARTICLES: u32 = 131_072;
/// Most landmarks a map may hold.
pub const MAX_LANDMARKS: u32 = 256;
/// Most waypoints or command segments in a plan.
pub const MAX_PLAN: usize = 1024;
/// Most detections the simulated sensor may report a step (the wire's and
/// the host's firmware builds' capacity, `firmware::hal::MAX_DETECTIONS`).
pub const MAX_DETECTIONS: u32 = firmware::hal::MAX_DETECTIONS as u32;

/// The seed's three simulation modes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Random waypoints from a seeded stream, for `steps` steps.
    #[default]
    Random,
    /// The given waypoints in order, stopping on the last.
    Chosen,
    /// Open-loop command segments of speed, turn rate and duration.
    Specific,
}

impl Mode {
    /// The mode's name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Random => "random",
            Mode::Chosen => "chosen",
            Mode::Specific => "specific",
        }
    }
}

/// Which landmarks the sensor reports each step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Obs {
    /// One random landmark in view (the seed's method).
    One,
    /// Every landmark in view.
    #[default]
    All,
}

/// Whether the sensor tells which landmark it saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Correspondence {
    /// Each detection carries the landmark's id (the seed's filter knows
    /// which landmark it measured).
    #[default]
    Known,
    /// Detections carry only a class; the filter associates by class.
    Class,
}

/// How the world's wheels follow the firmware's set-points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MotorModel {
    /// Each wheel turns at its set-point for the whole step (with the
    /// actuator noise): the firmware's set-points are the wheel speeds.
    #[default]
    Ideal,
    /// `robot.toml`'s motor (first-order lag, dead band, saturation) under
    /// the board's wheel-speed PI (`robot_drivers::speed`) at its rate, on
    /// the world's encoder counts (`world::motor`).
    Lag,
}

impl MotorModel {
    /// Whether this is the default (`ideal`; `config.toml` then leaves the
    /// key out, so files written before the key existed stay the same).
    pub fn is_ideal(&self) -> bool {
        *self == MotorModel::Ideal
    }

    /// The model's name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            MotorModel::Ideal => "ideal",
            MotorModel::Lag => "lag",
        }
    }
}

/// Noise of the simulated world (the truth the filter does not see).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldNoise {
    /// Relative error between a wheel's commanded and actual rotation
    /// (standard deviation per step).
    pub actuator_sigma: f32,
    /// Relative slip between a wheel's rotation and its ground travel
    /// (standard deviation per step): what makes odometry drift.
    pub slip_sigma: f32,
    /// Encoder miscount, ticks (standard deviation per step, accumulating).
    pub tick_sigma: f32,
}

impl Default for WorldNoise {
    fn default() -> Self {
        WorldNoise {
            actuator_sigma: 0.02,
            slip_sigma: 0.02,
            tick_sigma: 0.5,
        }
    }
}

/// Everything a run is configured with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Simulation mode.
    pub mode: Mode,
    /// Seed of every random stream of the run (map, world, sensor, filter).
    pub seed: u64,
    /// Steps to run (random mode), or the most steps (other modes).
    pub steps: u32,
    /// Active particles.
    pub particles: u32,
    /// Landmarks on the generated map.
    pub landmarks: u32,
    /// Half the side of the square map, metres.
    pub map_half: f32,
    /// Sensor field of view, degrees (360: all around).
    pub fov_deg: f32,
    /// Standard deviation of the bearing noise, degrees.
    pub bearing_noise_deg: f32,
    /// Which landmarks the sensor reports.
    pub obs: Obs,
    /// Whether detections carry landmark ids.
    pub correspondence: Correspondence,
    /// Probability that the sensor reports a wrong class.
    pub class_confusion: f32,
    /// Probability, per genuine detection, of an extra spurious detection
    /// at a random bearing.
    pub outlier_rate: f32,
    /// Most detections the sensor reports a step (a camera whose frames
    /// carry at most this many; the first in id order are kept), 1 to
    /// [`MAX_DETECTIONS`]. A firmware built with a smaller detection
    /// capacity (the micro:bit's 16) needs a run within it. Absent from
    /// `config.toml` at its default, 64, so files from before the key
    /// stay the same.
    #[serde(skip_serializing_if = "SimConfig::is_default_max_detections")]
    pub max_detections: u32,
    /// Control period, seconds.
    pub dt: f32,
    /// Teleport the true robot to a random pose before this step (a
    /// kidnapping the firmware is not told about); none if absent.
    pub kidnap_at: Option<u32>,
    /// The robot's true (and odometry's) start pose `[x, y, θ]`, metres and
    /// radians.
    pub start: [f32; 3],
    /// Waypoints `[x, y]` for chosen mode.
    pub waypoints: Vec<[f32; 2]>,
    /// Segments `[speed m/s, turn rate rad/s, duration s]` for specific mode.
    pub commands: Vec<[f32; 3]>,
    /// Take a particle snapshot every this many steps (0: only first and
    /// last).
    pub snapshot_every: u32,
    /// Margin, metres, that the firmware's motion guard keeps between the
    /// estimate's cloud and the map's edge (`guard_margin_m` in the TOML).
    pub guard_margin_m: f32,
    /// Filter bearing σ in degrees, if not the sensor's own.
    pub filter_bearing_noise_deg: Option<f32>,
    /// Filter class-confusion probability, if not the sensor's own.
    pub filter_class_confusion: Option<f32>,
    /// How the wheels follow the set-points (`motor_model` in the TOML,
    /// `--motor-model`; absent means `ideal`).
    #[serde(skip_serializing_if = "MotorModel::is_ideal")]
    pub motor_model: MotorModel,
    /// World noise.
    pub world: WorldNoise,
    /// The robot.
    pub robot: DiffDrive,
    /// Filter tuning (its bearing σ, field of view and class confusion
    /// follow the sensor's).
    pub filter: FilterConfig,
    /// Waypoint follower.
    pub driver: DriverConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            mode: Mode::Random,
            seed: 1,
            steps: 600,
            particles: 1000,
            landmarks: 40,
            map_half: 50.0,
            fov_deg: 360.0,
            bearing_noise_deg: 2.0,
            obs: Obs::All,
            correspondence: Correspondence::Known,
            class_confusion: 0.0,
            outlier_rate: 0.0,
            max_detections: MAX_DETECTIONS,
            dt: 0.1,
            kidnap_at: None,
            start: [0.0, 0.0, 0.0],
            waypoints: Vec::new(),
            commands: Vec::new(),
            snapshot_every: 25,
            guard_margin_m: 0.5,
            filter_bearing_noise_deg: None,
            filter_class_confusion: None,
            motor_model: MotorModel::Ideal,
            world: WorldNoise::default(),
            robot: DiffDrive::default(),
            filter: FilterConfig::default(),
            driver: DriverConfig::default(),
        }
    }
}

impl SimConfig {
    /// Whether `n` is the default detection capacity (serde's
    /// `skip_serializing_if`).
    fn is_default_max_detections(n: &u32) -> bool {
        *n == MAX_DETECTIONS
    }

    /// Reads a TOML file; missing keys take their defaults.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        toml::from_str(&text).map_err(|source| ConfigError::Toml {
            path: Some(path.to_path_buf()),
            source: Box::new(source),
        })
    }

    /// Parses TOML text; missing keys take their defaults.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|source| ConfigError::Toml {
            path: None,
            source: Box::new(source),
        })
    }

    /// The configuration as TOML (what `config.toml` holds).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot serialise: {e}\n"))
    }

    /// Checks everything, naming the first problem.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use ConfigError as E;
        let finite_pos = |v: f32| v.is_finite() && v > 0.0;
        let check = |ok: bool, key: &'static str, expected: &'static str, got: f32| {
            if ok {
                Ok(())
            } else {
                Err(E::OutOfRange { key, expected, got })
            }
        };
        if self.particles == 0 {
            return Err(E::Zero {
                key: "--particles",
                why: "",
            });
        }
        if self.particles > MAX_PARTICLES {
            return Err(E::TooManyParticles(self.particles));
        }
        if self.landmarks == 0 {
            return Err(E::Zero {
                key: "--landmarks",
                why: ": an empty map cannot localise",
            });
        }
        if self.landmarks > MAX_LANDMARKS {
            return Err(E::TooManyLandmarks(self.landmarks));
        }
        if !(1..=MAX_DETECTIONS).contains(&self.max_detections) {
            return Err(E::MaxDetections(self.max_detections));
        }
        check(
            finite_pos(self.map_half) && self.map_half <= 1.0e5,
            "--map-half",
            "a positive number of metres up to 100000",
            self.map_half,
        )?;
        check(
            self.guard_margin_m.is_finite() && self.guard_margin_m >= 0.0,
            "guard_margin_m",
            "a margin of 0 metres or more",
            self.guard_margin_m,
        )?;
        let fov = self.fov_deg;
        check(
            fov.is_finite() && fov > 0.0 && fov <= 360.0,
            "--fov-deg",
            "in (0, 360]",
            fov,
        )?;
        let noise = self.bearing_noise_deg;
        check(
            noise.is_finite() && (0.0..=90.0).contains(&noise),
            "--bearing-noise-deg",
            "in [0, 90]",
            noise,
        )?;
        if let Some(p) = self.filter_class_confusion {
            check(
                p.is_finite() && (0.0..1.0).contains(&p),
                "filter_class_confusion",
                "in [0, 1)",
                p,
            )?;
        }
        if let Some(f) = self.filter_bearing_noise_deg {
            check(
                f.is_finite() && f > 0.0 && f <= 90.0,
                "filter_bearing_noise_deg",
                "in (0, 90]",
                f,
            )?;
        }
        for (name, p) in [
            ("--class-confusion", self.class_confusion),
            ("--outlier-rate", self.outlier_rate),
        ] {
            check(
                p.is_finite() && (0.0..=1.0).contains(&p),
                name,
                "a probability in [0, 1]",
                p,
            )?;
        }
        check(
            finite_pos(self.dt) && self.dt <= 10.0,
            "--dt",
            "in (0, 10] seconds",
            self.dt,
        )?;
        if self.steps == 0 {
            return Err(E::Zero {
                key: "--steps",
                why: "",
            });
        }
        if let Some(at) = self.kidnap_at {
            if at == 0 || at > self.steps {
                return Err(E::KidnapOutside {
                    at,
                    steps: self.steps,
                });
            }
        }
        if self.start.iter().any(|v| !v.is_finite()) {
            return Err(E::StartNotFinite);
        }
        let half = self.map_half;
        let [x, y, _] = self.start;
        if x.abs() > half || y.abs() > half {
            return Err(E::StartOutside { x, y, half });
        }
        for (name, v) in [
            ("world.actuator_sigma", self.world.actuator_sigma),
            ("world.slip_sigma", self.world.slip_sigma),
            ("world.tick_sigma", self.world.tick_sigma),
        ] {
            check(
                v.is_finite() && v >= 0.0,
                name,
                "finite and non-negative",
                v,
            )?;
        }
        self.robot.validate().map_err(E::Robot)?;
        self.driver.validate().map_err(E::Driver)?;
        self.filter_config().validate().map_err(E::Filter)?;
        match self.mode {
            Mode::Random => {}
            Mode::Chosen => {
                if self.waypoints.is_empty() {
                    return Err(E::NoWaypoints);
                }
                if self.waypoints.len() > MAX_PLAN {
                    return Err(E::TooManyWaypoints(self.waypoints.len()));
                }
                for (i, &[x, y]) in self.waypoints.iter().enumerate() {
                    if !(x.is_finite() && y.is_finite()) {
                        return Err(E::WaypointNotFinite(i + 1));
                    }
                    if x.abs() > half || y.abs() > half {
                        return Err(E::WaypointOutside {
                            index: i + 1,
                            x,
                            y,
                            half,
                        });
                    }
                }
            }
            Mode::Specific => {
                if self.commands.is_empty() {
                    return Err(E::NoCommands);
                }
                if self.commands.len() > MAX_PLAN {
                    return Err(E::TooManySegments(self.commands.len()));
                }
                for (i, &[v, w, t]) in self.commands.iter().enumerate() {
                    if !(v.is_finite() && w.is_finite() && t.is_finite()) {
                        return Err(E::SegmentNotFinite(i + 1));
                    }
                    if t < 0.0 {
                        return Err(E::NegativeDuration { index: i + 1, t });
                    }
                }
                let total: f32 = self.commands.iter().map(|c| c[2]).sum();
                if total <= 0.0 {
                    return Err(E::NoDuration);
                }
            }
        }
        Ok(())
    }

    /// The filter configuration the firmware gets: the `[filter]` tuning with
    /// the sensor's bearing σ, field of view and class-confusion rate (a
    /// matched model; `filter_bearing_noise_deg` and `filter_class_confusion`
    /// override the first and the last).
    pub fn filter_config(&self) -> FilterConfig {
        let sigma_deg = self
            .filter_bearing_noise_deg
            .unwrap_or(self.bearing_noise_deg)
            // A noise-free sensor still needs a likelihood of finite width.
            .max(0.05);
        FilterConfig {
            bearing_sigma_rad: sigma_deg.to_radians(),
            fov_half_rad: (0.5 * self.fov_deg).to_radians().min(core::f32::consts::PI),
            // The filter's model needs a probability below 1.
            class_confusion: self
                .filter_class_confusion
                .unwrap_or(self.class_confusion)
                .min(0.99),
            ..self.filter
        }
    }

    /// The command segments as the driver takes them.
    pub fn segments(&self) -> Vec<Segment> {
        self.commands
            .iter()
            .map(|&[v, w, t]| Segment {
                speed_mps: v,
                turn_rate_rps: w,
                duration_s: t,
            })
            .collect()
    }

    /// Steps a run takes: `steps` in random mode; in specific mode the
    /// commands' total duration (at most `steps`); in chosen mode `steps`
    /// is a cap (the run ends when the robot stops on the last waypoint).
    pub fn planned_steps(&self) -> u32 {
        match self.mode {
            Mode::Specific => {
                let total: f32 = self.commands.iter().map(|c| c[2]).sum();
                let n = (total / self.dt).ceil() as u32;
                n.clamp(1, self.steps.max(1))
            }
            _ => self.steps,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip_through_toml() {
        let c = SimConfig::default();
        c.validate().unwrap();
        let back = SimConfig::from_toml(&c.to_toml()).unwrap();
        assert_eq!(c, back);
        // The detection capacity is written only when it is not the
        // default, and read back.
        assert!(!c.to_toml().contains("max_detections"));
        let sixteen = SimConfig {
            max_detections: 16,
            ..SimConfig::default()
        };
        assert!(sixteen.to_toml().contains("max_detections = 16"));
        assert_eq!(SimConfig::from_toml(&sixteen.to_toml()).unwrap(), sixteen);
    }

    #[test]
    fn partial_files_take_defaults_and_typos_are_errors() {
        let c = SimConfig::from_toml("particles = 500\n[filter]\nresample_ess = 0.3\n").unwrap();
        assert_eq!(c.particles, 500);
        assert_eq!(c.filter.resample_ess, 0.3);
        assert_eq!(c.landmarks, 40);
        let e = SimConfig::from_toml("particels = 500\n").unwrap_err();
        assert!(e.to_string().contains("particels"), "{e}");
        let e = SimConfig::from_toml("[filter]\nresampler = \"magic\"\n").unwrap_err();
        assert!(e.to_string().contains("magic"), "{e}");
    }

    #[test]
    fn lists_parse_and_malformed_ones_are_named() {
        assert_eq!(
            parse_waypoints("1,2; 3.5,-4\n").unwrap(),
            vec![[1.0, 2.0], [3.5, -4.0]]
        );
        assert_eq!(
            parse_waypoints("# header\n1,2\n3,4 # comment\n").unwrap(),
            vec![[1.0, 2.0], [3.0, 4.0]]
        );
        assert_eq!(parse_commands("1,0.5,10").unwrap(), vec![[1.0, 0.5, 10.0]]);
        for bad in ["1", "1,2,3", "a,b", "1,NaN", "1,inf", "", ";;"] {
            assert!(parse_waypoints(bad).is_err(), "{bad:?} accepted");
        }
        let e = parse_waypoints("1,2;3,x").unwrap_err().to_string();
        assert!(e.contains("waypoint 2") && e.contains("`x`"), "{e}");
        assert!(parse_commands("1,2").is_err());
    }

    #[test]
    fn validation_names_each_bad_input() {
        type Mutation = Box<dyn Fn(&mut SimConfig)>;
        let cases: Vec<(&str, Mutation)> = vec![
            (
                "--particles must be at least 1",
                Box::new(|c| c.particles = 0),
            ),
            (
                "exceeds the simulator's capacity",
                Box::new(|c| c.particles = MAX_PARTICLES + 1),
            ),
            ("empty map", Box::new(|c| c.landmarks = 0)),
            (
                "--max-detections 0 must be in 1 to 64",
                Box::new(|c| c.max_detections = 0),
            ),
            (
                "--max-detections 65 must be in 1 to 64",
                Box::new(|c| c.max_detections = 65),
            ),
            ("guard_margin_m", Box::new(|c| c.guard_margin_m = -1.0)),
            (
                "exceeds the map capacity",
                Box::new(|c| c.landmarks = MAX_LANDMARKS + 1),
            ),
            ("--map-half", Box::new(|c| c.map_half = f32::NAN)),
            ("--fov-deg", Box::new(|c| c.fov_deg = 0.0)),
            ("--fov-deg", Box::new(|c| c.fov_deg = 400.0)),
            (
                "--bearing-noise-deg",
                Box::new(|c| c.bearing_noise_deg = f32::NAN),
            ),
            ("--dt", Box::new(|c| c.dt = -0.1)),
            ("--steps", Box::new(|c| c.steps = 0)),
            ("--kidnap-at", Box::new(|c| c.kidnap_at = Some(601))),
            ("--class-confusion", Box::new(|c| c.class_confusion = 1.5)),
            ("--outlier-rate", Box::new(|c| c.outlier_rate = f32::NAN)),
            ("world.slip_sigma", Box::new(|c| c.world.slip_sigma = -1.0)),
            ("[robot]", Box::new(|c| c.robot.wheel_base_m = 0.0)),
            ("[filter]", Box::new(|c| c.filter.resample_ess = 2.0)),
            ("[driver]", Box::new(|c| c.driver.speed_mps = f32::INFINITY)),
            ("needs --waypoints", Box::new(|c| c.mode = Mode::Chosen)),
            (
                "outside the map",
                Box::new(|c| {
                    c.mode = Mode::Chosen;
                    c.waypoints = vec![[0.0, 0.0], [60.0, 0.0]];
                }),
            ),
            ("needs --commands", Box::new(|c| c.mode = Mode::Specific)),
            (
                "negative duration",
                Box::new(|c| {
                    c.mode = Mode::Specific;
                    c.commands = vec![[1.0, 0.0, -1.0]];
                }),
            ),
            ("start", Box::new(|c| c.start = [f32::NAN, 0.0, 0.0])),
        ];
        for (want, mutate) in cases {
            let mut c = SimConfig::default();
            mutate(&mut c);
            let e = c.validate().expect_err(want).to_string();
            assert!(e.contains(want), "expected `{want}` in `{e}`");
            assert!(!e.contains('\n'));
        }
    }
}
