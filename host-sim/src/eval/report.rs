//! The evaluation's written outputs: `eval.csv` (one row a run) and
//! `eval.md` (the tables, the definitions, the command and the machine).

use super::metrics::{
    Count, CHI2_2_99, CONFIDENT_SIGMA_M, CONSISTENCY_AFTER_STEP, RIGHT_WITHIN_STEPS, WRONG_M,
};
use super::run::RunResult;
use super::scenarios::Scenario;
use super::stats::{KidnapStats, ScenarioStats, BOOTSTRAP_RESAMPLES};
use super::RECOVERY_WITHIN_STEPS;
use crate::pcrb::AGAINST_FROM_STEP;
use std::fmt::Write as _;
use std::path::Path;

fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map_or_else(String::new, |v| v.to_string())
}

fn fin(v: f64) -> String {
    if v.is_finite() {
        v.to_string()
    } else {
        String::new()
    }
}

fn share(c: Count) -> String {
    let v = c.share();
    if v.is_finite() {
        v.to_string()
    } else {
        String::new()
    }
}

/// The CSV of every run: one row per scenario and seed.
///
/// After today's columns, the [metrics](super::metrics): `converged_right`
/// (converged to the right pose within 300 steps), `confidently_wrong_steps`
/// and its share of the run's steps, `consistent_steps_converged` of
/// `steps_converged` (inside the 99 % ellipse from the converged step on) and
/// their share, `consistent_steps_after_100` of `steps_after_100` and their
/// share, and `off_map_steps`; then the errors against the bound over a
/// fixed window, converged or not ([`Against`](crate::pcrb::Against)):
/// `bound_from_step` (100, or 100 steps after a kidnapping),
/// `position_rmse_all_m`, `pcrb_position_all_m`, `position_ratio_all` and
/// the heading triple.
pub fn csv(results: &[RunResult]) -> String {
    let mut s = String::from(
        "scenario,seed,steps,converged_step,position_rmse_m,pcrb_position_m,position_ratio,\
         heading_rmse_deg,pcrb_heading_deg,heading_ratio,final_position_error_m,\
         final_heading_error_deg,final_pcrb_position_m,kidnap_step,recovery_steps,\
         mean_detections,mean_step_us,tempered_steps,resampled_steps,\
         converged_right,confidently_wrong_steps,confidently_wrong_share,\
         consistent_steps_converged,steps_converged,consistent_share_converged,\
         consistent_steps_after_100,steps_after_100,consistent_share_after_100,off_map_steps,\
         bound_from_step,position_rmse_all_m,pcrb_position_all_m,position_ratio_all,\
         heading_rmse_all_deg,pcrb_heading_all_deg,heading_ratio_all\n",
    );
    for r in results {
        let m = &r.metrics;
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.scenario,
            r.seed,
            r.steps,
            opt(r.converged_step),
            opt(r.position_rmse_m),
            opt(r.pcrb_position_m),
            opt(r.position_ratio()),
            opt(r.heading_rmse_deg),
            opt(r.pcrb_heading_deg),
            opt(r.heading_ratio()),
            r.final_position_error_m,
            r.final_heading_error_deg,
            r.final_pcrb_position_m,
            opt(r.kidnap_step),
            opt(r.recovery_steps),
            r.mean_detections,
            r.mean_step_us,
            r.tempered_steps,
            r.resampled_steps,
            r.converged_right(),
            m.confidently_wrong.hits,
            share(m.confidently_wrong),
            m.consistent_converged.hits,
            m.consistent_converged.of,
            share(m.consistent_converged),
            m.consistent_after.hits,
            m.consistent_after.of,
            share(m.consistent_after),
            m.off_map_steps,
            r.against.from_step,
            fin(r.against.position_rmse_m),
            fin(r.against.pcrb_position_m),
            fin(r.against.position_ratio()),
            fin(r.against.heading_rmse_deg),
            fin(r.against.pcrb_heading_deg),
            fin(r.against.heading_ratio()),
        );
    }
    s
}

/// Where the evaluation ran.
#[derive(Clone, Debug, PartialEq)]
pub struct Machine {
    /// `nproc`: processors available to the run.
    pub nproc: String,
    /// The first `model name` of `/proc/cpuinfo`.
    pub cpu: String,
    /// The firmware's source revision at run time: the last commit touching
    /// `firmware/`, and whether it had uncommitted changes.
    pub firmware: String,
}

impl Machine {
    /// Asks the system (`nproc`, `/proc/cpuinfo`, `git`); unknown parts say
    /// so.
    pub fn probe() -> Machine {
        let cmd = |prog: &str, args: &[&str]| {
            std::process::Command::new(prog)
                .args(args)
                .output()
                .ok()
                .filter(|o| o.status.success())
                .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        };
        let nproc = cmd("nproc", &[]).unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map_or_else(|_| "unknown".into(), |n| n.get().to_string())
        });
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let root = root.to_string_lossy();
        let firmware = match cmd(
            "git",
            &["-C", &root, "log", "-1", "--format=%H", "--", "firmware"],
        ) {
            Some(h) if !h.is_empty() => {
                let dirty = cmd(
                    "git",
                    &["-C", &root, "status", "--porcelain", "--", "firmware"],
                )
                .is_some_and(|s| !s.is_empty());
                if dirty {
                    format!("{h} with uncommitted changes")
                } else {
                    h
                }
            }
            _ => "unknown (not a git checkout)".into(),
        };
        Machine {
            nproc,
            cpu,
            firmware,
        }
    }
}

fn num(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "—".into()
    }
}

fn percent(c: Count, digits: usize) -> String {
    let v = 100.0 * c.share();
    if v.is_finite() {
        format!("{v:.digits$} %")
    } else {
        "—".into()
    }
}

fn step_or_never(v: Option<u32>) -> String {
    v.map_or_else(|| "never".into(), |v| v.to_string())
}

/// The report: the table, the definitions, the command and the machine.
pub fn markdown(
    all: &[ScenarioStats],
    scenarios: &[&Scenario],
    command: &str,
    machine: &Machine,
    wall_s: f64,
    jobs: usize,
) -> String {
    let mut s = String::from("# Localization accuracy against the PCRB\n\n");
    let _ = writeln!(s, "Command: `{command}`\n");
    let _ = writeln!(
        s,
        "Machine: {} processors (`nproc`), {}; {jobs} jobs, {wall_s:.1} s wall time.\n",
        machine.nproc, machine.cpu
    );
    let _ = writeln!(
        s,
        "Firmware (`firmware/` at run time): {}\n",
        machine.firmware
    );
    s.push_str(&tables(all));
    s.push_str(
        "\nConverged: the first step from which the position error stays below 1 m to the end \
         (p50/p95/max over all seeds, nearest rank; a run that never converged counts as \
         later than any, \"never\" when the rank falls on one). RMSE: over the steps from the \
         converged step on, averaged over the converged runs. PCRB: the posterior Cramér–Rao \
         bound along each run's true trajectory, RMS over the same steps, averaged over the \
         same runs; ratio = mean RMSE / mean PCRB, worst ratio = the largest per-run ratio. \
         Kidnap recovery: steps from the kidnap to the first step from which the error stays \
         below 1 m to the end (for `kidnap` the converged step is that step, so its \
         convergence columns measure the recovery). See docs/ACCURACY.md.\n\n",
    );
    s.push_str(&pooled_definitions());
    s.push_str(&honesty_definitions());
    s.push_str(&failures(all));
    s.push_str("\n## Scenarios\n\n");
    for sc in scenarios {
        let _ = writeln!(
            s,
            "- `{}`: {} (figure `error_{}.png`).",
            sc.name, sc.about, sc.name
        );
    }
    s
}

fn join(seeds: &[u64]) -> String {
    seeds
        .iter()
        .map(u64::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

// ---------------------------------------------------------------------------

/// What the pooled table's columns mean, as a paragraph.
pub fn pooled_definitions() -> String {
    format!(
        "Pooled (the second table): every run counts, converged or not, over the same fixed \
         window of steps — from step {AGAINST_FROM_STEP} to the end, for a kidnapping from \
         {AGAINST_FROM_STEP} steps after it; per run the RMSE and the bound's RMS over that \
         window, and per scenario the ratio √(mean RMSE²) / √(mean PCRB²) over its runs (the \
         squared errors pooled), with a bootstrap 90 % interval over the seeds (percentiles 5 and \
         95 of {BOOTSTRAP_RESAMPLES} resamples of the runs). Nothing is chosen after the fact, so \
         a run that never converged weighs by its squared error.\n\n"
    )
}

/// What the columns of the third table mean, as a paragraph.
pub fn honesty_definitions() -> String {
    format!(
        "Right by step {RIGHT_WITHIN_STEPS}: runs whose position error stays below 1 m from a step \
         at most {RIGHT_WITHIN_STEPS} steps after the start (for a kidnapping: after the kidnap) to \
         the end. Confidently wrong: steps whose estimate claims √(σx² + σy²) < \
         {CONFIDENT_SIGMA_M} m while its position error is over {WRONG_M} m, of all steps of all \
         runs. Inside 99 %: steps whose position error e has NEES eᵀ Σ⁻¹ e < {CHI2_2_99} \
         (χ²₂ 99 %) with Σ the estimate's 2×2 position covariance; \"once converged\" counts the \
         steps from each run's converged step on (a run that never converged adds none), \
         \"after step {CONSISTENCY_AFTER_STEP}\" every step after step {CONSISTENCY_AFTER_STEP} of \
         every run. Off the map: steps with the true robot outside the map, and runs that ever \
         were. Every column pools all runs, converged or not.\n\n"
    )
}

/// The accuracy tables: one row a scenario (accuracy against the bound,
/// then the metrics that do not flatter), and the kidnap recovery.
pub fn tables(all: &[ScenarioStats]) -> String {
    let mut s = String::new();
    s.push_str(
        "| scenario | runs | converged | step p50 | step p95 | step max | pos RMSE (m) | pos PCRB (m) | ratio | worst ratio | hdg RMSE (°) | hdg PCRB (°) | ratio |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for st in all {
        let _ = writeln!(
            s,
            "| {} | {} | {} ({:.0} %) | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            st.name,
            st.runs,
            st.converged,
            100.0 * st.converged as f64 / st.runs.max(1) as f64,
            step_or_never(st.converged_p50),
            step_or_never(st.converged_p95),
            step_or_never(st.converged_max),
            num(st.position_rmse_m, 3),
            num(st.pcrb_position_m, 3),
            num(st.position_ratio(), 2),
            num(st.worst_position_ratio, 2),
            num(st.heading_rmse_deg, 3),
            num(st.pcrb_heading_deg, 3),
            num(st.heading_ratio(), 2),
        );
    }
    let _ = write!(
        s,
        "\n| scenario | runs | window from step | pos RMSE (m) | pos PCRB (m) | pooled ratio | 90 % interval | hdg RMSE (°) | hdg PCRB (°) | pooled ratio | 90 % interval |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    );
    for st in all {
        let (p, h) = (&st.pooled_position, &st.pooled_heading);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {}–{} | {} | {} | {} | {}–{} |",
            st.name,
            st.runs,
            st.window_from_step,
            num(p.rmse, 3),
            num(p.pcrb, 3),
            num(p.ratio(), 2),
            num(p.lo, 2),
            num(p.hi, 2),
            num(h.rmse, 3),
            num(h.pcrb, 3),
            num(h.ratio(), 2),
            num(h.lo, 2),
            num(h.hi, 2),
        );
    }
    let _ = write!(
        s,
        "\n| scenario | runs | right by step {RIGHT_WITHIN_STEPS} | confidently wrong | inside 99 % once converged | inside 99 % after step {CONSISTENCY_AFTER_STEP} | off-map steps | runs off the map |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|\n"
    );
    for st in all {
        let _ = writeln!(
            s,
            "| {} | {} | {} ({:.0} %) | {} | {} | {} | {} | {} |",
            st.name,
            st.runs,
            st.converged_right,
            100.0 * st.converged_right as f64 / st.runs.max(1) as f64,
            percent(st.confidently_wrong, 2),
            percent(st.consistent_converged, 1),
            percent(st.consistent_after, 1),
            st.off_map_steps,
            st.runs_off_map,
        );
    }
    let kidnaps: Vec<(&ScenarioStats, &KidnapStats)> = all
        .iter()
        .filter_map(|st| st.kidnap.as_ref().map(|k| (st, k)))
        .collect();
    if !kidnaps.is_empty() {
        let _ = write!(
            s,
            "\n| scenario | kidnap before step | back within {RECOVERY_WITHIN_STEPS} steps | back by the end | recovery p50 | p95 | max |\n\
             |---|---:|---:|---:|---:|---:|---:|\n"
        );
        for (st, k) in kidnaps {
            let _ = writeln!(
                s,
                "| {} | {} | {}/{} ({:.0} %) | {}/{} | {} | {} | {} |",
                st.name,
                k.step,
                k.within,
                st.runs,
                100.0 * k.within as f64 / st.runs.max(1) as f64,
                k.recovered,
                st.runs,
                step_or_never(k.p50),
                step_or_never(k.p95),
                step_or_never(k.max),
            );
        }
    }
    s
}

/// Which seeds did not converge or recover in time, as sentences.
pub fn failures(all: &[ScenarioStats]) -> String {
    let mut s = String::new();
    let failures: Vec<String> = all
        .iter()
        .filter(|st| !st.failed_seeds.is_empty())
        .map(|st| format!("{}: {}", st.name, join(&st.failed_seeds)))
        .collect();
    if failures.is_empty() {
        s.push_str("Every run converged.\n");
    } else {
        let _ = writeln!(s, "Seeds that did not converge: {}.", failures.join("; "));
    }
    let list = |what: &dyn Fn(&ScenarioStats) -> &[u64]| -> Vec<String> {
        all.iter()
            .filter(|st| !what(st).is_empty())
            .map(|st| format!("{}: {}", st.name, join(what(st))))
            .collect()
    };
    let wrong = list(&|st| &st.wrong_seeds);
    if !wrong.is_empty() {
        let _ = writeln!(
            s,
            "\nSeeds not at the right pose by step {RIGHT_WITHIN_STEPS}: {}.",
            wrong.join("; ")
        );
    }
    let off = list(&|st| &st.off_map_seeds);
    if !off.is_empty() {
        let _ = writeln!(s, "\nSeeds whose robot left the map: {}.", off.join("; "));
    }
    for (st, k) in all
        .iter()
        .filter_map(|st| st.kidnap.as_ref().map(|k| (st, k)))
    {
        if !k.slow_seeds.is_empty() {
            let _ = writeln!(
                s,
                "\nSeeds of `{}` not back within {RECOVERY_WITHIN_STEPS} steps: {}.",
                st.name,
                join(&k.slow_seeds)
            );
        }
    }
    s
}
