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
//!   below [`CONVERGED_M`](crate::output::CONVERGED_M) to the end of the run (none if the last step is
//!   above it);
//! - the position and heading RMSE over the steps from the converged step on,
//!   and the bound's RMS over the same steps, `√(mean(J⁻¹ₓₓ + J⁻¹ᵧᵧ))` and
//!   `√(mean J⁻¹θθ)`, and their ratio (at least 1 for an efficient
//!   estimator, up to the approximations listed in the `pcrb` docs);
//! - over a fixed window, every run counted whether it converged or not
//!   (step 100 to the end, or from 100 steps after a kidnapping:
//!   [`crate::pcrb::Against`]), the position and heading RMSE and the
//!   bound's RMS, and per scenario the RMS-pooled ratio
//!   `√(mean RMSE²) / √(mean PCRB²)` with a bootstrap 90 % interval over
//!   the seeds ([`Pooled`]);
//! - for a kidnapping, the *recovery*: steps from the kidnap to the first step
//!   from which the error stays below [`CONVERGED_M`](crate::output::CONVERGED_M) to the end;
//! - the [metrics] that do not flatter, over every run and not only the
//!   converged ones: whether it converged to the right pose within 300 steps,
//!   the share of *confidently wrong* steps (σ under 0.5 m, error over 2 m),
//!   the share of steps inside the reported covariance's 99 % ellipse
//!   (*consistency*), and the steps the true robot spent off the map.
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

mod error;
pub mod figures;
pub mod metrics;
pub mod readme;
pub mod report;
pub mod run;
pub mod scenarios;
pub mod stats;

pub use error::EvalError;
pub use figures::plot_all;
pub use report::{csv, markdown, Machine};
pub use run::{recovery, run_one, RunResult};
pub use scenarios::{scenario, scenario_config, Scenario, CAMERA_SCENARIOS, SCENARIOS};
pub use stats::{quantile, stats, KidnapStats, Pooled, ScenarioStats};

use rayon::prelude::*;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

/// Steps after a kidnapping within which the filter should be back under
/// [`CONVERGED_M`](crate::output::CONVERGED_M).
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
    /// fov-60, confusion-10, outliers-5, landmarks-10, kidnap, camera-90,
    /// camera-90-noisy, camera-120, camera-120-noisy, camera-180,
    /// camera-180-noisy.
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
    /// Also rewrite the generated accuracy tables of this Markdown file
    /// (between `<!-- BEGIN generated:accuracy -->` and its END marker),
    /// e.g. `docs/ACCURACY.md`.
    #[arg(long, value_name = "FILE")]
    pub markdown: Option<PathBuf>,
    /// The generated block of `--markdown` to rewrite: between
    /// `<!-- BEGIN generated:NAME -->` and its END marker (`docs/ACCURACY.md`
    /// has `accuracy` for the tuning seeds 1–200 and `accuracy-report` for
    /// the report seeds 1001–1200).
    #[arg(long, value_name = "NAME", default_value = ACCURACY_BLOCK)]
    pub block: String,
    /// The filter's arithmetic: float, or fixed (fixed-point lanes, run
    /// on the core in-process, `direct`, which computes the same bits as
    /// `sil` and the M0 board in either arithmetic).
    #[arg(long, value_enum, default_value = "float")]
    pub arith: crate::sim::Arith,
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
            markdown: None,
            block: ACCURACY_BLOCK.to_string(),
            arith: crate::sim::Arith::Float,
        }
    }
}

fn selected(args: &EvalArgs) -> Result<Vec<&'static Scenario>, EvalError> {
    if args.scenarios.is_empty() {
        return Ok(SCENARIOS.iter().collect());
    }
    let mut out: Vec<&'static Scenario> = Vec::new();
    for name in &args.scenarios {
        let name = name.trim();
        let sc = scenario(name).ok_or_else(|| EvalError::UnknownScenario(name.to_string()))?;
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
    if args.arith != crate::sim::Arith::Float {
        s.push_str(" --arith ");
        s.push_str(args.arith.name());
    }
    if args.quiet {
        s.push_str(" --quiet");
    }
    s
}

/// Runs the evaluation and writes its outputs; returns a one-line account.
pub fn eval_main(args: &EvalArgs) -> Result<String, EvalError> {
    if args.seeds == 0 {
        return Err(EvalError::NoSeeds);
    }
    if args.jobs == Some(0) {
        return Err(EvalError::NoJobs);
    }
    if args.first_seed.checked_add(u64::from(args.seeds)).is_none() {
        return Err(EvalError::SeedOverflow);
    }
    let scenarios = selected(args)?;
    for sc in &scenarios {
        scenario_config(args, sc, args.first_seed)
            .validate()
            .map_err(|error| EvalError::Scenario {
                scenario: sc.name,
                error,
            })?;
    }
    let jobs = jobs(args.jobs);
    let t0 = Instant::now();
    let results = run_all(args, &scenarios, jobs)?;
    let wall_s = t0.elapsed().as_secs_f64();
    let all = by_scenario(&scenarios, &results);
    let dir = &args.out;
    std::fs::create_dir_all(dir).map_err(|source| EvalError::CreateDir {
        path: dir.clone(),
        source,
    })?;
    let write = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|source| EvalError::Write { path, source })
    };
    write("eval.csv", &csv(&results))?;
    let cmd = command_line(args, &scenarios, jobs);
    write(
        "eval.md",
        &markdown(&all, &scenarios, &cmd, &Machine::probe(), wall_s, jobs),
    )?;
    if let Some(doc) = &args.markdown {
        let body = format!("{}\n{}", report::tables(&all), report::failures(&all));
        crate::docs::rewrite(doc, &args.block, &body)?;
    }
    let figures = plot_all(dir, &scenarios, &results)?;
    let converged: usize = all.iter().map(|s| s.converged).sum();
    Ok(format!(
        "eval: {} runs ({} scenarios × {} seeds, {} steps, {} particles) in {wall_s:.1} s on {jobs} jobs; \
         {converged}/{} converged; wrote {}, eval.csv and {} figures{}",
        results.len(),
        scenarios.len(),
        args.seeds,
        args.steps,
        args.particles,
        results.len(),
        dir.join("eval.md").display(),
        figures.len(),
        args.markdown
            .as_ref()
            .map_or_else(String::new, |d| format!(" and the tables of {}", d.display()))
    ))
}

/// The name of the generated block `--markdown` rewrites.
pub const ACCURACY_BLOCK: &str = "accuracy";

/// `--jobs`, or every core.
pub fn jobs(asked: Option<usize>) -> usize {
    asked.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    })
}

/// Each scenario's statistics over its runs, in scenario order.
pub fn by_scenario(scenarios: &[&Scenario], results: &[RunResult]) -> Vec<ScenarioStats> {
    scenarios
        .iter()
        .map(|sc| {
            let runs: Vec<&RunResult> = results.iter().filter(|r| r.scenario == sc.name).collect();
            stats(sc.name, &runs)
        })
        .collect()
}

/// Runs every scenario for every seed of `args` on `jobs` threads (a
/// progress bar on a terminal unless `--quiet`); the results in scenario
/// and seed order, whatever the threads' timing.
pub fn run_all(
    args: &EvalArgs,
    scenarios: &[&'static Scenario],
    jobs: usize,
) -> Result<Vec<RunResult>, EvalError> {
    let tasks: Vec<(&'static Scenario, u64)> = scenarios
        .iter()
        .flat_map(|&sc| (0..u64::from(args.seeds)).map(move |i| (sc, args.first_seed + i)))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|source| EvalError::Pool { jobs, source })?;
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
            .collect::<Result<Vec<_>, EvalError>>()
    })?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    Ok(results)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let e = eval_main(&bad).unwrap_err().to_string();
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
            ..EvalArgs::default()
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
            // Known ids all round: right at once, honest, on the map.
            assert_eq!(r[col("converged_right")], "true", "{r:?}");
            assert_eq!(r[col("confidently_wrong_steps")], "0", "{r:?}");
            assert_eq!(r[col("off_map_steps")], "0", "{r:?}");
            let inside: f64 = r[col("consistent_share_converged")].parse().unwrap();
            assert!(inside > 0.8, "{r:?}");
            // 60 steps: none after step 100, so no share.
            assert_eq!(r[col("steps_after_100")], "0");
            assert_eq!(r[col("consistent_share_after_100")], "");
        }
        for r in rows.iter().filter(|r| r[0] == "kidnap") {
            assert_eq!(r[col("kidnap_step")], "30");
        }

        let md = std::fs::read_to_string(out.join("eval.md")).unwrap();
        assert!(md.contains("| default | 2 |"), "{md}");
        assert!(md.contains("| kidnap | 2 |"), "{md}");
        assert!(md.contains("| kidnap | 30 |"), "{md}");
        assert!(md.contains("| default | 2 | 2 (100 %) | 0.00 % |"), "{md}");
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
