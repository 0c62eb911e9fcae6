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
use crate::math::{self, wrap_angle, PI, TAU};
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
            resample_ess: 0.5,
            temper_ess: 0.1,
            stage_ess: 0.5,
            max_stages: 8,
            roughening: 1.0,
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
        let noise = self.config.motion;
        let scheme = self.config.integration;
        for i in 0..self.len {
            let m = noise.sample(motion, rng);
            let p = Pose {
                x: self.x[i],
                y: self.y[i],
                theta: self.th[i],
            }
            .advance(m, scheme);
            self.x[i] = p.x;
            self.y[i] = p.y;
            self.th[i] = p.theta;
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
        let n = self.len as f32;
        if assoc.is_empty() {
            report.n_eff = self.n_eff();
            return Ok(report);
        }

        let floor = self.config.outlier_floor();
        self.log_likelihoods(&assoc, map, Lik::Robust(floor));
        let full_ess = self.ess_with(1.0);
        if full_ess.is_nan() || full_ess < 1.0 {
            // NaN or nothing left: every weight collapsed. Start over.
            self.reinit_global(map.bounds(), rng);
            report.reinitialised = true;
            report.n_eff = n;
            return Ok(report);
        }
        if full_ess >= self.config.temper_ess * n || self.config.max_stages == 0 {
            self.apply(1.0);
            report.n_eff = full_ess;
        } else {
            // Progressive correction on the Gaussian likelihood.
            let mut remaining = 1.0f32;
            while report.stages < self.config.max_stages && remaining > 0.0 {
                self.log_likelihoods(&assoc, map, Lik::Gaussian);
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
                    self.resample(rng);
                    self.roughen(rng);
                }
            }
            report.dropped = remaining;
        }
        if report.n_eff < self.config.resample_ess * n {
            self.resample(rng);
            report.resampled = true;
        }
        Ok(report)
    }

    /// Resamples with the configured scheme, in place, and resets the
    /// weights to equal.
    pub fn resample<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        let n = self.len;
        if n == 0 {
            return;
        }
        // Linear weights into logw (they are reset afterwards).
        let m = max_of(&self.logw[..n]);
        for w in &mut self.logw[..n] {
            *w = math::exp(*w - m);
        }
        let counts = &mut self.scratch[..n];
        replication_counts(self.config.resampler, &mut self.logw[..n], rng, counts);
        copy_by_counts(&mut self.x, &mut self.y, &mut self.th, counts);
        for w in &mut self.logw[..n] {
            *w = 0.0;
        }
    }

    /// Effective sample size of the current weights.
    pub fn n_eff(&self) -> f32 {
        ess(&self.logw[..self.len], None, 0.0)
    }

    /// The weighted mean pose (circular mean heading), covariance and
    /// effective sample size.
    pub fn estimate(&self) -> Estimate {
        let n = self.len;
        if n == 0 {
            return Estimate {
                pose: Pose::ORIGIN,
                cov: [f32::INFINITY, 0.0, 0.0, f32::INFINITY, 0.0, f32::INFINITY],
                n_eff: 0.0,
            };
        }
        let m = max_of(&self.logw[..n]);
        // Offsets from particle 0 keep the f32 sums small.
        let (x0, y0) = (self.x[0], self.y[0]);
        let (mut sw, mut sw2, mut sx, mut sy, mut sc, mut ss) = (0.0f32, 0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let w = math::exp(self.logw[i] - m);
            sw += w;
            sw2 += w * w;
            sx += w * (self.x[i] - x0);
            sy += w * (self.y[i] - y0);
            sc += w * math::cos(self.th[i]);
            ss += w * math::sin(self.th[i]);
        }
        let mx = sx / sw;
        let my = sy / sw;
        let mth = math::atan2(ss, sc);
        let mut c = [0.0f32; 6];
        for i in 0..n {
            let w = math::exp(self.logw[i] - m);
            let dx = self.x[i] - x0 - mx;
            let dy = self.y[i] - y0 - my;
            let dt = wrap_angle(self.th[i] - mth);
            c[0] += w * dx * dx;
            c[1] += w * dx * dy;
            c[2] += w * dx * dt;
            c[3] += w * dy * dy;
            c[4] += w * dy * dt;
            c[5] += w * dt * dt;
        }
        for v in &mut c {
            *v /= sw;
        }
        Estimate {
            pose: Pose {
                x: x0 + mx,
                y: y0 + my,
                theta: mth,
            },
            cov: c,
            n_eff: sw * sw / sw2,
        }
    }

    fn reinit_global<R: Rng + ?Sized>(&mut self, bounds: &Bounds, rng: &mut R) {
        let n = self.len;
        // Cannot fail: n is the current (valid) count and the map's bounds
        // were checked when the map was made.
        let _ = self.init_global(bounds, n, rng);
    }

    /// Per-particle log-likelihoods into `scratch` (as f32 bits).
    fn log_likelihoods<const L: usize>(&mut self, assoc: &[Assoc], map: &Map<L>, lik: Lik) {
        let inv2var = 0.5 / (self.config.bearing_sigma_rad * self.config.bearing_sigma_rad);
        let fov = self.config.fov_half_rad;
        for i in 0..self.len {
            let (px, py, pth) = (self.x[i], self.y[i], self.th[i]);
            let mut total = 0.0f32;
            for a in assoc {
                let term = match a.target {
                    Target::Known { x, y } => {
                        let e = wrap_angle(a.bearing - (math::atan2(y - py, x - px) - pth));
                        -inv2var * e * e
                    }
                    Target::Class(class) => {
                        // Best same-class landmark this particle would see.
                        let mut best = f32::NEG_INFINITY;
                        for lm in map.iter().filter(|l| l.class == class) {
                            let pred = wrap_angle(math::atan2(lm.y - py, lm.x - px) - pth);
                            if math::abs(pred) > fov {
                                continue;
                            }
                            let e = wrap_angle(a.bearing - pred);
                            best = best.max(-inv2var * e * e);
                        }
                        if best == f32::NEG_INFINITY {
                            // None in view: as bad as the worst innovation.
                            best = -inv2var * PI * PI;
                        }
                        best
                    }
                };
                total += match lik {
                    Lik::Robust(floor) => term.max(floor),
                    Lik::Gaussian => term,
                };
            }
            // A particle thrown out of the plane carries no weight.
            if !(px.is_finite() && py.is_finite()) {
                total = f32::NEG_INFINITY;
            }
            self.scratch[i] = total.to_bits();
        }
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
    /// shifts them so the largest is 0.
    fn apply(&mut self, beta: f32) {
        let n = self.len;
        for i in 0..n {
            self.logw[i] += beta * f32::from_bits(self.scratch[i]);
        }
        let m = max_of(&self.logw[..n]);
        for w in &mut self.logw[..n] {
            *w -= m;
        }
    }

    /// Jitters equally weighted particles with a Gaussian kernel of
    /// Silverman's width for the cloud's spread in x, y and θ.
    fn roughen<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        let n = self.len;
        if n < 2 || self.config.roughening <= 0.0 {
            return;
        }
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
        let h = self.config.roughening * 0.968_627 * math::exp(-math::ln(nf) / 7.0);
        let (hx, hy, hth) = (
            h * math::sqrt(var(sx, sxx)),
            h * math::sqrt(var(sy, syy)),
            h * sth,
        );
        for i in 0..n {
            self.x[i] += sampling::gaussian(rng, hx);
            self.y[i] += sampling::gaussian(rng, hy);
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

fn max_of(v: &[f32]) -> f32 {
    v.iter().copied().fold(f32::NEG_INFINITY, f32::max)
}

/// Effective sample size of `logw + beta × ll` (ll as f32 bits; `None`
/// means none).
fn ess(logw: &[f32], ll: Option<&[u32]>, beta: f32) -> f32 {
    let val = |i: usize| match ll {
        Some(ll) => logw[i] + beta * f32::from_bits(ll[i]),
        None => logw[i],
    };
    let mut m = f32::NEG_INFINITY;
    for i in 0..logw.len() {
        m = m.max(val(i));
    }
    if !m.is_finite() {
        return 0.0;
    }
    let (mut s1, mut s2) = (0.0f32, 0.0f32);
    for i in 0..logw.len() {
        let w = math::exp(val(i) - m);
        s1 += w;
        s2 += w * w;
    }
    let e = s1 * s1 / s2;
    if e.is_finite() {
        e
    } else {
        0.0
    }
}

/// How many copies of each particle a resampling keeps, from linear
/// (unnormalised, non-negative) `weights`; `counts` sums to `weights.len()`.
///
/// `weights` may be overwritten (the residual scheme keeps its residuals
/// there). Exposed for tests and for tools that resample their own sets.
pub fn replication_counts<R: Rng + ?Sized>(
    scheme: Resampler,
    weights: &mut [f32],
    rng: &mut R,
    counts: &mut [u32],
) {
    let n = weights.len();
    debug_assert_eq!(counts.len(), n);
    let total: f32 = weights.iter().sum();
    match scheme {
        Resampler::Systematic => {
            let u0 = sampling::uniform(rng);
            counts_from_pointers(weights, total, n, counts, |k| (k as f32 + u0) / n as f32);
        }
        Resampler::Stratified => {
            counts_from_pointers(weights, total, n, counts, |k| {
                (k as f32 + sampling::uniform(rng)) / n as f32
            });
        }
        Resampler::Multinomial => {
            // n sorted uniforms, generated in descending order without
            // storage: u_(k) = u_(k+1) · V^(1/k) (order statistics of the
            // uniform distribution), merged against the cumulative weights
            // from the top.
            for c in counts.iter_mut() {
                *c = 0;
            }
            let mut u = 1.0f32;
            let mut i = n - 1;
            let mut cum_hi = total;
            for k in (1..=n).rev() {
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
            let mut assigned = 0u32;
            let mut resid_total = 0.0f32;
            for i in 0..n {
                let share = weights[i] / total * n as f32;
                let whole = libm::floorf(share);
                counts[i] = whole as u32;
                assigned += counts[i];
                weights[i] = share - whole;
                resid_total += weights[i];
            }
            let rest = n as u32 - assigned.min(n as u32);
            if rest > 0 && resid_total > 0.0 {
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
            }
        }
    }
}

/// Counts for pointer-based schemes: pointer `k` (in `[0, 1)`, increasing)
/// selects the particle whose cumulative-weight interval contains it.
fn counts_from_pointers(
    weights: &[f32],
    total: f32,
    n: usize,
    counts: &mut [u32],
    mut pointer: impl FnMut(usize) -> f32,
) {
    for c in counts.iter_mut() {
        *c = 0;
    }
    let mut cum = 0.0f32;
    let mut i = 0usize;
    for k in 0..n {
        let u = pointer(k) * total;
        while i + 1 < n && cum + weights[i] <= u {
            cum += weights[i];
            i += 1;
        }
        counts[i] += 1;
    }
}

/// Rearranges the particle arrays in place so particle `i` appears
/// `counts[i]` times: the copies go into the slots of particles with no
/// copies. O(n), no extra storage.
fn copy_by_counts(x: &mut [f32], y: &mut [f32], th: &mut [f32], counts: &mut [u32]) {
    let n = counts.len();
    let mut free = 0usize;
    for i in 0..n {
        while counts[i] > 1 {
            while counts[free] != 0 {
                free += 1;
            }
            x[free] = x[i];
            y[free] = y[i];
            th[free] = th[i];
            counts[free] = 1;
            counts[i] -= 1;
        }
    }
}

#[cfg(test)]
mod tests;
