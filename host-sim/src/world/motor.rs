//! The world's motor model: what a DC gearmotor behind an H-bridge does with
//! a duty, and the wheel-speed loop that drives it.
//!
//! A [`MotorPlant`] is a first-order lag (the rotor's and wheel's inertia)
//! towards a steady speed that is zero inside a dead band (static friction)
//! and linear in the duty above it, saturated at full duty:
//!
//! ```text
//! τ dv/dt = v_ss − v
//! v_ss(d) = g · v_max · sign(d) · max(|d| − d₀, 0) / (1 − d₀)  −  load (towards 0)
//! ```
//!
//! with `d` clamped to `[−1, 1]`, `g` a gain (1 nominal; the world's
//! per-step actuator noise and a battery's sag change it) and `load` a speed
//! the wheel loses to a load torque (a slope, a carpet), never reversing it.
//! Within a sub-step the lag is integrated exactly.
//!
//! [`LagWheels`] is the simulated robot's two motors under the firmware
//! board's wheel-speed loop ([`robot_drivers::speed::SpeedLoop`], the code
//! the board runs in its timer interrupt) at `robot.toml`'s rate, reading
//! the world's (quantised) encoder counts: with `--motor-model lag`, a
//! step's wheel set-points from the firmware are the loop's targets, and
//! the wheels move as this plant under that loop does.
//!
//! [`step_response`] runs one wheel through a set-point step (and
//! optionally a load step): what `host-sim wheel-step` plots, and what the
//! settling tests below hold.
//!
//! # Examples
//!
//! ```
//! use host_sim::robot_file::RobotFile;
//! use host_sim::world::motor::{step_response, StepSpec};
//!
//! let robot = RobotFile::builtin();
//! let r = step_response(&robot, &StepSpec::default());
//! let s = r.settling(0.0, 0.02).unwrap();
//! assert!(s.settle_s < 0.15 && s.steady_error_mps.abs() < 0.002);
//! ```

use crate::robot_file::RobotFile;
use firmware::hal::{EncoderCounts, WheelSpeeds};
use robot_drivers::speed::{SpeedLoop, SpeedLoopConfig};

/// A motor's parameters (`robot.toml`'s `[motor]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorParams {
    /// Rim speed at full duty, unloaded, m/s.
    pub no_load_speed_mps: f64,
    /// The smallest duty that turns the wheel, in `[0, 1)`.
    pub deadband_duty: f64,
    /// The lag's time constant, s.
    pub time_constant_s: f64,
}

/// Why motor parameters were refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MotorParamsError {
    /// `no_load_speed_mps` is not finite and positive.
    Speed,
    /// `deadband_duty` is not in `[0, 1)`.
    Deadband,
    /// `time_constant_s` is not finite and positive.
    TimeConstant,
}

impl MotorParams {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), MotorParamsError> {
        if !(self.no_load_speed_mps.is_finite() && self.no_load_speed_mps > 0.0) {
            return Err(MotorParamsError::Speed);
        }
        if !(0.0..1.0).contains(&self.deadband_duty) {
            return Err(MotorParamsError::Deadband);
        }
        if !(self.time_constant_s.is_finite() && self.time_constant_s > 0.0) {
            return Err(MotorParamsError::TimeConstant);
        }
        Ok(())
    }
}

/// One motor and its wheel: the speed state of the lag.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorPlant {
    params: MotorParams,
    speed_mps: f64,
}

impl MotorPlant {
    /// A wheel at rest.
    pub fn new(params: MotorParams) -> Self {
        MotorPlant {
            params,
            speed_mps: 0.0,
        }
    }

    /// The rim speed now, m/s.
    pub fn speed_mps(&self) -> f64 {
        self.speed_mps
    }

    /// The speed the wheel settles at for a duty, a gain and a load.
    pub fn steady_speed(&self, duty: f64, gain: f64, load_mps: f64) -> f64 {
        let p = &self.params;
        let d = if duty.is_finite() {
            duty.clamp(-1.0, 1.0)
        } else {
            0.0
        };
        let above = (d.abs() - p.deadband_duty).max(0.0) / (1.0 - p.deadband_duty);
        let v = gain * p.no_load_speed_mps * above;
        let v = (v - load_mps.max(0.0)).max(0.0);
        if d < 0.0 {
            -v
        } else {
            v
        }
    }

    /// Holds a duty for `h_s` seconds; returns the rim distance travelled.
    pub fn advance(&mut self, duty: f64, gain: f64, load_mps: f64, h_s: f64) -> f64 {
        let target = self.steady_speed(duty, gain, load_mps);
        let tau = self.params.time_constant_s;
        let decay = (-h_s / tau).exp();
        let gap = self.speed_mps - target;
        let distance = target * h_s + gap * tau * (1.0 - decay);
        self.speed_mps = target + gap * decay;
        distance
    }
}

/// The simulated robot's two motors under the wheel-speed loop.
#[derive(Clone, Debug)]
pub struct LagWheels {
    speed_loop: SpeedLoop,
    plants: [MotorPlant; 2],
}

impl LagWheels {
    /// Both wheels at rest, with `robot.toml`'s motor and loop for a robot
    /// whose encoders give `metres_per_tick`.
    pub fn new(robot: &RobotFile, metres_per_tick: f32) -> Self {
        let config: SpeedLoopConfig = robot.speed_loop_config_for(metres_per_tick);
        let speed_loop = match SpeedLoop::new(config) {
            Ok(l) => l,
            // robot.toml's loop is validated by its tests.
            Err(e) => panic!("robot.toml [speed_control]: {e}"),
        };
        let plant = MotorPlant::new(robot.motor_params());
        LagWheels {
            speed_loop,
            plants: [plant; 2],
        }
    }

    /// Sub-steps of the loop in `dt_s` (at least one).
    pub fn substeps(&self, dt_s: f64) -> u32 {
        let n = (dt_s * f64::from(self.speed_loop.config().rate_hz)).round();
        if n.is_finite() && n >= 1.0 {
            n.min(1e6) as u32
        } else {
            1
        }
    }

    /// Sets the loop's targets.
    pub fn set_targets(&mut self, wheels: WheelSpeeds) {
        self.speed_loop.set_targets(wheels);
    }

    /// One loop period of `h_s`: reads `counts`, sets the duties, moves the
    /// plants with their gains; returns each wheel's rim distance.
    pub fn tick(&mut self, counts: EncoderCounts, gains: [f64; 2], h_s: f64) -> [f64; 2] {
        let d = self.speed_loop.update(counts);
        [
            self.plants[0].advance(f64::from(d.left), gains[0], 0.0, h_s),
            self.plants[1].advance(f64::from(d.right), gains[1], 0.0, h_s),
        ]
    }

    /// The wheels' rim speeds now, m/s.
    pub fn speeds(&self) -> [f64; 2] {
        [self.plants[0].speed_mps(), self.plants[1].speed_mps()]
    }
}

/// A step response's set-up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepSpec {
    /// The set-point from t = 0, m/s.
    pub target_mps: f64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// A load step: at this time the wheel starts losing `load_mps`.
    pub load_at_s: Option<f64>,
    /// The load's speed loss at the motor's duty, m/s.
    pub load_mps: f64,
    /// Plant integration steps per control period.
    pub plant_substeps: u32,
}

impl Default for StepSpec {
    /// 0.3 m/s for 1 s, no load.
    fn default() -> Self {
        StepSpec {
            target_mps: 0.3,
            duration_s: 1.0,
            load_at_s: None,
            load_mps: 0.15,
            plant_substeps: 10,
        }
    }
}

/// One sample of a step response.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepSample {
    /// Time, s.
    pub t_s: f64,
    /// The wheel's true rim speed, m/s.
    pub speed_mps: f64,
    /// The loop's measured (filtered) speed, m/s.
    pub measured_mps: f64,
    /// The duty applied.
    pub duty: f64,
}

/// A step response.
#[derive(Clone, Debug, PartialEq)]
pub struct StepResponse {
    /// What was run.
    pub spec: StepSpec,
    /// One sample per control period.
    pub samples: Vec<StepSample>,
}

/// How a response settled after an event.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settling {
    /// Time from the event until the speed stays within the band, s.
    pub settle_s: f64,
    /// Mean error (target − speed) over the last 0.2 s, m/s.
    pub steady_error_mps: f64,
    /// Largest overshoot above the target after the event, m/s.
    pub overshoot_mps: f64,
    /// Largest drop below the target after the event (a load step's
    /// dip), m/s.
    pub dip_mps: f64,
}

impl StepResponse {
    /// How the speed settled after `from_s`: the time until it stays within
    /// `band` (a fraction of the target) to the end, the steady-state error
    /// over the last 0.2 s. `None` if it never settles.
    pub fn settling(&self, from_s: f64, band: f64) -> Option<Settling> {
        let target = self.spec.target_mps;
        let tol = band * target.abs();
        let after: Vec<&StepSample> = self.samples.iter().filter(|s| s.t_s > from_s).collect();
        let last_out = after
            .iter()
            .rposition(|s| (s.speed_mps - target).abs() > tol);
        let settle_s = match last_out {
            None => after.first()?.t_s - from_s,
            Some(i) if i + 1 < after.len() => after[i + 1].t_s - from_s,
            Some(_) => return None,
        };
        let end = self.samples.last()?.t_s;
        let tail: Vec<f64> = self
            .samples
            .iter()
            .filter(|s| s.t_s > end - 0.2)
            .map(|s| target - s.speed_mps)
            .collect();
        let steady_error_mps = tail.iter().sum::<f64>() / tail.len().max(1) as f64;
        let overshoot_mps = after
            .iter()
            .map(|s| s.speed_mps - target)
            .fold(0.0f64, f64::max);
        let dip_mps = after
            .iter()
            .map(|s| target - s.speed_mps)
            .fold(0.0f64, f64::max);
        Some(Settling {
            settle_s,
            steady_error_mps,
            overshoot_mps,
            dip_mps,
        })
    }
}

/// Runs one wheel of `robot` (its motor, its loop, its encoder resolution)
/// through `spec`: the loop reads the wheel's quantised encoder count each
/// period; the plant is integrated in `plant_substeps` pieces between.
pub fn step_response(robot: &RobotFile, spec: &StepSpec) -> StepResponse {
    let mpt = f64::from(robot.diff_drive().metres_per_tick());
    let mut lp = match SpeedLoop::new(robot.speed_loop_config()) {
        Ok(l) => l,
        Err(e) => panic!("robot.toml [speed_control]: {e}"),
    };
    let mut plant = MotorPlant::new(robot.motor_params());
    let rate = f64::from(lp.config().rate_hz);
    let period = 1.0 / rate;
    let n = (spec.duration_s * rate).round().max(1.0) as u32;
    let sub = spec.plant_substeps.max(1);
    let h = period / f64::from(sub);
    let mut ticks = 0.0f64;
    let mut samples = Vec::with_capacity(n as usize + 1);
    lp.set_targets(WheelSpeeds {
        left_mps: spec.target_mps as f32,
        right_mps: 0.0,
    });
    for k in 0..n {
        let t = f64::from(k) * period;
        let count = ticks.floor() as i64 as i32;
        let d = lp.update(EncoderCounts {
            left: count,
            right: 0,
        });
        let load = match spec.load_at_s {
            Some(at) if t >= at => spec.load_mps,
            _ => 0.0,
        };
        for _ in 0..sub {
            ticks += plant.advance(f64::from(d.left), 1.0, load, h) / mpt;
        }
        samples.push(StepSample {
            t_s: t + period,
            speed_mps: plant.speed_mps(),
            measured_mps: f64::from(lp.measured().left_mps),
            duty: f64::from(d.left),
        });
    }
    StepResponse {
        spec: *spec,
        samples,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> MotorParams {
        RobotFile::builtin().motor_params()
    }

    #[test]
    fn plant_has_a_dead_band_a_linear_range_and_saturation() {
        let p = MotorPlant::new(params());
        assert_eq!(p.steady_speed(0.05, 1.0, 0.0), 0.0);
        assert!((p.steady_speed(1.0, 1.0, 0.0) - 0.6).abs() < 1e-6);
        assert!((p.steady_speed(2.0, 1.0, 0.0) - 0.6).abs() < 1e-6);
        assert!((p.steady_speed(-1.0, 1.0, 0.0) + 0.6).abs() < 1e-6);
        assert_eq!(p.steady_speed(0.3, 1.0, 5.0), 0.0); // load never reverses
        assert_eq!(p.steady_speed(f64::NAN, 1.0, 0.0), 0.0);
    }

    #[test]
    fn plant_lags_with_its_time_constant() {
        let mut p = MotorPlant::new(params());
        // One time constant at full duty: 1 − 1/e of the way.
        p.advance(1.0, 1.0, 0.0, 0.05);
        assert!((p.speed_mps() - 0.6 * (1.0 - (-1.0f64).exp())).abs() < 1e-6);
    }

    #[test]
    fn plant_distance_is_the_integral_of_its_speed() {
        let (mut a, mut b) = (MotorPlant::new(params()), MotorPlant::new(params()));
        let one = a.advance(0.7, 1.0, 0.0, 0.1);
        let many: f64 = (0..1000).map(|_| b.advance(0.7, 1.0, 0.0, 1e-4)).sum();
        assert!((one - many).abs() < 1e-9, "{one} {many}");
    }

    /// The loop's promise for robot.toml's gains: a 0.3 m/s step settles
    /// within ±2 % in under 0.15 s (three motor time constants) with under
    /// 2 mm/s of steady-state error and under 2 % overshoot.
    #[test]
    fn step_settles_within_the_stated_time_and_error() {
        let r = step_response(&RobotFile::builtin(), &StepSpec::default());
        let s = r.settling(0.0, 0.02).expect("settles");
        assert!(s.settle_s < 0.15, "{s:?}");
        assert!(s.steady_error_mps.abs() < 0.002, "{s:?}");
        assert!(s.overshoot_mps < 0.02 * 0.3, "{s:?}");
    }

    /// A load that costs 0.15 m/s open loop (half the set-point) is
    /// rejected: back within ±2 % in under 0.25 s, the same steady error.
    #[test]
    fn load_step_is_rejected_within_the_stated_time() {
        let spec = StepSpec {
            duration_s: 1.5,
            load_at_s: Some(0.6),
            ..StepSpec::default()
        };
        let r = step_response(&RobotFile::builtin(), &spec);
        let s = r.settling(0.6, 0.02).expect("recovers");
        assert!(s.settle_s < 0.25, "{s:?}");
        assert!(s.steady_error_mps.abs() < 0.002, "{s:?}");
        // The dip is real (the test would pass vacuously without it).
        assert!(s.dip_mps > 0.01, "{s:?}");
    }

    /// Without the integral the load is not rejected: the tests above can
    /// fail.
    #[test]
    fn without_the_integral_the_load_leaves_an_error() {
        let mut robot = RobotFile::builtin();
        robot.speed_control.ki = 0.0;
        let spec = StepSpec {
            duration_s: 1.5,
            load_at_s: Some(0.6),
            ..StepSpec::default()
        };
        let r = step_response(&robot, &spec);
        let err = r.settling(0.6, 0.02).map_or(1.0, |s| s.steady_error_mps);
        assert!(err > 0.02, "{err}");
    }

    /// Open loop (feed-forward only) the dead band is covered but a
    /// battery at 80 % leaves the wheel 20 % slow; closed loop it holds.
    #[test]
    fn lag_wheels_hold_the_set_point_against_a_weak_battery() {
        let robot = RobotFile::builtin();
        let mpt = robot.diff_drive().metres_per_tick();
        let mut w = LagWheels::new(&robot, mpt);
        w.set_targets(WheelSpeeds {
            left_mps: 0.3,
            right_mps: -0.2,
        });
        let mut ticks = [0.0f64; 2];
        let n = w.substeps(1.0);
        assert_eq!(n, 100);
        for _ in 0..n {
            let counts = EncoderCounts {
                left: ticks[0].round() as i32,
                right: ticks[1].round() as i32,
            };
            let d = w.tick(counts, [0.8, 0.8], 0.01);
            ticks[0] += d[0] / f64::from(mpt);
            ticks[1] += d[1] / f64::from(mpt);
        }
        let v = w.speeds();
        assert!(
            (v[0] - 0.3).abs() < 0.01 && (v[1] + 0.2).abs() < 0.01,
            "{v:?}"
        );
    }
}
