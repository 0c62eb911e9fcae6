//! Recorded datasets: everything the firmware received during a run, and
//! the truth beside it, as JSON lines (`dataset.jsonl`).
//!
//! `host-sim replay DIR` feeds a dataset back through the filter without
//! the world and writes the same `trace.csv` as the original run. The format
//! is plain enough for any other program to read; `docs/DATASET.md`
//! describes it line by line. Every float is an `f32` of the run, written
//! as the `f64` of the same value, so it reads back bit for bit.

use crate::config::{ConfigError, SimConfig};
use firmware::hal::Detection;
use firmware::map::{Bounds, Class, Landmark};
use firmware::model::Pose;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::io::{self, BufRead, Write};
use std::path::{Path, PathBuf};

/// The format's name, in the header.
pub const FORMAT: &str = "bearing-pf-dataset";
/// The format's version, in the header.
pub const VERSION: u32 = 1;

/// One line of a dataset.
// The header is large and rare, steps small and many; a line lives only
// while it is read or written, so boxing would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Line {
    /// First line: what this is and the run's configuration.
    Header(Header),
    /// Second line: the map.
    Map(MapLine),
    /// One per step, in order.
    Step(StepLine),
}

/// The first line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// Where the firmware ran (`direct`, `sil` or `qemu`).
    pub target: String,
    /// The link faults injected (`drop=..,flip=..,dup=..`), empty if none.
    pub link_faults: String,
    /// The whole simulation configuration (the firmware's configuration and
    /// plan follow from it exactly as in the run).
    pub config: SimConfig,
}

/// A landmark.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LandmarkLine {
    /// Id.
    pub id: u16,
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// `red`, `blue` or `cyan`.
    pub class: Class,
}

/// The map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapLine {
    /// `[min_x, max_x, min_y, max_y]`, metres.
    pub bounds: [f64; 4],
    /// The landmarks.
    pub landmarks: Vec<LandmarkLine>,
}

/// A detection as the firmware received it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectionLine {
    /// Bearing relative to the heading, radians.
    pub bearing_rad: f64,
    /// Reported class.
    pub class: Class,
    /// Reported landmark id, or null.
    pub id: Option<u16>,
}

fn one_try() -> u32 {
    1
}

/// One step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepLine {
    /// Step number (the protocol's `seq`), from 1.
    pub seq: u32,
    /// Time at the end of the step, seconds.
    pub t_s: f64,
    /// Control period, seconds.
    pub dt_s: f64,
    /// Cumulative left encoder count.
    pub left_ticks: i32,
    /// Cumulative right encoder count.
    pub right_ticks: i32,
    /// The sensor's error code this step, or null.
    pub sensor_error: Option<u8>,
    /// The detections.
    pub detections: Vec<DetectionLine>,
    /// Whether the step's input reached the firmware (it stepped on it).
    pub delivered: bool,
    /// Whether the step's output reached the host.
    pub answered: bool,
    /// How many times the host sent the step (more than 1: its input or
    /// answer was lost or damaged and the step was retransmitted; the
    /// firmware stepped once). Absent in older files: 1.
    #[serde(default = "one_try")]
    pub tries: u32,
    /// The true pose `[x, y, θ]` at the time of the readings.
    pub truth: [f64; 3],
}

impl StepLine {
    /// The detections as the core's type.
    pub fn core_detections(&self) -> Vec<Detection> {
        self.detections
            .iter()
            .map(|d| Detection {
                bearing_rad: d.bearing_rad as f32,
                class: d.class,
                landmark_id: d.id,
            })
            .collect()
    }

    /// The true pose.
    pub fn truth(&self) -> Pose {
        Pose {
            x: self.truth[0] as f32,
            y: self.truth[1] as f32,
            theta: self.truth[2] as f32,
        }
    }
}

impl MapLine {
    /// The map of a run.
    pub fn new(bounds: &Bounds, landmarks: &[Landmark]) -> Self {
        MapLine {
            bounds: [bounds.min_x, bounds.max_x, bounds.min_y, bounds.max_y].map(f64::from),
            landmarks: landmarks
                .iter()
                .map(|l| LandmarkLine {
                    id: l.id,
                    x: f64::from(l.x),
                    y: f64::from(l.y),
                    class: l.class,
                })
                .collect(),
        }
    }

    /// The bounds.
    pub fn core_bounds(&self) -> Bounds {
        Bounds {
            min_x: self.bounds[0] as f32,
            max_x: self.bounds[1] as f32,
            min_y: self.bounds[2] as f32,
            max_y: self.bounds[3] as f32,
        }
    }

    /// The landmarks.
    pub fn core_landmarks(&self) -> Vec<Landmark> {
        self.landmarks
            .iter()
            .map(|l| Landmark::new(l.id, l.x as f32, l.y as f32, l.class))
            .collect()
    }
}

/// A whole dataset in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// The header.
    pub header: Header,
    /// The map.
    pub map: MapLine,
    /// The steps.
    pub steps: Vec<StepLine>,
}

impl Dataset {
    /// Writes the dataset as JSON lines.
    pub fn write(&self, path: &Path) -> io::Result<()> {
        fn line(w: &mut impl Write, l: &Line) -> io::Result<()> {
            serde_json::to_writer(&mut *w, l).map_err(io::Error::other)?;
            w.write_all(b"\n")
        }
        let mut w = io::BufWriter::new(std::fs::File::create(path)?);
        line(&mut w, &Line::Header(self.header.clone()))?;
        line(&mut w, &Line::Map(self.map.clone()))?;
        for s in &self.steps {
            line(&mut w, &Line::Step(s.clone()))?;
        }
        w.flush()
    }

    /// Reads a dataset, naming the line of the first problem.
    pub fn read(path: &Path) -> Result<Self, DatasetError> {
        let fail = |line: usize, problem: Problem| DatasetError::Line {
            path: path.to_path_buf(),
            line,
            problem,
        };
        let file = std::fs::File::open(path).map_err(|source| DatasetError::Open {
            path: path.to_path_buf(),
            source,
        })?;
        let mut header = None;
        let mut map = None;
        let mut steps = Vec::new();
        for (i, line) in io::BufReader::new(file).lines().enumerate() {
            let n = i + 1;
            let line = line.map_err(|e| fail(n, Problem::Io(e)))?;
            if line.trim().is_empty() {
                continue;
            }
            let parsed: Line =
                serde_json::from_str(&line).map_err(|e| fail(n, Problem::Json(e)))?;
            match parsed {
                Line::Header(h) if n == 1 => {
                    if h.format != FORMAT || h.version != VERSION {
                        return Err(fail(
                            1,
                            Problem::Format {
                                format: h.format,
                                version: h.version,
                            },
                        ));
                    }
                    h.config
                        .validate()
                        .map_err(|e| fail(1, Problem::Config(e)))?;
                    header = Some(h);
                }
                Line::Map(m) if header.is_some() && map.is_none() => map = Some(m),
                Line::Step(s) if map.is_some() => {
                    let expected = steps.len() as u32 + 1;
                    if s.seq != expected {
                        return Err(fail(
                            n,
                            Problem::Seq {
                                got: s.seq,
                                expected,
                            },
                        ));
                    }
                    steps.push(s);
                }
                _ => return Err(fail(n, Problem::Order)),
            }
        }
        match (header, map) {
            (Some(header), Some(map)) => Ok(Dataset { header, map, steps }),
            _ => Err(DatasetError::Incomplete(path.to_path_buf())),
        }
    }
}

/// A dataset file that could not be read.
#[derive(Debug)]
#[non_exhaustive]
pub enum DatasetError {
    /// The file could not be opened.
    Open {
        /// The file.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// A line is wrong.
    Line {
        /// The file.
        path: PathBuf,
        /// The 1-based line.
        line: usize,
        /// What is wrong with it.
        problem: Problem,
    },
    /// The file ends before its header and map.
    Incomplete(PathBuf),
}

/// What is wrong with one line of a dataset.
#[derive(Debug)]
#[non_exhaustive]
pub enum Problem {
    /// It could not be read.
    Io(io::Error),
    /// It is not JSON of a dataset line.
    Json(serde_json::Error),
    /// The header names another format or version.
    Format {
        /// Its format.
        format: String,
        /// Its version.
        version: u32,
    },
    /// The header's configuration is invalid.
    Config(ConfigError),
    /// A step is out of sequence.
    Seq {
        /// Its `seq`.
        got: u32,
        /// The one expected.
        expected: u32,
    },
    /// The lines are not the header, the map, then steps.
    Order,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::Io(e) => write!(f, "{e}"),
            Problem::Json(e) => write!(f, "{e}"),
            Problem::Format { format, version } => write!(
                f,
                "not a {FORMAT} version {VERSION} file ({format} version {version})"
            ),
            Problem::Config(e) => write!(f, "{e}"),
            Problem::Seq { got, expected } => {
                write!(f, "step seq {got} where {expected} was expected")
            }
            Problem::Order => f.write_str("lines must be the header, the map, then steps"),
        }
    }
}

impl fmt::Display for DatasetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DatasetError::Open { path, source } => {
                write!(f, "cannot open {}: {source}", path.display())
            }
            DatasetError::Line {
                path,
                line,
                problem,
            } => write!(f, "{}:{line}: {problem}", path.display()),
            DatasetError::Incomplete(path) => write!(f, "{}: no header and map", path.display()),
        }
    }
}

impl std::error::Error for DatasetError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            DatasetError::Open { source, .. } => Some(source),
            DatasetError::Line {
                problem: Problem::Io(e),
                ..
            } => Some(e),
            DatasetError::Line {
                problem: Problem::Json(e),
                ..
            } => Some(e),
            DatasetError::Line {
                problem: Problem::Config(e),
                ..
            } => Some(e),
            _ => None,
        }
    }
}
