//! Why `host-sim bench` could not measure: one enum for the command, lower
//! layers' errors wrapped ([`QemuError`], [`ElfError`], the filter's).

use super::elf::ElfError;
use super::{MathBackend, LANDMARKS};
use crate::qemu::QemuError;
use firmware::filter::FilterError;
use std::fmt;
use std::io;
use std::path::PathBuf;
use std::process::ExitStatus;

/// A benchmark that could not be run.
#[derive(Debug)]
#[non_exhaustive]
pub enum BenchError {
    /// `--detections` exceeds the scenario's landmarks.
    TooManyDetections(u32),
    /// `--particles 0`.
    NoParticles,
    /// `--particles` exceeds the largest host capacity.
    TooManyParticles {
        /// What was asked for.
        asked: usize,
        /// The largest capacity.
        max: usize,
    },
    /// `--math` names another backend than this binary's firmware uses.
    HostMath {
        /// The linked firmware's backend.
        built: MathBackend,
        /// The one asked for.
        asked: MathBackend,
    },
    /// `--firmware` with `--target host`.
    FirmwareOnHost,
    /// `--steps` with `--target qemu`.
    StepsOnQemu,
    /// The measuring thread could not be started.
    Thread(io::Error),
    /// The measuring thread panicked.
    Panicked,
    /// The scenario's filter refused its set-up.
    Scenario(FilterError),
    /// The result could not be serialised.
    Json(serde_json::Error),
    /// QEMU could not build, boot or wait for the board.
    Qemu(QemuError),
    /// The bench binary's stdout could not be read.
    Stdout(io::Error),
    /// The bench binary exited with a failure.
    BenchFailed {
        /// Its exit status.
        status: ExitStatus,
        /// What QEMU wrote on stderr.
        stderr: String,
        /// What the binary printed.
        stdout: String,
    },
    /// The bench binary did not finish in time.
    Timeout {
        /// Seconds waited.
        seconds: u64,
        /// What it printed so far.
        stdout: String,
    },
    /// A line of the bench binary's output lacks a field or holds a bad one.
    BadLine {
        /// The field.
        field: String,
        /// The line.
        line: String,
    },
    /// The bench binary's output ended before its report did.
    Incomplete(String),
    /// The bench ELF was built with another math backend than asked for.
    WrongMath {
        /// The ELF.
        elf: PathBuf,
        /// Its backend.
        built: MathBackend,
        /// The one asked for.
        asked: MathBackend,
    },
    /// No compiled-in QEMU case has these parameters.
    NoCase {
        /// The case asked for (`particles x detections`, its sensing).
        asked: String,
        /// The cases there are, in the same form.
        available: Vec<String>,
    },
    /// `--class-confusion` outside `[0, 1)`.
    BadClassConfusion(f32),
    /// `--class-confusion` above 0 with known ids.
    ConfusionWithKnownIds,
    /// `--fov-deg` outside `(0, 360]`.
    BadFov(f32),
    /// `--workload run` or `--fov-deg` with `--target qemu` (the board runs
    /// its compiled-in tracking cases, all round).
    QemuTrackingOnly,
    /// `--arith fixed` without `--target qemu-m0` (the fixed-point bench is
    /// the M0 board's `bench-fixed`).
    FixedOnM0Only,
    /// The `run` workload's simulation failed.
    Run(crate::sim::SimError),
    /// An ELF could not be read.
    Elf(ElfError),
}

impl fmt::Display for BenchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BenchError::TooManyDetections(d) => {
                write!(
                    f,
                    "--detections {d} exceeds the scenario's {LANDMARKS} landmarks"
                )
            }
            BenchError::NoParticles => f.write_str("--particles must be at least 1"),
            BenchError::TooManyParticles { asked, max } => {
                write!(f, "--particles {asked} exceeds the largest capacity {max}")
            }
            BenchError::HostMath { built, asked } => write!(
                f,
                "this host-sim's firmware computes with {} but --math {} was asked for: \
                 host-sim cannot switch the firmware's math at run time; run \
                 `cargo run --release -p host-sim{} -- bench ...`",
                built.name(),
                asked.name(),
                match asked {
                    MathBackend::Micromath => " --features micromath",
                    MathBackend::Libm => "",
                }
            ),
            BenchError::FirmwareOnHost => f.write_str("--firmware is for --target qemu"),
            BenchError::StepsOnQemu => f.write_str(
                "--steps is for --target host: the QEMU cases have compiled-in step \
                 counts (firmware/boards/qemu-mps2-an386/src/bin/bench.rs)",
            ),
            BenchError::Thread(e) => write!(f, "spawning the bench thread: {e}"),
            BenchError::Panicked => f.write_str("the bench thread panicked"),
            BenchError::Scenario(e) => write!(f, "the bench scenario's filter: {e}"),
            BenchError::Json(e) => write!(f, "serialising the result: {e}"),
            BenchError::Qemu(e) => write!(f, "{e}"),
            BenchError::Stdout(e) => write!(f, "reading the bench binary's stdout: {e}"),
            BenchError::BenchFailed {
                status,
                stderr,
                stdout,
            } => write!(
                f,
                "the bench binary failed ({status}); stderr:\n{stderr}\nstdout:\n{stdout}"
            ),
            BenchError::Timeout { seconds, stdout } => write!(
                f,
                "the bench binary did not finish in {seconds} s; stdout so far:\n{stdout}"
            ),
            BenchError::BadLine { field, line } => {
                write!(f, "bench output: no valid `{field}` in `{line}`")
            }
            BenchError::Incomplete(stdout) => {
                write!(f, "the bench binary's output is incomplete:\n{stdout}")
            }
            BenchError::WrongMath { elf, built, asked } => write!(
                f,
                "{} was built with {} math, not {}",
                elf.display(),
                built.name(),
                asked.name()
            ),
            BenchError::NoCase { asked, available } => write!(
                f,
                "no compiled-in QEMU case {asked} (cases: {})",
                available.join(", ")
            ),
            BenchError::BadClassConfusion(p) => {
                write!(f, "--class-confusion must be in [0, 1), not {p}")
            }
            BenchError::ConfusionWithKnownIds => {
                f.write_str("--class-confusion needs --correspondence class")
            }
            BenchError::BadFov(d) => write!(f, "--fov-deg must be in (0, 360], not {d}"),
            BenchError::QemuTrackingOnly => f.write_str(
                "--target qemu runs the board's compiled-in tracking cases, all round: \
                 no --workload run, no --fov-deg",
            ),
            BenchError::FixedOnM0Only => f.write_str(
                "--arith fixed benches the M0 board's bench-fixed: --target qemu-m0 only",
            ),
            BenchError::Run(e) => write!(f, "the run workload: {e}"),
            BenchError::Elf(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for BenchError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            BenchError::Thread(e) | BenchError::Stdout(e) => Some(e),
            BenchError::Json(e) => Some(e),
            BenchError::Qemu(e) => Some(e),
            BenchError::Elf(e) => Some(e),
            BenchError::Run(e) => Some(e),
            _ => None,
        }
    }
}

impl From<QemuError> for BenchError {
    fn from(e: QemuError) -> Self {
        BenchError::Qemu(e)
    }
}

impl From<ElfError> for BenchError {
    fn from(e: ElfError) -> Self {
        BenchError::Elf(e)
    }
}

impl From<serde_json::Error> for BenchError {
    fn from(e: serde_json::Error) -> Self {
        BenchError::Json(e)
    }
}
