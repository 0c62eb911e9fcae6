//! `host-sim`: run the localization firmware against a simulated world.

use clap::{Args, Parser, Subcommand, ValueEnum};
use host_sim::config::{self, Correspondence, Mode, MotorModel, Obs, SimConfig};
use host_sim::output::{self, Summary};
use host_sim::sim;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

mod cli_error;
use cli_error::CliError;

/// Simulate a differential-drive robot localising itself on a map of
/// coloured landmarks with the firmware's particle filter.
///
/// The world (true robot, map, encoders, bearing sensor) is simulated here;
/// the filter and the control loop are the firmware's own code, in-process
/// (--target sil, the default) or cross-compiled and running in QEMU
/// (--target qemu), talking over the same hil-protocol frames. Every run
/// writes trace.csv, map.csv, config.toml, summary.json, dataset.jsonl and
/// the figures into --out.
#[derive(Parser, Debug)]
#[command(name = "host-sim", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one simulation in one of the seed's three modes.
    #[command(subcommand)]
    Run(RunMode),
    /// Run named scenarios over many seeds in parallel and compare the
    /// filter with the posterior Cramér–Rao bound (writes eval.md, eval.csv
    /// and figures).
    ///
    /// Example: host-sim eval --seeds 50 --scenarios default,kidnap
    Eval(host_sim::eval::EvalArgs),
    /// Measure what one filter step costs per particle: nanoseconds on the
    /// host, instructions on the Cortex-M4F in QEMU (deterministic).
    ///
    /// Example: host-sim bench --target qemu --particles 1000 --detections 40
    Bench(host_sim::bench::BenchArgs),
    /// Rewrite README.md's generated accuracy numbers (the seeds 1–10 table
    /// and the sentence over them) from runs of this code; with --check,
    /// fail if they differ instead.
    ///
    /// Example: host-sim readme --check
    Readme(host_sim::eval::readme::ReadmeArgs),
    /// The seed's graphical chosen mode: click the waypoints on the map in
    /// a browser, press Run, watch the run (serves a page on 127.0.0.1).
    ///
    /// Example: host-sim pick --seed 3 --open
    Pick(host_sim::pick::PickArgs),
    /// Step responses of one wheel of robot.toml's robot under its
    /// wheel-speed loop (the board's PI on the simulated motor: lag, dead
    /// band, saturation), without and with a load step: prints the settling
    /// numbers and writes the figure.
    ///
    /// Example: host-sim wheel-step --out docs/figures/wheel_step_response.png
    WheelStep(WheelStepArgs),
    /// Replay a recorded run (its dataset.jsonl) through the filter, without
    /// the world, and check the trace it writes against the original.
    ///
    /// Example: host-sim replay out --target qemu
    Replay {
        /// The directory of the original run (with dataset.jsonl and
        /// trace.csv), or the dataset file itself.
        run: PathBuf,
        #[command(flatten)]
        firmware: FirmwareArgs,
        /// Where to write the replay's outputs [default: RUN/replay-TARGET].
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
}

/// `host-sim wheel-step`'s flags.
#[derive(Args, Debug)]
struct WheelStepArgs {
    /// The figure to write.
    #[arg(
        long,
        value_name = "PNG",
        default_value = "docs/figures/wheel_step_response.png"
    )]
    out: PathBuf,
    /// The set-point step, m/s.
    #[arg(
        long,
        value_name = "MPS",
        default_value_t = 0.3,
        allow_negative_numbers = true
    )]
    speed: f64,
    /// The load: the speed it costs the motor at its duty, m/s.
    #[arg(
        long,
        value_name = "MPS",
        default_value_t = 0.15,
        allow_negative_numbers = true
    )]
    load: f64,
    /// When the load is applied, s.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 0.6,
        allow_negative_numbers = true
    )]
    load_at: f64,
    /// Simulated time, s.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 1.5,
        allow_negative_numbers = true
    )]
    duration: f64,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum MotorModelArg {
    /// Wheels turn at their set-points (the default; every trace as before).
    Ideal,
    /// robot.toml's motor (lag, dead band, saturation) under the board's
    /// wheel-speed PI, and robot.toml's geometry.
    Lag,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum TargetArg {
    /// The firmware's HIL node in-process, behind an in-memory link
    /// carrying the same frames as the real one.
    Sil,
    /// The cross-compiled firmware in QEMU (mps2-an386, Cortex-M4F) over
    /// its emulated UART.
    Qemu,
    /// The cross-compiled firmware for the Cortex-M0 (qemu-microbit:
    /// nRF51822, soft float, 16 KB RAM) in QEMU's microbit over its UART;
    /// its nodes take 16 detections a step (run with --max-detections 16)
    /// and 144 particles (112 with --arith fixed).
    #[value(name = "qemu-m0")]
    QemuM0,
    /// A board on a serial port (--port), the same frames as qemu: the
    /// NUCLEO's /dev/ttyACM0, or QEMU's UART on a pseudo-terminal.
    Serial,
    /// The core called directly, no frames (benchmarks, cross-checks).
    Direct,
}

/// Where the firmware runs.
#[derive(Args, Debug)]
struct FirmwareArgs {
    /// Where the firmware runs.
    #[arg(long, value_enum, default_value = "sil")]
    target: TargetArg,
    /// The board ELF for --target qemu or qemu-m0 [default: build it].
    #[arg(long, value_name = "ELF")]
    firmware: Option<PathBuf>,
    /// The serial port for --target serial, e.g. /dev/ttyACM0.
    #[arg(long, value_name = "PATH", required_if_eq("target", "serial"))]
    port: Option<PathBuf>,
    /// Baud rate for --target serial.
    #[arg(long, value_name = "N", default_value_t = host_sim::link::serial::DEFAULT_BAUD)]
    baud: u32,
    /// Longest silence of the port while an answer is due, seconds
    /// (--target serial).
    #[arg(long, value_name = "S", default_value = "5", value_parser = seconds)]
    timeout: std::time::Duration,
}

/// A positive number of seconds, at most an hour.
fn seconds(text: &str) -> Result<std::time::Duration, String> {
    match text.parse::<f64>() {
        Ok(s) if s > 0.0 && s <= 3600.0 => Ok(std::time::Duration::from_secs_f64(s)),
        _ => Err(format!("`{text}` is not a number of seconds in (0, 3600]")),
    }
}

impl FirmwareArgs {
    fn target(&self) -> host_sim::sim::Target {
        use host_sim::sim::Target;
        match self.target {
            TargetArg::Sil => Target::Sil,
            TargetArg::Qemu => Target::Qemu(self.firmware.clone()),
            TargetArg::QemuM0 => Target::QemuM0(self.firmware.clone()),
            TargetArg::Serial => Target::Serial(host_sim::link::SerialOptions {
                port: self.port.clone().unwrap_or_default(),
                baud: self.baud,
                timeout: self.timeout,
            }),
            TargetArg::Direct => Target::Direct,
        }
    }
}

#[derive(Subcommand, Debug)]
enum RunMode {
    /// Random waypoints from a seeded stream, for --steps steps.
    ///
    /// Example: host-sim run random --steps 600 --seed 3
    Random(Common),
    /// Through the given waypoints in order, stopping on the last.
    ///
    /// Example: host-sim run chosen --waypoints "10,0;10,10;-20,5"
    Chosen {
        /// Waypoints as "x,y;x,y;..." in metres, or a file with one "x,y"
        /// per line ('#' starts a comment).
        #[arg(long, value_name = "LIST|FILE", allow_hyphen_values = true)]
        waypoints: Option<String>,
        #[command(flatten)]
        common: Common,
    },
    /// Open-loop segments of speed, turn rate and duration.
    ///
    /// Example (the seed's circle): host-sim run specific --commands "1,0.2,31.4"
    Specific {
        /// Segments as "v,w,t;..." (m/s, rad/s, s), or a file with one
        /// "v,w,t" per line.
        #[arg(long, value_name = "LIST|FILE", allow_hyphen_values = true)]
        commands: Option<String>,
        #[command(flatten)]
        common: Common,
    },
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum ObsArg {
    /// One random landmark in view per step (the seed's method).
    One,
    /// Every landmark in view.
    All,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum CorrArg {
    /// Detections carry the landmark's id.
    Known,
    /// Detections carry only a colour; the filter associates by class.
    Class,
}

/// Flags every mode takes. Unset flags come from --config, then defaults.
#[derive(Args, Debug)]
struct Common {
    /// TOML file with any of these settings (keys as the flags, `-` as `_`)
    /// and the [world], [robot], [filter], [driver] sections.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "out")]
    out: PathBuf,
    /// Seed of every random stream of the run [default: 1].
    #[arg(long, allow_negative_numbers = true)]
    seed: Option<u64>,
    /// Steps to run (random), or the most steps (chosen, specific) [default: 600].
    #[arg(long, allow_negative_numbers = true)]
    steps: Option<u32>,
    /// Particles [default: 1000; at most 131072].
    #[arg(long, allow_negative_numbers = true)]
    particles: Option<u32>,
    /// Landmarks on the generated map [default: 40; at most 256].
    #[arg(long, allow_negative_numbers = true)]
    landmarks: Option<u32>,
    /// Half the side of the square map, metres [default: 50].
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    map_half: Option<f32>,
    /// Sensor field of view, degrees, in (0, 360] (a camera: 90 to 120)
    /// [default: 360].
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    fov_deg: Option<f32>,
    /// Bearing noise standard deviation, degrees [default: 2].
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    bearing_noise_deg: Option<f32>,
    /// Which landmarks the sensor reports per step [default: all].
    #[arg(long, value_enum)]
    obs: Option<ObsArg>,
    /// Whether detections carry landmark ids [default: known].
    #[arg(long, value_enum)]
    correspondence: Option<CorrArg>,
    /// Probability that the sensor reports a wrong colour, 0 to 1 [default: 0].
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    class_confusion: Option<f32>,
    /// Probability per detection of an extra spurious one, 0 to 1 [default: 0].
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    outlier_rate: Option<f32>,
    /// Most detections the sensor reports a step, the first in id order (a
    /// camera that reports at most N a frame) [default: 64; 1 to 64]. A
    /// firmware built for fewer (the micro:bit's nodes: 16) refuses a run
    /// above its capacity before it starts.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    max_detections: Option<u32>,
    /// Control period, seconds [default: 0.1].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    dt: Option<f32>,
    /// Teleport the true robot to a random pose before this step (1 to
    /// --steps) [default: none].
    #[arg(long, value_name = "STEP", allow_negative_numbers = true)]
    kidnap_at: Option<u32>,
    /// How the wheels follow the set-points: ideal, or robot.toml's motor
    /// and wheel-speed loop (lag: also robot.toml's geometry) [default: ideal].
    #[arg(long, value_enum)]
    motor_model: Option<MotorModelArg>,
    /// Faults on the link, e.g. "drop=0.02,flip=0.001,dup=0.01": per frame
    /// a byte dropped, per byte a bit flipped, per frame sent twice; also
    /// truncate=P (a frame loses its tail), reorder=P (a step sent after
    /// the next), reset=P (the board reboots before a step), silence=S
    /// (once, S seconds of run time with no traffic).
    #[arg(long, value_name = "SPEC")]
    link_faults: Option<String>,
    #[command(flatten)]
    firmware: FirmwareArgs,
    /// The filter's arithmetic: float, or fixed (fixed-point lanes and
    /// integer kernels). On a link (sil, qemu-m0, serial) the firmware's
    /// hello must name the same: qemu-m0 boots the M0 board's node of this
    /// arithmetic; the M4F board is float.
    #[arg(long, value_enum, default_value = "float")]
    arith: host_sim::sim::Arith,
    /// Also write the run as an MCAP file (Foxglove's schemas, JSON).
    #[arg(long, value_name = "FILE")]
    mcap: Option<PathBuf>,
    /// No progress bar, even on a terminal.
    #[arg(long)]
    quiet: bool,
}

impl Common {
    fn apply(&self, c: &mut SimConfig) {
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = self.$f { c.$f = v; } )* };
        }
        set!(
            seed,
            steps,
            particles,
            landmarks,
            map_half,
            fov_deg,
            bearing_noise_deg
        );
        set!(class_confusion, outlier_rate, max_detections, dt);
        if self.kidnap_at.is_some() {
            c.kidnap_at = self.kidnap_at;
        }
        if let Some(o) = self.obs {
            c.obs = match o {
                ObsArg::One => Obs::One,
                ObsArg::All => Obs::All,
            };
        }
        match self.motor_model {
            Some(MotorModelArg::Ideal) => c.motor_model = MotorModel::Ideal,
            Some(MotorModelArg::Lag) => {
                // The simulated robot is the flashed one: robot.toml's
                // geometry with its motor and loop.
                c.motor_model = MotorModel::Lag;
                c.robot = host_sim::robot_file::RobotFile::builtin().diff_drive();
            }
            None => {}
        }
        if let Some(k) = self.correspondence {
            c.correspondence = match k {
                CorrArg::Known => Correspondence::Known,
                CorrArg::Class => Correspondence::Class,
            };
        }
    }
}

fn configure(mode: &RunMode) -> Result<(SimConfig, &Common), config::ConfigError> {
    let (m, common) = match mode {
        RunMode::Random(c) => (Mode::Random, c),
        RunMode::Chosen { common, .. } => (Mode::Chosen, common),
        RunMode::Specific { common, .. } => (Mode::Specific, common),
    };
    let mut cfg = match &common.config {
        Some(p) => SimConfig::from_file(p)?,
        None => SimConfig::default(),
    };
    cfg.mode = m;
    common.apply(&mut cfg);
    match mode {
        RunMode::Chosen {
            waypoints: Some(w), ..
        } => cfg.waypoints = config::parse_waypoints(&config::list_argument(w)?)?,
        RunMode::Specific {
            commands: Some(c), ..
        } => cfg.commands = config::parse_commands(&config::list_argument(c)?)?,
        _ => {}
    }
    cfg.validate()?;
    Ok((cfg, common))
}

fn run(mode: &RunMode) -> Result<String, CliError> {
    let (cfg, common) = configure(mode)?;
    let faults = match &common.link_faults {
        Some(spec) => Some(host_sim::link::LinkFaults::parse(spec)?),
        None => None,
    };
    let target = common.firmware.target();
    if faults.is_some() && target == host_sim::sim::Target::Direct {
        return Err(CliError::FaultsNeedLink);
    }
    if let Some(elf) = &common.firmware.firmware {
        if !elf.is_file() {
            return Err(CliError::NoFirmware(elf.clone()));
        }
    }
    let opts = host_sim::sim::RunOptions {
        target,
        faults,
        arith: common.arith,
    };
    let total = cfg.planned_steps();
    let bar = (!common.quiet && std::io::stderr().is_terminal() && total >= 200).then(|| {
        let b = indicatif::ProgressBar::new(u64::from(total));
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} {elapsed_precise} [{bar:40}] {pos}/{len} steps ({per_sec}, eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b
    });
    let mut tick = |k: u32, _n: u32| {
        if let Some(b) = &bar {
            b.set_position(u64::from(k));
        }
    };
    let out = sim::run_with(&cfg, &opts, &mut tick)?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let summary = Summary::of_run(&out, &cfg, opts.target.name());
    output::write_all(&common.out, &out.record, &cfg, &summary, Some(&out.dataset)).map_err(
        |source| CliError::Write {
            dir: common.out.clone(),
            source,
        },
    )?;
    if let Some(p) = &common.mcap {
        host_sim::mcap_export::write(p, &out.record).map_err(|source| CliError::Mcap {
            file: p.clone(),
            source,
        })?;
    }
    let mut line = summary.one_line(&common.out);
    if let Some(l) = &out.link {
        line.push_str(&format!(
            "; link: {} steps lost, {} outputs lost",
            l.host.steps_lost, l.host.outputs_lost
        ));
    }
    Ok(line)
}

fn wheel_step(args: &WheelStepArgs) -> Result<String, CliError> {
    use host_sim::world::motor::{step_response, StepSpec};
    let ok = |v: f64| v.is_finite() && v > 0.0;
    if !(ok(args.speed) && args.speed <= 10.0) {
        return Err(CliError::WheelStep("--speed must be in (0, 10] m/s"));
    }
    if !(args.load.is_finite() && args.load >= 0.0) {
        return Err(CliError::WheelStep("--load must be 0 or more m/s"));
    }
    if !(ok(args.duration) && args.duration <= 60.0 && args.load_at.is_finite()) {
        return Err(CliError::WheelStep("--duration must be in (0, 60] s"));
    }
    if !(args.load_at > 0.0 && args.load_at < args.duration) {
        return Err(CliError::WheelStep(
            "--load-at must be inside (0, --duration)",
        ));
    }
    let robot = host_sim::robot_file::RobotFile::builtin();
    let free = StepSpec {
        target_mps: args.speed,
        duration_s: args.duration,
        load_at_s: None,
        load_mps: args.load,
        ..StepSpec::default()
    };
    let loaded = StepSpec {
        load_at_s: Some(args.load_at),
        ..free
    };
    let (rf, rl) = (step_response(&robot, &free), step_response(&robot, &loaded));
    let s0 = rf
        .settling(0.0, 0.02)
        .ok_or(CliError::WheelStep("the step does not settle within ±2 %"))?;
    let s1 = rl.settling(args.load_at, 0.02).ok_or(CliError::WheelStep(
        "the load step is not rejected within ±2 %",
    ))?;
    let sc = &robot.speed_control;
    let info = vec![
        format!("robot.toml: kp {} ki {}", sc.kp, sc.ki),
        format!("ff {} + {}·v, {} Hz", sc.ff_offset, sc.ff_slope, sc.rate_hz),
        format!(
            "motor τ {} s, dead band {}",
            robot.motor.time_constant_s, robot.motor.deadband_duty
        ),
        format!("step: ±2 % in {:.0} ms", 1e3 * s0.settle_s),
        format!("overshoot {:.1} mm/s", 1e3 * s0.overshoot_mps),
        format!("load {} m/s at {} s:", args.load, args.load_at),
        format!("  dip {:.0} mm/s", 1e3 * s1.dip_mps),
        format!("  ±2 % in {:.0} ms", 1e3 * s1.settle_s),
        format!("steady error {:.2} mm/s", 1e3 * s1.steady_error_mps),
    ];
    host_sim::plots::write_step_figure(&args.out, &rf, &rl, &info)?;
    Ok(format!(
        "step {} m/s: within ±2 % after {:.0} ms, overshoot {:.1} mm/s, steady-state error {:.2} mm/s; \
         load {} m/s at {} s: dip {:.0} mm/s, back within ±2 % after {:.0} ms, steady-state error {:.2} mm/s; wrote {}",
        args.speed,
        1e3 * s0.settle_s,
        1e3 * s0.overshoot_mps,
        1e3 * s0.steady_error_mps,
        args.load,
        args.load_at,
        1e3 * s1.dip_mps,
        1e3 * s1.settle_s,
        1e3 * s1.steady_error_mps,
        args.out.display()
    ))
}

fn replay(
    run: &std::path::Path,
    fw: &FirmwareArgs,
    out: Option<&PathBuf>,
) -> Result<String, CliError> {
    let (dir, data_path) = if run.is_dir() {
        (run.to_path_buf(), run.join("dataset.jsonl"))
    } else {
        (
            run.parent().map(PathBuf::from).unwrap_or_default(),
            run.to_path_buf(),
        )
    };
    let data = host_sim::dataset::Dataset::read(&data_path)?;
    let target = fw.target();
    let out_dir = out
        .cloned()
        .unwrap_or_else(|| dir.join(format!("replay-{}", target.name())));
    let result = sim::replay(&data, &target)?;
    let cfg = &data.header.config;
    let summary = Summary::of_run(&result, cfg, target.name());
    output::write_all(&out_dir, &result.record, cfg, &summary, None).map_err(|source| {
        CliError::Write {
            dir: out_dir.clone(),
            source,
        }
    })?;
    let original = dir.join("trace.csv");
    let verdict = match std::fs::read_to_string(&original) {
        Ok(orig) => {
            let mine = output::trace_csv_with_bound(
                &result.record,
                &host_sim::pcrb::of_run(&result.record, cfg),
            );
            if orig == mine {
                format!("trace.csv identical to {}", original.display())
            } else {
                let line = orig
                    .lines()
                    .zip(mine.lines())
                    .position(|(a, b)| a != b)
                    .map_or(orig.lines().count().min(mine.lines().count()), |i| i);
                return Err(CliError::ReplayDiffers {
                    original,
                    line: line + 1,
                });
            }
        }
        Err(_) => format!("no {} to compare with", original.display()),
    };
    Ok(format!(
        "replayed {} steps on {}: {verdict}; wrote {}",
        data.steps.len(),
        target.name(),
        out_dir.display()
    ))
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion)
                || e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            {
                let _ = e.print();
                return if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                    ExitCode::from(2)
                } else {
                    ExitCode::SUCCESS
                };
            }
            // One line: the problem and, where clap has them, the choices.
            let text = e.render().to_string();
            let line: Vec<&str> = text
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with("Usage:") && !l.starts_with("For more"))
                .collect();
            eprintln!("host-sim: {}", line.join(" ").trim_start_matches("error: "));
            return ExitCode::from(2);
        }
    };
    let result = match &cli.command {
        Command::Run(mode) => run(mode),
        Command::Eval(args) => host_sim::eval::eval_main(args).map_err(CliError::from),
        Command::Bench(args) => host_sim::bench::bench_main(args).map_err(CliError::from),
        Command::Readme(args) => host_sim::eval::readme::readme_main(args).map_err(CliError::from),
        Command::Replay { run, firmware, out } => replay(run, firmware, out.as_ref()),
        Command::WheelStep(args) => wheel_step(args),
        Command::Pick(args) => host_sim::pick::pick_main(args).map_err(CliError::from),
    };
    match result {
        Ok(line) => {
            // A reader that stops early (`| head`) is not an error; any
            // other failure to write the result is.
            use std::io::Write;
            match writeln!(std::io::stdout(), "{line}") {
                Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
                    eprintln!("host-sim: writing the result: {e}");
                    ExitCode::FAILURE
                }
                _ => ExitCode::SUCCESS,
            }
        }
        Err(e) => {
            eprintln!("host-sim: {e}");
            ExitCode::FAILURE
        }
    }
}
