//! `host-sim bench`: what one filter step costs, per particle, on the host
//! (nanoseconds) and on the Cortex-M4F in QEMU (instructions, exactly).
//!
//! Both targets run one scenario, the core's `firmware::bench_scenario`
//! (behind its `bench-scenario` feature; the QEMU board's bench binary
//! links the same module): a converged filter tracking a robot on a fixed, seeded
//! 40-landmark map with `D` known-id detections a step. One step is what
//! `App::step` does to the filter: predict, update (resampling when the
//! effective sample size runs low), estimate.
//!
//! - `--target host` (the default) runs it here, single-threaded, for
//!   `--steps` steps (default: as many as take at least one second) and
//!   reports nanoseconds per particle-step. Wall-clock numbers: for
//!   reading, never for CI thresholds.
//! - `--target qemu` builds and boots the board's `bench` binary under
//!   `-icount shift=0`, which runs a compiled-in set of cases and prints
//!   SysTick counts (40 instructions a tick, the same on every run), and
//!   reports instructions per particle-step for the requested case (and
//!   all the others).
//!
//! `--correspondence class` makes the sensor a colour camera (class-only
//! detections; `--class-confusion P` reports a detection as another
//! colour with probability `P`, and the filter is told so; `--fov-deg`
//! narrows its view). `--workload run` (host only) measures instead what a
//! user's run costs: the filter alone (predict, update, estimate, timed
//! inside the core's `App::step`) over a default `host-sim run random`
//! from a global start (seed 3, `--steps` steps, default 300, on the
//! `direct` target), per particle-step.
//!
//! `--math` names the firmware's math backend. On the host it must be the
//! one this binary was built with (`--features micromath` forwards the
//! firmware's feature: `cargo run --release -p host-sim --features
//! micromath -- bench --math micromath`); for QEMU the board is built with
//! it, micromath into its own target directory.
//!
//! The rest of the module is the measuring kit the budget test
//! (`tests/tests/budgets.rs`) shares: memory accounting ([`host`]), the
//! board's report ([`qemu`]), an ELF32 section reader ([`elf`]) and
//! `budgets.toml` ([`budgets`]).
//!
//! # Examples
//!
//! ```no_run
//! use clap::Parser;
//! use host_sim::bench::{bench_main, BenchArgs};
//!
//! #[derive(Parser)]
//! struct Cli {
//!     #[command(flatten)]
//!     bench: BenchArgs,
//! }
//! let cli = Cli::parse_from(["bench", "--particles", "1000", "--detections", "40", "--json"]);
//! println!("{}", bench_main(&cli.bench).unwrap());
//! ```

use firmware::bench_scenario as scenario;

pub mod budgets;
pub mod elf;
mod error;
pub mod host;
pub mod qemu;

use clap::{Args, ValueEnum};
use std::path::PathBuf;

pub use budgets::{
    budget_table, compare_budgets, format_budgets, qemu_metrics, qemu_metrics_in, read_budgets,
    BudgetError, BudgetRow, Metrics, BUDGET_TOLERANCE,
};
pub use elf::{elf32_sections, elf_sizes, ElfError, ElfFormat, ElfSizes};
pub use error::BenchError;
pub use host::{host_memory, run_host, HostMemory, HostRun, Totals, HOST_CAPACITIES};
pub use qemu::{
    board_target_dir, build_board, build_m0_board, run_qemu_bench, run_qemu_bench_on, QemuCase,
    QemuReport, BENCH_BIN, BENCH_FIXED_BIN,
};
pub use scenario::{Sensing, LANDMARKS, WARMUP_STEPS};

/// Where the benchmark runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum BenchTarget {
    /// This machine, nanoseconds (wall clock).
    #[default]
    Host,
    /// The Cortex-M4F in QEMU, instructions (deterministic).
    Qemu,
    /// The Cortex-M0 build (thumbv6m, soft float) in QEMU, instructions
    /// (deterministic; run on mps2-an385 for its RAM).
    #[value(name = "qemu-m0")]
    QemuM0,
}

impl BenchTarget {
    /// The target's name.
    pub fn name(self) -> &'static str {
        match self {
            BenchTarget::Host => "host",
            BenchTarget::Qemu => "qemu",
            BenchTarget::QemuM0 => "qemu-m0",
        }
    }
}

/// What the benchmark's sensor reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum BenchCorrespondence {
    /// Landmark ids (the filter knows which landmark it measured).
    #[default]
    Known,
    /// Colours only: the filter associates by class.
    Class,
}

impl BenchCorrespondence {
    /// The name (`known` or `class`).
    pub fn name(self) -> &'static str {
        match self {
            BenchCorrespondence::Known => "known",
            BenchCorrespondence::Class => "class",
        }
    }
}

/// What the host measures.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum Workload {
    /// The fixed scenario: a converged filter tracking (the default).
    #[default]
    Tracking,
    /// A default `host-sim run random` from a global start, the filter
    /// alone timed (what a user's run costs).
    Run,
}

impl Workload {
    /// The name.
    pub fn name(self) -> &'static str {
        match self {
            Workload::Tracking => "tracking",
            Workload::Run => "run",
        }
    }
}

/// The firmware's math backend.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MathBackend {
    /// `libm` (the default; the same bits on every target).
    Libm,
    /// `micromath`'s fast approximations (the `micromath` feature).
    Micromath,
}

impl MathBackend {
    /// The backend's name.
    pub fn name(self) -> &'static str {
        match self {
            MathBackend::Libm => "libm",
            MathBackend::Micromath => "micromath",
        }
    }

    pub(crate) fn parse(s: &str) -> Option<MathBackend> {
        match s {
            "libm" => Some(MathBackend::Libm),
            "micromath" => Some(MathBackend::Micromath),
            _ => None,
        }
    }
}

/// The backend the firmware linked into this binary computes with, found
/// by comparing its results with `libm`'s bit for bit (so it is right
/// however the firmware's feature was switched on).
pub fn host_math() -> MathBackend {
    let libm_bits = [
        firmware::math::sin(0.7).to_bits() == libm::sinf(0.7).to_bits(),
        firmware::math::atan2(0.3, -1.1).to_bits() == libm::atan2f(0.3, -1.1).to_bits(),
        firmware::math::exp(-2.3).to_bits() == libm::expf(-2.3).to_bits(),
        firmware::math::ln(5.5).to_bits() == libm::logf(5.5).to_bits(),
    ];
    if libm_bits.iter().all(|&same| same) {
        MathBackend::Libm
    } else {
        MathBackend::Micromath
    }
}

/// Measure what one filter step costs per particle (see the module docs).
///
/// Examples: `host-sim bench --particles 10000 --detections 40`;
/// `host-sim bench --target qemu --particles 1000 --detections 40 --json`.
#[derive(Args, Clone, Debug)]
pub struct BenchArgs {
    /// Particles (host: at most 1048576; qemu: one of the compiled-in cases).
    #[arg(long, default_value_t = 1000)]
    pub particles: u32,
    /// Detections a step, known landmark ids (at most 40).
    #[arg(long, default_value_t = 40)]
    pub detections: u32,
    /// Measured steps, after the warm-up (host only) [default: enough for 1 s].
    #[arg(long)]
    pub steps: Option<u32>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Host: run the whole measurement this many times (each from a fresh
    /// filter) and report the fastest, the run least disturbed by the rest
    /// of the machine; every run's figure is printed too.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub repeat: u32,
    /// Where to run.
    #[arg(long, value_enum, default_value = "host")]
    pub target: BenchTarget,
    /// The firmware's math backend [default: host: this build's; qemu: libm].
    #[arg(long, value_enum)]
    pub math: Option<MathBackend>,
    /// The filter's arithmetic: float, or fixed (the M0 board's
    /// `bench-fixed`: --target qemu-m0 only).
    #[arg(long, value_enum, default_value = "float")]
    pub arith: crate::sim::Arith,
    /// A prebuilt board `bench` ELF for --target qemu [default: build it].
    #[arg(long, value_name = "ELF")]
    pub firmware: Option<PathBuf>,
    /// What the sensor reports: landmark ids, or colours only.
    #[arg(long, value_enum, default_value = "known")]
    pub correspondence: BenchCorrespondence,
    /// Colours only: probability a detection is reported as another colour
    /// (the filter is told the same).
    #[arg(long, default_value_t = 0.0)]
    pub class_confusion: f32,
    /// The sensor's (and the filter's) field of view, degrees (host only).
    #[arg(long, default_value_t = 360.0)]
    pub fov_deg: f32,
    /// What to measure (host only): the tracking scenario, or a default
    /// run from a global start (the filter alone).
    #[arg(long, value_enum, default_value = "tracking")]
    pub workload: Workload,
}

impl BenchArgs {
    /// The scenario's sensing these arguments ask for.
    pub fn sensing(&self) -> Result<scenario::Sensing, BenchError> {
        let c = self.class_confusion;
        if !(c.is_finite() && (0.0..1.0).contains(&c)) {
            return Err(BenchError::BadClassConfusion(c));
        }
        if c > 0.0 && self.correspondence == BenchCorrespondence::Known {
            return Err(BenchError::ConfusionWithKnownIds);
        }
        let fov = self.fov_deg;
        if !(fov.is_finite() && fov > 0.0 && fov <= 360.0) {
            return Err(BenchError::BadFov(fov));
        }
        Ok(scenario::Sensing {
            class_only: self.correspondence == BenchCorrespondence::Class,
            class_confusion: c,
            fov_half_rad: (fov.to_radians() * 0.5).min(firmware::math::PI),
        })
    }
}

/// Runs `host-sim bench`; the text or JSON to print.
pub fn bench_main(args: &BenchArgs) -> Result<String, BenchError> {
    if args.detections as usize > LANDMARKS {
        return Err(BenchError::TooManyDetections(args.detections));
    }
    if args.particles == 0 {
        return Err(BenchError::NoParticles);
    }
    args.sensing()?;
    if args.arith != crate::sim::Arith::Float && args.target != BenchTarget::QemuM0 {
        return Err(BenchError::FixedOnM0Only);
    }
    match args.target {
        BenchTarget::Host => host::bench_host(args),
        BenchTarget::Qemu | BenchTarget::QemuM0 => qemu::bench_qemu(args),
    }
}
