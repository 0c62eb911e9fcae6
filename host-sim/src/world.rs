//! The simulated world: the true robot, the generated map, and what its
//! encoders and bearing sensor read (which reach the firmware through the
//! core's replay devices, `firmware::hil::Replay*`).
//!
//! The world computes in `f64` and exact arc kinematics; the firmware sees
//! only what real hardware would give it: integer encoder counts and noisy
//! bearings. Each concern draws from its own seeded stream (map, motion,
//! sensor), so changing, say, the sensor noise does not change the map.

use crate::config::{Correspondence, MotorModel, Obs, SimConfig};
use crate::record::DetectionRecord;
use firmware::geometry::{bearing, in_view, wrap};
use firmware::hal::{Detection, Detections, EncoderCounts, WheelSpeeds};
use firmware::map::{Bounds, Class, Landmark};
use firmware::model::{DiffDrive, Pose};
use firmware::sampling;
use rand_core::SeedableRng;
use rand_xorshift::XorShiftRng;
use std::f64::consts::PI;

pub mod motor;

/// Stream identifiers mixed into the run seed, one per concern.
const MAP_STREAM: u64 = 0x6d61_7000;
const MOTION_STREAM: u64 = 0x6d6f_7400;
const SENSOR_STREAM: u64 = 0x7365_6e00;

/// A seed for one concern of a run.
pub fn stream_seed(seed: u64, stream: u64) -> u64 {
    // SplitMix64 finaliser: nearby run seeds give unrelated streams.
    let mut z = seed ^ stream;
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Generates the seed's map: `n` landmarks uniformly over the square of
/// half-side `half`, each a random colour, ids `0..n`.
pub fn generate_map(seed: u64, n: u32, half: f32) -> Vec<Landmark> {
    let mut rng = XorShiftRng::seed_from_u64(stream_seed(seed, MAP_STREAM));
    (0..n)
        .map(|i| {
            let x = sampling::uniform_in(&mut rng, -half, half);
            let y = sampling::uniform_in(&mut rng, -half, half);
            let class = Class::ALL[sampling::index(&mut rng, Class::COUNT)];
            Landmark::new(i as u16, x, y, class)
        })
        .collect()
}

/// The world: true state and the sensors' models.
#[derive(Clone, Debug)]
pub struct World {
    robot: DiffDrive,
    landmarks: Vec<Landmark>,
    bounds: Bounds,
    // True pose, f64.
    x: f64,
    y: f64,
    theta: f64,
    // Cumulative wheel rotation seen by the encoders, in ticks (fractional).
    enc: [f64; 2],
    motion_rng: XorShiftRng,
    sensor_rng: XorShiftRng,
    cfg: SensorModel,
    noise: crate::config::WorldNoise,
    /// The motors under the wheel-speed loop (`--motor-model lag`); `None`:
    /// ideal wheels.
    lag: Option<motor::LagWheels>,
}

#[derive(Clone, Copy, Debug)]
struct SensorModel {
    sigma_rad: f32,
    fov_half_rad: f64,
    obs: Obs,
    correspondence: Correspondence,
    class_confusion: f32,
    outlier_rate: f32,
    /// Most detections a reading holds (`--max-detections`).
    max_detections: usize,
}

impl World {
    /// The world of a configuration, with its generated map.
    pub fn new(cfg: &SimConfig) -> Self {
        let landmarks = generate_map(cfg.seed, cfg.landmarks, cfg.map_half);
        World {
            robot: cfg.robot,
            landmarks,
            bounds: Bounds::square(cfg.map_half),
            x: f64::from(cfg.start[0]),
            y: f64::from(cfg.start[1]),
            theta: wrap(f64::from(cfg.start[2])),
            enc: [0.0, 0.0],
            motion_rng: XorShiftRng::seed_from_u64(stream_seed(cfg.seed, MOTION_STREAM)),
            sensor_rng: XorShiftRng::seed_from_u64(stream_seed(cfg.seed, SENSOR_STREAM)),
            cfg: SensorModel {
                sigma_rad: cfg.bearing_noise_deg.to_radians(),
                fov_half_rad: f64::from(0.5 * cfg.fov_deg).to_radians(),
                obs: cfg.obs,
                correspondence: cfg.correspondence,
                class_confusion: cfg.class_confusion,
                outlier_rate: cfg.outlier_rate,
                max_detections: cfg.max_detections as usize,
            },
            noise: cfg.world,
            lag: (cfg.motor_model == MotorModel::Lag).then(|| {
                motor::LagWheels::new(
                    &crate::robot_file::RobotFile::builtin(),
                    cfg.robot.metres_per_tick(),
                )
            }),
        }
    }

    /// The wheels' true rim speeds now, m/s (`--motor-model lag` only).
    pub fn wheel_speeds(&self) -> Option<[f64; 2]> {
        self.lag.as_ref().map(motor::LagWheels::speeds)
    }

    /// The landmarks.
    pub fn landmarks(&self) -> &[Landmark] {
        &self.landmarks
    }

    /// The map bounds.
    pub fn bounds(&self) -> Bounds {
        self.bounds
    }

    /// The true pose.
    pub fn truth(&self) -> Pose {
        Pose {
            x: self.x as f32,
            y: self.y as f32,
            theta: wrap(self.theta) as f32,
        }
    }

    /// Moves the robot to a random pose inside the map, at least a fifth of
    /// the map's side away from where it is (a kidnapping: the encoders see
    /// nothing). Returns the new pose.
    pub fn kidnap(&mut self) -> Pose {
        let b = self.bounds;
        let min_jump = 0.2 * f64::from(b.width());
        loop {
            let x = sampling::uniform_in(&mut self.motion_rng, 0.9 * b.min_x, 0.9 * b.max_x);
            let y = sampling::uniform_in(&mut self.motion_rng, 0.9 * b.min_y, 0.9 * b.max_y);
            let th = sampling::uniform_in(
                &mut self.motion_rng,
                -core::f32::consts::PI,
                core::f32::consts::PI,
            );
            if (f64::from(x) - self.x).hypot(f64::from(y) - self.y) >= min_jump {
                let p = Pose::new(x, y, th);
                self.teleport(p);
                return p;
            }
        }
    }

    /// Moves the robot to a pose (a kidnapping: the encoders see nothing).
    pub fn teleport(&mut self, pose: Pose) {
        self.x = f64::from(pose.x);
        self.y = f64::from(pose.y);
        self.theta = wrap(f64::from(pose.theta));
    }

    /// What the encoders read now (cumulative ticks, wrapping in `i32`).
    pub fn encoder_counts(&self) -> EncoderCounts {
        let to_i32 = |t: f64| (t.round() as i64) as i32;
        EncoderCounts {
            left: to_i32(self.enc[0]),
            right: to_i32(self.enc[1]),
        }
    }

    /// Drives the robot for `dt_s` at the wheel set-points: the actuators
    /// realise them with noise, the encoders count the wheels' rotation
    /// (with miscounts), and the ground travel differs by slip.
    ///
    /// With `--motor-model lag` the set-points are the wheel-speed loop's
    /// targets instead, and the wheels move as the motor model under that
    /// loop does (see [`motor`]).
    pub fn apply(&mut self, wheels: WheelSpeeds, dt_s: f32) {
        if self.lag.is_some() {
            return self.apply_lag(wheels, dt_s);
        }
        let dt = f64::from(dt_s);
        let mpt = f64::from(self.robot.metres_per_tick());
        let mut ground = [0.0f64; 2];
        for (i, set) in [wheels.left_mps, wheels.right_mps].into_iter().enumerate() {
            let set = if set.is_finite() { f64::from(set) } else { 0.0 };
            let act = 1.0
                + f64::from(sampling::gaussian(
                    &mut self.motion_rng,
                    self.noise.actuator_sigma,
                ));
            let rotation = set * dt * act;
            let slip = 1.0
                + f64::from(sampling::gaussian(
                    &mut self.motion_rng,
                    self.noise.slip_sigma,
                ));
            ground[i] = rotation * slip;
            let miscount = if rotation != 0.0 {
                f64::from(sampling::gaussian(
                    &mut self.motion_rng,
                    self.noise.tick_sigma,
                ))
            } else {
                0.0
            };
            self.enc[i] += rotation / mpt + miscount;
        }
        self.move_by(ground);
    }

    /// [`Self::apply`] through the motor model: each step draws one gain per
    /// motor (the actuator noise: a battery's sag, a motor's spread) that
    /// the loop has to correct; the loop reads the encoder counts at its
    /// rate, the motors lag; slip and miscounts are drawn per step as in
    /// the ideal model.
    fn apply_lag(&mut self, wheels: WheelSpeeds, dt_s: f32) {
        let Some(lag) = self.lag.as_mut() else {
            return;
        };
        let dt = f64::from(dt_s);
        let mpt = f64::from(self.robot.metres_per_tick());
        let mut gains = [1.0f64; 2];
        for g in &mut gains {
            *g += f64::from(sampling::gaussian(
                &mut self.motion_rng,
                self.noise.actuator_sigma,
            ));
        }
        lag.set_targets(wheels);
        let n = lag.substeps(dt);
        let h = dt / f64::from(n);
        let mut rotation = [0.0f64; 2];
        for _ in 0..n {
            let counts = EncoderCounts {
                left: (self.enc[0].round() as i64) as i32,
                right: (self.enc[1].round() as i64) as i32,
            };
            let d = lag.tick(counts, gains, h);
            for i in 0..2 {
                rotation[i] += d[i];
                self.enc[i] += d[i] / mpt;
            }
        }
        let mut ground = [0.0f64; 2];
        for i in 0..2 {
            let slip = 1.0
                + f64::from(sampling::gaussian(
                    &mut self.motion_rng,
                    self.noise.slip_sigma,
                ));
            ground[i] = rotation[i] * slip;
            if rotation[i] != 0.0 {
                self.enc[i] += f64::from(sampling::gaussian(
                    &mut self.motion_rng,
                    self.noise.tick_sigma,
                ));
            }
        }
        self.move_by(ground);
    }

    /// Moves the robot by its wheels' ground travel (exact arc).
    fn move_by(&mut self, ground: [f64; 2]) {
        let b = f64::from(self.robot.wheel_base_m);
        let ds = 0.5 * (ground[0] + ground[1]);
        let dth = (ground[1] - ground[0]) / b;
        if dth.abs() < 1e-12 {
            self.x += ds * self.theta.cos();
            self.y += ds * self.theta.sin();
        } else {
            let r = ds / dth;
            self.x += r * ((self.theta + dth).sin() - self.theta.sin());
            self.y -= r * ((self.theta + dth).cos() - self.theta.cos());
        }
        self.theta = wrap(self.theta + dth);
    }

    /// The bearing sensor's reading at the true pose: fills `out` (at most
    /// `--max-detections` and its capacity, the first in id order) and
    /// returns records of what was reported with the truth beside it.
    pub fn sense(&mut self, out: &mut Detections) -> Vec<DetectionRecord> {
        out.clear();
        let m = self.cfg;
        let in_view: Vec<(usize, f64)> = self
            .landmarks
            .iter()
            .enumerate()
            .filter_map(|(i, l)| {
                let b = bearing(
                    [self.x, self.y, self.theta],
                    [f64::from(l.x), f64::from(l.y)],
                );
                in_view(b, m.fov_half_rad).then_some((i, b))
            })
            .collect();
        let chosen: Vec<(usize, f64)> = match m.obs {
            Obs::All => in_view,
            Obs::One if in_view.is_empty() => Vec::new(),
            Obs::One => vec![in_view[sampling::index(&mut self.sensor_rng, in_view.len())]],
        };
        let mut records = Vec::with_capacity(chosen.len());
        let fov = m.fov_half_rad.min(PI) as f32;
        for (i, b) in chosen {
            let lm = self.landmarks[i];
            let noisy = wrap(b + f64::from(sampling::gaussian(&mut self.sensor_rng, m.sigma_rad)));
            // Noise cannot push a detection outside the field of view.
            let bearing = (noisy as f32).clamp(-fov, fov);
            let class = self.maybe_confuse(lm.class);
            let id = (m.correspondence == Correspondence::Known).then_some(lm.id);
            records.push(DetectionRecord {
                bearing_rad: bearing,
                class,
                landmark_id: id,
                true_bearing_rad: b as f32,
            });
            if m.outlier_rate > 0.0 && sampling::uniform(&mut self.sensor_rng) < m.outlier_rate {
                let bearing = sampling::uniform_in(&mut self.sensor_rng, -fov, fov);
                let class = Class::ALL[sampling::index(&mut self.sensor_rng, Class::COUNT)];
                let id = (m.correspondence == Correspondence::Known).then(|| {
                    self.landmarks[sampling::index(&mut self.sensor_rng, self.landmarks.len())].id
                });
                records.push(DetectionRecord {
                    bearing_rad: bearing,
                    class,
                    landmark_id: id,
                    true_bearing_rad: f32::NAN,
                });
            }
        }
        records.truncate(m.max_detections.min(out.capacity()));
        for r in &records {
            // Cannot fail: truncated to the capacity above.
            let _ = out.push(Detection {
                bearing_rad: r.bearing_rad,
                class: r.class,
                landmark_id: r.landmark_id,
            });
        }
        records
    }

    fn maybe_confuse(&mut self, class: Class) -> Class {
        if self.cfg.class_confusion > 0.0
            && sampling::uniform(&mut self.sensor_rng) < self.cfg.class_confusion
        {
            // One of the other classes, uniformly.
            let k = 1 + sampling::index(&mut self.sensor_rng, Class::COUNT - 1);
            Class::ALL[(class.code() as usize + k) % Class::COUNT]
        } else {
            class
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_is_seeded_and_inside_bounds() {
        let a = generate_map(3, 40, 50.0);
        assert_eq!(a, generate_map(3, 40, 50.0));
        assert_ne!(a, generate_map(4, 40, 50.0));
        assert!(a.iter().all(|l| l.x.abs() <= 50.0 && l.y.abs() <= 50.0));
        let classes: std::collections::HashSet<_> = a.iter().map(|l| l.class).collect();
        assert_eq!(classes.len(), 3);
    }

    #[test]
    fn noiseless_encoders_track_the_truth() {
        let cfg = SimConfig {
            world: crate::config::WorldNoise {
                actuator_sigma: 0.0,
                slip_sigma: 0.0,
                tick_sigma: 0.0,
            },
            ..SimConfig::default()
        };
        let mut w = World::new(&cfg);
        for _ in 0..100 {
            w.apply(
                WheelSpeeds {
                    left_mps: 1.0,
                    right_mps: 1.0,
                },
                0.1,
            );
        }
        let t = w.truth();
        assert!((t.x - 10.0).abs() < 1e-4 && t.y.abs() < 1e-6, "{t:?}");
        let c = w.encoder_counts();
        let expect = cfg.robot.ticks_for_distance(10.0);
        assert!((c.left - expect).abs() <= 1 && c.left == c.right);
    }

    #[test]
    fn sensor_respects_field_of_view_and_obs_one() {
        let cfg = SimConfig {
            fov_deg: 60.0,
            bearing_noise_deg: 0.0,
            ..SimConfig::default()
        };
        let mut w = World::new(&cfg);
        let mut out = Detections::new();
        let recs = w.sense(&mut out);
        assert!(!recs.is_empty() && recs.len() < 40);
        assert!(recs
            .iter()
            .all(|r| r.bearing_rad.abs() <= 30f32.to_radians() + 1e-6));
        assert_eq!(out.len(), recs.len());
        let one = SimConfig {
            obs: Obs::One,
            ..SimConfig::default()
        };
        let mut w = World::new(&one);
        assert_eq!(w.sense(&mut out).len(), 1);
        assert_eq!(out.len(), 1);
    }

    #[test]
    fn max_detections_keeps_the_first_of_the_reading() {
        let mut all = World::new(&SimConfig::default());
        let mut few = World::new(&SimConfig {
            max_detections: 5,
            ..SimConfig::default()
        });
        let (mut out, mut out5) = (Detections::new(), Detections::new());
        let full = all.sense(&mut out);
        let five = few.sense(&mut out5);
        assert!(full.len() > 5, "{}", full.len());
        assert_eq!(out5.len(), 5);
        assert_eq!(five.len(), 5);
        assert_eq!(&out5[..], &out[..5]);
    }

    #[test]
    fn class_confusion_changes_classes_at_the_given_rate() {
        let cfg = SimConfig {
            class_confusion: 0.3,
            ..SimConfig::default()
        };
        let mut w = World::new(&cfg);
        let mut out = Detections::new();
        let (mut wrong, mut total) = (0, 0);
        for _ in 0..200 {
            for r in w.sense(&mut out) {
                let id = r.landmark_id.unwrap();
                total += 1;
                wrong += usize::from(w.landmarks()[usize::from(id)].class != r.class);
            }
        }
        let rate = wrong as f64 / total as f64;
        assert!((rate - 0.3).abs() < 0.02, "{rate}");
    }
}
