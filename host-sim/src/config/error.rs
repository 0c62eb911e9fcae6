//! Why a configuration was refused: one enum, one line of `Display` a
//! variant, naming the flag or key at fault. The firmware's own validation
//! errors are wrapped, not stringified.

use super::{MAX_DETECTIONS, MAX_LANDMARKS, MAX_PARTICLES, MAX_PLAN};
use firmware::driver::DriverError;
use firmware::filter::FilterError;
use firmware::model::ModelError;
use std::fmt;
use std::io;
use std::path::PathBuf;

/// A configuration problem.
#[derive(Debug)]
#[non_exhaustive]
pub enum ConfigError {
    /// A config file could not be read.
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// A config file, or text, is not a valid configuration.
    Toml {
        /// The file, if it came from one.
        path: Option<PathBuf>,
        /// Why (boxed: TOML's error is large).
        source: Box<toml::de::Error>,
    },
    /// A list argument names a file that could not be read.
    ReadList {
        /// The file.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// A list of waypoints or command segments is malformed.
    List(ListError),
    /// A count that must be at least 1 is 0.
    Zero {
        /// The flag.
        key: &'static str,
        /// What follows "must be at least 1" (may be empty).
        why: &'static str,
    },
    /// More particles than the simulator holds.
    TooManyParticles(u32),
    /// More landmarks than a map holds.
    TooManyLandmarks(u32),
    /// A sensor detection capacity outside 1 to [`MAX_DETECTIONS`].
    MaxDetections(u32),
    /// More waypoints than a plan holds.
    TooManyWaypoints(usize),
    /// More command segments than a plan holds.
    TooManySegments(usize),
    /// A number outside its range.
    OutOfRange {
        /// The flag or key.
        key: &'static str,
        /// What it must be ("in (0, 360]").
        expected: &'static str,
        /// What it is.
        got: f32,
    },
    /// The kidnapping is not at a step of the run.
    KidnapOutside {
        /// The step asked for.
        at: u32,
        /// The run's steps.
        steps: u32,
    },
    /// The start pose is not finite.
    StartNotFinite,
    /// The start position lies outside the map.
    StartOutside {
        /// x, metres.
        x: f32,
        /// y, metres.
        y: f32,
        /// The map's half-width, metres.
        half: f32,
    },
    /// `[robot]` is invalid.
    Robot(ModelError),
    /// `[driver]` is invalid.
    Driver(DriverError),
    /// `[filter]` is invalid.
    Filter(FilterError),
    /// Chosen mode without waypoints.
    NoWaypoints,
    /// Specific mode without command segments.
    NoCommands,
    /// A waypoint (1-based) is not finite.
    WaypointNotFinite(usize),
    /// A waypoint (1-based) lies outside the map.
    WaypointOutside {
        /// Its 1-based index.
        index: usize,
        /// x, metres.
        x: f32,
        /// y, metres.
        y: f32,
        /// The map's half-width, metres.
        half: f32,
    },
    /// A command segment (1-based) is not finite.
    SegmentNotFinite(usize),
    /// A command segment (1-based) has a negative duration.
    NegativeDuration {
        /// Its 1-based index.
        index: usize,
        /// The duration, seconds.
        t: f32,
    },
    /// The command segments last no time at all.
    NoDuration,
}

/// Which list a [`ListError`] is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ListKind {
    /// `--waypoints`: `x,y` pairs.
    Waypoints,
    /// `--commands`: `speed,turn_rate,duration` triples.
    Commands,
}

impl ListKind {
    /// What one item is called.
    pub fn item(self) -> &'static str {
        match self {
            ListKind::Waypoints => "waypoint",
            ListKind::Commands => "command segment",
        }
    }

    /// The shape of one item.
    pub fn shape(self) -> &'static str {
        match self {
            ListKind::Waypoints => "x,y",
            ListKind::Commands => "speed,turn_rate,duration",
        }
    }

    /// Numbers per item.
    pub fn arity(self) -> usize {
        match self {
            ListKind::Waypoints => 2,
            ListKind::Commands => 3,
        }
    }
}

/// A malformed list argument.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ListError {
    /// An item has the wrong number of fields.
    Shape {
        /// The list.
        kind: ListKind,
        /// The item's 1-based index.
        index: usize,
        /// The item.
        item: String,
    },
    /// A field is not a number.
    NotANumber {
        /// The list.
        kind: ListKind,
        /// The item's 1-based index.
        index: usize,
        /// The item.
        item: String,
        /// The field.
        field: String,
    },
    /// A field is not finite.
    NotFinite {
        /// The list.
        kind: ListKind,
        /// The item's 1-based index.
        index: usize,
        /// The item.
        item: String,
        /// The field.
        field: String,
    },
    /// The list is empty.
    Empty(ListKind),
}

impl fmt::Display for ListError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ListError::Shape { kind, index, item } => write!(
                f,
                "{} {index} `{item}` should be `{}` ({} numbers)",
                kind.item(),
                kind.shape(),
                kind.arity()
            ),
            ListError::NotANumber {
                kind,
                index,
                item,
                field,
            } => write!(
                f,
                "{} {index} `{item}`: `{field}` is not a number",
                kind.item()
            ),
            ListError::NotFinite {
                kind,
                index,
                item,
                field,
            } => write!(
                f,
                "{} {index} `{item}`: `{field}` is not finite",
                kind.item()
            ),
            ListError::Empty(kind) => write!(
                f,
                "no {}s given (expected `{};{};...`)",
                kind.item(),
                kind.shape(),
                kind.shape()
            ),
        }
    }
}

impl std::error::Error for ListError {}

/// TOML's message on one line.
fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::Read { path, source } => {
                write!(f, "cannot read config {}: {source}", path.display())
            }
            ConfigError::Toml { path, source } => {
                if let Some(p) = path {
                    write!(f, "{}: ", p.display())?;
                }
                f.write_str(&one_line(&source.to_string()))
            }
            ConfigError::ReadList { path, source } => write!(
                f,
                "cannot read {}: {source} (a list argument is a file, or numbers such as \"10,0;10,10\")",
                path.display()
            ),
            ConfigError::List(e) => write!(f, "{e}"),
            ConfigError::Zero { key, why } => write!(f, "{key} must be at least 1{why}"),
            ConfigError::TooManyParticles(n) => write!(
                f,
                "--particles {n} exceeds the simulator's capacity of {MAX_PARTICLES}"
            ),
            ConfigError::TooManyLandmarks(n) => write!(
                f,
                "--landmarks {n} exceeds the map capacity of {MAX_LANDMARKS}"
            ),
            ConfigError::MaxDetections(n) => write!(
                f,
                "--max-detections {n} must be in 1 to {MAX_DETECTIONS} (the most detections \
                 a step carries)"
            ),
            ConfigError::TooManyWaypoints(n) => {
                write!(f, "{n} waypoints exceed the plan capacity of {MAX_PLAN}")
            }
            ConfigError::TooManySegments(n) => write!(
                f,
                "{n} command segments exceed the plan capacity of {MAX_PLAN}"
            ),
            ConfigError::OutOfRange { key, expected, got } => {
                write!(f, "{key} must be {expected}, got {got}")
            }
            ConfigError::KidnapOutside { at, steps } => write!(
                f,
                "--kidnap-at {at} must be a step of the run (1 to {steps})"
            ),
            ConfigError::StartNotFinite => f.write_str("start pose must be finite"),
            ConfigError::StartOutside { x, y, half } => {
                write!(f, "start ({x}, {y}) lies outside the map ±{half} m")
            }
            ConfigError::Robot(e) => write!(f, "[robot]: {e}"),
            ConfigError::Driver(e) => write!(f, "[driver]: {e}"),
            ConfigError::Filter(e) => write!(f, "[filter]: {e}"),
            ConfigError::NoWaypoints => {
                f.write_str("chosen mode needs --waypoints \"x,y;x,y;...\" or a file")
            }
            ConfigError::NoCommands => {
                f.write_str("specific mode needs --commands \"v,w,t;...\" or a file")
            }
            ConfigError::WaypointNotFinite(i) => write!(f, "waypoint {i} is not finite"),
            ConfigError::WaypointOutside { index, x, y, half } => write!(
                f,
                "waypoint {index} ({x}, {y}) lies outside the map ±{half} m"
            ),
            ConfigError::SegmentNotFinite(i) => write!(f, "command segment {i} is not finite"),
            ConfigError::NegativeDuration { index, t } => {
                write!(f, "command segment {index} has a negative duration {t} s")
            }
            ConfigError::NoDuration => f.write_str("the command segments last no time at all"),
        }
    }
}

impl std::error::Error for ConfigError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ConfigError::Read { source, .. } | ConfigError::ReadList { source, .. } => Some(source),
            ConfigError::Toml { source, .. } => Some(&**source),
            ConfigError::List(e) => Some(e),
            _ => None,
        }
    }
}

impl From<ListError> for ConfigError {
    fn from(e: ListError) -> Self {
        ConfigError::List(e)
    }
}
