//! The particle filter: a belief over the robot's pose as `N` weighted
//! samples, in fixed-capacity structure-of-arrays storage.
//!
//! One step is [`ParticleFilter::predict`] (each particle moves by the
//! measured odometry plus sampled noise) followed by
//! [`ParticleFilter::update`] (each particle is weighed by how well it
//! explains the step's bearings, then the set is resampled when its effective
//! sample size runs low). [`ParticleFilter::estimate`] summarises the belief.
//!
//! ## The measurement model
//!
//! A detection is a bearing `z` relative to the robot's heading. For a
//! particle at `(x, y, θ)` and a landmark at `(lx, ly)` the innovation is
//! `e = wrap(z − (atan2(ly − y, lx − x) − θ))` and its log-likelihood is
//! `−e²/(2σ²)`, floored at the log-density of an outlier (a detection at a
//! uniformly random bearing, with probability `outlier_prob`), so one bad
//! detection costs a good particle a bounded amount. Weights live in the
//! log domain and every detection of the step is used. A detection that
//! carries a landmark id is matched to that landmark; one that does not is
//! matched, per particle, to the best-explaining landmark of its class inside
//! the field of view.
//!
//! ## Not depleting
//!
//! Forty 2° bearings make the likelihood so sharp that, from a global start,
//! a single update would leave one particle standing. When the full update
//! would leave fewer than `temper_ess × n` effective particles, the filter
//! applies it by *progressive correction*: in stages, each taking the largest
//! fraction `β` of the (Gaussian) log-likelihood that keeps `stage_ess × n`
//! effective particles, resampling and roughening (a kernel jitter scaled by
//! the cloud's own spread, Silverman's rule) between stages. What the stage
//! budget cannot absorb is dropped for this step (tempering), and the next
//! step's measurements finish the job. Once the cloud has converged, the full
//! robust update passes in one stage.
//!
//! ## The estimate reported
//!
//! While the cloud is a single narrow mode, [`ParticleFilter::estimate`]
//! reports a Gauss–Newton (Laplace) refinement of it on each update's
//! detections, with the last refined estimate carried through the odometry
//! as the prior, and its covariance; otherwise the cloud's moments
//! ([`ParticleFilter::cloud_estimate`]). The refinement module has the
//! details.
//!
//! ## One pass, the same bits on every target
//!
//! An update that needs no progressive correction reads the particles once,
//! in blocks of 64: the log-likelihoods, and with them the moments of the
//! updated weights (taken about each block's largest log-weight and rescaled
//! as the running largest grows), which give the effective sample size, the
//! estimate ([`ParticleFilter::estimate`] returns it until the particles
//! move) and augmented MCL's likelihood average. Sums run in four
//! interleaved lanes added in a fixed order, and where the host and the
//! Cortex-M want different code (SIMD-friendly masks and sums on x86,
//! branches and register-resident sums on the Cortex-M), both forms compute
//! the same bits; tests hold each pair equal, and the HIL tests hold the
//! host's and the QEMU board's traces byte-identical. docs/BENCHMARKS.md has
//! what each part costs.
//!
//! # Examples
//!
//! ```
//! use firmware::filter::{FilterConfig, ParticleFilter};
//! use firmware::map::{Bounds, Map};
//! use rand_core::SeedableRng;
//!
//! let map: Map<4> = Map::new(Bounds::square(20.0)).unwrap();
//! let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(9);
//! let mut pf: ParticleFilter<100> = ParticleFilter::new(FilterConfig::default());
//! assert!(pf.init_global(map.bounds(), 101, &mut rng).is_err()); // over capacity
//! pf.init_global(map.bounds(), 100, &mut rng).unwrap();
//! let est = pf.estimate();
//! assert!((est.n_eff - 100.0).abs() < 1e-3);
//! ```

mod arith;
mod camera;
mod config;
mod lanes;
mod measurement;
mod moments;
mod probe;
mod prune;
mod refine;
mod resample;
mod tempering;

pub use arith::{fixed_point, Arith, Fixed, Float, MotionStep, I16F16};
pub use camera::Camera;
use config::Outliers;
pub use config::{FilterConfig, FilterError, Kld, Recovery, Resampler, KLD_BINS};
pub use measurement::innovation_sq;
pub use refine::{REFINE_BELOW_M, REFINE_BELOW_RAD};
pub use resample::replication_counts;
pub use tempering::LOST_REFERENCE;

use crate::geometry::wrap;
use crate::hal::Detection;
use crate::map::{Bounds, Map};
use crate::math::{self, PI};
use crate::model::{Integration, Motion, Pose};
use crate::sampling;
use measurement::{associate, Assoc, Lik, Pass, Target};
use rand_core::Rng;

/// The filter's summary of its belief.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Estimate {
    /// Weighted mean position and circular mean heading.
    pub pose: Pose,
    /// Covariance of (x, y, θ), upper triangle row by row:
    /// `[xx, xy, xθ, yy, yθ, θθ]`, heading residuals wrapped about the mean.
    pub cov: [f32; 6],
    /// Effective sample size `(Σw)² / Σw²`.
    pub n_eff: f32,
}

impl Estimate {
    /// Standard deviation of the position (√(σx² + σy²)), metres.
    pub fn position_sigma(&self) -> f32 {
        math::sqrt(self.cov[0] + self.cov[3])
    }

    /// Standard deviation of the heading, radians.
    pub fn heading_sigma(&self) -> f32 {
        math::sqrt(self.cov[5])
    }
}

/// What one update did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct UpdateReport {
    /// Detections that weighed the particles.
    pub used: u16,
    /// Detections ignored: non-finite bearing, unknown landmark id, a class
    /// absent from the map, or beyond [`MAX_DETECTIONS`](crate::hal::MAX_DETECTIONS).
    pub rejected: u16,
    /// Progressive-correction stages run (0: the full update passed at once).
    pub stages: u8,
    /// Fraction of the step's log-likelihood left unapplied after the last
    /// stage (0 when nothing was tempered away).
    pub dropped: f32,
    /// Whether the set was resampled after the update.
    pub resampled: bool,
    /// Whether every weight had collapsed and the filter reinitialised
    /// globally.
    pub reinitialised: bool,
    /// Particles replaced by random poses before the update (augmented MCL).
    pub injected: u32,
    /// Particle count after the update (KLD-sampling may change it).
    pub particles: u32,
    /// Effective sample size after the update, before any final resampling.
    pub n_eff: f32,
}

/// A particle filter over at most `N` particles, in the arithmetic `A`
/// ([`Float`] by default; see [`Arith`]).
///
/// Storage is five arrays of `N` words: x, y, θ, log-weight and a scratch
/// array (per-particle log-likelihoods during an update, replication counts
/// during resampling), 20 bytes a particle in all.
#[derive(Clone, Debug)]
pub struct ParticleFilter<const N: usize, A: Arith = Float> {
    config: FilterConfig,
    /// `config`'s outlier floor and density ([`Outliers`]): set by
    /// [`Self::set_config`] and the first update (not `const`).
    outliers: Option<Outliers>,
    len: usize,
    x: [A::Pos; N],
    y: [A::Pos; N],
    th: [A::Angle; N],
    logw: [A::LogW; N],
    scratch: [u32; N],
    /// Long- and short-term averages of the per-detection likelihood
    /// (augmented MCL); 0 until the first update.
    w_slow: f32,
    w_fast: f32,
    /// `Σ exp(logw)`, kept by every change of the log-weights (the prior
    /// mass the step's marginal likelihood is measured against).
    mass: f32,
    /// The estimate the last update computed in its weighing pass, while the
    /// belief is unchanged since (resampling draws from the same belief and
    /// keeps it; moving, re-initialising or roughening drops it).
    cached: Option<Estimate>,
    /// The refined estimate carried from update to update while the cloud
    /// is concentrated ([`refine`](self::refine)); `None` reports the
    /// cloud's moments.
    track: Option<Estimate>,
    /// Whether the last update with detections was class-only with the
    /// camera terms on (the camera's lost test then judges
    /// [`Self::is_localised`]).
    class_only: bool,
    /// The lost test of known-id updates ([`LOST_REFERENCE`]): the
    /// per-detection likelihood averaged since the cloud last became
    /// concentrated, and the cloud's position σ after the last update with
    /// detections (infinite before the first).
    w_lost: f32,
    spread: f32,
    /// The offset to the better pose the refinement's local search found in
    /// the last update, and how many updates in a row found it there.
    search: Option<([f32; 3], u8)>,
    /// The probe (`filter::probe`): a track from a wide prior, and the
    /// detections it has absorbed.
    probe: Option<(Estimate, u16)>,
    /// The evidence the track's updates leave unabsorbed, and the widening
    /// of its reported covariance it gives ([`refine::Drift`]).
    drift: refine::Drift,
}

impl<const N: usize, A: Arith> ParticleFilter<N, A> {
    /// The capacity, `N`.
    pub const CAPACITY: usize = N;

    /// An empty filter. Large filters belong in a `static` or on the heap
    /// of a host; this is `const` so a board can do the former.
    pub const fn new(config: FilterConfig) -> Self {
        ParticleFilter {
            config,
            outliers: None,
            len: 0,
            x: [A::POS_ZERO; N],
            y: [A::POS_ZERO; N],
            th: [A::ANGLE_ZERO; N],
            logw: [A::LOGW_ZERO; N],
            scratch: [0; N],
            w_slow: 0.0,
            w_fast: 0.0,
            mass: 0.0,
            cached: None,
            track: None,
            class_only: false,
            w_lost: LOST_REFERENCE,
            spread: f32::INFINITY,
            search: None,
            probe: None,
            drift: refine::Drift::NONE,
        }
    }

    /// The settings.
    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    /// The settings' outlier floor and density, as cached (the same bits
    /// as computing them).
    fn outliers(&self) -> Outliers {
        self.outliers.unwrap_or_else(|| Outliers::of(&self.config))
    }

    /// Replaces the settings (checked; unchanged on error).
    pub fn set_config(&mut self, config: FilterConfig) -> Result<(), FilterError> {
        config.validate()?;
        self.outliers = Some(Outliers::of(&config));
        self.config = config;
        Ok(())
    }

    /// Number of active particles.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the filter has no particles (not initialised).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Particle x positions (metres for [`Float`]).
    pub fn xs(&self) -> &[A::Pos] {
        &self.x[..self.len]
    }

    /// Particle y positions (metres for [`Float`]).
    pub fn ys(&self) -> &[A::Pos] {
        &self.y[..self.len]
    }

    /// Particle headings (radians for [`Float`]).
    pub fn thetas(&self) -> &[A::Angle] {
        &self.th[..self.len]
    }

    /// Particle log-weights (unnormalised; the largest is 0 after an update;
    /// nats for [`Float`], [`Arith::logw_f32`] converts).
    pub fn log_weights(&self) -> &[A::LogW] {
        &self.logw[..self.len]
    }

    /// Particle `i` as a pose.
    pub fn particle(&self, i: usize) -> Option<Pose> {
        (i < self.len).then(|| Pose {
            x: A::pos_f32(self.x[i]),
            y: A::pos_f32(self.y[i]),
            theta: A::angle_f32(self.th[i]),
        })
    }

    fn check_count(&self, n: usize) -> Result<(), FilterError> {
        if n == 0 {
            return Err(FilterError::NoParticles);
        }
        if n > N {
            return Err(FilterError::Capacity {
                requested: n,
                capacity: N,
            });
        }
        Ok(())
    }

    /// Forgets the belief before `n` particles are drawn afresh: equal
    /// weights, no likelihood history, no cached estimate.
    fn start_over(&mut self, n: usize) {
        self.len = n;
        self.w_slow = 0.0;
        self.w_fast = 0.0;
        self.mass = n as f32;
        self.cached = None;
        self.track = None;
        self.class_only = false;
        self.w_lost = LOST_REFERENCE;
        self.spread = f32::INFINITY;
        self.search = None;
        self.probe = None;
    }

    /// Spreads `n` equally weighted particles uniformly over the bounds, with
    /// uniformly random headings (the seed's initialisation).
    pub fn init_global<R: Rng + ?Sized>(
        &mut self,
        bounds: &Bounds,
        n: usize,
        rng: &mut R,
    ) -> Result<(), FilterError> {
        self.check_count(n)?;
        if !bounds.is_valid() {
            return Err(FilterError::NonFinite);
        }
        if !fits::<A>(bounds) {
            return Err(FilterError::OutOfRange);
        }
        self.start_over(n);
        for i in 0..n {
            self.x[i] = A::pos(sampling::uniform_in(rng, bounds.min_x, bounds.max_x));
            self.y[i] = A::pos(sampling::uniform_in(rng, bounds.min_y, bounds.max_y));
            self.th[i] = A::angle(sampling::uniform_in(rng, -PI, PI));
            self.logw[i] = A::LOGW_ZERO;
        }
        Ok(())
    }

    /// Draws `n` equally weighted particles from a Gaussian around `pose`
    /// with standard deviations `sigma = [σx, σy, σθ]`.
    pub fn init_around<R: Rng + ?Sized>(
        &mut self,
        pose: Pose,
        sigma: [f32; 3],
        n: usize,
        rng: &mut R,
    ) -> Result<(), FilterError> {
        self.check_count(n)?;
        if !pose.is_finite() || sigma.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
            return Err(FilterError::NonFinite);
        }
        if !(A::pos_fits(pose.x) && A::pos_fits(pose.y)) {
            return Err(FilterError::OutOfRange);
        }
        self.start_over(n);
        for i in 0..n {
            self.x[i] = A::pos(pose.x + sampling::gaussian(rng, sigma[0]));
            self.y[i] = A::pos(pose.y + sampling::gaussian(rng, sigma[1]));
            self.th[i] = A::angle(wrap(pose.theta + sampling::gaussian(rng, sigma[2])));
            self.logw[i] = A::LOGW_ZERO;
        }
        Ok(())
    }

    /// Moves every particle by the measured motion plus noise drawn from the
    /// motion model. A non-finite motion is refused and nothing moves.
    pub fn predict<R: Rng + ?Sized>(
        &mut self,
        motion: Motion,
        rng: &mut R,
    ) -> Result<(), FilterError> {
        if self.len == 0 {
            return Err(FilterError::Uninitialised);
        }
        if !(motion.distance_m.is_finite() && motion.heading_change_rad.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        let (sd, sr) = self.config.motion.sigmas(motion);
        let half = match self.config.integration {
            Integration::Euler => 0.0,
            Integration::Midpoint => 0.5,
        };
        let (d, r) = (motion.distance_m, motion.heading_change_rad);
        let mut step = MotionStep {
            d,
            r,
            sd,
            sr,
            half,
            key: 0,
        };
        if !A::motion_fits(&step) {
            return Err(FilterError::OutOfRange);
        }
        // One draw from the caller's generator keys this step's noise; each
        // particle's pair of normals is a hash of (key, index), so the loop
        // has no serial dependency and vectorises.
        step.key = rng.next_u32();
        self.cached = None;
        self.predict_track(motion, sd, sr);
        let n = self.len;
        A::predict(&mut self.x[..n], &mut self.y[..n], &mut self.th[..n], step);
        Ok(())
    }

    /// Weighs the particles by the step's detections and resamples when the
    /// effective sample size runs low (see the module docs).
    ///
    /// Detections that cannot be used are counted in
    /// [`UpdateReport::rejected`] and otherwise ignored; with none usable
    /// the weights are left as they are.
    pub fn update<const L: usize, R: Rng + ?Sized>(
        &mut self,
        detections: &[Detection],
        map: &Map<L>,
        rng: &mut R,
    ) -> Result<UpdateReport, FilterError> {
        if self.len == 0 {
            return Err(FilterError::Uninitialised);
        }
        if !fits::<A>(map.bounds()) {
            return Err(FilterError::OutOfRange);
        }
        let mut report = UpdateReport::default();
        let assoc = associate(detections, map, &mut report);
        if assoc.is_empty() {
            report.n_eff = self.n_eff();
            report.particles = self.len as u32;
            return Ok(report);
        }
        let class_only = self.config.camera.enabled
            && assoc.iter().all(|a| matches!(a.target, Target::Class(_)));
        self.class_only = class_only;
        if !class_only && self.is_lost_known() {
            // Sure of a pose that does not explain what it sees: start over
            // (a global start converges where injected particles, judged
            // against a tight wrong cloud, would not).
            self.reinit_global(map.bounds(), rng);
            report.reinitialised = true;
        }
        report.injected = self.inject(map.bounds(), class_only, rng);
        let n = self.len as f32;

        let floor = self
            .outliers
            .get_or_insert_with(|| Outliers::of(&self.config))
            .floor;
        // One pass: log-likelihoods into scratch, and the moments of the
        // weights the full update would give (effective sample size,
        // estimate) with augmented MCL's likelihood average.
        let moments = self.weigh_full(&assoc, floor, map);
        self.track_likelihood(assoc.len(), &moments, class_only);
        if !class_only {
            self.follow_lost(assoc.len(), &moments);
        }
        let full_ess = moments.n_eff();
        if full_ess.is_nan() || full_ess < 1.0 {
            // NaN or nothing left: every weight collapsed. Start over.
            self.reinit_global(map.bounds(), rng);
            report.reinitialised = true;
            report.n_eff = n;
            report.particles = self.len as u32;
            self.track = None;
            return Ok(report);
        }
        if full_ess >= self.config.temper_ess * n || self.config.max_stages == 0 {
            self.apply_full(&moments);
            report.n_eff = full_ess;
        } else {
            self.correct_progressively(&assoc, floor, map, &mut report, rng);
        }
        if report.n_eff < self.config.resample_ess * self.len as f32 {
            self.resample(rng);
            report.resampled = true;
        }
        report.particles = self.len as u32;
        self.refine(&assoc, map, &report);
        self.follow_probe(&assoc, map);
        self.spread = self.cloud_estimate().position_sigma();
        Ok(report)
    }

    /// The weighing pass of [`Self::update`] on the robust likelihood
    /// (floored at `floor`): its [`Pass`] and block buffers live in this
    /// frame only, never inlined, so they are off the stack by the time the
    /// refinement (the other deep phase of an update) runs. On a 16 KB
    /// Cortex-M0 that is what makes a node fit (the micro:bit board's
    /// README has the numbers).
    #[inline(never)]
    fn weigh_full<const L: usize>(
        &mut self,
        assoc: &[Assoc],
        floor: f32,
        map: &Map<L>,
    ) -> moments::Moments {
        let pass = Pass::new(&self.config, assoc, Lik::Robust(floor), map.bounds());
        self.weigh(&pass, map)
    }

    /// Progressive correction (see the module docs): in stages, each
    /// taking the largest fraction of the log-likelihood that keeps
    /// `stage_ess × n` effective particles, resampling and roughening
    /// between them; what the stage budget cannot absorb is dropped
    /// (`report.dropped`). Never inlined, for the same reason as
    /// [`Self::weigh_full`]: its pass is off the stack before the
    /// refinement runs.
    #[inline(never)]
    fn correct_progressively<const L: usize, R: Rng + ?Sized>(
        &mut self,
        assoc: &[Assoc],
        floor: f32,
        map: &Map<L>,
        report: &mut UpdateReport,
        rng: &mut R,
    ) {
        let n = self.len as f32;
        // On the plain Gaussian likelihood while the cloud is spread (a
        // smooth landscape to converge on), on the robust one once it has
        // converged (so an outlier cannot drag it).
        let lik = if self.position_spread() < self.config.robust_stages_below_m {
            Lik::Robust(floor)
        } else {
            Lik::Gaussian
        };
        let pass = Pass::new(&self.config, assoc, lik, map.bounds());
        // A converged cloud whose prior weights are already below a
        // stage's budget would leave the first stage nothing to spend
        // (β ≈ 0, then a full-width jitter that throws away what the
        // cloud knew): resample it first, without jitter. (A spread
        // cloud keeps the jitter: it is the diversity it converges by.)
        let robust = matches!(lik, Lik::Robust(_));
        let resample_first = robust && self.n_eff() < self.config.stage_ess * n;
        if resample_first {
            self.resample_to(self.len, rng);
        }
        // The weighing pass left the robust log-likelihoods of these very
        // particles in scratch: the first robust stage reuses them (the same
        // bits) unless resampling moved the particles.
        let mut fresh = robust && !resample_first;
        let mut remaining = 1.0f32;
        while report.stages < self.config.max_stages && remaining > 0.0 {
            if !fresh {
                self.log_likelihoods(&pass, map);
            }
            fresh = false;
            let beta = self.stage_beta(remaining);
            self.apply(beta);
            remaining = if beta >= remaining {
                0.0
            } else {
                remaining - beta
            };
            report.stages += 1;
            report.n_eff = self.n_eff();
            if remaining > 0.0 {
                let distinct = self.resample_to(self.len, rng);
                // Many detections all round whose likelihood is so sharp
                // that, three quarters of the stage budget spent, the stages
                // left cannot take what remains at this stage's β: the
                // cloud's modes are narrower than its spread (see
                // [`Self::roughen`]).
                let max = self.config.max_stages;
                let left = f32::from(max.saturating_sub(report.stages));
                let sharp = self.config.fov_half_rad >= PI
                    && assoc.len() >= SHARP_DETECTIONS
                    && 4 * report.stages >= 3 * max
                    && beta * left < remaining;
                self.roughen(map.bounds(), report.stages, sharp.then_some(distinct), rng);
            }
        }
        report.dropped = remaining;
    }
}

/// How many detections an update needs before its progressive correction
/// holds the roughening to the modes' width (fewer leave a likelihood broad
/// enough for the plain kernel).
///
/// Only a view all round qualifies, whatever the count: its bearings
/// surround every pose, so each mode is a small blob a few centimetres
/// wide in every direction. A narrow view's bearings come from one side
/// (a 120° camera at the map's edge can see thirty landmarks), and its
/// modes are ridges along the line of sight, far longer than the nearest
/// neighbours of 32 survivors suggest: held to that width the kernel
/// starves a ridge of diversity (measured, `docs/ACCURACY.md`, issue 15
/// phase 8: camera-120-noisy's report seeds went 1.69 → 2.86 pooled with
/// one run lost until step 224).
const SHARP_DETECTIONS: usize = 16;

/// Whether the arithmetic's lanes hold every point of `b` (the map's
/// landmarks are inside its bounds).
fn fits<A: Arith>(b: &Bounds) -> bool {
    A::pos_fits(b.min_x) && A::pos_fits(b.max_x) && A::pos_fits(b.min_y) && A::pos_fits(b.max_y)
}

#[cfg(test)]
mod tests;
