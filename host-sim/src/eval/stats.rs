//! A scenario's numbers over its seeds: nearest-rank quantiles of the
//! converged step and the recovery, mean RMSE and bound, and the step
//! metrics pooled over every run.

use super::metrics::Count;
use super::run::RunResult;
use super::RECOVERY_WITHIN_STEPS;
use rand_core::{Rng, SeedableRng};
use rand_xorshift::XorShiftRng;

/// Bootstrap resamples of the seeds behind a [`Pooled`] interval.
pub const BOOTSTRAP_RESAMPLES: usize = 2000;

/// The seed of the bootstrap's generator: fixed, so a report is
/// reproducible.
pub const BOOTSTRAP_SEED: u64 = 0x000b_0075_78a9;

/// A scenario's RMS-pooled ratio of error to bound over its runs,
/// `√(mean RMSE²) / √(mean PCRB²)` (each run's RMSE and PCRB over the same
/// fixed window, every run counted), with a bootstrap 90 % interval over
/// the seeds (percentiles 5 and 95 of [`BOOTSTRAP_RESAMPLES`] resamples of
/// the runs with replacement).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pooled {
    /// `√(mean RMSE²)` over the runs.
    pub rmse: f64,
    /// `√(mean PCRB²)` over the same runs.
    pub pcrb: f64,
    /// Lower end of the 90 % interval of the ratio.
    pub lo: f64,
    /// Upper end of the 90 % interval of the ratio.
    pub hi: f64,
}

impl Pooled {
    /// NaN all round: no run had a step in the window.
    pub const NONE: Pooled = Pooled {
        rmse: f64::NAN,
        pcrb: f64::NAN,
        lo: f64::NAN,
        hi: f64::NAN,
    };

    /// `rmse / pcrb`.
    pub fn ratio(&self) -> f64 {
        self.rmse / self.pcrb
    }

    /// Pools `(rmse, pcrb)` pairs, one a run; runs whose window is empty
    /// (NaN) are left out. A NaN RMSE of a run with a window (a NaN
    /// estimate) makes the ratio NaN: it is not hidden.
    ///
    /// ```
    /// use host_sim::eval::stats::Pooled;
    /// let p = Pooled::of(&[(2.0, 1.0), (2.0, 1.0)]);
    /// assert_eq!(p.ratio(), 2.0);
    /// assert_eq!((p.lo, p.hi), (2.0, 2.0));
    /// // √((1 + 9)/2) / √((1 + 1)/2) = √5: the bad run weighs by its square.
    /// let p = Pooled::of(&[(1.0, 1.0), (3.0, 1.0)]);
    /// assert!((p.ratio() - 5f64.sqrt()).abs() < 1e-12);
    /// assert!(p.lo < p.ratio() && p.ratio() < p.hi);
    /// ```
    pub fn of(runs: &[(f64, f64)]) -> Pooled {
        let runs: Vec<(f64, f64)> = runs
            .iter()
            .copied()
            .filter(|(_, b)| !b.is_nan())
            .map(|(e, b)| (e * e, b * b))
            .collect();
        if runs.is_empty() {
            return Pooled::NONE;
        }
        let ratio = |idx: &mut dyn Iterator<Item = usize>| {
            let (e, b) = idx.fold((0.0, 0.0), |(e, b), i| (e + runs[i].0, b + runs[i].1));
            (e / b).sqrt()
        };
        let n = runs.len();
        let mut rng = XorShiftRng::seed_from_u64(BOOTSTRAP_SEED);
        let mut draws: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
            .map(|_| {
                // Lemire's multiply-shift: a uniform index in 0..n.
                let mut idx =
                    (0..n).map(|_| ((u64::from(rng.next_u32()) * n as u64) >> 32) as usize);
                ratio(&mut idx)
            })
            .collect();
        draws.sort_by(f64::total_cmp);
        let at = |p: f64| draws[((p * draws.len() as f64) as usize).min(draws.len() - 1)];
        let (e, b) = runs.iter().fold((0.0, 0.0), |(e, b), r| (e + r.0, b + r.1));
        Pooled {
            rmse: (e / n as f64).sqrt(),
            pcrb: (b / n as f64).sqrt(),
            lo: at(0.05),
            hi: at(0.95),
        }
    }
}

/// The nearest-rank `p`-quantile (`0 < p ≤ 1`) of values where `None` counts
/// as larger than any number (a run that never converged); `None` when that
/// rank falls on one, or there are no values.
pub fn quantile(values: &[Option<u32>], p: f64) -> Option<u32> {
    if values.is_empty() {
        return None;
    }
    let mut v: Vec<u32> = values.iter().map(|v| v.unwrap_or(u32::MAX)).collect();
    v.sort_unstable();
    let rank = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len());
    Some(v[rank - 1]).filter(|&x| x != u32::MAX)
}

/// A scenario's numbers over its seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioStats {
    /// Scenario name.
    pub name: &'static str,
    /// Runs.
    pub runs: usize,
    /// Runs that converged.
    pub converged: usize,
    /// Median converged step (none: the median run did not converge).
    pub converged_p50: Option<u32>,
    /// 95th-percentile converged step (none: that run did not converge).
    pub converged_p95: Option<u32>,
    /// Largest converged step (none: some run did not converge).
    pub converged_max: Option<u32>,
    /// Mean position RMSE over the converged runs, metres.
    pub position_rmse_m: f64,
    /// Mean of the bound's position RMS over the same runs and steps, metres.
    pub pcrb_position_m: f64,
    /// The largest per-run position ratio.
    pub worst_position_ratio: f64,
    /// Mean heading RMSE over the converged runs, degrees.
    pub heading_rmse_deg: f64,
    /// Mean of the bound's heading RMS over the same runs and steps, degrees.
    pub pcrb_heading_deg: f64,
    /// The first step of the fixed window (of the first run).
    pub window_from_step: u32,
    /// Position error against the bound over the fixed window, every run
    /// ([`Pooled`]).
    pub pooled_position: Pooled,
    /// Heading error against the bound over the same window, every run.
    pub pooled_heading: Pooled,
    /// Seeds that did not converge.
    pub failed_seeds: Vec<u64>,
    /// Kidnap recovery, for a scenario with a kidnapping.
    pub kidnap: Option<KidnapStats>,
    /// Runs that converged to the right pose in time
    /// ([`RunResult::converged_right`]).
    pub converged_right: usize,
    /// Confidently-wrong steps, pooled over every run.
    pub confidently_wrong: Count,
    /// Steps inside the 99 % ellipse from the converged step on, pooled
    /// over every run (a run that never converged adds none).
    pub consistent_converged: Count,
    /// Steps inside the 99 % ellipse after step
    /// [`CONSISTENCY_AFTER_STEP`](super::metrics::CONSISTENCY_AFTER_STEP),
    /// pooled over every run.
    pub consistent_after: Count,
    /// Steps the true robot spent off the map, over every run.
    pub off_map_steps: u64,
    /// Runs whose true robot ever left the map.
    pub runs_off_map: usize,
    /// Seeds that did not converge to the right pose in time.
    pub wrong_seeds: Vec<u64>,
    /// Seeds whose true robot left the map.
    pub off_map_seeds: Vec<u64>,
}

impl ScenarioStats {
    /// Mean position RMSE over the mean bound.
    pub fn position_ratio(&self) -> f64 {
        self.position_rmse_m / self.pcrb_position_m
    }

    /// Mean heading RMSE over the mean bound.
    pub fn heading_ratio(&self) -> f64 {
        self.heading_rmse_deg / self.pcrb_heading_deg
    }
}

/// How the filter came back from a kidnapping.
#[derive(Clone, Debug, PartialEq)]
pub struct KidnapStats {
    /// The step the robot was kidnapped before (of the first run).
    pub step: u32,
    /// Runs back under 1 m within [`RECOVERY_WITHIN_STEPS`].
    pub within: usize,
    /// Runs back under 1 m by the end.
    pub recovered: usize,
    /// Median recovery steps (none: the median run did not recover).
    pub p50: Option<u32>,
    /// 95th-percentile recovery steps.
    pub p95: Option<u32>,
    /// Largest recovery (none: some run did not recover).
    pub max: Option<u32>,
    /// Seeds not back within [`RECOVERY_WITHIN_STEPS`].
    pub slow_seeds: Vec<u64>,
}

/// Aggregates the runs of one scenario.
pub fn stats(name: &'static str, runs: &[&RunResult]) -> ScenarioStats {
    let conv: Vec<Option<u32>> = runs.iter().map(|r| r.converged_step).collect();
    let ok: Vec<&&RunResult> = runs.iter().filter(|r| r.converged_step.is_some()).collect();
    let mean = |f: &dyn Fn(&RunResult) -> Option<f64>| {
        let v: Vec<f64> = ok.iter().filter_map(|r| f(r)).collect();
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let kidnap = runs.first().and_then(|r| r.kidnap_step).map(|step| {
        let rec: Vec<Option<u32>> = runs.iter().map(|r| r.recovery_steps).collect();
        KidnapStats {
            step,
            within: rec
                .iter()
                .filter(|r| r.is_some_and(|s| s <= RECOVERY_WITHIN_STEPS))
                .count(),
            recovered: rec.iter().filter(|r| r.is_some()).count(),
            p50: quantile(&rec, 0.5),
            p95: quantile(&rec, 0.95),
            max: quantile(&rec, 1.0),
            slow_seeds: runs
                .iter()
                .filter(|r| r.recovery_steps.is_none_or(|s| s > RECOVERY_WITHIN_STEPS))
                .map(|r| r.seed)
                .collect(),
        }
    });
    let pooled =
        |f: &dyn Fn(&RunResult) -> Count| runs.iter().fold(Count::default(), |acc, r| acc + f(r));
    let seeds = |f: &dyn Fn(&RunResult) -> bool| -> Vec<u64> {
        runs.iter().filter(|r| f(r)).map(|r| r.seed).collect()
    };
    let off_map_seeds = seeds(&|r| r.metrics.off_map_steps > 0);
    let wrong_seeds = seeds(&|r| !r.converged_right());
    ScenarioStats {
        name,
        runs: runs.len(),
        converged: ok.len(),
        converged_p50: quantile(&conv, 0.5),
        converged_p95: quantile(&conv, 0.95),
        converged_max: quantile(&conv, 1.0),
        position_rmse_m: mean(&|r| r.position_rmse_m),
        pcrb_position_m: mean(&|r| r.pcrb_position_m),
        worst_position_ratio: ok
            .iter()
            .filter_map(|r| r.position_ratio())
            .fold(f64::NAN, f64::max),
        heading_rmse_deg: mean(&|r| r.heading_rmse_deg),
        pcrb_heading_deg: mean(&|r| r.pcrb_heading_deg),
        window_from_step: runs
            .first()
            .map_or(crate::pcrb::AGAINST_FROM_STEP, |r| r.against.from_step),
        pooled_position: Pooled::of(
            &runs
                .iter()
                .map(|r| (r.against.position_rmse_m, r.against.pcrb_position_m))
                .collect::<Vec<_>>(),
        ),
        pooled_heading: Pooled::of(
            &runs
                .iter()
                .map(|r| (r.against.heading_rmse_deg, r.against.pcrb_heading_deg))
                .collect::<Vec<_>>(),
        ),
        failed_seeds: runs
            .iter()
            .filter(|r| r.converged_step.is_none())
            .map(|r| r.seed)
            .collect(),
        kidnap,
        converged_right: runs.len() - wrong_seeds.len(),
        confidently_wrong: pooled(&|r| r.metrics.confidently_wrong),
        consistent_converged: pooled(&|r| r.metrics.consistent_converged),
        consistent_after: pooled(&|r| r.metrics.consistent_after),
        off_map_steps: runs.iter().map(|r| r.metrics.off_map_steps).sum(),
        runs_off_map: off_map_seeds.len(),
        wrong_seeds,
        off_map_seeds,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_count_failures_as_latest() {
        let v = [Some(5), Some(1), None, Some(3)];
        assert_eq!(quantile(&v, 0.5), Some(3));
        assert_eq!(quantile(&v, 0.25), Some(1));
        assert_eq!(quantile(&v, 0.95), None);
        assert_eq!(quantile(&v[..2], 1.0), Some(5));
        assert_eq!(quantile(&[], 0.5), None);
    }
}
