//! What a run writes: `trace.csv`, `map.csv`, `config.toml`,
//! `summary.json` and the figures.

use crate::config::SimConfig;
use crate::pcrb::{self, Bound};
use crate::record::RunRecord;
use firmware::app::DriveMode;
use serde::Serialize;
use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};

/// Position error under which a step counts as converged, metres.
pub const CONVERGED_M: f32 = 1.0;

/// The run's `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// `random`, `chosen` or `specific`.
    pub mode: String,
    /// Run seed.
    pub seed: u64,
    /// Steps run.
    pub steps: u32,
    /// Particles.
    pub particles: u32,
    /// Landmarks on the map.
    pub landmarks: u32,
    /// `one` or `all`.
    pub obs: String,
    /// `known` or `class`.
    pub correspondence: String,
    /// Where the firmware ran (`sil`: in-process).
    pub target: String,
    /// First step from which the position error stays below 1 m to the end.
    pub converged_step: Option<u32>,
    /// Position RMSE from `converged_step` on, metres.
    pub position_rmse_m: Option<f64>,
    /// Heading RMSE from `converged_step` on, degrees.
    pub heading_rmse_deg: Option<f64>,
    /// The first step of the fixed window the `*_all` numbers take
    /// ([`pcrb::Against`]): step 100, or 100 steps after a kidnapping.
    pub bound_from_step: u32,
    /// Position RMSE over every step of the window, converged or not,
    /// metres (null if the run is shorter).
    pub position_rmse_all_m: Option<f64>,
    /// The posterior Cramér–Rao bound's position RMS over the same steps,
    /// metres.
    pub pcrb_position_all_m: Option<f64>,
    /// `position_rmse_all_m / pcrb_position_all_m` (1 is the best any
    /// estimator can do).
    pub position_ratio_all: Option<f64>,
    /// Heading RMSE over the window, degrees.
    pub heading_rmse_all_deg: Option<f64>,
    /// The bound's heading RMS over the window, degrees.
    pub pcrb_heading_all_deg: Option<f64>,
    /// `heading_rmse_all_deg / pcrb_heading_all_deg`.
    pub heading_ratio_all: Option<f64>,
    /// Position error at the last step, metres.
    pub final_position_error_m: f64,
    /// Heading error at the last step, degrees.
    pub final_heading_error_deg: f64,
    /// Mean wall time of one firmware step on this host, microseconds.
    pub mean_step_us: f64,
    /// Mean wall time of the filter alone (predict, update, estimate) a
    /// step, microseconds: `direct` and `sil` (the in-process node);
    /// `null` where the filter is not in this process (`qemu`, `serial`:
    /// their `step_cycles` are the whole step, in the target's units, see
    /// `target_cycles_per_step`).
    pub filter_us_per_step: Option<f64>,
    /// Mean of the target's own measure of a step (`step_cycles`: DWT
    /// cycles on a board, instructions in QEMU) over the answered steps
    /// that carry one; `None` where the target measures nothing (sil,
    /// direct).
    pub target_cycles_per_step: Option<f64>,
    /// That mean as a share of a core at the run's control rate (`1/dt`),
    /// at 84 MHz (the NUCLEO-F401RE's clock).
    pub target_core_share_84mhz: Option<f64>,
    /// The same at 168 MHz (an STM32F4 at its fastest).
    pub target_core_share_168mhz: Option<f64>,
    /// The largest of those measures: the step a control period must have
    /// room for (a global start or a re-converging cloud's progressive
    /// correction, several times the mean); `None` where the target
    /// measures nothing.
    pub target_cycles_max_step: Option<u32>,
    /// The step that took [`Summary::target_cycles_max_step`] (the first
    /// if several did).
    pub target_cycles_max_at_step: Option<u32>,
    /// The largest step as a share of a core at the control rate, at
    /// 168 MHz: above 1 the core cannot keep the rate in that step.
    pub target_core_share_168mhz_max: Option<f64>,
    /// Whether the plan finished (chosen and specific modes).
    pub plan_completed: bool,
    /// Mean detections per step.
    pub mean_detections: f64,
    /// Steps whose update needed progressive correction.
    pub tempered_steps: u32,
    /// Steps that resampled.
    pub resampled_steps: u32,
    /// Steps the filter considered itself localised.
    pub localised_steps: u32,
    /// Steps per drive mode (`tracking`, `scanning`, `guarding`,
    /// `holding`; `none` for steps without an answer).
    pub drive_modes: std::collections::BTreeMap<String, u32>,
    /// Link counts of both ends (`sil` and `qemu` targets).
    pub link: Option<crate::link::LinkReport>,
}

impl Summary {
    /// The summary of a run's output on its target.
    pub fn of_run(out: &crate::sim::RunOutput, cfg: &SimConfig, target: &str) -> Summary {
        Summary {
            target: target.to_string(),
            link: out.link,
            filter_us_per_step: out
                .filter_ns
                .map(|ns| ns as f64 / 1000.0 / out.record.steps.len().max(1) as f64),
            ..Summary::of(&out.record, cfg, out.plan_completed)
        }
    }

    /// Computes the summary of a run.
    pub fn of(rec: &RunRecord, cfg: &SimConfig, plan_completed: bool) -> Summary {
        let steps = &rec.steps;
        let converged_idx = {
            // Last index whose error is at or above the threshold.
            match steps
                .iter()
                .rposition(|s| s.position_error_m.is_nan() || s.position_error_m >= CONVERGED_M)
            {
                None if !steps.is_empty() => Some(0),
                None => None,
                Some(i) if i + 1 < steps.len() => Some(i + 1),
                Some(_) => None,
            }
        };
        let rmse = |from: usize, f: &dyn Fn(&crate::record::StepRecord) -> f64| {
            let tail = &steps[from..];
            (tail.iter().map(|s| f(s).powi(2)).sum::<f64>() / tail.len() as f64).sqrt()
        };
        let last = steps.last();
        let bound = pcrb::of_run(rec, cfg);
        let against = pcrb::Against::of(rec, &bound, pcrb::Against::from_step(cfg.kidnap_at));
        let some = |v: f64| (against.steps > 0).then_some(v);
        let measured: Vec<f64> = steps
            .iter()
            .filter(|s| s.step_cycles > 0)
            .map(|s| f64::from(s.step_cycles))
            .collect();
        let cycles =
            (!measured.is_empty()).then(|| measured.iter().sum::<f64>() / measured.len() as f64);
        let worst = worst_step(steps);
        // A number of cycles a step as a share of a core at `hz`.
        let share = |c: f64, hz: f64| c / (hz * f64::from(cfg.dt));
        Summary {
            mode: rec.mode.clone(),
            seed: rec.seed,
            steps: steps.len() as u32,
            particles: cfg.particles,
            landmarks: cfg.landmarks,
            obs: format!("{:?}", cfg.obs).to_lowercase(),
            correspondence: format!("{:?}", cfg.correspondence).to_lowercase(),
            target: "sil".into(),
            converged_step: converged_idx.map(|i| steps[i].step),
            position_rmse_m: converged_idx.map(|i| rmse(i, &|s| f64::from(s.position_error_m))),
            heading_rmse_deg: converged_idx
                .map(|i| rmse(i, &|s| f64::from(s.heading_error_rad).to_degrees())),
            bound_from_step: against.from_step,
            position_rmse_all_m: some(against.position_rmse_m),
            pcrb_position_all_m: some(against.pcrb_position_m),
            position_ratio_all: some(against.position_ratio()),
            heading_rmse_all_deg: some(against.heading_rmse_deg),
            pcrb_heading_all_deg: some(against.pcrb_heading_deg),
            heading_ratio_all: some(against.heading_ratio()),
            final_position_error_m: last.map_or(f64::NAN, |s| f64::from(s.position_error_m)),
            final_heading_error_deg: last
                .map_or(f64::NAN, |s| f64::from(s.heading_error_rad).to_degrees()),
            mean_step_us: steps.iter().map(|s| s.step_us).sum::<f64>() / steps.len().max(1) as f64,
            filter_us_per_step: None,
            target_cycles_per_step: cycles,
            target_core_share_84mhz: cycles.map(|c| share(c, 84e6)),
            target_core_share_168mhz: cycles.map(|c| share(c, 168e6)),
            target_cycles_max_step: worst.map(|s| s.step_cycles),
            target_cycles_max_at_step: worst.map(|s| s.step),
            target_core_share_168mhz_max: worst.map(|s| share(f64::from(s.step_cycles), 168e6)),
            plan_completed,
            mean_detections: steps.iter().map(|s| s.detections.len() as f64).sum::<f64>()
                / steps.len().max(1) as f64,
            tempered_steps: steps.iter().filter(|s| s.stages > 0).count() as u32,
            resampled_steps: steps.iter().filter(|s| s.resampled).count() as u32,
            localised_steps: steps.iter().filter(|s| s.localised).count() as u32,
            drive_modes: {
                let mut m = std::collections::BTreeMap::new();
                for s in steps {
                    let name = s.drive_mode.map_or("none", DriveMode::name);
                    *m.entry(name.to_string()).or_insert(0) += 1;
                }
                m
            },
            link: None,
        }
    }

    /// The one-line account printed at the end of a run.
    pub fn one_line(&self, out: &Path) -> String {
        let conv = match (
            self.converged_step,
            self.position_rmse_m,
            self.heading_rmse_deg,
        ) {
            (Some(k), Some(p), Some(h)) => {
                format!("converged at step {k}, RMSE {p:.3} m / {h:.2}°")
            }
            _ => "did not converge".to_string(),
        };
        format!(
            "{} seed {}: {} steps, {}; final error {:.3} m / {:.2}°; {:.1} µs/step; wrote {}",
            self.mode,
            self.seed,
            self.steps,
            conv,
            self.final_position_error_m,
            self.final_heading_error_deg,
            self.mean_step_us,
            out.display()
        ) + &self.target_line()
    }

    /// What the target measured (QEMU: instructions; a board: cycles), mean
    /// and worst, as shares of a 168 MHz core at the control rate; empty
    /// where it measures nothing (sil, direct).
    fn target_line(&self) -> String {
        match (
            self.target_cycles_per_step,
            self.target_core_share_168mhz,
            self.target_cycles_max_step,
            self.target_cycles_max_at_step,
            self.target_core_share_168mhz_max,
        ) {
            (Some(mean), Some(share), Some(max), Some(at), Some(share_max)) => format!(
                "; target: {mean:.0} a step ({:.1} % of 168 MHz), worst {max} at step {at} ({:.1} %)",
                100.0 * share,
                100.0 * share_max,
            ),
            _ => String::new(),
        }
    }
}

/// The trace CSV: one row per step. Floats are written in Rust's shortest
/// round-trip form, so identical runs give identical bytes.
pub fn trace_csv(rec: &RunRecord) -> String {
    trace_rows(rec, None)
}

/// The trace CSV with the posterior Cramér–Rao bound of each step
/// (`bound`, one per step: [`pcrb::of_run`]) in two more columns,
/// `pcrb_position_m` and `pcrb_heading_deg`, so the run's error can be
/// judged against it step by step: the `trace.csv` a run writes.
pub fn trace_csv_with_bound(rec: &RunRecord, bound: &[Bound]) -> String {
    trace_rows(rec, Some(bound))
}

fn trace_rows(rec: &RunRecord, bound: Option<&[Bound]>) -> String {
    let mut s = String::from(
        "step,t_s,true_x,true_y,true_theta,odom_x,odom_y,odom_theta,est_x,est_y,est_theta,\
         position_error_m,heading_error_deg,n_eff,detections,est_sigma_x,est_sigma_y,\
         est_sigma_theta,stages,resampled,answered,localised,drive_mode,est_cov_xy",
    );
    s.push_str(if bound.is_some() {
        ",pcrb_position_m,pcrb_heading_deg\n"
    } else {
        "\n"
    });
    for (i, r) in rec.steps.iter().enumerate() {
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.step,
            r.t_s as f32,
            r.truth.x,
            r.truth.y,
            r.truth.theta,
            r.odometry.x,
            r.odometry.y,
            r.odometry.theta,
            r.estimate.x,
            r.estimate.y,
            r.estimate.theta,
            r.position_error_m,
            r.heading_error_rad.to_degrees(),
            r.n_eff,
            r.detections.len(),
            r.cov[0].max(0.0).sqrt(),
            r.cov[3].max(0.0).sqrt(),
            r.cov[5].max(0.0).sqrt(),
            r.stages,
            u8::from(r.resampled),
            u8::from(r.answered),
            u8::from(r.localised),
            r.drive_mode.map_or("none", DriveMode::name),
            r.cov[1],
        );
        if let Some(bound) = bound {
            let b = bound.get(i);
            let _ = write!(
                s,
                ",{},{}",
                b.map_or(f32::NAN, |b| b.position_m() as f32),
                b.map_or(f32::NAN, |b| b.heading_rad().to_degrees() as f32),
            );
        }
        s.push('\n');
    }
    s
}

/// The map CSV: `id,x,y,class`.
pub fn map_csv(rec: &RunRecord) -> String {
    let mut s = String::from("id,x,y,class\n");
    for l in &rec.landmarks {
        let _ = writeln!(s, "{},{},{},{}", l.id, l.x, l.y, l.class.name());
    }
    s
}

/// Writes every output of a run into `dir` (the dataset too, if given) and
/// returns the paths written.
pub fn write_all(
    dir: &Path,
    rec: &RunRecord,
    cfg: &SimConfig,
    summary: &Summary,
    dataset: Option<&crate::dataset::Dataset>,
) -> Result<Vec<PathBuf>, OutputError> {
    std::fs::create_dir_all(dir)?;
    let mut written = Vec::new();
    let mut put = |name: &str, text: &str| -> io::Result<()> {
        let p = dir.join(name);
        std::fs::write(&p, text)?;
        written.push(p);
        Ok(())
    };
    put(
        "trace.csv",
        &trace_csv_with_bound(rec, &pcrb::of_run(rec, cfg)),
    )?;
    put("map.csv", &map_csv(rec))?;
    put(
        "config.toml",
        &format!(
            "# host-sim configuration of this run; rerun with --config {}/config.toml\n{}",
            dir.display(),
            cfg.to_toml()
        ),
    )?;
    let json = serde_json::to_string_pretty(summary)?;
    put("summary.json", &(json + "\n"))?;
    put("view.html", &crate::viewer::view_html(rec))?;
    if let Some(d) = dataset {
        let p = dir.join("dataset.jsonl");
        d.write(&p)?;
        written.push(p);
    }
    let figs = crate::plots::render_all(rec, dir)?;
    written.extend(figs);
    Ok(written)
}

/// Why a run's outputs could not be written.
#[derive(Debug)]
#[non_exhaustive]
pub enum OutputError {
    /// A file or the directory could not be written.
    Io(io::Error),
    /// The summary could not be serialised.
    Json(serde_json::Error),
    /// The figures could not be drawn.
    Plot(crate::plots::PlotError),
}

impl std::fmt::Display for OutputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OutputError::Io(e) => write!(f, "{e}"),
            OutputError::Json(e) => write!(f, "{e}"),
            OutputError::Plot(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for OutputError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            OutputError::Io(e) => Some(e),
            OutputError::Json(e) => Some(e),
            OutputError::Plot(e) => Some(e),
        }
    }
}

impl From<io::Error> for OutputError {
    fn from(e: io::Error) -> Self {
        OutputError::Io(e)
    }
}

impl From<serde_json::Error> for OutputError {
    fn from(e: serde_json::Error) -> Self {
        OutputError::Json(e)
    }
}

impl From<crate::plots::PlotError> for OutputError {
    fn from(e: crate::plots::PlotError) -> Self {
        OutputError::Plot(e)
    }
}

/// The measured step (`step_cycles > 0`) with the largest measure, the
/// first of equals (`min_by_key` of the reverse keeps the first;
/// `max_by_key` would keep the last).
fn worst_step(steps: &[crate::record::StepRecord]) -> Option<&crate::record::StepRecord> {
    steps
        .iter()
        .filter(|s| s.step_cycles > 0)
        .min_by_key(|s| std::cmp::Reverse(s.step_cycles))
}

#[cfg(test)]
mod worst_step_tests {
    use super::worst_step;
    use crate::record::StepRecord;
    use firmware::model::Pose;

    fn step(step: u32, step_cycles: u32) -> StepRecord {
        let pose = Pose {
            x: 0.0,
            y: 0.0,
            theta: 0.0,
        };
        StepRecord {
            step,
            t_s: 0.1 * f64::from(step),
            truth: pose,
            odometry: pose,
            estimate: pose,
            cov: [0.0; 6],
            n_eff: 100.0,
            detections: Vec::new(),
            position_error_m: 0.0,
            heading_error_rad: 0.0,
            stages: 0,
            resampled: false,
            answered: step_cycles > 0,
            localised: true,
            drive_mode: None,
            goal: None,
            step_us: 1.0,
            step_cycles,
        }
    }

    #[test]
    fn the_worst_step_is_the_first_largest_measured_one() {
        let steps: Vec<_> = [0, 5, 9, 0, 9, 3]
            .into_iter()
            .enumerate()
            .map(|(i, c)| step(i as u32 + 1, c))
            .collect();
        let w = worst_step(&steps).expect("measured steps");
        assert_eq!((w.step, w.step_cycles), (3, 9));
        // Nothing measured (sil, direct): no worst step.
        assert!(worst_step(&[step(1, 0), step(2, 0)]).is_none());
        assert!(worst_step(&[]).is_none());
    }
}
