//! The posterior Cramér–Rao bound (PCRB) of the pose `(x, y, θ)` along a
//! true trajectory: a floor under the mean-square error any estimator of the
//! pose could reach with the scenario's own noise.
//!
//! The bound follows Tichavský, Muravchik and Nehorai, "Posterior
//! Cramér–Rao bounds for discrete-time nonlinear filtering" (IEEE Trans.
//! Signal Processing 46(5), 1998), in the recursive information form for
//! additive-noise models:
//!
//! ```text
//! J₁     = J₀ + I(x₁)
//! Jₖ₊₁   = (Qₖ + Fₖ Jₖ⁻¹ Fₖᵀ)⁻¹ + I(xₖ₊₁),      I(x) = E[Hᵀ R⁻¹ H]
//! ```
//!
//! `Jₖ⁻¹` bounds the error covariance of step `k`; this module reports its
//! position part `√(J⁻¹ₓₓ + J⁻¹ᵧᵧ)` (metres) and heading part `√J⁻¹θθ`
//! (radians), the numbers to hold against a filter's position and heading
//! RMSE. The expectations are evaluated along the run's *true* trajectory
//! (the usual single-trajectory approximation of the expectation over
//! trajectories), with the run's own map and noise values.
//!
//! The tests check the bound against hand derivations and against an
//! extended Kalman filter run with the world's own noise on simulated
//! encoder counts and bearings: over 100 seeds of 1500 default steps the
//! EKF's position and heading RMSE came to 0.995 and 1.000 times the bound,
//! so for this problem the bound is tight, and attained by an estimator.
//!
//! # The prior `J₀`
//!
//! The filter starts globally: uniform over the map and over the heading.
//! A uniform density has no Fisher information, so the bound takes the
//! Gaussian prior with the same covariance, `J₀⁻¹ = diag(w²/12, h²/12, π²/3)`
//! for a `w × h` map. A kidnapping at step `k` (the world teleports the
//! robot and the firmware is not told) makes the pose before step `k`
//! uninformative, so the recursion restarts there: `Jₖ = J₀ + I(xₖ)`.
//!
//! # The measurement information `I(x)`
//!
//! A landmark at `(lx, ly)` seen from `(x, y, θ)` has bearing
//! `atan2(ly − y, lx − x) − θ`, with Jacobian
//! `H = [(ly − y)/r², −(lx − x)/r², −1]` and noise variance `R = σ²`
//! (the sensor's bearing σ). Only landmarks inside the field of view
//! `|bearing| ≤ fov/2` count. With `obs all` every landmark in view is
//! measured and `I = Σ HᵀH/σ²` over them (the first
//! `--max-detections` in id order, as the
//! sensor truncates); with `obs one` one of the `m` landmarks in view is
//! drawn uniformly, independently of the pose, so the expected information
//! is the mean `I = (1/m) Σ HᵀH/σ²`.
//!
//! Along a run ([`of_run`]) with `obs one` and ids, the bound takes the
//! landmark each step's detection actually came from instead
//! ([`PcrbModel::bound_measured`]): which landmark is reported is drawn
//! independently of the pose and the noise, and the estimator sees it (the
//! id), so the bound given the draws is a bound too, and a tighter one.
//! The mean information holds only in expectation: `(E J)⁻¹ ≤ E[J⁻¹]`
//! (the inverse is convex), and with one bearing a step the information
//! varies a hundredfold between a landmark a metre away and one across the
//! map, so the mean-information bound sat far under any estimator (obs-one
//! seed 1002: 0.03 m where the draws allow about 0.1 m; docs/ACCURACY.md,
//! "Issue 15, phase 3").
//!
//! Class confusion, class-only correspondence and spurious detections make
//! the real problem harder (the filter has to find out which landmark a
//! detection belongs to, or whether it belongs to any). The bound here
//! assumes known correspondence and no outliers: it is the bound of an
//! easier problem, so it is still a valid (if looser) lower bound for those
//! scenarios.
//!
//! # The motion: `Fₖ` and `Qₖ`
//!
//! The world ([`World::apply`](crate::world::World::apply)) moves each wheel
//! `i` (left, right) per step as follows: the actuator turns it by
//! `ρᵢ = vᵢ Δt (1 + aᵢ)`, `aᵢ ~ N(0, σ_act²)`; the wheel's ground travel is
//! `gᵢ = ρᵢ (1 + sᵢ)`, `sᵢ ~ N(0, σ_slip²)`; the encoder accumulates
//! `ρᵢ / m + nᵢ` ticks (`m` metres per tick, miscount `nᵢ ~ N(0, σ_tick²)`
//! whenever the wheel turns) and reports the count rounded to an integer.
//! The centre then follows the exact arc of `Δd = (g_L + g_R)/2`,
//! `Δθ = (g_R − g_L)/b` (`b` the wheel base).
//!
//! The filter moves its particles by the *measured* odometry, so the process
//! noise it faces is the difference between ground travel and measured
//! travel `uᵢ = m · Δcountᵢ`, to first order
//!
//! ```text
//! gᵢ − uᵢ = ρᵢ sᵢ − m (nᵢ + qᵢ,ₖ − qᵢ,ₖ₋₁)
//! ```
//!
//! with `q` the rounding error of the count. The actuator error `aᵢ` does not
//! appear: it changes where the robot goes (which the bound takes as given)
//! but the encoder sees it. The rounding error telescopes: summed over any
//! number of steps it stays within one tick, so it is a bounded measurement
//! error of the odometry, not a process noise that accumulates; treating it
//! as white noise of variance `m²/6` per step would overstate the noise and
//! could push the bound above what an estimator can reach, so it is left out
//! (it is 0.4 % of the slip variance at 1 m/s with the default robot). Slip
//! and miscount are independent per step and per wheel:
//!
//! ```text
//! σᵢ² = (gᵢ σ_slip)² + (m σ_tick)²      (the second term only if the wheel turns)
//! ```
//!
//! with `ρᵢ` replaced by the true ground travel `gᵢ` (they differ by the
//! slip, a 2 % change of a standard deviation). The wheel errors map to the
//! motion `(Δd, Δθ)` through `G = [[½, ½], [−1/b, 1/b]]`, giving
//! `Σ_u = G diag(σ_L², σ_R²) Gᵀ`:
//! `var Δd = (σ_L² + σ_R²)/4`, `var Δθ = (σ_L² + σ_R²)/b²`,
//! `cov = (σ_R² − σ_L²)/(2b)`.
//!
//! The exact arc from `(x, y, θ)` displaces the centre by the chord
//! `Δd · S(Δθ)` along `α = θ + Δθ/2`, with `S(φ) = sin(φ/2)/(φ/2)`, and turns
//! it by `Δθ`. Its Jacobians are
//!
//! ```text
//! Fₖ = ∂f/∂(x, y, θ) = [[1, 0, −Δy], [0, 1, Δx], [0, 0, 1]]
//! Bₖ = ∂f/∂(Δd, Δθ)  = [[S cos α, Δd (S′ cos α − ½ S sin α)],
//!                       [S sin α, Δd (S′ sin α + ½ S cos α)],
//!                       [0,       1                        ]]
//! ```
//!
//! (`Δx, Δy` the step's true displacement, `S′ = dS/dΔθ`) and
//! `Qₖ = Bₖ Σ_u Bₖᵀ`. The true per-step motion `(Δd, Δθ)` is recovered from
//! consecutive true poses: `Δθ` is the wrapped heading change and
//! `|Δd| = chord / S(Δθ)`, negative when the chord points against `α`.
//!
//! # Examples
//!
//! A robot standing still in a ring of `n` landmarks at radius `r` learns
//! `n/(2σ²r²)` per axis per step about its position:
//!
//! ```
//! use firmware::map::{Class, Landmark};
//! use firmware::model::Pose;
//! use host_sim::pcrb::PcrbModel;
//!
//! let model = PcrbModel::of(&host_sim::config::SimConfig::default());
//! let ring: Vec<Landmark> = (0..8)
//!     .map(|i| {
//!         let a = i as f32 * core::f32::consts::TAU / 8.0;
//!         Landmark::new(i, 10.0 * a.cos(), 10.0 * a.sin(), Class::Red)
//!     })
//!     .collect();
//! let bound = model.bound(&ring, &[Pose::ORIGIN; 100], &[]);
//! let sigma = 2f64.to_radians();
//! // Two axes, each 2σ²r²/(n k) after k steps (the prior is negligible).
//! let expect = (2.0 * 2.0 * sigma * sigma * 100.0 / (8.0 * 100.0)).sqrt();
//! assert!((bound[99].position_m() / expect - 1.0).abs() < 1e-3);
//! ```

use crate::config::{Correspondence, Obs, SimConfig};
use crate::record::RunRecord;
use firmware::geometry::{bearing, in_view, wrap};
use firmware::map::Landmark;
use firmware::model::Pose;
use std::f64::consts::PI;

/// A 3×3 matrix over `(x, y, θ)`, row-major.
pub type Mat3 = [[f64; 3]; 3];

/// The smallest bearing σ the bound uses, radians: a noise-free sensor
/// would make the information infinite.
pub const MIN_BEARING_SIGMA_RAD: f64 = 1e-6;

/// Everything the bound depends on: the sensor, the odometry noise and the
/// prior.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PcrbModel {
    /// Bearing noise standard deviation, radians.
    pub bearing_sigma_rad: f64,
    /// Half-angle of the field of view, radians (π or more: all around).
    pub fov_half_rad: f64,
    /// Which landmarks the sensor reports each step.
    pub obs: Obs,
    /// Most detections the sensor reports in one step.
    pub max_detections: usize,
    /// Relative slip between wheel rotation and ground travel (σ per step).
    pub slip_sigma: f64,
    /// Encoder miscount, ticks (σ per step while the wheel turns).
    pub tick_sigma: f64,
    /// Rim distance per encoder tick, metres.
    pub metres_per_tick: f64,
    /// Distance between the wheels, metres.
    pub wheel_base_m: f64,
    /// Prior variances of x, y (metres²) and θ (radians²).
    pub prior_var: [f64; 3],
}

/// The bound at one step: the lower bound `J⁻¹` on the error covariance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bound {
    /// `J⁻¹` over `(x, y, θ)`.
    pub cov: Mat3,
}

impl Bound {
    /// Position part `√(J⁻¹ₓₓ + J⁻¹ᵧᵧ)`, metres: a floor under the position
    /// RMSE.
    pub fn position_m(&self) -> f64 {
        (self.cov[0][0] + self.cov[1][1]).max(0.0).sqrt()
    }

    /// Heading part `√J⁻¹θθ`, radians: a floor under the heading RMSE.
    pub fn heading_rad(&self) -> f64 {
        self.cov[2][2].max(0.0).sqrt()
    }
}

impl PcrbModel {
    /// The model of a simulation configuration: the sensor's own bearing σ
    /// and field of view, the world's slip and miscount, the robot's
    /// geometry, and the uniform prior over the map.
    pub fn of(cfg: &SimConfig) -> Self {
        let side = 2.0 * f64::from(cfg.map_half);
        PcrbModel {
            bearing_sigma_rad: f64::from(cfg.bearing_noise_deg).to_radians(),
            fov_half_rad: f64::from(0.5 * cfg.fov_deg).to_radians(),
            obs: cfg.obs,
            max_detections: cfg.max_detections as usize,
            slip_sigma: f64::from(cfg.world.slip_sigma),
            tick_sigma: f64::from(cfg.world.tick_sigma),
            metres_per_tick: f64::from(cfg.robot.metres_per_tick()),
            wheel_base_m: f64::from(cfg.robot.wheel_base_m),
            prior_var: [side * side / 12.0, side * side / 12.0, PI * PI / 3.0],
        }
    }

    /// The prior information `J₀` (the inverse of the prior covariance).
    pub fn prior_information(&self) -> Mat3 {
        let mut j = [[0.0; 3]; 3];
        for (i, v) in self.prior_var.iter().enumerate() {
            j[i][i] = 1.0 / v;
        }
        j
    }

    /// The expected information `E[Hᵀ R⁻¹ H]` one step's bearings give at
    /// `pose` (see the module docs for `obs one` and `obs all`).
    pub fn bearing_information(&self, pose: [f64; 3], landmarks: &[Landmark]) -> Mat3 {
        let [x, y, th] = pose;
        let sigma = self.bearing_sigma_rad.max(MIN_BEARING_SIGMA_RAD);
        let w = 1.0 / (sigma * sigma);
        let mut info = [[0.0; 3]; 3];
        let mut seen = 0usize;
        for l in landmarks {
            if self.obs == Obs::All && seen == self.max_detections {
                break;
            }
            let (lx, ly) = (f64::from(l.x), f64::from(l.y));
            let (dx, dy) = (lx - x, ly - y);
            let r2 = dx * dx + dy * dy;
            if r2 <= 0.0 || !in_view(bearing([x, y, th], [lx, ly]), self.fov_half_rad) {
                continue;
            }
            seen += 1;
            let h = [dy / r2, -dx / r2, -1.0];
            for (i, row) in info.iter_mut().enumerate() {
                for (j, v) in row.iter_mut().enumerate() {
                    *v += w * h[i] * h[j];
                }
            }
        }
        if self.obs == Obs::One && seen > 1 {
            let k = 1.0 / seen as f64;
            info.iter_mut().flatten().for_each(|v| *v *= k);
        }
        info
    }

    /// The information `Σ Hᵀ R⁻¹ H` of bearings to the landmarks `measured`
    /// (ids into `landmarks`) from `pose`: the steps' actual detections.
    pub fn measured_information(
        &self,
        pose: [f64; 3],
        landmarks: &[Landmark],
        measured: &[u16],
    ) -> Mat3 {
        let [x, y, _] = pose;
        let sigma = self.bearing_sigma_rad.max(MIN_BEARING_SIGMA_RAD);
        let w = 1.0 / (sigma * sigma);
        let mut info = [[0.0; 3]; 3];
        for l in measured
            .iter()
            .filter_map(|id| landmarks.iter().find(|l| l.id == *id))
        {
            let (dx, dy) = (f64::from(l.x) - x, f64::from(l.y) - y);
            let r2 = dx * dx + dy * dy;
            if r2 <= 0.0 {
                continue;
            }
            let h = [dy / r2, -dx / r2, -1.0];
            for (i, row) in info.iter_mut().enumerate() {
                for (j, v) in row.iter_mut().enumerate() {
                    *v += w * h[i] * h[j];
                }
            }
        }
        info
    }

    /// The Jacobian `F` of the motion from `from` to `to` with respect to the
    /// pose and the process noise covariance `Q` of the pose increment (see
    /// the module docs).
    pub fn motion(&self, from: [f64; 3], to: [f64; 3]) -> (Mat3, Mat3) {
        let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
        let dth = wrap(to[2] - from[2]);
        let h = 0.5 * dth;
        let (s, ds) = chord_factor(dth);
        let alpha = from[2] + h;
        let (sa, ca) = alpha.sin_cos();
        let chord = dx.hypot(dy);
        let dd = if dx * ca + dy * sa < 0.0 {
            -chord / s
        } else {
            chord / s
        };
        let f = [[1.0, 0.0, -dy], [0.0, 1.0, dx], [0.0, 0.0, 1.0]];

        let b = self.wheel_base_m;
        let tick_m = self.metres_per_tick * self.tick_sigma;
        let wheel_var = |g: f64| {
            let slip = g * self.slip_sigma;
            let miscount = if g.abs() > 1e-12 {
                tick_m * tick_m
            } else {
                0.0
            };
            slip * slip + miscount
        };
        let (vl, vr) = (wheel_var(dd - 0.5 * b * dth), wheel_var(dd + 0.5 * b * dth));
        let var_d = 0.25 * (vl + vr);
        let var_t = (vl + vr) / (b * b);
        let cov_dt = (vr - vl) / (2.0 * b);
        let bm = [
            [s * ca, dd * (ds * ca - 0.5 * s * sa)],
            [s * sa, dd * (ds * sa + 0.5 * s * ca)],
            [0.0, 1.0],
        ];
        let su = [[var_d, cov_dt], [cov_dt, var_t]];
        let mut q = [[0.0; 3]; 3];
        for (i, row) in q.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (0..2)
                    .map(|a| (0..2).map(|c| bm[i][a] * su[a][c] * bm[j][c]).sum::<f64>())
                    .sum();
            }
        }
        (f, q)
    }

    /// The bound at every pose of a true trajectory (one pose per step, the
    /// pose at the time of that step's bearings). `resets` lists the indices
    /// into `truth` where the robot was kidnapped: the recursion restarts
    /// from the prior there.
    pub fn bound(&self, landmarks: &[Landmark], truth: &[Pose], resets: &[usize]) -> Vec<Bound> {
        self.bound_with(landmarks, truth, resets, None)
    }

    /// [`Self::bound`] with each step's information from the landmarks its
    /// detections came from (`measured[k]`, ids, one list per pose), not
    /// the expectation over the sensor's draws (see the module docs).
    pub fn bound_measured(
        &self,
        landmarks: &[Landmark],
        truth: &[Pose],
        resets: &[usize],
        measured: &[Vec<u16>],
    ) -> Vec<Bound> {
        self.bound_with(landmarks, truth, resets, Some(measured))
    }

    fn bound_with(
        &self,
        landmarks: &[Landmark],
        truth: &[Pose],
        resets: &[usize],
        measured: Option<&[Vec<u16>]>,
    ) -> Vec<Bound> {
        let j0 = self.prior_information();
        let mut out = Vec::with_capacity(truth.len());
        let mut prev: Option<([f64; 3], Mat3)> = None;
        for (k, p) in truth.iter().enumerate() {
            let x = [f64::from(p.x), f64::from(p.y), f64::from(p.theta)];
            let predicted = match prev {
                Some((from, cov)) if !resets.contains(&k) => {
                    let (f, q) = self.motion(from, x);
                    inverse(&add(&mul(&mul(&f, &cov), &transpose(&f)), &q))
                }
                _ => j0,
            };
            let info = match measured {
                Some(m) => self.measured_information(x, landmarks, m.get(k).map_or(&[], |v| v)),
                None => self.bearing_information(x, landmarks),
            };
            let cov = inverse(&add(&predicted, &info));
            out.push(Bound { cov });
            prev = Some((x, cov));
        }
        out
    }
}

/// The bound along a simulated run, with the run's own noise values; a
/// kidnapping (`kidnap_at`) restarts it from the prior at that step.
pub fn of_run(rec: &RunRecord, cfg: &SimConfig) -> Vec<Bound> {
    let truth: Vec<Pose> = rec.steps.iter().map(|s| s.truth).collect();
    let resets: Vec<usize> = rec
        .steps
        .iter()
        .position(|s| Some(s.step) == cfg.kidnap_at)
        .into_iter()
        .collect();
    let model = PcrbModel::of(cfg);
    if cfg.obs == Obs::One && cfg.correspondence == Correspondence::Known {
        // The landmark each step's genuine detection came from (see the
        // module docs).
        let measured: Vec<Vec<u16>> = rec
            .steps
            .iter()
            .map(|s| {
                s.detections
                    .iter()
                    .filter(|d| d.true_bearing_rad.is_finite())
                    .filter_map(|d| d.landmark_id)
                    .collect()
            })
            .collect();
        return model.bound_measured(&rec.landmarks, &truth, &resets, &measured);
    }
    model.bound(&rec.landmarks, &truth, &resets)
}

/// The first step the [`Against`] comparison counts: a fixed step, the
/// same for every run, so no run chooses its own window.
pub const AGAINST_FROM_STEP: u32 = 100;

/// A run's errors against its bound over a fixed window of steps, whether
/// or not it converged: every step from [`AGAINST_FROM_STEP`] to the end, or
/// for a kidnapping from [`AGAINST_FROM_STEP`] steps after it. Nothing is
/// chosen after the fact, so runs pool: a scenario's ratio is
/// `√(mean RMSE²) / √(mean PCRB²)` over its runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Against {
    /// The first step counted.
    pub from_step: u32,
    /// Steps counted (0: the run is shorter than the window's start).
    pub steps: u32,
    /// Position RMSE over the window, metres (NaN if a step's error is).
    pub position_rmse_m: f64,
    /// The bound's position RMS `√(mean(J⁻¹ₓₓ + J⁻¹ᵧᵧ))` over the window,
    /// metres.
    pub pcrb_position_m: f64,
    /// Heading RMSE over the window, degrees.
    pub heading_rmse_deg: f64,
    /// The bound's heading RMS `√(mean J⁻¹θθ)` over the window, degrees.
    pub pcrb_heading_deg: f64,
}

impl Against {
    /// The first step of the window for a run kidnapped before `kidnap_at`
    /// (or not kidnapped).
    pub fn from_step(kidnap_at: Option<u32>) -> u32 {
        kidnap_at.map_or(AGAINST_FROM_STEP, |k| k.saturating_add(AGAINST_FROM_STEP))
    }

    /// The comparison of the run `rec` with its bound `bound` (one per
    /// step, [`of_run`]) from `from_step` on.
    ///
    /// ```
    /// # use host_sim::pcrb::Against;
    /// assert_eq!(Against::from_step(None), 100);
    /// assert_eq!(Against::from_step(Some(300)), 400);
    /// ```
    pub fn of(rec: &RunRecord, bound: &[Bound], from_step: u32) -> Against {
        let (mut n, mut pe, mut pb, mut he, mut hb) = (0u32, 0.0, 0.0, 0.0, 0.0);
        for (s, b) in rec.steps.iter().zip(bound) {
            if s.step < from_step {
                continue;
            }
            n += 1;
            pe += f64::from(s.position_error_m).powi(2);
            he += f64::from(s.heading_error_rad).powi(2);
            pb += b.position_m().powi(2);
            hb += b.heading_rad().powi(2);
        }
        let rms = |sum: f64| {
            if n == 0 {
                f64::NAN
            } else {
                (sum / f64::from(n)).sqrt()
            }
        };
        Against {
            from_step,
            steps: n,
            position_rmse_m: rms(pe),
            pcrb_position_m: rms(pb),
            heading_rmse_deg: rms(he).to_degrees(),
            pcrb_heading_deg: rms(hb).to_degrees(),
        }
    }

    /// Position RMSE over the bound's RMS.
    pub fn position_ratio(&self) -> f64 {
        self.position_rmse_m / self.pcrb_position_m
    }

    /// Heading RMSE over the bound's RMS.
    pub fn heading_ratio(&self) -> f64 {
        self.heading_rmse_deg / self.pcrb_heading_deg
    }
}

/// `S(φ) = sin(φ/2)/(φ/2)` and its derivative `dS/dφ`.
fn chord_factor(phi: f64) -> (f64, f64) {
    let h = 0.5 * phi;
    if h.abs() < 1e-4 {
        let h2 = h * h;
        (1.0 - h2 / 6.0, -h / 6.0 + h * h2 / 60.0)
    } else {
        let (sh, ch) = h.sin_cos();
        (sh / h, 0.5 * (h * ch - sh) / (h * h))
    }
}

fn add(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = *a;
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] += b[i][j];
        }
    }
    c
}

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = [[0.0; 3]; 3];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn transpose(a: &Mat3) -> Mat3 {
    let mut t = [[0.0; 3]; 3];
    for (i, row) in a.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            t[j][i] = *v;
        }
    }
    t
}

/// The inverse of a symmetric positive-definite 3×3 matrix (by cofactors),
/// symmetrised against rounding.
fn inverse(m: &Mat3) -> Mat3 {
    let c = |i: usize, j: usize| {
        let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
        let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
        m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
    };
    let cof = [
        [c(0, 0), c(0, 1), c(0, 2)],
        [c(1, 0), c(1, 1), c(1, 2)],
        [c(2, 0), c(2, 1), c(2, 2)],
    ];
    let det = m[0][0] * cof[0][0] + m[0][1] * cof[0][1] + m[0][2] * cof[0][2];
    let mut inv = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            // inverse = adjugate / det, adjugate = cofactorᵀ.
            inv[i][j] = 0.5 * (cof[j][i] + cof[i][j]) / det;
        }
    }
    inv
}

#[cfg(test)]
mod tests;
