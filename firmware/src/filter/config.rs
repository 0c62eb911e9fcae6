//! The filter's settings and its error: [`FilterConfig`] and what it
//! holds (the resampling scheme, augmented MCL's [`Recovery`], KLD-sampling's
//! [`Kld`]), each checked by [`FilterConfig::validate`] before the filter
//! takes it, so the algorithm never meets a setting out of range.

use super::camera::Camera;
use crate::math::{self, PI, TAU};
use crate::model::{Integration, MotionNoise};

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
    /// The camera terms of class-only updates: negative information, the
    /// map's bounds and the lost test ([`Camera`]).
    pub camera: Camera,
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
            camera: Camera::default(),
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
        if !self.camera.is_valid() {
            return Err(FilterError::InvalidConfig("camera"));
        }
        Ok(())
    }

    /// The density of a class-only detection whose colour was confused,
    /// relative to the inlier peak: with probability `class_confusion` it
    /// comes from a landmark of another colour, and its bearing then falls
    /// anywhere in the view as far as the matched landmark is concerned
    /// (0 without confusion).
    pub fn wrong_class_density(&self) -> f32 {
        let c = self.class_confusion;
        if c <= 0.0 {
            return 0.0;
        }
        let width = 2.0 * self.fov_half_rad.min(PI);
        let peak = (1.0 - c) / (self.bearing_sigma_rad * math::sqrt(TAU));
        (c / width) / peak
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

/// [`FilterConfig::outlier_floor`] and the outlier density it stands for
/// relative to the inlier peak (its `exp`; 0 without outliers), computed
/// once a configuration by the filter: a `ln`, a `sqrt` and an `exp`, some
/// 5 000 instructions in a soft-float M0's libm, which an update otherwise
/// recomputed at every weighing pass, gate and match.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Outliers {
    pub(crate) floor: f32,
    pub(crate) rho: f32,
}

impl Outliers {
    pub(crate) fn of(config: &FilterConfig) -> Self {
        let floor = config.outlier_floor();
        let rho = if floor > f32::NEG_INFINITY {
            crate::math::kernel::exp_neg(floor)
        } else {
            0.0
        };
        Outliers { floor, rho }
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
    /// A position, odometry step or noise beyond what the filter's
    /// arithmetic holds ([`Fixed`](super::Fixed)'s limits); refused, never
    /// wrapped.
    OutOfRange,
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
            FilterError::OutOfRange => {
                f.write_str("a position, odometry step or noise is beyond the filter's range")
            }
        }
    }
}

impl core::error::Error for FilterError {}
