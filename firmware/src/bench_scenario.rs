//! The benchmark scenario: one fixed, seeded filter workload that the
//! Cortex-M4F `bench` binary, `host-sim bench` and the criterion benches
//! (`firmware/benches/filter_step.rs`) all run, so their numbers describe
//! the same work. It is this crate's `bench-scenario` feature.
//!
//! The world: [`LANDMARKS`] landmarks placed by a seeded generator in a
//! square of half-side [`MAP_HALF_M`]; the robot drives a circle of 10 m
//! radius ([`STEP_MOTION`] every step) from [`START`]; each step the sensor
//! reports `D` of the landmarks by id (ids `(7·step + k) mod 40`,
//! `k < D`, so every landmark comes round), with 2° Gaussian bearing
//! noise from its own seeded generator. The filter runs [`filter_config`]
//! (the defaults, with the settings that shape the workload pinned, so
//! tuning the defaults does not move the benchmark), is initialised around
//! the true start and runs [`WARMUP_STEPS`] steps before anything is
//! measured, so the numbers are those of a converged, tracking filter.
//!
//! The sensor reports known ids by default ([`Sensing::KNOWN`]); a
//! [`Sensing`] makes it a colour camera instead: class-only detections
//! (`--correspondence class`), each reported as another colour with
//! probability `class_confusion`, of the landmarks inside a field of view,
//! with the filter told the same (its `class_confusion` and
//! `fov_half_rad`).
//!
//! One measured step is what [`crate::app::App::step`] does to the
//! filter: predict by the odometry, update by the detections (which
//! resamples when the effective sample size runs low), estimate.
//!
//! It uses nothing but the core, `rand_core`, `rand_xorshift` and `core`,
//! so it builds for the board and for the host alike.

use crate::filter::{Arith, FilterConfig, FilterError, ParticleFilter, Resampler};
use crate::geometry::wrap;
use crate::hal::{Detection, Detections, MAX_DETECTIONS};
use crate::map::{Bounds, Class, Landmark, Map};
use crate::math::{self, PI};
use crate::model::{Integration, Motion, MotionNoise, Pose};
use crate::sampling;
use rand_core::SeedableRng;
use rand_xorshift::XorShiftRng;

/// Landmarks on the map.
pub const LANDMARKS: usize = 40;
/// The map's capacity.
pub const MAP_CAPACITY: usize = 64;
/// Half the side of the square map, metres.
pub const MAP_HALF_M: f32 = 50.0;
/// Seed of the landmark placement.
pub const MAP_SEED: u64 = 0xbe9c_0001;
/// Seed of the sensor's bearing noise.
pub const SENSOR_SEED: u64 = 0xbe9c_0002;
/// Seed of the filter's generator.
pub const FILTER_SEED: u64 = 0xbe9c_0003;
/// Steps run before measuring.
pub const WARMUP_STEPS: u32 = 20;
/// The robot's motion every step (also the odometry the filter gets):
/// 0.1 m and 0.01 rad, a circle of 10 m radius.
pub const STEP_MOTION: Motion = Motion {
    distance_m: 0.1,
    heading_change_rad: 0.01,
};
/// Where the robot starts (the circle's centre is the origin).
pub const START: Pose = Pose {
    x: 0.0,
    y: -10.0,
    theta: 0.0,
};
/// Standard deviations of the initial cloud around [`START`].
pub const INIT_SIGMA: [f32; 3] = [0.3, 0.3, 0.05];
/// Standard deviation of the simulated bearing noise (the filter's own
/// default), radians.
pub const BEARING_SIGMA_RAD: f32 = 2.0 * PI / 180.0;

/// The scenario's map type.
pub type BenchMap = Map<MAP_CAPACITY>;

/// The fixed map: [`LANDMARKS`] landmarks with ids `0..40`, uniformly
/// placed in the inner 90% of the square, classes in turn.
pub fn map() -> BenchMap {
    let mut rng = XorShiftRng::seed_from_u64(MAP_SEED);
    let mut map = BenchMap::new(Bounds::square(MAP_HALF_M)).expect("valid bounds");
    let inner = 0.9 * MAP_HALF_M;
    for id in 0..LANDMARKS {
        let x = sampling::uniform_in(&mut rng, -inner, inner);
        let y = sampling::uniform_in(&mut rng, -inner, inner);
        let class = Class::ALL[id % Class::COUNT];
        map.push(Landmark::new(id as u16, x, y, class))
            .expect("distinct ids inside the bounds");
    }
    map
}

/// What the sensor reports (and the filter is told it reports).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensing {
    /// Class-only detections (no landmark ids).
    pub class_only: bool,
    /// Probability that a detection is reported as another class (drawn
    /// uniformly among the others).
    pub class_confusion: f32,
    /// Half-angle of the field of view, radians (π: all round).
    pub fov_half_rad: f32,
}

impl Sensing {
    /// Known ids, all round: the scenario's original workload.
    pub const KNOWN: Sensing = Sensing {
        class_only: false,
        class_confusion: 0.0,
        fov_half_rad: PI,
    };

    /// Colours only, no confusion, all round.
    pub const CLASS: Sensing = Sensing {
        class_only: true,
        class_confusion: 0.0,
        fov_half_rad: PI,
    };

    /// Colours only with this confusion, all round.
    pub const fn class_with_confusion(class_confusion: f32) -> Sensing {
        Sensing {
            class_only: true,
            class_confusion,
            fov_half_rad: PI,
        }
    }
}

impl Default for Sensing {
    fn default() -> Self {
        Sensing::KNOWN
    }
}

/// The scripted robot on its circle and its bearing sensor (the bearings
/// by [`Pose::bearing_to`], the geometry module's [`crate::geometry::bearing`]).
#[derive(Clone, Debug)]
pub struct Circuit {
    truth: Pose,
    step: u32,
    detections_per_step: usize,
    sensing: Sensing,
    rng: XorShiftRng,
    out: Detections,
}

impl Circuit {
    /// The robot at [`START`], reporting `detections` landmarks a step (at
    /// most [`LANDMARKS`]).
    pub fn new(detections: usize) -> Circuit {
        Circuit::with_sensing(detections, Sensing::KNOWN)
    }

    /// The robot at [`START`], reporting `detections` landmarks a step as
    /// `sensing` says.
    pub fn with_sensing(detections: usize, sensing: Sensing) -> Circuit {
        Circuit {
            truth: START,
            step: 0,
            detections_per_step: detections.min(LANDMARKS).min(MAX_DETECTIONS),
            sensing,
            rng: XorShiftRng::seed_from_u64(SENSOR_SEED),
            out: Detections::new(),
        }
    }

    /// The true pose.
    pub fn truth(&self) -> Pose {
        self.truth
    }

    /// Steps taken.
    pub fn steps(&self) -> u32 {
        self.step
    }

    /// Moves the robot one step, takes that step's readings (see
    /// [`Circuit::detections`]) and returns the odometry motion.
    pub fn advance(&mut self, map: &BenchMap) -> Motion {
        self.truth = self.truth.advance(STEP_MOTION, Integration::Midpoint);
        self.step = self.step.wrapping_add(1);
        self.out.clear();
        let lms = map.landmarks();
        let s = self.sensing;
        // The landmarks in turn from `7·step`, those in view, up to D.
        let mut k = 0;
        while k < lms.len() && self.out.len() < self.detections_per_step {
            let lm = &lms[(self.step as usize * 7 + k) % lms.len()];
            k += 1;
            let b = self.truth.bearing_to(lm.x, lm.y);
            if s.fov_half_rad < PI && !crate::geometry::in_view(b, s.fov_half_rad) {
                continue;
            }
            let z = wrap(b + sampling::gaussian(&mut self.rng, BEARING_SIGMA_RAD));
            let d = if s.class_only {
                let mut class = lm.class;
                if s.class_confusion > 0.0 && sampling::uniform(&mut self.rng) < s.class_confusion {
                    let shift = 1 + sampling::index(&mut self.rng, Class::COUNT - 1);
                    class = Class::ALL[(class as usize + shift) % Class::COUNT];
                }
                Detection::by_class(z, class)
            } else {
                Detection::with_id(z, lm.class, lm.id)
            };
            let _ = self.out.push(d);
        }
        STEP_MOTION
    }

    /// The detections of the last [`Circuit::advance`].
    pub fn detections(&self) -> &[Detection] {
        &self.out
    }
}

/// The filter's settings: the defaults, with the bearing model, motion
/// noise, integration and resampling pinned to fixed values (they decide
/// how often the filter resamples and how wide the cloud is).
pub fn filter_config() -> FilterConfig {
    filter_config_for(Sensing::KNOWN)
}

/// [`filter_config`] told what the sensor reports: its confusion and
/// field of view.
pub fn filter_config_for(sensing: Sensing) -> FilterConfig {
    FilterConfig {
        class_confusion: sensing.class_confusion,
        bearing_sigma_rad: BEARING_SIGMA_RAD,
        outlier_prob: 0.02,
        fov_half_rad: sensing.fov_half_rad,
        motion: MotionNoise {
            d_per_m: 0.05,
            d_per_rad: 0.005,
            rad_per_rad: 0.05,
            rad_per_m: 0.02,
            floor_m: 0.002,
            floor_rad: 0.001,
        },
        integration: Integration::Midpoint,
        resampler: Resampler::Systematic,
        resample_ess: 0.5,
        ..FilterConfig::default()
    }
}

/// The filter's generator, freshly seeded.
pub fn filter_rng() -> XorShiftRng {
    XorShiftRng::seed_from_u64(FILTER_SEED)
}

/// Everything one measured run adds up. Times are in the caller's clock
/// units (nanoseconds on the host, SysTick ticks on the board).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Totals {
    /// Measured steps.
    pub steps: u32,
    /// Time in `predict`.
    pub predict: u64,
    /// Time in `update` (resampling included).
    pub update: u64,
    /// Time in `estimate`.
    pub estimate: u64,
    /// Steps whose update resampled.
    pub resampled: u32,
    /// Steps whose update needed progressive correction.
    pub staged: u32,
    /// Steps whose update reinitialised the filter (a lost track: should
    /// be 0).
    pub reinitialised: u32,
    /// Position error of the last estimate, millimetres.
    pub position_error_mm: u32,
}

impl Totals {
    /// Time in the whole step.
    pub fn total(&self) -> u64 {
        self.predict + self.update + self.estimate
    }
}

/// A filter initialised for the scenario with `n` particles and run
/// through the warm-up: the world, the map and the filter's generator to go
/// on with.
pub fn setup<const N: usize, A: Arith>(
    pf: &mut ParticleFilter<N, A>,
    n: usize,
    detections: usize,
) -> Result<(Circuit, BenchMap, XorShiftRng), FilterError> {
    setup_with(pf, n, detections, Sensing::KNOWN)
}

/// [`setup`] with the sensor reporting as `sensing` says.
pub fn setup_with<const N: usize, A: Arith>(
    pf: &mut ParticleFilter<N, A>,
    n: usize,
    detections: usize,
    sensing: Sensing,
) -> Result<(Circuit, BenchMap, XorShiftRng), FilterError> {
    pf.set_config(filter_config_for(sensing))?;
    let mut rng = filter_rng();
    pf.init_around(START, INIT_SIGMA, n, &mut rng)?;
    let map = map();
    let mut world = Circuit::with_sensing(detections, sensing);
    for _ in 0..WARMUP_STEPS {
        let motion = world.advance(&map);
        step(pf, motion, world.detections(), &map, &mut rng);
    }
    Ok((world, map, rng))
}

/// One filter step as [`crate::app::App::step`] does it: predict,
/// update (resampling when needed), estimate. Returns whether the update
/// resampled.
pub fn step<const N: usize, A: Arith>(
    pf: &mut ParticleFilter<N, A>,
    motion: Motion,
    detections: &[Detection],
    map: &BenchMap,
    rng: &mut XorShiftRng,
) -> bool {
    let _ = pf.predict(motion, rng);
    let report = pf.update(detections, map, rng).unwrap_or_default();
    core::hint::black_box(pf.estimate());
    report.resampled
}

/// Runs `steps` more steps, timing predict, update and estimate with
/// `clock` (read four times a step; the world's own work is not timed).
pub fn measure<const N: usize, A: Arith, C: FnMut() -> u64>(
    pf: &mut ParticleFilter<N, A>,
    world: &mut Circuit,
    map: &BenchMap,
    rng: &mut XorShiftRng,
    steps: u32,
    mut clock: C,
) -> Totals {
    let mut t = Totals::default();
    let mut last = None;
    for _ in 0..steps {
        let motion = world.advance(map);
        let t0 = clock();
        let _ = pf.predict(motion, rng);
        let t1 = clock();
        let report = pf.update(world.detections(), map, rng).unwrap_or_default();
        let t2 = clock();
        let est = core::hint::black_box(pf.estimate());
        let t3 = clock();
        t.predict += t1.wrapping_sub(t0);
        t.update += t2.wrapping_sub(t1);
        t.estimate += t3.wrapping_sub(t2);
        t.resampled += u32::from(report.resampled);
        t.staged += u32::from(report.stages > 0);
        t.reinitialised += u32::from(report.reinitialised);
        t.steps += 1;
        last = Some(est);
    }
    if let Some(est) = last {
        let truth = world.truth();
        let (dx, dy) = (est.pose.x - truth.x, est.pose.y - truth.y);
        t.position_error_mm = (math::sqrt(dx * dx + dy * dy) * 1000.0) as u32;
    }
    t
}

/// A case of a board's bench: `(particles, detections, measured steps,
/// sensing)`.
pub type Case = (usize, usize, u32, Sensing);

/// Calls per primitive [`report`] times.
pub const PRIM_CALLS: u32 = 1000;

/// What [`report`] can fail on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReportError {
    /// The scenario's filter refused its set-up (a case over the capacity).
    Setup(FilterError),
    /// The output refused a line.
    Write,
}

impl From<core::fmt::Error> for ReportError {
    fn from(_: core::fmt::Error) -> Self {
        ReportError::Write
    }
}

/// The body of every board's `bench` binary, after its `bench:` and
/// `sizes:` lines: the cost of the clock (`clock:`), of the math the filter
/// is made of (`prim:`), then each case (`measure:` before its measured
/// steps, `case:` with its [`Totals`]), one line each, written to `out`.
/// `now` is the board's clock (SysTick ticks); `host-sim`'s bench reader
/// parses these lines, so their format is the boards' contract with it.
pub fn report<const N: usize, A: Arith, W: core::fmt::Write>(
    pf: &mut ParticleFilter<N, A>,
    cases: &[Case],
    now: impl Fn() -> u64,
    out: &mut W,
) -> Result<(), ReportError> {
    // The cost of the clock itself: one interval is two reads.
    let mut ticks = 0u64;
    for _ in 0..1000 {
        let t0 = now();
        let t1 = now();
        ticks += t1 - t0;
    }
    writeln!(out, "clock: intervals=1000 ticks={}", ticks)?;
    primitives(&now, out)?;
    for &(n, d, steps, sensing) in cases {
        let (mut world, map, mut rng) =
            setup_with(pf, n, d, sensing).map_err(ReportError::Setup)?;
        // Marks the start of the measured steps (for instruction traces of
        // QEMU, `-d exec`: docs/BENCHMARKS.md).
        writeln!(out, "measure: particles={} detections={}", n, d)?;
        let t = measure(pf, &mut world, &map, &mut rng, steps, &now);
        write!(out, "case: particles={} detections={} ", n, d)?;
        // Known-id cases print what they always printed.
        if sensing.class_only {
            write!(
                out,
                "correspondence=class class_confusion_pct={} ",
                (sensing.class_confusion * 100.0 + 0.5) as u32
            )?;
        }
        writeln!(
            out,
            "warmup={} steps={} predict={} update={} estimate={} resampled={} staged={} reinitialised={} position_error_mm={}",
            WARMUP_STEPS,
            t.steps,
            t.predict,
            t.update,
            t.estimate,
            t.resampled,
            t.staged,
            t.reinitialised,
            t.position_error_mm
        )?;
    }
    Ok(())
}

/// Ticks for [`PRIM_CALLS`] calls of `f` on varying inputs, and for the
/// same loop with `f` replaced by a pass-through (the loop's own cost).
fn time_calls(now: &impl Fn() -> u64, mut f: impl FnMut(f32, f32) -> f32) -> (u64, u64) {
    use core::hint::black_box;
    let input = |i: u32| {
        let t = i as f32 * (1.0 / PRIM_CALLS as f32);
        (black_box(8.0 * t - 4.0), black_box(3.0 - 5.0 * t))
    };
    let t0 = now();
    for i in 0..PRIM_CALLS {
        let (a, b) = input(i);
        black_box(f(a, b));
    }
    let t1 = now();
    for i in 0..PRIM_CALLS {
        let (a, b) = input(i);
        black_box(a + b);
    }
    let t2 = now();
    (t1 - t0, t2 - t1)
}

/// Instruction costs of the math the filter is made of, a `prim:` line
/// each.
fn primitives<W: core::fmt::Write>(now: &impl Fn() -> u64, out: &mut W) -> Result<(), ReportError> {
    let mut rng = filter_rng();
    let mut line = |name: &str, (ticks, empty): (u64, u64)| {
        writeln!(
            out,
            "prim: name={} calls={} ticks={} empty_ticks={}",
            name, PRIM_CALLS, ticks, empty
        )
    };
    line("atan2", time_calls(now, math::atan2))?;
    line("sin", time_calls(now, |a, _| math::sin(a)))?;
    line("cos", time_calls(now, |a, _| math::cos(a)))?;
    line("exp", time_calls(now, |a, _| math::exp(a)))?;
    line("ln", time_calls(now, |a, b| math::ln(a * a + b)))?;
    line("sqrt", time_calls(now, |a, b| math::sqrt(a * a + b)))?;
    line("wrap_angle", time_calls(now, |a, b| wrap(a * b)))?;
    line(
        "normal",
        time_calls(now, |a, _| a + sampling::normal(&mut rng)),
    )?;
    line(
        "uniform",
        time_calls(now, |a, _| a + sampling::uniform(&mut rng)),
    )?;
    Ok(())
}
