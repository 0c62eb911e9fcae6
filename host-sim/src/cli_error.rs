//! Why a `host-sim` command failed: one enum for the command line, each
//! lower layer's error wrapped; `Display` is the one line `main` prints.

use host_sim::bench::BenchError;
use host_sim::config::ConfigError;
use host_sim::dataset::DatasetError;
use host_sim::eval::EvalError;
use host_sim::link::LinkFaultsError;
use host_sim::mcap_export::McapExportError;
use host_sim::output::OutputError;
use host_sim::pick::PickError;
use host_sim::plots::PlotError;
use host_sim::sim::SimError;
use std::fmt;
use std::path::PathBuf;

/// A command that failed.
#[derive(Debug)]
pub enum CliError {
    /// The configuration is invalid.
    Config(ConfigError),
    /// `--link-faults` does not parse.
    Faults(LinkFaultsError),
    /// `--link-faults` with `--target direct`.
    FaultsNeedLink,
    /// `--firmware` names no file.
    NoFirmware(PathBuf),
    /// The run failed.
    Sim(SimError),
    /// The outputs could not be written.
    Write {
        /// The output directory.
        dir: PathBuf,
        /// Why.
        source: OutputError,
    },
    /// The dataset could not be read.
    Dataset(DatasetError),
    /// A replay wrote another trace than the original run.
    ReplayDiffers {
        /// The original trace.
        original: PathBuf,
        /// The first line that differs (1-based).
        line: usize,
    },
    /// `host-sim eval` or `host-sim readme` failed.
    Eval(EvalError),
    /// `host-sim bench` failed.
    Bench(BenchError),
    /// `host-sim pick` failed.
    Pick(PickError),
    /// `host-sim wheel-step`'s figure could not be written.
    Plot(PlotError),
    /// `host-sim wheel-step`: a response did not settle, or a bad value.
    WheelStep(&'static str),
    /// `--mcap FILE` could not be written.
    Mcap {
        /// The file.
        file: PathBuf,
        /// Why.
        source: McapExportError,
    },
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Config(e) => write!(f, "{e}"),
            CliError::Faults(e) => write!(f, "{e}"),
            CliError::FaultsNeedLink => {
                f.write_str("--link-faults needs a link: use --target sil or qemu")
            }
            CliError::NoFirmware(p) => write!(f, "--firmware {}: no such file", p.display()),
            CliError::Sim(e) => write!(f, "{e}"),
            CliError::Write { dir, source } => {
                write!(f, "cannot write outputs to {}: {source}", dir.display())
            }
            CliError::Dataset(e) => write!(f, "{e}"),
            CliError::ReplayDiffers { original, line } => write!(
                f,
                "replay trace differs from {} at line {line}",
                original.display()
            ),
            CliError::Eval(e) => write!(f, "{e}"),
            CliError::Bench(e) => write!(f, "{e}"),
            CliError::Pick(e) => write!(f, "{e}"),
            CliError::Plot(e) => write!(f, "{e}"),
            CliError::WheelStep(why) => write!(f, "wheel-step: {why}"),
            CliError::Mcap { file, source } => {
                write!(f, "cannot write {}: {source}", file.display())
            }
        }
    }
}

impl std::error::Error for CliError {}

macro_rules! wrap {
    ($($variant:ident($ty:ty)),* $(,)?) => {
        $(impl From<$ty> for CliError {
            fn from(e: $ty) -> Self {
                CliError::$variant(e)
            }
        })*
    };
}

wrap!(
    Config(ConfigError),
    Faults(LinkFaultsError),
    Sim(SimError),
    Dataset(DatasetError),
    Eval(EvalError),
    Bench(BenchError),
    Pick(PickError),
    Plot(PlotError),
);
