//! A run: the simulated [`World`] against the firmware, on one of three
//! targets, recorded as a [`RunRecord`] and a [`Dataset`].
//!
//! - [`Target::Sil`] (the default): the firmware's HIL node linked
//!   in-process, behind an in-memory link that carries the same encoded
//!   frames as the real one; the only difference from `qemu` is the
//!   processor.
//! - [`Target::Qemu`]: the cross-compiled board firmware in QEMU, over its
//!   emulated UART.
//! - [`Target::QemuM0`]: the Cortex-M0 board firmware (soft float, 16 KB
//!   of RAM) in QEMU's microbit, over its emulated UART.
//! - [`Target::Serial`]: a board on a serial port (or QEMU's UART on a
//!   pseudo-terminal), the same frames as `qemu`.
//! - [`Target::Direct`]: the core's `App` called directly through the
//!   simulated hardware traits, no frames (for benchmarks, and as a
//!   cross-check that the link changes nothing).
//!
//! Each step the world produces what the hardware would read (cumulative
//! encoder counts, detections), the firmware runs one control step on them,
//! and the world applies the firmware's wheel set-points for `dt`. A step
//! whose output is lost on the link keeps the last set-points (the motors
//! hold them) and the last estimate in the trace.

use crate::config::{Mode, SimConfig, MAX_PARTICLES, MAX_PLAN};
use crate::dataset::{Dataset, DetectionLine, Header, MapLine, StepLine};
use crate::link::{
    Client, InProcess, LinkFaults, LinkReport, QemuTransport, SerialOptions, SerialTransport,
};
use crate::record::{DetectionRecord, RunRecord, StepRecord};
use crate::world::{stream_seed, World};
use firmware::app::{AppConfig, DriveMode, InitMode};
use firmware::driver::{Plan, RandomGoals};
use firmware::filter::Fixed;
use firmware::geometry::wrap;
use firmware::hal::{Detections, WheelSpeeds};
use firmware::hil::{detection, wire_detection};
use firmware::map::{Bounds, Landmark};
use firmware::model::Pose;
use hil_protocol::{StepInput, StepOutput};
use std::path::PathBuf;
use std::time::Instant;
use targets::{Direct, Firmware, Linked};

/// Landmark capacity of the simulator's firmware builds.
pub const LANDMARK_CAPACITY: usize = crate::config::MAX_LANDMARKS as usize;

mod error;
mod targets;

pub use error::SimError;

const DRIVER_STREAM: u64 = 0x6472_7600;
const FILTER_STREAM: u64 = 0x7066_0000;

/// Where the firmware runs.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum Target {
    /// The core called directly, no frames.
    Direct,
    /// The HIL node in-process, behind an in-memory link.
    #[default]
    Sil,
    /// The board firmware in QEMU; `None` builds it.
    Qemu(Option<PathBuf>),
    /// The Cortex-M0 board firmware (`qemu-microbit`) in QEMU's microbit;
    /// `None` builds it.
    QemuM0(Option<PathBuf>),
    /// A board on a serial port.
    Serial(SerialOptions),
}

impl Target {
    /// The target's name.
    pub fn name(&self) -> &'static str {
        match self {
            Target::Direct => "direct",
            Target::Sil => "sil",
            Target::Qemu(_) => "qemu",
            Target::QemuM0(_) => "qemu-m0",
            Target::Serial(_) => "serial",
        }
    }
}

/// The filter's arithmetic (`--arith`): `firmware::filter::Float` or
/// `firmware::filter::Fixed`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Arith {
    /// IEEE `f32` lanes (the default).
    #[default]
    Float,
    /// Fixed-point lanes, integer per-particle kernels (for cores without
    /// an FPU): `direct`, `sil` (the node in `Fixed`), `qemu-m0` (the M0
    /// board's fixed-point node); a board's `Hello` names its arithmetic
    /// and a mismatch is refused.
    Fixed,
}

impl Arith {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Arith::Float => "float",
            Arith::Fixed => "fixed",
        }
    }

    /// The wire's name for it (a firmware's `Hello`).
    pub fn wire(self) -> hil_protocol::Arithmetic {
        match self {
            Arith::Float => hil_protocol::Arithmetic::Float,
            Arith::Fixed => hil_protocol::Arithmetic::Fixed,
        }
    }
}

/// How to run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunOptions {
    /// Where the firmware runs.
    pub target: Target,
    /// Faults injected on the link (`sil` and `qemu` only).
    pub faults: Option<LinkFaults>,
    /// The filter's arithmetic (the firmware on a link must compute in it).
    pub arith: Arith,
}

/// Per-step hook for progress reporting.
pub type OnStep<'a> = &'a mut (dyn FnMut(u32, u32) + Send);

/// Everything a run produced.
#[derive(Clone, Debug)]
pub struct RunOutput {
    /// The record for the writers and the figures.
    pub record: RunRecord,
    /// What the firmware received, for replay.
    pub dataset: Dataset,
    /// Both ends' link counts (`sil` and `qemu`).
    pub link: Option<LinkReport>,
    /// Whether the plan finished (always true in random mode).
    pub plan_completed: bool,
    /// Wall time spent in the filter alone (predict, update, estimate)
    /// over the run, nanoseconds: on `direct`, where the core runs in this
    /// process (`None` elsewhere).
    pub filter_ns: Option<u64>,
}

/// The firmware configuration a simulation runs with.
pub fn app_config(cfg: &SimConfig) -> AppConfig {
    AppConfig {
        robot: cfg.robot,
        filter: cfg.filter_config(),
        driver: cfg.driver,
        particles: cfg.particles,
        init: InitMode::Global,
        start_pose: Pose::new(cfg.start[0], cfg.start[1], cfg.start[2]),
        seed: stream_seed(cfg.seed, FILTER_STREAM),
        guard_margin_m: cfg.guard_margin_m,
        ..AppConfig::default()
    }
}

/// The driver plan of a simulation.
pub fn plan(cfg: &SimConfig) -> Result<Plan<MAX_PLAN>, SimError> {
    let p = match cfg.mode {
        Mode::Random => Plan::random(
            Bounds::square(cfg.map_half),
            0.1 * cfg.map_half,
            stream_seed(cfg.seed, DRIVER_STREAM),
        ),
        Mode::Chosen => {
            let pts: Vec<(f32, f32)> = cfg.waypoints.iter().map(|w| (w[0], w[1])).collect();
            Plan::waypoints(&pts)
        }
        Mode::Specific => Plan::commands(&cfg.segments()),
    };
    p.map_err(SimError::Plan)
}

/// Runs a configuration in-process (`sil`, no faults) and returns its
/// record.
pub fn run(cfg: &SimConfig, on_step: OnStep<'_>) -> Result<RunRecord, SimError> {
    run_with(cfg, &RunOptions::default(), on_step).map(|o| o.record)
}

/// Runs a validated configuration to the end on a target (on a thread with
/// a stack large enough for the biggest filter).
pub fn run_with(
    cfg: &SimConfig,
    opts: &RunOptions,
    on_step: OnStep<'_>,
) -> Result<RunOutput, SimError> {
    cfg.validate().map_err(SimError::Config)?;
    with_firmware(cfg.particles, cfg.seed, opts, |fw| {
        drive(cfg, opts, fw, on_step)
    })
}

/// Replays a dataset on a target (faults are not replayed: only the steps
/// the firmware received are sent, as it received them).
pub fn replay(data: &Dataset, target: &Target) -> Result<RunOutput, SimError> {
    let cfg = &data.header.config;
    let opts = RunOptions {
        target: target.clone(),
        faults: None,
        arith: Arith::Float,
    };
    with_firmware(cfg.particles, cfg.seed, &opts, |fw| replay_on(data, fw))
}

fn with_firmware<T: Send>(
    particles: u32,
    seed: u64,
    opts: &RunOptions,
    body: impl FnOnce(&mut dyn Firmware) -> Result<T, SimError> + Send,
) -> Result<T, SimError> {
    let faults = opts.faults.unwrap_or_default();
    let link_faults = opts.faults.map(|f| (f, seed));
    std::thread::scope(|s| {
        std::thread::Builder::new()
            .name("sim".into())
            .stack_size(64 << 20)
            .spawn_scoped(s, move || -> Result<T, SimError> {
                match &opts.target {
                    Target::Direct if opts.arith == Arith::Fixed => match particles {
                        n if n <= 1024 => body(&mut Direct::<1024, Fixed> { app: None }),
                        n if n <= 16_384 => body(&mut Direct::<16_384, Fixed> { app: None }),
                        _ => body(&mut Direct::<{ MAX_PARTICLES as usize }, Fixed> { app: None }),
                    },
                    Target::Direct => match particles {
                        n if n <= 1024 => body(&mut Direct::<1024> { app: None }),
                        n if n <= 16_384 => body(&mut Direct::<16_384> { app: None }),
                        _ => body(&mut Direct::<{ MAX_PARTICLES as usize }> { app: None }),
                    },
                    Target::Sil => {
                        let transport: Box<dyn crate::link::Transport> =
                            match (opts.arith, particles) {
                                (Arith::Float, n) if n <= 1024 => {
                                    Box::new(InProcess::<1024>::new())
                                }
                                (Arith::Float, n) if n <= 16_384 => {
                                    Box::new(InProcess::<16_384>::new())
                                }
                                (Arith::Float, _) => {
                                    Box::new(InProcess::<{ MAX_PARTICLES as usize }>::new())
                                }
                                (Arith::Fixed, n) if n <= 1024 => {
                                    Box::new(InProcess::<1024, Fixed>::new())
                                }
                                (Arith::Fixed, _) => {
                                    Box::new(InProcess::<{ MAX_PARTICLES as usize }, Fixed>::new())
                                }
                            };
                        body(&mut Linked::new(
                            Client::new(transport, link_faults),
                            faults,
                            opts.arith.wire(),
                        ))
                    }
                    Target::Qemu(elf) | Target::QemuM0(elf) => {
                        let spec = match &opts.target {
                            Target::QemuM0(_) => &crate::qemu::M0,
                            _ => &crate::qemu::M4F,
                        };
                        // The M0 board builds a node of each arithmetic; the
                        // M4F board's is float (a fixed run on it is refused
                        // at its hello).
                        let bin = match (&opts.target, opts.arith) {
                            (Target::QemuM0(_), Arith::Fixed) => crate::qemu::M0_FIXED_NODE_BIN,
                            _ => spec.node_bin,
                        };
                        let elf = match elf {
                            Some(p) => p.clone(),
                            None => crate::qemu::build_node_of(spec, bin, true)
                                .map_err(SimError::Qemu)?,
                        };
                        let board = crate::qemu::QemuBoard::launch(&elf, &spec.node_options())
                            .map_err(SimError::Qemu)?;
                        let client = Client::new(Box::new(QemuTransport(board)), link_faults);
                        // The board is killed when the client (and with it
                        // the transport) is dropped, on success or error.
                        body(&mut Linked::new(client, faults, opts.arith.wire()))
                    }
                    Target::Serial(port) => {
                        let port = SerialTransport::open(port).map_err(SimError::Serial)?;
                        let client = Client::new(Box::new(port), link_faults);
                        body(&mut Linked::new(client, faults, opts.arith.wire()))
                    }
                }
            })
            .map_err(SimError::Thread)?
            .join()
            .unwrap_or_else(|_| Err(SimError::Panicked))
    })
}

/// The goal the driver follows at a plan index, as the host can tell it.
struct Goals {
    random: Option<RandomGoals>,
    listed: Vec<(f32, f32)>,
    waypoints: Vec<(f32, f32)>,
}

impl Goals {
    fn new(cfg: &SimConfig, plan: &Plan<MAX_PLAN>) -> Self {
        let (random, waypoints) = match plan {
            Plan::Random {
                bounds,
                margin_m,
                seed,
            } => (
                Some(RandomGoals::new(*bounds, *margin_m, *seed)),
                Vec::new(),
            ),
            _ => (None, cfg.waypoints.iter().map(|w| (w[0], w[1])).collect()),
        };
        Goals {
            random,
            listed: Vec::new(),
            waypoints,
        }
    }

    fn at(&mut self, out: Option<&StepOutput>) -> Option<(f32, f32)> {
        let o = out?;
        if o.has(StepOutput::FLAG_PLAN_DONE) {
            return None;
        }
        let i = o.plan_index as usize;
        match &mut self.random {
            Some(gen) => {
                while self.listed.len() <= i {
                    self.listed.push(gen.next()?);
                }
                Some(self.listed[i])
            }
            None => self.waypoints.get(i).copied(),
        }
    }
}

fn pose3(p: [f32; 3]) -> Pose {
    Pose {
        x: p[0],
        y: p[1],
        theta: p[2],
    }
}

/// What the host knows of a step besides the firmware's output.
struct Observed {
    seq: u32,
    dt: f32,
    truth: Pose,
    detections: Vec<DetectionRecord>,
    goal: Option<(f32, f32)>,
    step_us: f64,
}

/// One trace row from the last output the host holds (the same function
/// for a run and its replay, so the two write the same bytes).
fn row(obs: Observed, last: Option<&StepOutput>, answered: bool) -> StepRecord {
    let Observed {
        seq,
        dt,
        truth,
        detections,
        goal,
        step_us,
    } = obs;
    let nan3 = [f32::NAN; 3];
    let estimate = pose3(last.map_or(nan3, |o| o.estimate));
    StepRecord {
        step: seq,
        t_s: f64::from(seq) * f64::from(dt),
        truth,
        odometry: pose3(last.map_or(nan3, |o| o.odometry)),
        estimate,
        cov: last.map_or([f32::NAN; 6], |o| o.cov),
        n_eff: last.map_or(f32::NAN, |o| o.n_eff),
        detections,
        position_error_m: estimate.distance_to(&truth),
        heading_error_rad: wrap(estimate.theta - truth.theta),
        stages: last.map_or(0, |o| o.stages),
        resampled: last.is_some_and(|o| o.has(StepOutput::FLAG_RESAMPLED)),
        answered,
        localised: last.is_some_and(|o| o.has(StepOutput::FLAG_LOCALISED)),
        drive_mode: last.and_then(|o| DriveMode::from_u8(o.drive_mode)),
        goal,
        step_us,
        step_cycles: match last {
            Some(o) if answered => o.step_cycles,
            _ => 0,
        },
    }
}

fn new_record(
    cfg: &SimConfig,
    bounds: Bounds,
    landmarks: Vec<Landmark>,
    steps: usize,
) -> RunRecord {
    RunRecord {
        mode: cfg.mode.name().to_string(),
        seed: cfg.seed,
        dt_s: cfg.dt,
        fov_half_rad: (0.5 * cfg.fov_deg).to_radians(),
        bounds,
        landmarks,
        waypoints: match cfg.mode {
            Mode::Chosen => cfg.waypoints.iter().map(|w| (w[0], w[1])).collect(),
            _ => Vec::new(),
        },
        steps: Vec::with_capacity(steps),
        snapshots: Vec::new(),
    }
}

fn header(cfg: &SimConfig, opts: &RunOptions) -> Header {
    Header {
        format: crate::dataset::FORMAT.into(),
        version: crate::dataset::VERSION,
        target: opts.target.name().into(),
        link_faults: opts
            .faults
            .filter(LinkFaults::any)
            .map(|f| f.spec())
            .unwrap_or_default(),
        config: cfg.clone(),
    }
}

fn drive(
    cfg: &SimConfig,
    opts: &RunOptions,
    fw: &mut dyn Firmware,
    on_step: OnStep<'_>,
) -> Result<RunOutput, SimError> {
    let mut world = World::new(cfg);
    let plan = plan(cfg)?;
    let bounds = world.bounds();
    fw.start(
        &app_config(cfg),
        cfg.max_detections,
        &bounds,
        world.landmarks(),
        &plan,
    )?;

    let total = cfg.planned_steps();
    let mut rec = new_record(cfg, bounds, world.landmarks().to_vec(), total as usize);
    let mut data = Dataset {
        header: header(cfg, opts),
        map: MapLine::new(&bounds, world.landmarks()),
        steps: Vec::with_capacity(total as usize),
    };
    rec.snapshots.extend(fw.particles(0)?);
    let mut goals = Goals::new(cfg, &plan);
    let mut last: Option<StepOutput> = None;
    let mut wheels = WheelSpeeds::STOP;
    let mut sensor = Detections::new();
    let mut completed = cfg.mode == Mode::Random;
    for k in 1..=total {
        if cfg.kidnap_at == Some(k) {
            world.kidnap();
        }
        let truth = world.truth();
        let counts = world.encoder_counts();
        let detections = world.sense(&mut sensor);
        let input = StepInput {
            seq: k,
            dt_s: cfg.dt,
            left_ticks: counts.left,
            right_ticks: counts.right,
            sensor_error: None,
            detections: sensor.iter().map(wire_detection).collect(),
        };
        data.steps.push(step_line(&input, truth, cfg.dt));
        let t0 = Instant::now();
        let res = fw.step(input)?;
        let step_us = t0.elapsed().as_secs_f64() * 1e6;
        if let Some(line) = data.steps.last_mut() {
            line.delivered = res.delivered;
            line.answered = res.output.is_some();
            line.tries = res.tries;
        }
        if let Some(o) = res.output {
            wheels = WheelSpeeds {
                left_mps: o.wheels[0],
                right_mps: o.wheels[1],
            };
            last = Some(o);
        }
        world.apply(wheels, cfg.dt);
        let goal = goals.at(last.as_ref());
        if cfg.mode == Mode::Random {
            if let Some(g) = goal {
                if rec.waypoints.last() != Some(&g) {
                    rec.waypoints.push(g);
                }
            }
        }
        let answered = res.output.is_some();
        let obs = Observed {
            seq: k,
            dt: cfg.dt,
            truth,
            detections,
            goal,
            step_us,
        };
        rec.steps.push(row(obs, last.as_ref(), answered));
        let done =
            cfg.mode != Mode::Random && last.is_some_and(|o| o.has(StepOutput::FLAG_PLAN_DONE));
        completed |= done;
        let snap_due = cfg.snapshot_every > 0 && k % cfg.snapshot_every == 0;
        if answered && (done || k == total || snap_due) {
            rec.snapshots.extend(fw.particles(k)?);
        }
        on_step(k, total);
        if done {
            break;
        }
    }
    Ok(RunOutput {
        record: rec,
        dataset: data,
        link: fw.report(),
        plan_completed: completed,
        filter_ns: fw.filter_ns(),
    })
}

fn step_line(input: &StepInput, truth: Pose, dt: f32) -> StepLine {
    StepLine {
        seq: input.seq,
        t_s: f64::from(input.seq) * f64::from(dt),
        dt_s: f64::from(input.dt_s),
        left_ticks: input.left_ticks,
        right_ticks: input.right_ticks,
        sensor_error: input.sensor_error,
        detections: input
            .detections
            .iter()
            .filter_map(detection)
            .map(|d| DetectionLine {
                bearing_rad: f64::from(d.bearing_rad),
                class: d.class,
                id: d.landmark_id,
            })
            .collect(),
        delivered: true,
        answered: true,
        tries: 1,
        truth: [truth.x, truth.y, truth.theta].map(f64::from),
    }
}

fn replay_on(data: &Dataset, fw: &mut dyn Firmware) -> Result<RunOutput, SimError> {
    let cfg = &data.header.config;
    let plan = plan(cfg)?;
    let bounds = data.map.core_bounds();
    let landmarks = data.map.core_landmarks();
    fw.start(
        &app_config(cfg),
        cfg.max_detections,
        &bounds,
        &landmarks,
        &plan,
    )?;
    let mut rec = new_record(cfg, bounds, landmarks, data.steps.len());
    rec.snapshots.extend(fw.particles(0)?);
    let mut goals = Goals::new(cfg, &plan);
    let mut last: Option<StepOutput> = None;
    let mut completed = cfg.mode == Mode::Random;
    let total = data.steps.len();
    for (i, s) in data.steps.iter().enumerate() {
        let dets = s.core_detections();
        let mut output = None;
        let t0 = Instant::now();
        if s.delivered {
            let input = StepInput {
                seq: s.seq,
                dt_s: s.dt_s as f32,
                left_ticks: s.left_ticks,
                right_ticks: s.right_ticks,
                sensor_error: s.sensor_error,
                detections: dets.iter().map(wire_detection).collect(),
            };
            output = fw.step(input)?.output;
        }
        let step_us = t0.elapsed().as_secs_f64() * 1e6;
        // What the original host saw: the output only if it was answered.
        if s.answered {
            match output {
                Some(o) => last = Some(o),
                None => return Err(SimError::ReplayDiverged(s.seq)),
            }
        }
        let records = dets
            .iter()
            .map(|d| DetectionRecord {
                bearing_rad: d.bearing_rad,
                class: d.class,
                landmark_id: d.landmark_id,
                true_bearing_rad: f32::NAN,
            })
            .collect();
        let goal = goals.at(last.as_ref());
        let obs = Observed {
            seq: s.seq,
            dt: s.dt_s as f32,
            truth: s.truth(),
            detections: records,
            goal,
            step_us,
        };
        rec.steps.push(row(obs, last.as_ref(), s.answered));
        completed |=
            cfg.mode != Mode::Random && last.is_some_and(|o| o.has(StepOutput::FLAG_PLAN_DONE));
        if i + 1 == total && s.answered {
            rec.snapshots.extend(fw.particles(s.seq)?);
        }
    }
    Ok(RunOutput {
        record: rec,
        dataset: data.clone(),
        link: fw.report(),
        plan_completed: completed,
        filter_ns: fw.filter_ns(),
    })
}
