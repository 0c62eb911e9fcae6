//! Why a run could not be carried out: one enum over the layers a run
//! crosses (the simulator's configuration, the firmware's set-up and step,
//! the link, QEMU).

use crate::link::LinkError;
use std::fmt;

/// A run that could not be carried out.
#[derive(Debug)]
#[non_exhaustive]
pub enum SimError {
    /// The simulator's configuration is invalid.
    Config(crate::config::ConfigError),
    /// The firmware's driver refused the plan.
    Plan(firmware::driver::DriverError),
    /// The firmware refused the configuration.
    App(firmware::app::ConfigError),
    /// More particles than the firmware holds.
    TooManyParticles {
        /// Asked for.
        asked: u32,
        /// The firmware's capacity.
        capacity: u32,
    },
    /// More detections a step (`--max-detections`) than the firmware takes.
    TooManyDetections {
        /// Asked for.
        asked: u32,
        /// The firmware's capacity (its `Hello`'s `max_detections`).
        capacity: u16,
    },
    /// More landmarks than the firmware holds.
    TooManyLandmarks {
        /// Asked for.
        asked: usize,
        /// The firmware's capacity.
        capacity: u16,
    },
    /// A firmware step failed.
    Step {
        /// The step.
        seq: u32,
        /// Why.
        error: firmware::app::StepError<firmware::hal::ErrorKind, firmware::hal::ErrorKind>,
    },
    /// A step was asked for before the firmware was started.
    NotStarted,
    /// The firmware's filter computes in another arithmetic than the run
    /// asked for (its `Hello` says which).
    ArithMismatch {
        /// The arithmetic asked for (`--arith`).
        asked: &'static str,
        /// The firmware's.
        firmware: &'static str,
    },
    /// A replayed step gave no output where the original run got one.
    ReplayDiverged(u32),
    /// The simulation thread could not be started.
    Thread(std::io::Error),
    /// The simulation thread panicked.
    Panicked,
    /// The link to the firmware failed.
    Link(LinkError),
    /// QEMU could not be built or started.
    Qemu(crate::qemu::QemuError),
    /// The serial port could not be opened.
    Serial(crate::link::SerialError),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const REFUSED: &str = "configuration refused";
        const FAILED: &str = "firmware step failed";
        match self {
            SimError::Config(e) => write!(f, "{REFUSED}: {e}"),
            SimError::Plan(e) => write!(f, "{REFUSED}: {e}"),
            SimError::App(e) => write!(f, "{REFUSED}: {e}"),
            SimError::TooManyParticles { asked, capacity } => write!(
                f,
                "{REFUSED}: --particles {asked} exceeds the firmware's capacity of {capacity}"
            ),
            SimError::TooManyDetections { asked, capacity } => write!(
                f,
                "{REFUSED}: --max-detections {asked} exceeds the firmware's capacity of \
                 {capacity} detections a step (run with --max-detections {capacity})"
            ),
            SimError::TooManyLandmarks { asked, capacity } => write!(
                f,
                "{REFUSED}: {asked} landmarks exceed the firmware's capacity of {capacity}"
            ),
            SimError::Link(e @ (LinkError::Refused { .. } | LinkError::Version(_))) => {
                write!(f, "{REFUSED}: {e}")
            }
            SimError::Step { seq, error } => write!(f, "{FAILED}: step {seq}: {error:?}"),
            SimError::NotStarted => write!(f, "{FAILED}: not started"),
            SimError::ArithMismatch { asked, firmware } => write!(
                f,
                "{REFUSED}: --arith {asked} asked for, but the firmware computes in {firmware} \
                 (its hello says so; run with --arith {firmware}, or a firmware built in {asked})"
            ),
            SimError::ReplayDiverged(seq) => write!(
                f,
                "{FAILED}: step {seq}: the original run got an output, the replay none"
            ),
            SimError::Thread(e) => {
                write!(f, "{FAILED}: cannot start the simulation thread: {e}")
            }
            SimError::Panicked => write!(f, "{FAILED}: the simulation thread panicked"),
            SimError::Link(e) => write!(f, "{e}"),
            SimError::Qemu(e) => write!(f, "{e}"),
            SimError::Serial(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for SimError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SimError::Config(e) => Some(e),
            SimError::Thread(e) => Some(e),
            SimError::Link(e) => Some(e),
            SimError::Qemu(e) => Some(e),
            SimError::Serial(e) => Some(e),
            _ => None,
        }
    }
}

impl From<LinkError> for SimError {
    fn from(e: LinkError) -> Self {
        SimError::Link(e)
    }
}
