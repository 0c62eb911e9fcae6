//! `host-sim eval`: named scenarios over many seeds, run in parallel, with the
//! filter's accuracy held against the posterior Cramér–Rao bound.
//!
//! Each [`Scenario`] is a change to the base configuration (the defaults
//! with `--steps` and `--particles`); each is run for `--seeds` consecutive
//! seeds through the in-process simulation ([`crate::sim::run`]) and
//! summarised ([`crate::output::Summary::of`]). Per run the evaluation
//! computes the [posterior Cramér–Rao bound](crate::pcrb) along the true
//! trajectory and reports:
//!
//! - the *converged step*: the first step from which the position error stays
//!   below [`CONVERGED_M`] to the end of the run (none if the last step is
//!   above it);
//! - the position and heading RMSE over the steps from the converged step on,
//!   and the bound's RMS over the same steps, `√(mean(J⁻¹ₓₓ + J⁻¹ᵧᵧ))` and
//!   `√(mean J⁻¹θθ)`, and their ratio (at least 1 for an efficient
//!   estimator, up to the approximations listed in the `pcrb` docs);
//! - for a kidnapping, the *recovery*: steps from the kidnap to the first step
//!   from which the error stays below [`CONVERGED_M`] to the end.
//!
//! It writes `eval.md` (the table, the command line and the machine),
//! `eval.csv` (one row per scenario and seed) and per scenario
//! `error_<scenario>.png` (median and 90 % band of the position error
//! against time across seeds, with the median bound), plus
//! `error_all.png` with every scenario.
//!
//! # Examples
//!
//! ```no_run
//! use host_sim::eval::{eval_main, EvalArgs};
//!
//! let args = EvalArgs {
//!     seeds: 4,
//!     scenarios: vec!["default".into(), "kidnap".into()],
//!     out: "out/eval-small".into(),
//!     ..EvalArgs::default()
//! };
//! println!("{}", eval_main(&args).unwrap());
//! ```

use crate::config::{Correspondence, Obs, SimConfig};
use crate::output::{Summary, CONVERGED_M};
use crate::pcrb;
use crate::sim;
use plotters::coord::Shift;
use plotters::prelude::*;
use rayon::prelude::*;
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Steps after a kidnapping within which the filter should be back under
/// [`CONVERGED_M`].
pub const RECOVERY_WITHIN_STEPS: u32 = 100;

/// Flags of `host-sim eval`.
#[derive(clap::Args, Clone, Debug, PartialEq)]
pub struct EvalArgs {
    /// Seeds per scenario.
    #[arg(long, default_value_t = 50)]
    pub seeds: u32,
    /// The first seed; the others follow it.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Steps per run.
    #[arg(long, default_value_t = 600)]
    pub steps: u32,
    /// Particles per run.
    #[arg(long, default_value_t = 1000)]
    pub particles: u32,
    /// Scenarios to run, comma-separated [default: all]: default, obs-one,
    /// fov-60, confusion-10, outliers-5, landmarks-10, kidnap.
    #[arg(long, value_delimiter = ',', value_name = "A,B,...")]
    pub scenarios: Vec<String>,
    /// Runs in parallel [default: all cores].
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "out/eval")]
    pub out: PathBuf,
    /// No progress bar, even on a terminal.
    #[arg(long)]
    pub quiet: bool,
}

impl Default for EvalArgs {
    /// The command-line defaults.
    fn default() -> Self {
        EvalArgs {
            seeds: 50,
            first_seed: 1,
            steps: 600,
            particles: 1000,
            scenarios: Vec::new(),
            jobs: None,
            out: PathBuf::from("out/eval"),
            quiet: false,
        }
    }
}

/// A named change to the base configuration.
#[derive(Clone, Copy, Debug)]
pub struct Scenario {
    /// Name on the command line and in the outputs.
    pub name: &'static str,
    /// What it changes, for the report.
    pub about: &'static str,
    /// Applies the change to a base configuration.
    pub apply: fn(&mut SimConfig),
}

/// Every scenario, in report order.
pub const SCENARIOS: &[Scenario] = &[
    Scenario {
        name: "default",
        about: "the defaults: 40 landmarks, 360° view, every landmark in view, 2° noise, known ids",
        apply: |_| {},
    },
    Scenario {
        name: "obs-one",
        about: "one random landmark in view per step (the seed's sensor)",
        apply: |c| c.obs = Obs::One,
    },
    Scenario {
        name: "fov-60",
        about: "60° field of view (±30°)",
        apply: |c| c.fov_deg = 60.0,
    },
    Scenario {
        name: "confusion-10",
        about: "colour only (no ids), 10 % of colours wrong",
        apply: |c| {
            c.class_confusion = 0.1;
            c.correspondence = Correspondence::Class;
        },
    },
    Scenario {
        name: "outliers-5",
        about: "5 % chance per detection of an extra one at a random bearing",
        apply: |c| c.outlier_rate = 0.05,
    },
    Scenario {
        name: "landmarks-10",
        about: "10 landmarks on the map",
        apply: |c| c.landmarks = 10,
    },
    Scenario {
        name: "kidnap",
        about: "the robot is teleported half-way through the run",
        apply: |c| c.kidnap_at = Some((c.steps / 2).max(1)),
    },
];

/// The scenario called `name`.
pub fn scenario(name: &str) -> Option<&'static Scenario> {
    SCENARIOS.iter().find(|s| s.name == name)
}

/// The configuration of one run of a scenario.
pub fn scenario_config(args: &EvalArgs, sc: &Scenario, seed: u64) -> SimConfig {
    let mut cfg = SimConfig {
        seed,
        steps: args.steps,
        particles: args.particles,
        ..SimConfig::default()
    };
    (sc.apply)(&mut cfg);
    cfg
}

/// What one run gave.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    /// Scenario name.
    pub scenario: &'static str,
    /// Run seed.
    pub seed: u64,
    /// Steps run.
    pub steps: u32,
    /// First step from which the position error stays below 1 m.
    pub converged_step: Option<u32>,
    /// Position RMSE from the converged step on, metres.
    pub position_rmse_m: Option<f64>,
    /// Heading RMSE from the converged step on, degrees.
    pub heading_rmse_deg: Option<f64>,
    /// The bound's position RMS over the same steps, metres.
    pub pcrb_position_m: Option<f64>,
    /// The bound's heading RMS over the same steps, degrees.
    pub pcrb_heading_deg: Option<f64>,
    /// Position error at the last step, metres.
    pub final_position_error_m: f64,
    /// Heading error at the last step, degrees.
    pub final_heading_error_deg: f64,
    /// The bound's position part at the last step, metres.
    pub final_pcrb_position_m: f64,
    /// The step the robot was kidnapped before, if it was.
    pub kidnap_step: Option<u32>,
    /// Steps from the kidnapping to the first step from which the position
    /// error stays below 1 m (none: not back by the end).
    pub recovery_steps: Option<u32>,
    /// Mean detections per step.
    pub mean_detections: f64,
    /// Mean wall time of a firmware step, microseconds.
    pub mean_step_us: f64,
    /// Steps whose update needed progressive correction.
    pub tempered_steps: u32,
    /// Steps that resampled.
    pub resampled_steps: u32,
    /// Position error of every step, metres (for the figures).
    pub position_error_m: Vec<f32>,
    /// The bound's position part at every step, metres (for the figures).
    pub pcrb_position_series_m: Vec<f32>,
}

impl RunResult {
    /// Position RMSE over the bound (none if the run did not converge).
    pub fn position_ratio(&self) -> Option<f64> {
        Some(self.position_rmse_m? / self.pcrb_position_m?)
    }

    /// Heading RMSE over the bound (none if the run did not converge).
    pub fn heading_ratio(&self) -> Option<f64> {
        Some(self.heading_rmse_deg? / self.pcrb_heading_deg?)
    }
}

/// Runs one scenario for one seed.
pub fn run_one(args: &EvalArgs, sc: &'static Scenario, seed: u64) -> Result<RunResult, String> {
    let cfg = scenario_config(args, sc, seed);
    let rec =
        sim::run(&cfg, &mut |_, _| {}).map_err(|e| format!("{} seed {seed}: {e}", sc.name))?;
    let summary = Summary::of(&rec, &cfg, true);
    let bound = pcrb::of_run(&rec, &cfg);
    let errors: Vec<f32> = rec.steps.iter().map(|s| s.position_error_m).collect();
    let from = summary
        .converged_step
        .and_then(|k| rec.steps.iter().position(|s| s.step == k));
    let rms = |v: &mut dyn Iterator<Item = f64>| {
        let (n, sum) = v.fold((0usize, 0.0), |(n, s), x| (n + 1, s + x * x));
        (sum / n.max(1) as f64).sqrt()
    };
    let pcrb_position_m = from.map(|i| rms(&mut bound[i..].iter().map(|b| b.position_m())));
    let pcrb_heading_deg =
        from.map(|i| rms(&mut bound[i..].iter().map(|b| b.heading_rad())).to_degrees());
    let kidnap_step = cfg.kidnap_at;
    let recovery_steps = kidnap_step.and_then(|k| {
        let steps: Vec<u32> = rec.steps.iter().map(|s| s.step).collect();
        recovery(&steps, &errors, k)
    });
    Ok(RunResult {
        scenario: sc.name,
        seed,
        steps: summary.steps,
        converged_step: summary.converged_step,
        position_rmse_m: summary.position_rmse_m,
        heading_rmse_deg: summary.heading_rmse_deg,
        pcrb_position_m,
        pcrb_heading_deg,
        final_position_error_m: summary.final_position_error_m,
        final_heading_error_deg: summary.final_heading_error_deg,
        final_pcrb_position_m: bound.last().map_or(f64::NAN, |b| b.position_m()),
        kidnap_step,
        recovery_steps,
        mean_detections: summary.mean_detections,
        mean_step_us: summary.mean_step_us,
        tempered_steps: summary.tempered_steps,
        resampled_steps: summary.resampled_steps,
        pcrb_position_series_m: bound.iter().map(|b| b.position_m() as f32).collect(),
        position_error_m: errors,
    })
}

/// Steps from the kidnapping before step `kidnap` to the first step at or
/// after it from which `errors` stay below [`CONVERGED_M`] to the end; none
/// if the last step is not below it.
pub fn recovery(steps: &[u32], errors: &[f32], kidnap: u32) -> Option<u32> {
    let start = steps.iter().position(|&s| s >= kidnap)?;
    let tail = &errors[start..];
    let first_good = match tail.iter().rposition(|e| e.is_nan() || *e >= CONVERGED_M) {
        None => 0,
        Some(i) if i + 1 < tail.len() => i + 1,
        Some(_) => return None,
    };
    Some(steps[start + first_good] - kidnap)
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
    /// Seeds that did not converge.
    pub failed_seeds: Vec<u64>,
    /// Kidnap recovery, for a scenario with a kidnapping.
    pub kidnap: Option<KidnapStats>,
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
        failed_seeds: runs
            .iter()
            .filter(|r| r.converged_step.is_none())
            .map(|r| r.seed)
            .collect(),
        kidnap,
    }
}

fn selected(args: &EvalArgs) -> Result<Vec<&'static Scenario>, String> {
    if args.scenarios.is_empty() {
        return Ok(SCENARIOS.iter().collect());
    }
    let mut out: Vec<&'static Scenario> = Vec::new();
    for name in &args.scenarios {
        let name = name.trim();
        let sc = scenario(name).ok_or_else(|| {
            let known: Vec<&str> = SCENARIOS.iter().map(|s| s.name).collect();
            format!("unknown scenario `{name}`; known: {}", known.join(", "))
        })?;
        if !out.iter().any(|s| s.name == sc.name) {
            out.push(sc);
        }
    }
    Ok(out)
}

/// The command line that reproduces a run of `args` on `jobs` threads.
pub fn command_line(args: &EvalArgs, scenarios: &[&Scenario], jobs: usize) -> String {
    let names: Vec<&str> = scenarios.iter().map(|s| s.name).collect();
    let mut s = format!(
        "host-sim eval --seeds {} --first-seed {} --steps {} --particles {} --scenarios {} --jobs {jobs} --out {}",
        args.seeds,
        args.first_seed,
        args.steps,
        args.particles,
        names.join(","),
        args.out.display()
    );
    if args.quiet {
        s.push_str(" --quiet");
    }
    s
}

/// Runs the evaluation and writes its outputs; returns a one-line account.
pub fn eval_main(args: &EvalArgs) -> Result<String, String> {
    if args.seeds == 0 {
        return Err("--seeds must be at least 1".into());
    }
    if args.jobs == Some(0) {
        return Err("--jobs must be at least 1".into());
    }
    if args.first_seed.checked_add(u64::from(args.seeds)).is_none() {
        return Err("--first-seed plus --seeds overflows the seed range".into());
    }
    let scenarios = selected(args)?;
    for sc in &scenarios {
        scenario_config(args, sc, args.first_seed)
            .validate()
            .map_err(|e| format!("scenario {}: {e}", sc.name))?;
    }
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    let tasks: Vec<(&'static Scenario, u64)> = scenarios
        .iter()
        .flat_map(|&sc| (0..u64::from(args.seeds)).map(move |i| (sc, args.first_seed + i)))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| format!("cannot start {jobs} worker threads: {e}"))?;
    let bar = (!args.quiet && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(tasks.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} {elapsed_precise} [{bar:40}] {pos}/{len} runs (eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b
    });
    let t0 = Instant::now();
    let results: Vec<RunResult> = pool.install(|| {
        tasks
            .par_iter()
            .map(|&(sc, seed)| {
                let r = run_one(args, sc, seed);
                if let Some(b) = &bar {
                    b.inc(1);
                }
                r
            })
            .collect::<Result<Vec<_>, String>>()
    })?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let wall_s = t0.elapsed().as_secs_f64();

    let all: Vec<ScenarioStats> = scenarios
        .iter()
        .map(|sc| {
            let runs: Vec<&RunResult> = results.iter().filter(|r| r.scenario == sc.name).collect();
            stats(sc.name, &runs)
        })
        .collect();
    let dir = &args.out;
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(|e| format!("cannot write {}: {e}", p.display()))
    };
    write("eval.csv", &csv(&results))?;
    let cmd = command_line(args, &scenarios, jobs);
    write(
        "eval.md",
        &markdown(&all, &scenarios, &cmd, &Machine::probe(), wall_s, jobs),
    )?;
    let figures = plot_all(dir, &scenarios, &results)?;
    let converged: usize = all.iter().map(|s| s.converged).sum();
    Ok(format!(
        "eval: {} runs ({} scenarios × {} seeds, {} steps, {} particles) in {wall_s:.1} s on {jobs} jobs; \
         {converged}/{} converged; wrote {}, eval.csv and {} figures",
        results.len(),
        scenarios.len(),
        args.seeds,
        args.steps,
        args.particles,
        results.len(),
        dir.join("eval.md").display(),
        figures.len()
    ))
}

fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map_or_else(String::new, |v| v.to_string())
}

/// The CSV of every run: one row per scenario and seed.
pub fn csv(results: &[RunResult]) -> String {
    let mut s = String::from(
        "scenario,seed,steps,converged_step,position_rmse_m,pcrb_position_m,position_ratio,\
         heading_rmse_deg,pcrb_heading_deg,heading_ratio,final_position_error_m,\
         final_heading_error_deg,final_pcrb_position_m,kidnap_step,recovery_steps,\
         mean_detections,mean_step_us,tempered_steps,resampled_steps\n",
    );
    for r in results {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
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
// Figures.

/// Font family the evaluation's figures register the bundled font under.
const FONT: &str = "host-sim-eval-sans";

fn register_font() -> Result<(), String> {
    static DONE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(
            FONT,
            FontStyle::Normal,
            include_bytes!("../assets/DejaVuSans.ttf"),
        )
        .map_err(|_| "the bundled DejaVu Sans font does not load".to_string())
    })
    .clone()
}

/// Per-step statistics of one scenario across seeds.
struct Bands {
    steps: Vec<f64>,
    p05: Vec<f64>,
    p50: Vec<f64>,
    p95: Vec<f64>,
    pcrb: Vec<f64>,
    kidnap: Option<u32>,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    // Linear interpolation between order statistics.
    if sorted.is_empty() {
        return f64::NAN;
    }
    let x = p * (sorted.len() - 1) as f64;
    let (i, f) = (x.floor() as usize, x - x.floor());
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] + f * (sorted[j] - sorted[i])
}

fn bands(runs: &[&RunResult]) -> Bands {
    let len = runs
        .iter()
        .map(|r| r.position_error_m.len())
        .max()
        .unwrap_or(0);
    let mut b = Bands {
        steps: Vec::with_capacity(len),
        p05: Vec::with_capacity(len),
        p50: Vec::with_capacity(len),
        p95: Vec::with_capacity(len),
        pcrb: Vec::with_capacity(len),
        kidnap: runs.first().and_then(|r| r.kidnap_step),
    };
    for k in 0..len {
        let mut e: Vec<f64> = runs
            .iter()
            .filter_map(|r| r.position_error_m.get(k).map(|&v| f64::from(v)))
            // A NaN estimate is as lost as a run can be.
            .map(|v| if v.is_nan() { f64::INFINITY } else { v })
            .collect();
        let mut p: Vec<f64> = runs
            .iter()
            .filter_map(|r| r.pcrb_position_series_m.get(k).map(|&v| f64::from(v)))
            .collect();
        e.sort_by(f64::total_cmp);
        p.sort_by(f64::total_cmp);
        b.steps.push((k + 1) as f64);
        b.p05.push(percentile(&e, 0.05));
        b.p50.push(percentile(&e, 0.5));
        b.p95.push(percentile(&e, 0.95));
        b.pcrb.push(percentile(&p, 0.5));
    }
    b
}

const BAND: RGBColor = RGBColor(60, 110, 200);
const BOUND: RGBColor = RGBColor(200, 40, 40);

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    b: &Bands,
    runs: usize,
    big: bool,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let (title_px, label_px, tick_px) = if big { (24, 18, 15) } else { (19, 15, 13) };
    let last = b.steps.last().copied().unwrap_or(1.0).max(2.0);
    fn finite(v: &[f64]) -> impl Iterator<Item = f64> + '_ {
        v.iter().copied().filter(|x| x.is_finite() && *x > 0.0)
    }
    let lo = finite(&b.p05)
        .chain(finite(&b.pcrb))
        .fold(f64::INFINITY, f64::min)
        .max(1e-4);
    let hi = finite(&b.p95).fold(CONVERGED_M.into(), f64::max).min(1e3);
    let lo = if lo.is_finite() { lo * 0.7 } else { 1e-3 };
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, title_px))
        .margin(10)
        .margin_right(if big { 28 } else { 22 })
        .x_label_area_size(if big { 45 } else { 38 })
        .y_label_area_size(if big { 70 } else { 60 })
        .build_cartesian_2d(1.0..last, (lo..hi * 1.5).log_scale())
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("step")
        .y_desc("position error (m)")
        .axis_desc_style((FONT, label_px))
        .label_style((FONT, tick_px))
        .light_line_style(RGBColor(238, 238, 238))
        .x_labels(8)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| {
            if *v >= 1.0 {
                format!("{v:.0}")
            } else {
                format!("{v}")
            }
        })
        .draw()
        .map_err(e)?;
    let clamp = |v: f64| v.clamp(lo, hi * 1.5);
    if let Some(k) = b.kidnap {
        let kx = f64::from(k);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(kx, lo), (kx, hi * 1.5)],
                RGBColor(230, 120, 0).stroke_width(2),
            )))
            .map_err(e)?
            .label("kidnap")
            .legend(|(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 22, y)],
                    RGBColor(230, 120, 0).stroke_width(2),
                )
            });
    }
    let mut poly: Vec<(f64, f64)> = b
        .steps
        .iter()
        .zip(&b.p95)
        .map(|(&x, &y)| (x, clamp(y)))
        .collect();
    poly.extend(
        b.steps
            .iter()
            .zip(&b.p05)
            .rev()
            .map(|(&x, &y)| (x, clamp(y))),
    );
    chart
        .draw_series(std::iter::once(Polygon::new(poly, BAND.mix(0.25).filled())))
        .map_err(e)?
        .label(format!("5–95 % of {runs} seeds"))
        .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 22, y + 6)], BAND.mix(0.25).filled()));
    chart
        .draw_series(LineSeries::new(
            b.steps.iter().zip(&b.p50).map(|(&x, &y)| (x, clamp(y))),
            BAND.stroke_width(2),
        ))
        .map_err(e)?
        .label("median error")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], BAND.stroke_width(2)));
    chart
        .draw_series(DashedLineSeries::new(
            b.steps.iter().zip(&b.pcrb).map(|(&x, &y)| (x, clamp(y))),
            8,
            5,
            BOUND.stroke_width(2),
        ))
        .map_err(e)?
        .label("median PCRB")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], BOUND.stroke_width(2)));
    let muted = RGBColor(120, 120, 120);
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![
                (1.0, f64::from(CONVERGED_M)),
                (last, f64::from(CONVERGED_M)),
            ],
            muted.stroke_width(1),
        )))
        .map_err(e)?
        .label("1 m (converged)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], muted.stroke_width(1)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(muted)
        .label_font((FONT, tick_px))
        .draw()
        .map_err(e)?;
    Ok(())
}

/// Draws `error_<scenario>.png` for every scenario and `error_all.png`;
/// returns the paths written.
pub fn plot_all(
    dir: &Path,
    scenarios: &[&Scenario],
    results: &[RunResult],
) -> Result<Vec<PathBuf>, String> {
    register_font()?;
    let per: Vec<(&Scenario, Bands, usize)> = scenarios
        .iter()
        .map(|sc| {
            let runs: Vec<&RunResult> = results.iter().filter(|r| r.scenario == sc.name).collect();
            (*sc, bands(&runs), runs.len())
        })
        .collect();
    let mut written = Vec::new();
    let fail = |p: &Path, e: String| format!("cannot draw {}: {e}", p.display());
    for (sc, b, n) in &per {
        let path = dir.join(format!("error_{}.png", sc.name));
        {
            let root = BitMapBackend::new(&path, (1100, 650)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| fail(&path, e.to_string()))?;
            panel(
                &root,
                &format!("{}: position error across seeds", sc.name),
                b,
                *n,
                true,
            )
            .map_err(|e| fail(&path, e))?;
            root.present().map_err(|e| fail(&path, e.to_string()))?;
        }
        written.push(path);
    }
    if per.len() > 1 {
        let path = dir.join("error_all.png");
        {
            let cols = 2usize;
            let rows = per.len().div_ceil(cols);
            let root = BitMapBackend::new(&path, (1600, 420 * rows as u32)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| fail(&path, e.to_string()))?;
            let cells = root.split_evenly((rows, cols));
            for ((sc, b, n), cell) in per.iter().zip(cells.iter()) {
                panel(cell, sc.name, b, *n, false).map_err(|e| fail(&path, e))?;
            }
            root.present().map_err(|e| fail(&path, e.to_string()))?;
        }
        written.push(path);
    }
    Ok(written)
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

    #[test]
    fn recovery_is_the_first_step_staying_under_a_metre() {
        let steps: Vec<u32> = (1..=10).collect();
        let e = [0.1, 0.1, 30.0, 20.0, 0.5, 2.0, 0.9, 0.8, 0.7, 0.6];
        assert_eq!(recovery(&steps, &e, 3), Some(4));
        let bad = [0.1, 0.1, 30.0, 20.0, 0.5, 2.0, 0.9, 0.8, 0.7, 1.6];
        assert_eq!(recovery(&steps, &bad, 3), None);
        let never_lost = [0.1; 10];
        assert_eq!(recovery(&steps, &never_lost, 3), Some(0));
    }

    #[test]
    fn scenarios_are_valid_and_unknown_names_are_refused() {
        let args = EvalArgs::default();
        for sc in SCENARIOS {
            scenario_config(&args, sc, 1).validate().unwrap();
        }
        let bad = EvalArgs {
            scenarios: vec!["default".into(), "nope".into()],
            ..EvalArgs::default()
        };
        let e = eval_main(&bad).unwrap_err();
        assert!(
            e.contains("unknown scenario `nope`") && e.contains("kidnap"),
            "{e}"
        );
        assert_eq!(
            scenario_config(&args, scenario("kidnap").unwrap(), 1).kidnap_at,
            Some(300)
        );
    }

    #[test]
    fn small_eval_writes_rows_and_sane_numbers() {
        let out = std::env::temp_dir().join(format!("host-sim-eval-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let args = EvalArgs {
            seeds: 2,
            first_seed: 3,
            steps: 60,
            particles: 1000,
            scenarios: vec!["default".into(), "kidnap".into()],
            jobs: Some(2),
            out: out.clone(),
            quiet: true,
        };
        let line = eval_main(&args).unwrap();
        assert!(line.contains("4 runs") && !line.contains('\n'), "{line}");

        let csv = std::fs::read_to_string(out.join("eval.csv")).unwrap();
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        let keys: Vec<(&str, &str)> = rows.iter().map(|r| (r[0], r[1])).collect();
        assert_eq!(
            keys,
            [
                ("default", "3"),
                ("default", "4"),
                ("kidnap", "3"),
                ("kidnap", "4")
            ]
        );
        for r in &rows {
            assert_eq!(r.len(), header.len());
            assert_eq!(r[col("steps")], "60");
            let pcrb: f64 = r[col("final_pcrb_position_m")].parse().unwrap();
            assert!(pcrb.is_finite() && pcrb > 0.0 && pcrb < 1.0, "{r:?}");
        }
        for r in rows.iter().filter(|r| r[0] == "default") {
            // The default scenario converges within a few steps.
            let conv: u32 = r[col("converged_step")].parse().unwrap();
            assert!(conv < 40, "{r:?}");
            let ratio: f64 = r[col("position_ratio")].parse().unwrap();
            assert!(ratio.is_finite() && ratio > 0.5 && ratio < 20.0, "{r:?}");
            let hr: f64 = r[col("heading_ratio")].parse().unwrap();
            assert!(hr.is_finite() && hr > 0.5, "{r:?}");
            let rmse: f64 = r[col("position_rmse_m")].parse().unwrap();
            assert!(rmse > 0.0 && rmse < 1.0);
            assert_eq!(r[col("kidnap_step")], "");
        }
        for r in rows.iter().filter(|r| r[0] == "kidnap") {
            assert_eq!(r[col("kidnap_step")], "30");
        }

        let md = std::fs::read_to_string(out.join("eval.md")).unwrap();
        assert!(md.contains("| default | 2 |"), "{md}");
        assert!(md.contains("| kidnap | 2 |"), "{md}");
        assert!(md.contains("| kidnap | 30 |"), "{md}");
        assert!(md.contains(
            "host-sim eval --seeds 2 --first-seed 3 --steps 60 --particles 1000 --scenarios default,kidnap --jobs 2"
        ));
        assert!(md.contains("processors (`nproc`)"));
        for f in ["error_default.png", "error_kidnap.png", "error_all.png"] {
            let len = std::fs::metadata(out.join(f)).unwrap().len();
            assert!(len > 10_000, "{f}: {len} bytes");
        }
        let _ = std::fs::remove_dir_all(&out);
    }
}
