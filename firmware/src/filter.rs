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

use crate::hal::{Detection, MAX_DETECTIONS};
use crate::map::{Bounds, Class, Map};
use crate::math::{self, kernel, wrap_angle, PI, TAU};
use crate::model::{Integration, Motion, MotionNoise, Pose};
use crate::sampling;
use heapless::Vec;
use rand_core::Rng;

/// How the filter resamples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Resampler {
    /// One uniform offset, `n` evenly spaced pointers (lowest variance).
    #[default]
    Systematic,
    /// One uniform per stratum `[k/n, (k+1)/n)`.
    Stratified,
    /// Independent draws, by sorted uniforms from exponential spacings (O(n)).
    Multinomial,
    /// `floor(n w)` copies each, the rest systematic on the residual weights.
    Residual,
}

/// Filter settings. [`FilterConfig::default`] suits the seed's robot and
/// sensor (2° bearing noise).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct FilterConfig {
    /// Standard deviation of a bearing measurement, radians.
    pub bearing_sigma_rad: f32,
    /// Probability that a detection is an outlier (a random bearing);
    /// sets the floor of the per-detection log-likelihood. 0 disables it.
    pub outlier_prob: f32,
    /// Half-angle of the sensor's field of view, radians (π: all around).
    /// Class association considers only landmarks a particle would see.
    pub fov_half_rad: f32,
    /// Motion-model noise.
    pub motion: MotionNoise,
    /// How particles integrate their sampled motion.
    pub integration: Integration,
    /// Resampling scheme.
    pub resampler: Resampler,
    /// Resample when the effective sample size falls below this fraction of
    /// the particle count.
    pub resample_ess: f32,
    /// Switch to progressive correction when the full update would leave
    /// fewer effective particles than this fraction.
    pub temper_ess: f32,
    /// Effective-sample-size fraction each progressive-correction stage keeps.
    pub stage_ess: f32,
    /// Most progressive-correction stages in one update (0: never temper).
    pub max_stages: u8,
    /// Roughening kernel width as a multiple of Silverman's bandwidth.
    pub roughening: f32,
    /// Progressive-correction stages use the robust likelihood (outlier
    /// floor) once the cloud's position spread is below this, metres; the
    /// plain Gaussian above it.
    pub robust_stages_below_m: f32,
    /// Probability that the sensor reports a wrong class; class association
    /// then weighs every landmark by how likely its class is to be reported
    /// as the one seen (0: only same-class landmarks are considered).
    pub class_confusion: f32,
    /// Augmented MCL: recovery from a lost track (kidnapping).
    pub recovery: Recovery,
    /// KLD-sampling: adapt the particle count at each resampling.
    pub kld: Kld,
}

/// Augmented MCL (Thrun et al., *Probabilistic Robotics*, table 8.3): a
/// short- and a long-term average of the measurement likelihood; when the
/// short-term one falls below `ratio ×` the long-term one, a fraction
/// `1 − w_fast / (ratio · w_slow)` of the particles is replaced by uniformly
/// random poses before the update.
///
/// The likelihood averaged is the per-detection one (the geometric mean over
/// the step's detections), and the averages forget per *detection*: an
/// update with `D` detections moves them by `1 − (1 − α)^D`. So a sensor
/// that sees one landmark a step (whose single likelihood swings widely)
/// averages over as many detections as one that sees forty.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct Recovery {
    /// Smoothing of the long-term average, per detection, in (0, 1].
    pub alpha_slow: f32,
    /// Smoothing of the short-term average, per detection, in (0, 1], at
    /// least `alpha_slow`.
    pub alpha_fast: f32,
    /// Inject only when `w_fast < ratio · w_slow`; 0 disables injection.
    pub ratio: f32,
    /// Largest fraction of the particles injected in one update.
    pub max_fraction: f32,
}

impl Default for Recovery {
    fn default() -> Self {
        Recovery {
            alpha_slow: 0.000_25,
            alpha_fast: 0.005,
            ratio: 0.5,
            max_fraction: 1.0,
        }
    }
}

/// KLD-sampling (Fox 2003): after each resampling the particle count is the
/// number that bounds, with probability `1 − δ` (`z` its upper quantile),
/// the Kullback–Leibler divergence between the sampled and true posterior
/// by `epsilon`, given the number `k` of occupied bins over (x, y, θ):
/// `n = (k−1)/(2ε) · (1 − 2/(9(k−1)) + √(2/(9(k−1)))·z)³`, within
/// `[min_particles, max_particles]` and the capacity.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct Kld {
    /// Whether the count adapts (off: it stays as initialised).
    pub enabled: bool,
    /// The KL-divergence bound ε.
    pub epsilon: f32,
    /// Upper standard-normal quantile of `1 − δ` (2.326 for δ = 0.01).
    pub z: f32,
    /// Bin size in x and y, metres.
    pub bin_xy_m: f32,
    /// Bin size in heading, radians.
    pub bin_theta_rad: f32,
    /// Fewest particles.
    pub min_particles: u32,
    /// Most particles (also capped by the capacity).
    pub max_particles: u32,
}

impl Default for Kld {
    fn default() -> Self {
        Kld {
            enabled: false,
            epsilon: 0.05,
            z: 2.326,
            bin_xy_m: 0.25,
            bin_theta_rad: 5.0 * PI / 180.0,
            min_particles: 200,
            max_particles: 5000,
        }
    }
}

/// Occupied KLD bins are counted in a set of this many entries; past it the
/// count saturates (and the particle count goes to its maximum).
pub const KLD_BINS: usize = 1024;

impl Kld {
    /// The particle count for `k` occupied bins (before clamping).
    pub fn bound(&self, k: usize) -> f32 {
        if k < 2 {
            return 0.0;
        }
        let km1 = (k - 1) as f32;
        let a = 2.0 / (9.0 * km1);
        let t = 1.0 - a + math::sqrt(a) * self.z;
        km1 / (2.0 * self.epsilon) * t * t * t
    }
}

impl Default for FilterConfig {
    fn default() -> Self {
        FilterConfig {
            bearing_sigma_rad: 2.0 * PI / 180.0,
            outlier_prob: 0.02,
            fov_half_rad: PI,
            motion: MotionNoise::default(),
            integration: Integration::Midpoint,
            resampler: Resampler::Systematic,
            // Resampling throws information away; with many informative
            // detections a step it hardly matters, with one it does
            // (docs/ACCURACY.md): resample only below a fifth.
            resample_ess: 0.2,
            temper_ess: 0.1,
            stage_ess: 0.5,
            max_stages: 8,
            roughening: 1.0,
            robust_stages_below_m: 2.0,
            class_confusion: 0.0,
            recovery: Recovery::default(),
            kld: Kld::default(),
        }
    }
}

impl FilterConfig {
    /// Checks every setting; the error names the first bad one.
    pub fn validate(&self) -> Result<(), FilterError> {
        let frac = |v: f32| v.is_finite() && (0.0..=1.0).contains(&v);
        if !(self.bearing_sigma_rad.is_finite() && self.bearing_sigma_rad > 0.0) {
            return Err(FilterError::InvalidConfig("bearing_sigma_rad"));
        }
        if !(self.outlier_prob.is_finite() && (0.0..1.0).contains(&self.outlier_prob)) {
            return Err(FilterError::InvalidConfig("outlier_prob"));
        }
        if !(self.fov_half_rad.is_finite() && self.fov_half_rad > 0.0 && self.fov_half_rad <= PI) {
            return Err(FilterError::InvalidConfig("fov_half_rad"));
        }
        if self.motion.validate().is_err() {
            return Err(FilterError::InvalidConfig("motion"));
        }
        if !frac(self.resample_ess) {
            return Err(FilterError::InvalidConfig("resample_ess"));
        }
        if !frac(self.temper_ess) {
            return Err(FilterError::InvalidConfig("temper_ess"));
        }
        if !(frac(self.stage_ess) && self.stage_ess > 0.0 && self.stage_ess < 1.0) {
            return Err(FilterError::InvalidConfig("stage_ess"));
        }
        if !(self.roughening.is_finite() && self.roughening >= 0.0) {
            return Err(FilterError::InvalidConfig("roughening"));
        }
        if self.robust_stages_below_m.is_nan() || self.robust_stages_below_m < 0.0 {
            return Err(FilterError::InvalidConfig("robust_stages_below_m"));
        }
        if !(self.class_confusion.is_finite() && (0.0..1.0).contains(&self.class_confusion)) {
            return Err(FilterError::InvalidConfig("class_confusion"));
        }
        let r = &self.recovery;
        let unit = |v: f32| v.is_finite() && v > 0.0 && v <= 1.0;
        if !(unit(r.alpha_slow) && unit(r.alpha_fast) && r.alpha_fast >= r.alpha_slow) {
            return Err(FilterError::InvalidConfig("recovery.alpha_slow/alpha_fast"));
        }
        if !(frac(r.ratio) && frac(r.max_fraction)) {
            return Err(FilterError::InvalidConfig("recovery.ratio/max_fraction"));
        }
        let k = &self.kld;
        if !(k.epsilon.is_finite() && k.epsilon > 0.0 && k.z.is_finite() && k.z >= 0.0) {
            return Err(FilterError::InvalidConfig("kld.epsilon/z"));
        }
        let positive = |v: f32| v.is_finite() && v > 0.0;
        if !(positive(k.bin_xy_m) && positive(k.bin_theta_rad)) {
            return Err(FilterError::InvalidConfig("kld.bin_xy_m/bin_theta_rad"));
        }
        if k.min_particles == 0 || k.min_particles > k.max_particles {
            return Err(FilterError::InvalidConfig(
                "kld.min_particles/max_particles",
            ));
        }
        Ok(())
    }

    /// The per-detection log-likelihood floor (relative to a perfect
    /// match): the log of the outlier density over the inlier peak density.
    pub fn outlier_floor(&self) -> f32 {
        if self.outlier_prob <= 0.0 {
            return f32::NEG_INFINITY;
        }
        let peak = (1.0 - self.outlier_prob) / (self.bearing_sigma_rad * math::sqrt(TAU));
        let outlier = self.outlier_prob / TAU;
        math::ln(outlier / peak)
    }
}

/// Why the filter refused an operation. The filter is unchanged after any.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum FilterError {
    /// More particles were asked for than the capacity `N`.
    Capacity {
        /// Particles asked for.
        requested: usize,
        /// The filter's capacity.
        capacity: usize,
    },
    /// Zero particles were asked for.
    NoParticles,
    /// A setting is out of range (its name).
    InvalidConfig(&'static str),
    /// A pose, spread or motion is NaN or infinite.
    NonFinite,
    /// The filter has not been initialised.
    Uninitialised,
}

impl core::fmt::Display for FilterError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FilterError::Capacity {
                requested,
                capacity,
            } => write!(
                f,
                "{requested} particles requested but the filter holds at most {capacity}"
            ),
            FilterError::NoParticles => f.write_str("at least one particle is needed"),
            FilterError::InvalidConfig(name) => {
                write!(f, "filter setting `{name}` is out of range")
            }
            FilterError::NonFinite => f.write_str("pose, spread or motion is not finite"),
            FilterError::Uninitialised => f.write_str("the filter has not been initialised"),
        }
    }
}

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
    /// absent from the map, or beyond [`MAX_DETECTIONS`].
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

/// A detection matched to what it can be compared against.
#[derive(Clone, Copy, Debug)]
struct Assoc {
    bearing: f32,
    target: Target,
}

#[derive(Clone, Copy, Debug)]
enum Target {
    Known { x: f32, y: f32 },
    Class(Class),
}

/// How per-detection log-likelihoods are combined in a pass.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Lik {
    /// Floored at the outlier level (the full update).
    Robust(f32),
    /// Plain Gaussian (progressive-correction stages: a smooth landscape).
    Gaussian,
}

/// A particle filter over at most `N` particles.
///
/// Storage is five arrays of `N` words: x, y, θ, log-weight and a scratch
/// array (per-particle log-likelihoods during an update, replication counts
/// during resampling), 20 bytes a particle in all.
#[derive(Clone, Debug)]
pub struct ParticleFilter<const N: usize> {
    config: FilterConfig,
    len: usize,
    x: [f32; N],
    y: [f32; N],
    th: [f32; N],
    logw: [f32; N],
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
}

impl<const N: usize> ParticleFilter<N> {
    /// The capacity, `N`.
    pub const CAPACITY: usize = N;

    /// An empty filter. Large filters belong in a `static` or on the heap
    /// of a host; this is `const` so a board can do the former.
    pub const fn new(config: FilterConfig) -> Self {
        ParticleFilter {
            config,
            len: 0,
            x: [0.0; N],
            y: [0.0; N],
            th: [0.0; N],
            logw: [0.0; N],
            scratch: [0; N],
            w_slow: 0.0,
            w_fast: 0.0,
            mass: 0.0,
            cached: None,
        }
    }

    /// The settings.
    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    /// Replaces the settings (checked; unchanged on error).
    pub fn set_config(&mut self, config: FilterConfig) -> Result<(), FilterError> {
        config.validate()?;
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

    /// Particle x positions.
    pub fn xs(&self) -> &[f32] {
        &self.x[..self.len]
    }

    /// Particle y positions.
    pub fn ys(&self) -> &[f32] {
        &self.y[..self.len]
    }

    /// Particle headings.
    pub fn thetas(&self) -> &[f32] {
        &self.th[..self.len]
    }

    /// Particle log-weights (unnormalised; the largest is 0 after an update).
    pub fn log_weights(&self) -> &[f32] {
        &self.logw[..self.len]
    }

    /// Particle `i` as a pose.
    pub fn particle(&self, i: usize) -> Option<Pose> {
        (i < self.len).then(|| Pose {
            x: self.x[i],
            y: self.y[i],
            theta: self.th[i],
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
        self.len = n;
        self.w_slow = 0.0;
        self.w_fast = 0.0;
        self.mass = n as f32;
        self.cached = None;
        for i in 0..n {
            self.x[i] = sampling::uniform_in(rng, bounds.min_x, bounds.max_x);
            self.y[i] = sampling::uniform_in(rng, bounds.min_y, bounds.max_y);
            self.th[i] = sampling::uniform_in(rng, -PI, PI);
            self.logw[i] = 0.0;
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
        self.len = n;
        self.w_slow = 0.0;
        self.w_fast = 0.0;
        self.mass = n as f32;
        self.cached = None;
        for i in 0..n {
            self.x[i] = pose.x + sampling::gaussian(rng, sigma[0]);
            self.y[i] = pose.y + sampling::gaussian(rng, sigma[1]);
            self.th[i] = wrap_angle(pose.theta + sampling::gaussian(rng, sigma[2]));
            self.logw[i] = 0.0;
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
        // One draw from the caller's generator keys this step's noise; each
        // particle's pair of normals is a hash of (key, index), so the loop
        // has no serial dependency and vectorises.
        let key = rng.next_u32();
        self.cached = None;
        let n = self.len;
        let (xs, ys, ths) = (&mut self.x[..n], &mut self.y[..n], &mut self.th[..n]);
        for (i, ((x, y), th)) in xs
            .iter_mut()
            .zip(ys.iter_mut())
            .zip(ths.iter_mut())
            .enumerate()
        {
            let (n1, n2) = sampling::hashed_normals(key, i as u32);
            let dd = d + sd * n1;
            let dr = r + sr * n2;
            let (s, c) = kernel::sin_cos(*th + half * dr);
            *x += dd * c;
            *y += dd * s;
            *th = kernel::wrap(*th + dr);
        }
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
        let mut report = UpdateReport::default();
        let assoc = associate(detections, map, &mut report);
        if assoc.is_empty() {
            report.n_eff = self.n_eff();
            report.particles = self.len as u32;
            return Ok(report);
        }
        report.injected = self.inject(map.bounds(), rng);
        let n = self.len as f32;

        let floor = self.config.outlier_floor();
        let pass = Pass::new(&self.config, &assoc, Lik::Robust(floor));
        // One pass: log-likelihoods into scratch, and the moments of the
        // weights the full update would give (effective sample size,
        // estimate) with augmented MCL's likelihood average.
        let moments = self.weigh(&pass, map);
        self.track_likelihood(assoc.len(), &moments);
        let full_ess = moments.n_eff();
        if full_ess.is_nan() || full_ess < 1.0 {
            // NaN or nothing left: every weight collapsed. Start over.
            self.reinit_global(map.bounds(), rng);
            report.reinitialised = true;
            report.n_eff = n;
            report.particles = self.len as u32;
            return Ok(report);
        }
        if full_ess >= self.config.temper_ess * n || self.config.max_stages == 0 {
            self.apply_full(&moments);
            report.n_eff = full_ess;
        } else {
            // Progressive correction: on the plain Gaussian likelihood while
            // the cloud is spread (a smooth landscape to converge on), on the
            // robust one once it has converged (so an outlier cannot drag it).
            let lik = if self.position_spread() < self.config.robust_stages_below_m {
                Lik::Robust(floor)
            } else {
                Lik::Gaussian
            };
            let pass = Pass::new(&self.config, &assoc, lik);
            // A converged cloud whose prior weights are already below a
            // stage's budget would leave the first stage nothing to spend
            // (β ≈ 0, then a full-width jitter that throws away what the
            // cloud knew): resample it first, without jitter. (A spread
            // cloud keeps the jitter: it is the diversity it converges by.)
            if matches!(lik, Lik::Robust(_)) && self.n_eff() < self.config.stage_ess * n {
                self.resample_to(self.len, rng);
            }
            let mut remaining = 1.0f32;
            while report.stages < self.config.max_stages && remaining > 0.0 {
                self.log_likelihoods(&pass, map);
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
                    self.resample_to(self.len, rng);
                    self.roughen(map.bounds(), report.stages, rng);
                }
            }
            report.dropped = remaining;
        }
        if report.n_eff < self.config.resample_ess * self.len as f32 {
            self.resample(rng);
            report.resampled = true;
        }
        report.particles = self.len as u32;
        Ok(report)
    }

    /// The augmented-MCL injection for this update: replaces a fraction of
    /// the particles (chosen at random) by uniformly random poses with the
    /// largest weight, so this update's detections judge them at once.
    fn inject<R: Rng + ?Sized>(&mut self, bounds: &Bounds, rng: &mut R) -> u32 {
        let r = self.config.recovery;
        if r.ratio <= 0.0 || self.w_slow <= 0.0 {
            return 0;
        }
        let frac = (1.0 - self.w_fast / (r.ratio * self.w_slow)).clamp(0.0, r.max_fraction);
        let count = (frac * self.len as f32) as usize;
        for _ in 0..count {
            let i = sampling::index(rng, self.len);
            self.x[i] = sampling::uniform_in(rng, bounds.min_x, bounds.max_x);
            self.y[i] = sampling::uniform_in(rng, bounds.min_y, bounds.max_y);
            self.th[i] = sampling::uniform_in(rng, -PI, PI);
            self.logw[i] = 0.0;
        }
        if count > 0 {
            self.cached = None;
            self.mass = self.linear_mass();
        }
        count as u32
    }

    /// `Σ exp(logw)` recomputed (the log-weights' largest is 0, so no
    /// shift is needed).
    fn linear_mass(&self) -> f32 {
        let (s, _) = lane_sums2(self.logw[..self.len].iter().map(|w| kernel::exp_neg(*w)));
        s
    }

    /// Updates the long- and short-term averages of the per-detection
    /// likelihood `Σ w̄ᵢ exp(llᵢ / D)` (the prior weights `w̄` normalised)
    /// from the weighing pass's `Σ exp(logwᵢ + llᵢ / D)` and the prior mass.
    fn track_likelihood(&mut self, detections: usize, moments: &Moments) {
        let avg = moments.track / self.mass;
        if !avg.is_finite() {
            return;
        }
        let r = self.config.recovery;
        if self.w_slow <= 0.0 {
            self.w_slow = avg;
            self.w_fast = avg;
        } else {
            // 1 − (1 − α)^D = −expm1(D · log1p(−α)): for α of 10⁻⁴ the
            // plain exp(D · ln(1 − α)) loses most of its digits, and with a
            // fast-math ln nearly all. Always libm: two calls an update.
            let per = |alpha: f32| -libm::expm1f(detections as f32 * libm::log1pf(-alpha));
            self.w_slow += per(r.alpha_slow) * (avg - self.w_slow);
            self.w_fast += per(r.alpha_fast) * (avg - self.w_fast);
        }
    }

    /// The long- and short-term likelihood averages of augmented MCL.
    pub fn likelihood_averages(&self) -> (f32, f32) {
        (self.w_slow, self.w_fast)
    }

    /// Resamples with the configured scheme, in place, and resets the
    /// weights to equal. With KLD-sampling on, the particle count becomes
    /// the KLD bound for the bins the resampled set occupies.
    pub fn resample<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        let n = self.len;
        if n == 0 {
            return;
        }
        self.linear_weights();
        let kld = self.config.kld;
        let n_out = if kld.enabled {
            // Draw as many as we have (systematic: leaves the weights
            // intact), count the bins the draw occupies, and draw the count
            // those bins call for.
            replication_counts(
                Resampler::Systematic,
                &mut self.logw[..n],
                rng,
                &mut self.scratch[..n],
                n,
            );
            let bins = self.occupied_bins();
            let cap = (kld.max_particles as usize).min(N);
            (libm::ceilf(kld.bound(bins)) as usize).clamp(kld.min_particles as usize, cap)
        } else {
            n
        };
        self.draw(n_out, rng);
    }

    /// Resamples to `n_out` particles from the current log-weights.
    fn resample_to<R: Rng + ?Sized>(&mut self, n_out: usize, rng: &mut R) {
        self.linear_weights();
        self.draw(n_out, rng);
    }

    /// Draws `n_out` particles (at most the capacity) in place with the
    /// configured scheme from the linear weights held in `logw`; weights
    /// become equal.
    fn draw<R: Rng + ?Sized>(&mut self, n_out: usize, rng: &mut R) {
        let n = self.len;
        let n_out = n_out.clamp(1, N);
        replication_counts(
            self.config.resampler,
            &mut self.logw[..n],
            rng,
            &mut self.scratch[..n],
            n_out,
        );
        self.len = copy_by_counts(
            &mut self.x,
            &mut self.y,
            &mut self.th,
            &mut self.scratch[..n],
        );
        for w in &mut self.logw[..self.len] {
            *w = 0.0;
        }
        self.mass = self.len as f32;
    }

    /// Turns the log-weights into linear weights in place (largest 1).
    fn linear_weights(&mut self) {
        let n = self.len;
        let m = max_of(&self.logw[..n]);
        for w in &mut self.logw[..n] {
            *w = kernel::exp_neg(*w - m);
        }
    }

    /// Distinct (x, y, θ) bins among the particles with a non-zero count in
    /// `scratch` (saturating at [`KLD_BINS`]).
    fn occupied_bins(&self) -> usize {
        let kld = &self.config.kld;
        let mut set: heapless::index_set::FnvIndexSet<u64, KLD_BINS> =
            heapless::index_set::FnvIndexSet::new();
        let (ix, ith) = (1.0 / kld.bin_xy_m, 1.0 / kld.bin_theta_rad);
        for i in 0..self.len {
            if self.scratch[i] == 0 {
                continue;
            }
            let bx = libm::floorf(self.x[i] * ix) as i32 as u32 as u64;
            let by = libm::floorf(self.y[i] * ix) as i32 as u32 as u64;
            let bt = libm::floorf((self.th[i] + PI) * ith) as u32 as u64;
            let key = (bx & 0xff_ffff) | ((by & 0xff_ffff) << 24) | ((bt & 0xffff) << 48);
            if set.insert(key).is_err() {
                return KLD_BINS;
            }
        }
        set.len()
    }

    /// Effective sample size of the current weights.
    pub fn n_eff(&self) -> f32 {
        ess(&self.logw[..self.len], None, 0.0)
    }

    /// The weighted mean pose (circular mean heading), covariance and
    /// effective sample size.
    ///
    /// After an update this is the estimate its weighing pass computed
    /// (before any resampling: resampling draws from the same belief and
    /// only adds sampling noise); after anything that moves the particles
    /// it is computed afresh in one pass.
    pub fn estimate(&self) -> Estimate {
        match self.cached {
            Some(e) => e,
            None => self.fresh_estimate(),
        }
    }

    /// The estimate of the current weighted set, computed now.
    fn fresh_estimate(&self) -> Estimate {
        let n = self.len;
        if n == 0 {
            return Estimate {
                pose: Pose::ORIGIN,
                cov: [f32::INFINITY, 0.0, 0.0, f32::INFINITY, 0.0, f32::INFINITY],
                n_eff: 0.0,
            };
        }
        let origin = self.origin();
        let mut moments = Moments::EMPTY;
        let (mut c, mut s) = ([0.0f32; BLOCK], [0.0f32; BLOCK]);
        let mut start = 0;
        while start < n {
            let len = BLOCK.min(n - start);
            let r = start..start + len;
            let (xs, ys, ts, ws) = (
                &self.x[r.clone()],
                &self.y[r.clone()],
                &self.th[r.clone()],
                &self.logw[r],
            );
            for k in 0..len {
                (s[k], c[k]) = kernel::sin_cos(ts[k]);
            }
            let bmax = max_of(ws);
            moments.add_block(bmax, block_moments(ws, bmax, xs, ys, ts, &c, &s, origin));
            start += len;
        }
        moments.estimate(origin)
    }

    /// The point the estimate's moments are taken about: particle 0 (small
    /// `f32` sums; heading residuals wrapped about its heading).
    fn origin(&self) -> Pose {
        Pose {
            x: self.x[0],
            y: self.y[0],
            theta: self.th[0],
        }
    }

    fn reinit_global<R: Rng + ?Sized>(&mut self, bounds: &Bounds, rng: &mut R) {
        let n = self.len;
        // Cannot fail: n is the current (valid) count and the map's bounds
        // were checked when the map was made.
        let _ = self.init_global(bounds, n, rng);
    }

    /// Per-particle log-likelihoods into `scratch` (as f32 bits), for the
    /// progressive-correction stages.
    fn log_likelihoods<const L: usize>(&mut self, pass: &Pass, map: &Map<L>) {
        let n = self.len;
        let mut buf = BlockBuf::new();
        let mut start = 0;
        while start < n {
            let len = BLOCK.min(n - start);
            let r = start..start + len;
            let (xs, ys, ts) = (&self.x[r.clone()], &self.y[r.clone()], &self.th[r.clone()]);
            block_log_likelihoods(xs, ys, ts, pass, map, &mut buf);
            let out = &mut self.scratch[r];
            for k in 0..len {
                out[k] = finite_only(xs[k], ys[k], buf.ll[k]).to_bits();
            }
            start += len;
        }
    }

    /// The weighing pass of an update, block by block: each particle's
    /// log-likelihood `ll` into `scratch`, and the moments of the weights
    /// `exp(logw + ll)` the full update would give, with each block's sums
    /// taken about the block's own largest log-weight and rescaled as the
    /// running largest grows (so no separate pass finds the maximum first).
    fn weigh<const L: usize>(&mut self, pass: &Pass, map: &Map<L>) -> Moments {
        let n = self.len;
        let single = pass.dets.len() == 1;
        let inv_d = 1.0 / pass.dets.len().max(1) as f32;
        let origin = self.origin();
        let mut buf = BlockBuf::new();
        let (mut v, mut t) = ([0.0f32; BLOCK], [0.0f32; BLOCK]);
        let mut moments = Moments::EMPTY;
        let mut start = 0;
        while start < n {
            let len = BLOCK.min(n - start);
            let r = start..start + len;
            let (xs, ys, ts) = (&self.x[r.clone()], &self.y[r.clone()], &self.th[r.clone()]);
            block_log_likelihoods(xs, ys, ts, pass, map, &mut buf);
            let ws = &self.logw[r.clone()];
            let out = &mut self.scratch[r];
            for k in 0..len {
                let ll = finite_only(xs[k], ys[k], buf.ll[k]);
                out[k] = ll.to_bits();
                v[k] = ws[k] + ll;
            }
            if !single {
                for k in 0..len {
                    // The log-weights' largest is 0 and `ll ≤ 0`: no shift
                    // needed (a particle out of the plane, `-inf`, adds 0).
                    t[k] = kernel::exp_neg(ws[k] + f32::from_bits(out[k]) * inv_d);
                }
                t[len..len.next_multiple_of(LANES)].fill(0.0);
                moments.track += lane_sum(&t[..len.next_multiple_of(LANES)]);
            }
            let bmax = max_of(&v[..len]);
            moments.add_block(
                bmax,
                block_moments(&v[..len], bmax, xs, ys, ts, &buf.c, &buf.s, origin),
            );
            start += len;
        }
        if single {
            // One detection: Σ exp(logw + ll) is the pass's Σw, rescaled.
            moments.track = math::exp(moments.m) * moments.s[0];
        }
        self.cached = Some(moments.estimate(origin));
        moments
    }

    /// Applies the whole update the weighing pass measured:
    /// `logw ← (logw + ll) − m`, so the largest is 0; the estimate the pass
    /// computed stays.
    fn apply_full(&mut self, moments: &Moments) {
        let n = self.len;
        let m = moments.m;
        for (w, ll) in self.logw[..n].iter_mut().zip(&self.scratch[..n]) {
            *w = (*w + f32::from_bits(*ll)) - m;
        }
        self.mass = moments.s[0];
    }

    fn ess_with(&self, beta: f32) -> f32 {
        ess(
            &self.logw[..self.len],
            Some(&self.scratch[..self.len]),
            beta,
        )
    }

    /// The largest `β ≤ remaining` whose tempered update keeps
    /// `stage_ess × n` effective particles (bisection in log β).
    fn stage_beta(&self, remaining: f32) -> f32 {
        let target = self.config.stage_ess * self.len as f32;
        if self.ess_with(remaining) >= target {
            return remaining;
        }
        let (mut lo, mut hi) = (math::ln(remaining) - 30.0, math::ln(remaining));
        for _ in 0..24 {
            let mid = 0.5 * (lo + hi);
            if self.ess_with(math::exp(mid)) >= target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        math::exp(lo)
    }

    /// Adds `beta ×` the scratch log-likelihoods to the log-weights and
    /// shifts them so the largest is 0 (a progressive-correction stage).
    fn apply(&mut self, beta: f32) {
        let n = self.len;
        for i in 0..n {
            self.logw[i] += beta * f32::from_bits(self.scratch[i]);
        }
        let m = max_of(&self.logw[..n]);
        for w in &mut self.logw[..n] {
            *w -= m;
        }
        self.cached = None;
        self.mass = self.linear_mass();
    }

    /// Weighted standard deviation of the particle positions, metres.
    fn position_spread(&self) -> f32 {
        let e = self.fresh_estimate();
        e.position_sigma()
    }

    /// Jitters equally weighted particles with a Gaussian kernel of
    /// Silverman's width for the cloud's spread in x, y and θ, divided by
    /// `√stage` (so the stages of one update together widen the cloud by a
    /// bounded factor, about `1 + h²·ln(stages)`, not `(1 + h²)^stages`), and
    /// keeps them inside the map grown by a tenth on each side: a single
    /// bearing cannot narrow the cloud along its line of sight, and stage
    /// after stage of jitter must not blow it up.
    fn roughen<R: Rng + ?Sized>(&mut self, bounds: &Bounds, stage: u8, rng: &mut R) {
        let n = self.len;
        if n < 2 || self.config.roughening <= 0.0 {
            return;
        }
        self.cached = None;
        let nf = n as f32;
        let (x0, y0) = (self.x[0], self.y[0]);
        let (mut sx, mut sy, mut sxx, mut syy, mut sc, mut ss) = (0.0f32, 0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let (dx, dy) = (self.x[i] - x0, self.y[i] - y0);
            sx += dx;
            sy += dy;
            sxx += dx * dx;
            syy += dy * dy;
            sc += math::cos(self.th[i]);
            ss += math::sin(self.th[i]);
        }
        let var = |s: f32, s2: f32| (s2 / nf - (s / nf) * (s / nf)).max(0.0);
        // Circular standard deviation from the mean resultant length.
        let r = (math::sqrt(sc * sc + ss * ss) / nf).clamp(1e-6, 1.0);
        let sth = math::sqrt(-2.0 * math::ln(r)).min(PI);
        // Silverman, d = 3: (4 / (d + 2))^(1 / (d + 4)) n^(-1 / (d + 4)).
        let h = self.config.roughening * 0.968_627 * math::exp(-math::ln(nf) / 7.0)
            / math::sqrt(f32::from(stage.max(1)));
        let (hx, hy, hth) = (
            h * math::sqrt(var(sx, sxx)),
            h * math::sqrt(var(sy, syy)),
            h * sth,
        );
        let (gx, gy) = (0.1 * bounds.width(), 0.1 * bounds.height());
        let (lo_x, hi_x) = (bounds.min_x - gx, bounds.max_x + gx);
        let (lo_y, hi_y) = (bounds.min_y - gy, bounds.max_y + gy);
        for i in 0..n {
            self.x[i] = (self.x[i] + sampling::gaussian(rng, hx)).clamp(lo_x, hi_x);
            self.y[i] = (self.y[i] + sampling::gaussian(rng, hy)).clamp(lo_y, hi_y);
            self.th[i] = wrap_angle(self.th[i] + sampling::gaussian(rng, hth));
        }
    }
}

fn associate<const L: usize>(
    detections: &[Detection],
    map: &Map<L>,
    report: &mut UpdateReport,
) -> Vec<Assoc, MAX_DETECTIONS> {
    let mut out = Vec::new();
    let mut rejected = 0usize;
    for d in detections {
        let target = if !d.bearing_rad.is_finite() {
            None
        } else {
            match d.landmark_id {
                Some(id) => map.get(id).map(|l| Target::Known { x: l.x, y: l.y }),
                None => map
                    .iter()
                    .any(|l| l.class == d.class)
                    .then_some(Target::Class(d.class)),
            }
        };
        match target {
            Some(target) => {
                let a = Assoc {
                    bearing: wrap_angle(d.bearing_rad),
                    target,
                };
                if out.push(a).is_err() {
                    rejected += 1;
                }
            }
            None => rejected += 1,
        }
    }
    report.used = out.len() as u16;
    report.rejected = rejected.min(usize::from(u16::MAX)) as u16;
    out
}

/// The largest of `v` (`-inf` for none; NaNs are skipped), in [`LANES`]
/// running maxima so the loop vectorises.
fn max_of(v: &[f32]) -> f32 {
    let mut m = [f32::NEG_INFINITY; LANES];
    let chunks = v.chunks_exact(LANES);
    let tail = chunks.remainder();
    for c in chunks {
        for l in 0..LANES {
            m[l] = kernel::max(c[l], m[l]);
        }
    }
    for (l, x) in tail.iter().enumerate() {
        m[l] = kernel::max(*x, m[l]);
    }
    kernel::max(kernel::max(m[0], m[1]), kernel::max(m[2], m[3]))
}

/// `Σ v` for a whole number of [`LANES`] (pad with zeros), in interleaved
/// lanes added in a fixed order.
fn lane_sum(v: &[f32]) -> f32 {
    let mut a = [0.0f32; LANES];
    for c in v.chunks_exact(LANES) {
        for l in 0..LANES {
            a[l] += c[l];
        }
    }
    ((a[0] + a[1]) + a[2]) + a[3]
}

/// Effective sample size of `logw + beta × ll` (ll as f32 bits; `None`
/// means none).
fn ess(logw: &[f32], ll: Option<&[u32]>, beta: f32) -> f32 {
    // Two specialised loops (no branch inside), each vectorisable.
    let (s1, s2) = match ll {
        Some(ll) => {
            let ll = &ll[..logw.len()];
            let v = |(w, l): (&f32, &u32)| *w + beta * f32::from_bits(*l);
            let m = logw
                .iter()
                .zip(ll)
                .map(v)
                .fold(f32::NEG_INFINITY, |m, x| kernel::max(x, m));
            if !m.is_finite() {
                return 0.0;
            }
            lane_sums2(logw.iter().zip(ll).map(|p| kernel::exp_neg(v(p) - m)))
        }
        None => {
            let m = max_of(logw);
            if !m.is_finite() {
                return 0.0;
            }
            lane_sums2(logw.iter().map(|w| kernel::exp_neg(*w - m)))
        }
    };
    let e = s1 * s1 / s2;
    if e.is_finite() {
        e
    } else {
        0.0
    }
}

/// `(Σw, Σw²)` over the weights, in [`LANES`] interleaved partial sums
/// added in a fixed order: vectorisable, and the same bits everywhere.
fn lane_sums2(weights: impl Iterator<Item = f32>) -> (f32, f32) {
    let (mut a, mut b) = ([0.0f32; LANES], [0.0f32; LANES]);
    for (i, w) in weights.enumerate() {
        a[i % LANES] += w;
        b[i % LANES] += w * w;
    }
    (a.iter().sum(), b.iter().sum())
}

/// How many copies of each particle a resampling of `n_out` draws keeps,
/// from linear (unnormalised, non-negative) `weights`; `counts` has one
/// entry per weight and sums to `n_out`.
///
/// `weights` may be overwritten (the residual scheme keeps its residuals
/// there; the others leave them). Exposed for tests and for tools that
/// resample their own sets.
pub fn replication_counts<R: Rng + ?Sized>(
    scheme: Resampler,
    weights: &mut [f32],
    rng: &mut R,
    counts: &mut [u32],
    n_out: usize,
) {
    let n = weights.len();
    debug_assert_eq!(counts.len(), n);
    for c in counts.iter_mut() {
        *c = 0;
    }
    if n == 0 || n_out == 0 {
        return;
    }
    let total: f32 = weights.iter().sum();
    let m = n_out as f32;
    match scheme {
        Resampler::Systematic => {
            let u0 = sampling::uniform(rng);
            counts_from_pointers(weights, total, n_out, counts, |k| (k as f32 + u0) / m);
        }
        Resampler::Stratified => {
            counts_from_pointers(weights, total, n_out, counts, |k| {
                (k as f32 + sampling::uniform(rng)) / m
            });
        }
        Resampler::Multinomial => {
            // n_out sorted uniforms, generated in descending order without
            // storage: u_(k) = u_(k+1) · V^(1/k) (order statistics of the
            // uniform distribution), merged against the cumulative weights
            // from the top.
            let mut u = 1.0f32;
            let mut i = n - 1;
            let mut cum_hi = total;
            for k in (1..=n_out).rev() {
                u *= math::exp(math::ln(sampling::uniform_open0(rng)) / k as f32);
                let p = u * total;
                while i > 0 && cum_hi - weights[i] > p {
                    cum_hi -= weights[i];
                    i -= 1;
                }
                counts[i] += 1;
            }
        }
        Resampler::Residual => {
            let mut assigned = 0usize;
            let mut resid_total = 0.0f32;
            for i in 0..n {
                let share = weights[i] / total * m;
                let whole = libm::floorf(share);
                counts[i] = whole as u32;
                assigned += counts[i] as usize;
                weights[i] = share - whole;
                resid_total += weights[i];
            }
            let rest = n_out.saturating_sub(assigned);
            if rest > 0 {
                if resid_total > 0.0 {
                    let u0 = sampling::uniform(rng);
                    let mut cum = 0.0f32;
                    let mut i = 0usize;
                    for k in 0..rest {
                        let u = (k as f32 + u0) / rest as f32 * resid_total;
                        while i + 1 < n && cum + weights[i] <= u {
                            cum += weights[i];
                            i += 1;
                        }
                        counts[i] += 1;
                    }
                } else {
                    // Rounding left no residual: give the rest to the first.
                    counts[0] += rest as u32;
                }
            }
        }
    }
}

/// Counts for pointer-based schemes: pointer `k` of `n_out` (in `[0, 1)`,
/// increasing) selects the particle whose cumulative-weight interval
/// contains it.
fn counts_from_pointers(
    weights: &[f32],
    total: f32,
    n_out: usize,
    counts: &mut [u32],
    mut pointer: impl FnMut(usize) -> f32,
) {
    let n = weights.len();
    let mut cum = 0.0f32;
    let mut i = 0usize;
    for k in 0..n_out {
        let u = pointer(k) * total;
        while i + 1 < n && cum + weights[i] <= u {
            cum += weights[i];
            i += 1;
        }
        counts[i] += 1;
    }
}

/// Rearranges the particle arrays in place so particle `i` of the first
/// `counts.len()` appears `counts[i]` times, and returns the new count
/// `Σ counts` (at most the arrays' length). O(n), no extra storage: the
/// survivors move to the front in order, then their extra copies fill the
/// slots after them.
fn copy_by_counts(x: &mut [f32], y: &mut [f32], th: &mut [f32], counts: &mut [u32]) -> usize {
    let cap = x.len();
    // Compact the survivors to the front, keeping their counts beside them.
    let mut kept = 0usize;
    for i in 0..counts.len() {
        let c = counts[i];
        if c > 0 {
            x[kept] = x[i];
            y[kept] = y[i];
            th[kept] = th[i];
            counts[kept] = c;
            kept += 1;
        }
    }
    // Extra copies go after the survivors.
    let mut next = kept;
    for i in 0..kept {
        for _ in 1..counts[i] {
            if next == cap {
                return next;
            }
            x[next] = x[i];
            y[next] = y[i];
            th[next] = th[i];
            next += 1;
        }
    }
    next
}

/// Particles per block of the weighing pass (its stack arrays).
const BLOCK: usize = 64;
/// Interleaved accumulator lanes of the sums over particles (one SSE
/// register's worth); the lanes are added in a fixed order, so every
/// target computes the same bits.
const LANES: usize = 4;
/// Moments the estimate accumulates.
const MOMENTS: usize = 13;

/// One likelihood pass's settings and detections, prepared once an update.
struct Pass {
    /// `1 / (2σ²)`.
    inv2var: f32,
    /// Per-detection floor (`-inf`: the plain Gaussian).
    floor: f32,
    fov: FovTest,
    /// Log-probability of a wrong class relative to a correct one.
    other_class_ll: f32,
    /// Each detection's bearing unit vector `(cos z, sin z)` and target.
    dets: Vec<(f32, f32, Target), MAX_DETECTIONS>,
    /// A landmark behind the measured direction (`sin² e` past 1) always
    /// scores the floor: `inv2var ≥ −floor`.
    behind_floors: bool,
}

impl Pass {
    fn new(config: &FilterConfig, assoc: &[Assoc], lik: Lik) -> Self {
        let c = config.class_confusion;
        let mut dets = Vec::new();
        for a in assoc {
            let (sz, cz) = kernel::sin_cos(a.bearing);
            // Cannot overflow: `assoc` holds at most MAX_DETECTIONS.
            let _ = dets.push((cz, sz, a.target));
        }
        let inv2var = 0.5 / (config.bearing_sigma_rad * config.bearing_sigma_rad);
        let floor = match lik {
            Lik::Robust(f) => f,
            Lik::Gaussian => f32::NEG_INFINITY,
        };
        Pass {
            inv2var,
            floor,
            behind_floors: floor > f32::NEG_INFINITY && inv2var >= -floor,
            fov: FovTest::new(config.fov_half_rad),
            other_class_ll: if c > 0.0 {
                math::ln(0.5 * c / (1.0 - c))
            } else {
                f32::NEG_INFINITY
            },
            dets,
        }
    }
}

/// A block's working arrays: heading unit vectors, log-likelihoods and the
/// best class match so far.
struct BlockBuf {
    c: [f32; BLOCK],
    s: [f32; BLOCK],
    ll: [f32; BLOCK],
    best: [f32; BLOCK],
}

impl BlockBuf {
    fn new() -> Self {
        BlockBuf {
            c: [0.0; BLOCK],
            s: [0.0; BLOCK],
            ll: [0.0; BLOCK],
            best: [0.0; BLOCK],
        }
    }
}

/// The log-likelihoods of one block of particles (`xs`, `ys`, `ts` of at
/// most [`BLOCK`]) into `buf.ll`, their heading unit vectors into `buf.c`,
/// `buf.s`; the caller masks particles out of the plane ([`finite_only`]).
///
/// For each detection, a branch-free pass over the block. The innovation
/// comes from dot and cross products of the measured direction (heading
/// plus bearing, by rotating the detection's unit vector) with the
/// direction to the landmark — no `atan2` per particle and detection (see
/// [`innovation_sq`]). Each particle sums its terms in detection order.
///
/// Not inlined: it runs once a block, and its specialised loops (by
/// detection grouping and floor form) would otherwise be copied into both
/// callers.
#[inline(never)]
fn block_log_likelihoods<const L: usize>(
    xs: &[f32],
    ys: &[f32],
    ts: &[f32],
    pass: &Pass,
    map: &Map<L>,
    buf: &mut BlockBuf,
) {
    let len = xs.len().min(BLOCK);
    let (xs, ys, ts) = (&xs[..len], &ys[..len], &ts[..len]);
    let (cs, sn, acc, best) = (
        &mut buf.c[..len],
        &mut buf.s[..len],
        &mut buf.ll[..len],
        &mut buf.best[..len],
    );
    for k in 0..len {
        (sn[k], cs[k]) = kernel::sin_cos(ts[k]);
        acc[k] = 0.0;
    }
    let (inv2var, floor, fov) = (pass.inv2var, pass.floor, pass.fov);
    let kc = KnownConsts {
        inv2var,
        neg_floor: -floor,
    };
    let dir_scale = if pass.behind_floors {
        math::sqrt(inv2var)
    } else {
        1.0
    };
    let dets = &pass.dets;
    let mut i = 0;
    while i < dets.len() {
        let (cz, sz, target) = dets[i];
        i += 1;
        match target {
            Target::Known { x: lx, y: ly } => {
                // Up to four known detections in one sweep: fewer loads and
                // stores, and each particle still adds its terms in
                // detection order (the same bits).
                let known = |j: usize| match dets.get(j) {
                    Some(&(cz, sz, Target::Known { x: lx, y: ly })) => Some(KnownDet {
                        cz: cz * dir_scale,
                        sz: sz * dir_scale,
                        lx,
                        ly,
                    }),
                    _ => None,
                };
                let a = KnownDet {
                    cz: cz * dir_scale,
                    sz: sz * dir_scale,
                    lx,
                    ly,
                };
                if !pass.behind_floors {
                    // The plain form (a very wide bearing σ): one at a time.
                    known_sweep::<false, 1>(xs, ys, cs, sn, acc, [a], &kc);
                } else if let (Some(b), Some(c), Some(d)) = (known(i), known(i + 1), known(i + 2)) {
                    i += 3;
                    known_sweep::<true, 4>(xs, ys, cs, sn, acc, [a, b, c, d], &kc);
                } else if let Some(b) = known(i) {
                    i += 1;
                    known_sweep::<true, 2>(xs, ys, cs, sn, acc, [a, b], &kc);
                } else {
                    known_sweep::<true, 1>(xs, ys, cs, sn, acc, [a], &kc);
                }
            }
            Target::Class(class) => {
                best.fill(f32::NEG_INFINITY);
                for lm in map.iter() {
                    let class_ll = if lm.class == class {
                        0.0
                    } else if pass.other_class_ll > f32::NEG_INFINITY {
                        pass.other_class_ll
                    } else {
                        continue;
                    };
                    for k in 0..len {
                        let (dx, dy) = (lm.x - xs[k], lm.y - ys[k]);
                        let ux = cs[k] * cz - sn[k] * sz;
                        let uy = sn[k] * cz + cs[k] * sz;
                        let g = innovation_sq(ux, uy, dx, dy);
                        let seen = fov.contains(cs[k] * dx + sn[k] * dy, dx * dx + dy * dy);
                        let v = if seen {
                            class_ll - inv2var * g
                        } else {
                            f32::NEG_INFINITY
                        };
                        best[k] = kernel::max(v, best[k]);
                    }
                }
                // None in view: as bad as the worst innovation.
                let worst = -2.0 * inv2var;
                for k in 0..len {
                    let b = if best[k] == f32::NEG_INFINITY {
                        worst
                    } else {
                        best[k]
                    };
                    acc[k] += kernel::max(b, floor);
                }
            }
        }
    }
}

/// A detection of a known landmark: its bearing's unit vector and the
/// landmark's position.
#[derive(Clone, Copy)]
struct KnownDet {
    cz: f32,
    sz: f32,
    lx: f32,
    ly: f32,
}

/// One particle's penalty for a known detection: minus its floored
/// log-likelihood term, `min(inv2var · g, −floor)` (subtracting it adds
/// `max(−inv2var · g, floor)`, bit for bit).
///
/// With `BEHIND_FLOORS` (the pass knows that a landmark behind the measured
/// direction always scores the floor: `inv2var ≥ −floor`) the detection's
/// unit vector comes scaled by `√inv2var`, so the penalty needs no multiply,
/// and "behind" scores the floor directly instead of through `2 − sin² e`:
/// three SIMD operations fewer per particle and detection.
#[inline(always)]
fn known_penalty<const BEHIND_FLOORS: bool>(
    c: f32,
    s: f32,
    x: f32,
    y: f32,
    d: KnownDet,
    k: &KnownConsts,
) -> f32 {
    let ux = c * d.cz - s * d.sz;
    let uy = s * d.cz + c * d.sz;
    if BEHIND_FLOORS {
        let (dx, dy) = (d.lx - x, d.ly - y);
        let dot = ux * dx + uy * dy;
        let cross = ux * dy - uy * dx;
        let r2 = dx * dx + dy * dy;
        if cfg!(target_arch = "arm") {
            scaled_penalty_by_branch(dot > 0.0, cross, r2, k)
        } else {
            scaled_penalty_by_mask(dot > 0.0, cross, r2, k)
        }
    } else {
        kernel::min(
            k.inv2var * innovation_sq(ux, uy, d.lx - x, d.ly - y),
            k.neg_floor,
        )
    }
}

/// The scaled penalty `min(cross² / r², −floor)` ahead, `−floor` behind,
/// with a mask: branch-free, for SIMD (x86). Behind, `r²` is masked to
/// `+0`, so the quotient is `+inf` (or NaN for `cross = 0`) and the minimum
/// is `−floor`.
#[inline(always)]
fn scaled_penalty_by_mask(ahead: bool, cross: f32, r2: f32, k: &KnownConsts) -> f32 {
    kernel::min(cross * cross / kernel::keep_if(ahead, r2), k.neg_floor)
}

/// The same bits by a branch, for the Cortex-M (no float select): a
/// tracking cloud sees its landmarks ahead, so it is well predicted, and
/// behind skips the division.
#[inline(always)]
fn scaled_penalty_by_branch(ahead: bool, cross: f32, r2: f32, k: &KnownConsts) -> f32 {
    if ahead {
        kernel::min(cross * cross / r2, k.neg_floor)
    } else {
        k.neg_floor
    }
}

/// The pass constants [`known_penalty`] needs.
#[derive(Clone, Copy)]
struct KnownConsts {
    inv2var: f32,
    neg_floor: f32,
}

/// The trip count of a sweep over `n ≤ BLOCK` particles. On x86 a full
/// block's is the constant [`BLOCK`], so the compiler vectorises it without
/// a remainder; a scalar FPU gains nothing from the extra loop copy.
#[inline(always)]
fn sweep_len(n: usize) -> usize {
    if cfg!(not(target_arch = "arm")) && n == BLOCK {
        BLOCK
    } else {
        n.min(BLOCK)
    }
}

/// Subtracts each particle's penalties for the `G` detections `d`, in
/// order, from `acc` (one sweep over the block for up to four detections).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn known_sweep<const F: bool, const G: usize>(
    xs: &[f32],
    ys: &[f32],
    cs: &[f32],
    sn: &[f32],
    acc: &mut [f32],
    d: [KnownDet; G],
    kc: &KnownConsts,
) {
    let len = sweep_len(acc.len());
    let (xs, ys, cs, sn, acc) = (
        &xs[..len],
        &ys[..len],
        &cs[..len],
        &sn[..len],
        &mut acc[..len],
    );
    for k in 0..len {
        let mut a = acc[k];
        for det in d {
            a -= known_penalty::<F>(cs[k], sn[k], xs[k], ys[k], det, kc);
        }
        acc[k] = a;
    }
}

/// A particle's log-likelihood `ll`, or `-inf` when it was thrown out of the
/// plane: it carries no weight.
#[inline(always)]
fn finite_only(x: f32, y: f32, ll: f32) -> f32 {
    if x.is_finite() && y.is_finite() {
        ll
    } else {
        f32::NEG_INFINITY
    }
}

/// The estimate's sums over one block, with weights `exp(v − vmax)`:
/// `[Σw, Σw², Σw·dx, Σw·dy, Σw·dθ, Σw·dx², Σw·dx·dy, Σw·dx·dθ, Σw·dy²,
/// Σw·dy·dθ, Σw·dθ², Σw·cos θ, Σw·sin θ]`, the `d`s about `origin` (heading
/// residuals wrapped). `v`, `xs`, `ys`, `ts` hold the block's particles;
/// `c`, `s` their heading unit vectors, finite past the block's end too.
/// Particle `k` goes to lane `k mod LANES`; lanes are summed last, in order.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn block_moments(
    v: &[f32],
    vmax: f32,
    xs: &[f32],
    ys: &[f32],
    ts: &[f32],
    c: &[f32; BLOCK],
    s: &[f32; BLOCK],
    origin: Pose,
) -> [f32; MOMENTS] {
    let len = v.len().min(BLOCK);
    let p = BlockParticles {
        v: &v[..len],
        xs: &xs[..len],
        ys: &ys[..len],
        ts: &ts[..len],
        c,
        s,
    };
    #[cfg(target_arch = "arm")]
    let acc = moment_lanes_by_lane(&p, vmax, origin);
    #[cfg(not(target_arch = "arm"))]
    let acc = moment_lanes_by_moment(&p, vmax, origin);
    let mut out = [0.0f32; MOMENTS];
    for (o, a) in out.iter_mut().zip(&acc) {
        *o = ((a[0] + a[1]) + a[2]) + a[3];
    }
    out
}

/// One block's particles as [`block_moments`] reads them.
struct BlockParticles<'a> {
    v: &'a [f32],
    xs: &'a [f32],
    ys: &'a [f32],
    ts: &'a [f32],
    c: &'a [f32; BLOCK],
    s: &'a [f32; BLOCK],
}

/// Particle `k`'s weight and offsets from `origin` for the moments.
#[inline(always)]
fn moment_terms(p: &BlockParticles, k: usize, vmax: f32, origin: Pose) -> (f32, f32, f32, f32) {
    let w = kernel::exp_neg(p.v[k] - vmax);
    // A weightless particle adds nothing, even if it left the plane. x86
    // masks (branch-free); the Cortex-M branches once for all three (no
    // float select; weightless particles are rare). The same bits.
    let live = w > 0.0;
    if cfg!(target_arch = "arm") && !live {
        return (w, 0.0, 0.0, 0.0);
    }
    let dx = kernel::keep_if(live, p.xs[k] - origin.x);
    let dy = kernel::keep_if(live, p.ys[k] - origin.y);
    let dt = kernel::keep_if(live, kernel::wrap(p.ts[k] - origin.theta));
    (w, dx, dy, dt)
}

/// Per-lane sums of the [`block_moments`] terms: lane `l` of moment `j` is
/// the sum of `term_j(k)` over the block's `k ≡ l (mod LANES)` in
/// increasing `k`.
///
/// Two loop orders compute these same bits. Moment by moment (13 short
/// reductions, each a few vector registers: what SSE2 runs best) and lane
/// by lane (one pass a lane with the 13 sums in registers: what a scalar
/// FPU with 32 registers runs best). Past the block's end the first adds
/// zeros, which change no sum. A test holds the two equal.
type MomentLanes = [[f32; LANES]; MOMENTS];

#[inline(always)]
#[cfg_attr(target_arch = "arm", allow(dead_code))]
fn moment_lanes_by_moment(p: &BlockParticles, vmax: f32, origin: Pose) -> MomentLanes {
    let len = p.v.len().min(BLOCK);
    // The terms first (a vectorised loop), zero past the end up to a whole
    // number of lanes.
    let (mut w, mut dx, mut dy, mut dt) = (
        [0.0f32; BLOCK],
        [0.0f32; BLOCK],
        [0.0f32; BLOCK],
        [0.0f32; BLOCK],
    );
    for k in 0..len {
        (w[k], dx[k], dy[k], dt[k]) = moment_terms(p, k, vmax, origin);
    }
    let n = len.next_multiple_of(LANES);
    let (mut wx, mut wy, mut wt) = ([0.0f32; BLOCK], [0.0f32; BLOCK], [0.0f32; BLOCK]);
    for k in 0..n {
        wx[k] = w[k] * dx[k];
        wy[k] = w[k] * dy[k];
        wt[k] = w[k] * dt[k];
    }
    let sum = |a: &[f32; BLOCK]| {
        let mut acc = [0.0f32; LANES];
        for ch in a[..n].chunks_exact(LANES) {
            for l in 0..LANES {
                acc[l] += ch[l];
            }
        }
        acc
    };
    let dot = |a: &[f32; BLOCK], b: &[f32; BLOCK]| {
        let mut acc = [0.0f32; LANES];
        for (ca, cb) in a[..n].chunks_exact(LANES).zip(b[..n].chunks_exact(LANES)) {
            for l in 0..LANES {
                acc[l] += ca[l] * cb[l];
            }
        }
        acc
    };
    [
        sum(&w),
        dot(&w, &w),
        sum(&wx),
        sum(&wy),
        sum(&wt),
        dot(&wx, &dx),
        dot(&wx, &dy),
        dot(&wx, &dt),
        dot(&wy, &dy),
        dot(&wy, &dt),
        dot(&wt, &dt),
        dot(&w, p.c),
        dot(&w, p.s),
    ]
}

#[inline(always)]
#[cfg_attr(not(target_arch = "arm"), allow(dead_code))]
fn moment_lanes_by_lane(p: &BlockParticles, vmax: f32, origin: Pose) -> MomentLanes {
    let len = p.v.len();
    let mut out = [[0.0f32; LANES]; MOMENTS];
    for l in 0..LANES {
        let mut a = [0.0f32; MOMENTS];
        let mut k = l;
        while k < len {
            let (w, dx, dy, dt) = moment_terms(p, k, vmax, origin);
            let (wx, wy, wt) = (w * dx, w * dy, w * dt);
            a[0] += w;
            a[1] += w * w;
            a[2] += wx;
            a[3] += wy;
            a[4] += wt;
            a[5] += wx * dx;
            a[6] += wx * dy;
            a[7] += wx * dt;
            a[8] += wy * dy;
            a[9] += wy * dt;
            a[10] += wt * dt;
            a[11] += w * p.c[k];
            a[12] += w * p.s[k];
            k += LANES;
        }
        for (o, v) in out.iter_mut().zip(a) {
            o[l] = v;
        }
    }
    out
}

/// The estimate's sums ([`block_moments`]) over the particles so far, with
/// weights `exp(v − m)` for the largest `v` seen, `m`; and the weighing
/// pass's `Σ exp(logw + ll / D)` (augmented MCL's likelihood average).
#[derive(Clone, Copy, Debug)]
struct Moments {
    m: f32,
    s: [f32; MOMENTS],
    track: f32,
}

impl Moments {
    const EMPTY: Moments = Moments {
        m: f32::NEG_INFINITY,
        s: [0.0; MOMENTS],
        track: 0.0,
    };

    /// Adds a block's sums taken about its own largest `bmax`, rescaling
    /// whichever side has the smaller maximum (`Σw²` by the square).
    fn add_block(&mut self, bmax: f32, mut b: [f32; MOMENTS]) {
        if bmax.is_nan() || bmax == f32::NEG_INFINITY {
            return; // nothing in this block carries weight
        }
        let scale = |s: &mut [f32; MOMENTS], f: f32| {
            for (j, v) in s.iter_mut().enumerate() {
                *v *= if j == 1 { f * f } else { f };
            }
        };
        if bmax > self.m {
            scale(&mut self.s, kernel::exp_neg(self.m - bmax));
            self.m = bmax;
        } else {
            scale(&mut b, kernel::exp_neg(bmax - self.m));
        }
        for (s, b) in self.s.iter_mut().zip(&b) {
            *s += *b;
        }
    }

    /// Effective sample size `(Σw)² / Σw²` (NaN when nothing has weight).
    fn n_eff(&self) -> f32 {
        self.s[0] * self.s[0] / self.s[1]
    }

    fn estimate(&self, origin: Pose) -> Estimate {
        let [sw, _, sx, sy, st, sxx, sxy, sxt, syy, syt, stt, sc, ss] = self.s;
        let (mx, my, mt) = (sx / sw, sy / sw, st / sw);
        let c = [
            sxx / sw - mx * mx,
            sxy / sw - mx * my,
            sxt / sw - mx * mt,
            syy / sw - my * my,
            syt / sw - my * mt,
            stt / sw - mt * mt,
        ];
        // Variances cannot be negative; rounding can make them so.
        let c = [
            kernel::max(c[0], 0.0),
            c[1],
            c[2],
            kernel::max(c[3], 0.0),
            c[4],
            kernel::max(c[5], 0.0),
        ];
        Estimate {
            pose: Pose {
                x: origin.x + mx,
                y: origin.y + my,
                theta: math::atan2(ss, sc),
            },
            cov: c,
            n_eff: self.n_eff(),
        }
    }
}

/// A generalised squared innovation between the measured direction `u`
/// (unit) and the direction `d` to the landmark, without `atan2`:
/// `sin² e` while the landmark is ahead of the measured direction
/// (`u·d > 0`), `2 − sin² e` behind it. It equals `e²` to within `e⁴/3`
/// (0.7% at 8°, where the robust floor takes over anyway), grows
/// monotonically with `|e|` up to 2 at `e = π`, and costs one division.
#[inline(always)]
pub fn innovation_sq(ux: f32, uy: f32, dx: f32, dy: f32) -> f32 {
    let dot = ux * dx + uy * dy;
    let cross = ux * dy - uy * dx;
    let q = cross * cross / (dx * dx + dy * dy);
    if dot > 0.0 {
        q
    } else {
        2.0 - q
    }
}

/// Whether a direction lies inside the field of view, from its component
/// along the heading `along` and its squared length `r2`: `cos(bearing) ≥
/// cos(fov)` without a square root.
#[derive(Clone, Copy, Debug)]
struct FovTest {
    all_round: bool,
    cos_fov: f32,
}

impl FovTest {
    fn new(half: f32) -> Self {
        FovTest {
            all_round: half >= PI,
            cos_fov: math::cos(half),
        }
    }

    #[inline(always)]
    fn contains(&self, along: f32, r2: f32) -> bool {
        let c = self.cos_fov;
        let sq = along * along;
        self.all_round
            || if c >= 0.0 {
                along >= 0.0 && sq >= c * c * r2
            } else {
                along >= 0.0 || sq <= c * c * r2
            }
    }
}

#[cfg(test)]
mod tests;
