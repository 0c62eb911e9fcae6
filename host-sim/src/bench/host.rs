//! The host measurement: the scenario single-threaded on this machine, in
//! nanoseconds per particle-step (wall clock: for reading, never for CI
//! thresholds), and the filter's and the HIL node's sizes here.

use super::scenario::{self, Sensing, WARMUP_STEPS};
use super::{host_math, BenchArgs, BenchCorrespondence, BenchError, Workload};
use crate::config::{Correspondence, SimConfig};
use crate::sim::{self, RunOptions, Target};
use firmware::filter::ParticleFilter;
use firmware::hil::HilNode;
use serde_json::json;
use std::fmt::Write as _;
use std::time::{Duration, Instant};

/// One host measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HostRun {
    /// Active particles.
    pub particles: usize,
    /// Detections a step (the run workload: the mean).
    pub detections: f64,
    /// The filter's capacity the run used.
    pub capacity: usize,
    /// `size_of` that filter, bytes.
    pub filter_bytes: usize,
    /// Sums over the measured steps, nanoseconds.
    pub totals: Totals,
}

/// The scenario's sums (times in the clock's units).
pub type Totals = scenario::Totals;

impl HostRun {
    /// Nanoseconds per particle-step of the whole step.
    pub fn ns_per_particle_step(&self) -> f64 {
        self.per_particle_step(self.totals.total())
    }

    /// `value` (summed over the steps) per particle-step.
    pub fn per_particle_step(&self, value: u64) -> f64 {
        value as f64 / (f64::from(self.totals.steps) * self.particles as f64)
    }
}

/// Capacities the host can run, smallest first.
pub const HOST_CAPACITIES: [usize; 5] = [128, 1024, 16_384, 131_072, 1 << 20];

/// Stack of the measuring thread: the filter is boxed, but a large one may
/// be built on the stack before it is moved into its box.
const BENCH_STACK: usize = 256 << 20;

/// Runs the scenario on the host with `particles` particles and
/// `detections` detections a step: the warm-up, then `steps` measured
/// steps, or (with `None`) as many as take at least `min_time`. Single
/// thread (a fresh one, with a large stack).
pub fn run_host(
    particles: usize,
    detections: usize,
    sensing: Sensing,
    steps: Option<u32>,
    min_time: Duration,
) -> Result<HostRun, BenchError> {
    let Some(&capacity) = HOST_CAPACITIES.iter().find(|&&c| c >= particles) else {
        return Err(BenchError::TooManyParticles {
            asked: particles,
            max: HOST_CAPACITIES[HOST_CAPACITIES.len() - 1],
        });
    };
    let work = move || match capacity {
        128 => run_host_in::<128>(particles, detections, sensing, steps, min_time),
        1024 => run_host_in::<1024>(particles, detections, sensing, steps, min_time),
        16_384 => run_host_in::<16_384>(particles, detections, sensing, steps, min_time),
        131_072 => run_host_in::<131_072>(particles, detections, sensing, steps, min_time),
        _ => run_host_in::<{ 1 << 20 }>(particles, detections, sensing, steps, min_time),
    };
    std::thread::Builder::new()
        .name("bench".into())
        .stack_size(BENCH_STACK)
        .spawn(work)
        .map_err(BenchError::Thread)?
        .join()
        .map_err(|_| BenchError::Panicked)?
}

fn run_host_in<const N: usize>(
    particles: usize,
    detections: usize,
    sensing: Sensing,
    steps: Option<u32>,
    min_time: Duration,
) -> Result<HostRun, BenchError> {
    let mut pf: Box<ParticleFilter<N>> = Box::new(ParticleFilter::new(Default::default()));
    let (mut world, map, mut rng) = scenario::setup_with(&mut pf, particles, detections, sensing)
        .map_err(BenchError::Scenario)?;
    let epoch = Instant::now();
    let clock = || epoch.elapsed().as_nanos() as u64;
    let totals = match steps {
        Some(k) => scenario::measure(&mut pf, &mut world, &map, &mut rng, k, clock),
        None => {
            // Chunks of growing size until the measured time is long enough.
            let mut sum = Totals::default();
            let mut chunk = 1u32;
            let start = Instant::now();
            while start.elapsed() < min_time || sum.steps < 3 {
                let t = scenario::measure(&mut pf, &mut world, &map, &mut rng, chunk, clock);
                add_totals(&mut sum, &t);
                chunk = (chunk * 2).min(1024);
            }
            sum
        }
    };
    Ok(HostRun {
        particles,
        detections: detections as f64,
        capacity: N,
        filter_bytes: std::mem::size_of::<ParticleFilter<N>>(),
        totals,
    })
}

fn add_totals(sum: &mut Totals, t: &Totals) {
    sum.steps += t.steps;
    sum.predict += t.predict;
    sum.update += t.update;
    sum.estimate += t.estimate;
    sum.resampled += t.resampled;
    sum.staged += t.staged;
    sum.reinitialised += t.reinitialised;
    sum.position_error_mm = t.position_error_mm;
}

/// Seed of the `run` workload (the measurements used it).
pub const RUN_SEED: u64 = 3;
/// Steps of the `run` workload unless `--steps` says otherwise.
pub const RUN_STEPS: u32 = 300;

/// The `run` workload: a default `host-sim run random` from a global start
/// ([`RUN_SEED`], `steps` steps) on `direct` with these particles and this
/// sensor, the filter alone timed inside the core (predict, update,
/// estimate). The phases are not split: `totals.update` holds the whole.
pub fn run_workload(args: &BenchArgs, steps: u32) -> Result<HostRun, BenchError> {
    let cfg = SimConfig {
        seed: RUN_SEED,
        steps,
        particles: args.particles,
        correspondence: match args.correspondence {
            BenchCorrespondence::Known => Correspondence::Known,
            BenchCorrespondence::Class => Correspondence::Class,
        },
        class_confusion: args.class_confusion,
        fov_deg: args.fov_deg,
        ..SimConfig::default()
    };
    let out = sim::run_with(
        &cfg,
        &RunOptions {
            target: Target::Direct,
            faults: None,
            arith: sim::Arith::Float,
        },
        &mut |_, _| {},
    )
    .map_err(BenchError::Run)?;
    let recs = &out.record.steps;
    let n = recs.len().max(1) as u32;
    let last = recs.last();
    let totals = Totals {
        steps: n,
        update: out.filter_ns.unwrap_or(0),
        resampled: recs.iter().filter(|s| s.resampled).count() as u32,
        staged: recs.iter().filter(|s| s.stages > 0).count() as u32,
        position_error_mm: last.map_or(0, |s| (s.position_error_m * 1000.0) as u32),
        ..Totals::default()
    };
    let particles = args.particles as usize;
    Ok(HostRun {
        particles,
        detections: recs.iter().map(|s| s.detections.len() as f64).sum::<f64>() / f64::from(n),
        capacity: match particles {
            n if n <= 1024 => 1024,
            n if n <= 16_384 => 16_384,
            _ => crate::config::MAX_PARTICLES as usize,
        },
        filter_bytes: 0,
        totals,
    })
}

pub(crate) fn bench_host(args: &BenchArgs) -> Result<String, BenchError> {
    let built = host_math();
    if let Some(asked) = args.math {
        if asked != built {
            return Err(BenchError::HostMath { built, asked });
        }
    }
    if args.firmware.is_some() {
        return Err(BenchError::FirmwareOnHost);
    }
    let sensing = args.sensing()?;
    let measure = || match args.workload {
        Workload::Tracking => run_host(
            args.particles as usize,
            args.detections as usize,
            sensing,
            args.steps,
            Duration::from_secs(1),
        ),
        Workload::Run => run_workload(args, args.steps.unwrap_or(RUN_STEPS)),
    };
    let mut run = measure()?;
    let mut all = vec![run.ns_per_particle_step()];
    for _ in 1..args.repeat {
        let next = measure()?;
        all.push(next.ns_per_particle_step());
        if next.ns_per_particle_step() < run.ns_per_particle_step() {
            run = next;
        }
    }
    let t = &run.totals;
    let memory = host_memory();
    if args.json {
        let v = json!({
            "target": "host",
            "math": built.name(),
            "workload": args.workload.name(),
            "correspondence": args.correspondence.name(),
            "class_confusion": args.class_confusion,
            "fov_deg": args.fov_deg,
            "particles": run.particles,
            "detections": run.detections,
            "steps": t.steps,
            "warmup_steps": WARMUP_STEPS,
            "ns_per_particle_step": run.ns_per_particle_step(),
            "runs_ns_per_particle_step": all,
            "ns_per_step": t.total() as f64 / f64::from(t.steps),
            "phases_ns_per_particle_step": {
                "predict": run.per_particle_step(t.predict),
                "update": run.per_particle_step(t.update),
                "estimate": run.per_particle_step(t.estimate),
            },
            "resampled_steps": t.resampled,
            "staged_steps": t.staged,
            "reinitialised_steps": t.reinitialised,
            "position_error_m": f64::from(t.position_error_mm) / 1000.0,
            "capacity": run.capacity,
            "filter_bytes": run.filter_bytes,
            "ram_bytes_per_particle": memory.ram_bytes_per_particle,
            "hil_node_1024_64_64_bytes": memory.hil_node_1024_64_64,
        });
        return Ok(serde_json::to_string_pretty(&v)?);
    }
    let mut s = String::new();
    let _ =
        writeln!(
        s,
        "host, {} math, {} workload, {} correspondence (confusion {}, view {}°), {} particles, \
         {:.1} detections: {:.2} ns per particle-step \
         ({:.1} µs per step over {} steps after {} warm-up; fastest of {} runs: {})",
        built.name(),
        args.workload.name(),
        args.correspondence.name(),
        args.class_confusion,
        args.fov_deg,
        run.particles,
        run.detections,
        run.ns_per_particle_step(),
        t.total() as f64 / f64::from(t.steps) / 1000.0,
        t.steps,
        if args.workload == Workload::Run { 0 } else { WARMUP_STEPS },
        all.len(),
        all.iter()
            .map(|v| format!("{v:.2}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if args.workload == Workload::Run {
        let _ = writeln!(
            s,
            "  the filter alone (predict, update, estimate), from a global start"
        );
    } else {
        let _ = writeln!(
            s,
            "  predict {:.2}, update {:.2}, estimate {:.2} ns per particle-step",
            run.per_particle_step(t.predict),
            run.per_particle_step(t.update),
            run.per_particle_step(t.estimate)
        );
    }
    let _ = writeln!(
        s,
        "  resampled {} of {} steps, progressive correction in {}, final position error {:.3} m",
        t.resampled,
        t.steps,
        t.staged,
        f64::from(t.position_error_mm) / 1000.0
    );
    let _ = write!(
        s,
        "  RAM: {:.3} bytes per particle (resampling scratch included); filter of capacity {}: {} bytes",
        memory.ram_bytes_per_particle, run.capacity, run.filter_bytes
    );
    Ok(s)
}

/// Sizes of the filter and the HIL node on this host.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HostMemory {
    /// `size_of::<ParticleFilter<N>>() / N` for `N = 2^20`: the RAM a
    /// particle takes, the resampling scratch included.
    pub ram_bytes_per_particle: f64,
    /// `size_of::<ParticleFilter<1024>>()`.
    pub particle_filter_1024: usize,
    /// `size_of::<HilNode<1024, 64, 64>>()`: a 1000-particle node.
    pub hil_node_1024_64_64: usize,
    /// `size_of::<HilNode<16384, 256, 1024>>()`: the QEMU board's node.
    pub hil_node_16384_256_1024: usize,
}

/// The filter's and the node's sizes on this host (the board prints its own;
/// they differ by the width of `usize` in a few fields).
pub fn host_memory() -> HostMemory {
    const BIG: usize = 1 << 20;
    HostMemory {
        ram_bytes_per_particle: std::mem::size_of::<ParticleFilter<BIG>>() as f64 / BIG as f64,
        particle_filter_1024: std::mem::size_of::<ParticleFilter<1024>>(),
        hil_node_1024_64_64: std::mem::size_of::<HilNode<1024, 64, 64>>(),
        hil_node_16384_256_1024: std::mem::size_of::<HilNode<16_384, 256, 1024>>(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        bench: BenchArgs,
    }

    fn args(extra: &[&str]) -> BenchArgs {
        let mut v = vec!["bench"];
        v.extend_from_slice(extra);
        Cli::parse_from(v).bench
    }

    #[test]
    fn the_run_workload_times_the_filter_of_a_global_start() {
        let a = args(&[
            "--particles",
            "200",
            "--workload",
            "run",
            "--correspondence",
            "class",
        ]);
        let run = run_workload(&a, 6).unwrap();
        assert_eq!(run.totals.steps, 6);
        assert!(run.totals.update > 0, "the filter was not timed");
        assert!(run.detections > 1.0);
    }

    #[test]
    fn sensing_arguments_are_checked() {
        assert!(args(&["--class-confusion", "0.1"]).sensing().is_err());
        assert!(
            args(&["--correspondence", "class", "--class-confusion", "1.0"])
                .sensing()
                .is_err()
        );
        assert!(args(&["--fov-deg", "0"]).sensing().is_err());
        let s = args(&["--correspondence", "class", "--fov-deg", "90"])
            .sensing()
            .unwrap();
        assert!(s.class_only && (s.fov_half_rad - core::f32::consts::FRAC_PI_4).abs() < 1e-6);
    }
}
