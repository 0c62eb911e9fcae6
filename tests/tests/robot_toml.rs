//! `robot.toml` is one robot: the NUCLEO board's build script
//! (`firmware/boards/nucleo-f401re/robot_gen.rs`, included here as it is)
//! and host-sim (`host_sim::robot_file`) read it to the same bits; and
//! `--motor-model lag` runs that robot with the board's wheel-speed loop
//! in the loop on every target, while `ideal` stays what it was.

#[path = "../../firmware/boards/nucleo-f401re/robot_gen.rs"]
#[allow(dead_code)]
mod robot_gen;

use host_sim::config::{MotorModel, SimConfig};
use host_sim::output::trace_csv;
use host_sim::qemu;
use host_sim::robot_file::{RobotFile, ROBOT_TOML};
use host_sim::sim::{self, RunOptions, Target};
use std::collections::HashMap;

/// The generated constants: name → literal.
fn board_consts(text: &str) -> HashMap<String, String> {
    let src = robot_gen::render(text).expect("robot.toml renders");
    src.lines()
        .filter_map(|l| l.strip_prefix("pub const "))
        .map(|l| {
            let (name, rest) = l.split_once(':').expect("name: type = value;");
            let value = rest.split_once('=').expect("= value").1;
            (
                name.trim().to_string(),
                value.trim().trim_end_matches(';').to_string(),
            )
        })
        .collect()
}

#[test]
fn the_board_and_host_sim_read_the_same_robot() {
    let board = board_consts(ROBOT_TOML);
    let r = RobotFile::builtin();
    // `{:?}` of an f32 is its shortest round-trip form: equal text, equal bits.
    let host: Vec<(&str, String)> = vec![
        (
            "GEOMETRY_WHEEL_RADIUS_M",
            format!("{:?}", r.geometry.wheel_radius_m),
        ),
        (
            "GEOMETRY_WHEEL_BASE_M",
            format!("{:?}", r.geometry.wheel_base_m),
        ),
        (
            "GEOMETRY_TICKS_PER_REV",
            r.geometry.ticks_per_rev.to_string(),
        ),
        (
            "GEOMETRY_MAX_SPEED_MPS",
            format!("{:?}", r.geometry.max_speed_mps),
        ),
        (
            "GEOMETRY_MAX_TURN_RATE_RPS",
            format!("{:?}", r.geometry.max_turn_rate_rps),
        ),
        ("ENCODER_INVERT_LEFT", r.encoder.invert_left.to_string()),
        ("ENCODER_INVERT_RIGHT", r.encoder.invert_right.to_string()),
        (
            "MOTOR_NO_LOAD_SPEED_MPS",
            format!("{:?}", r.motor.no_load_speed_mps),
        ),
        (
            "MOTOR_DEADBAND_DUTY",
            format!("{:?}", r.motor.deadband_duty),
        ),
        (
            "MOTOR_TIME_CONSTANT_S",
            format!("{:?}", r.motor.time_constant_s),
        ),
        ("MOTOR_INVERT_LEFT", r.motor.invert_left.to_string()),
        ("MOTOR_INVERT_RIGHT", r.motor.invert_right.to_string()),
        (
            "SPEED_CONTROL_RATE_HZ",
            format!("{:?}", r.speed_control.rate_hz),
        ),
        ("SPEED_CONTROL_KP", format!("{:?}", r.speed_control.kp)),
        ("SPEED_CONTROL_KI", format!("{:?}", r.speed_control.ki)),
        (
            "SPEED_CONTROL_FF_SLOPE",
            format!("{:?}", r.speed_control.ff_slope),
        ),
        (
            "SPEED_CONTROL_FF_OFFSET",
            format!("{:?}", r.speed_control.ff_offset),
        ),
        (
            "SPEED_CONTROL_MAX_DUTY",
            format!("{:?}", r.speed_control.max_duty),
        ),
        (
            "SPEED_CONTROL_STOP_BELOW_MPS",
            format!("{:?}", r.speed_control.stop_below_mps),
        ),
        (
            "SPEED_CONTROL_SPEED_FILTER",
            format!("{:?}", r.speed_control.speed_filter),
        ),
        (
            "SPEED_CONTROL_REFERENCE_TIME_CONSTANT_S",
            format!("{:?}", r.speed_control.reference_time_constant_s),
        ),
        ("SAFETY_WATCHDOG_MS", r.safety.watchdog_ms.to_string()),
        (
            "SAFETY_LINK_SILENCE_MS",
            r.safety.link_silence_ms.to_string(),
        ),
        (
            "SAFETY_CAMERA_SILENCE_MS",
            r.safety.camera_silence_ms.to_string(),
        ),
    ];
    assert_eq!(
        board.len(),
        host.len(),
        "every key has a constant: {board:?}"
    );
    for (name, value) in host {
        assert_eq!(board.get(name), Some(&value), "{name}");
    }
}

#[test]
fn both_readers_refuse_the_same_broken_files() {
    let typo = ROBOT_TOML.replace("kp =", "kq =");
    assert!(robot_gen::render(&typo).is_err());
    assert!(RobotFile::parse(&typo).is_err());
    let missing = ROBOT_TOML.replace("watchdog_ms = 500\n", "");
    assert!(robot_gen::render(&missing).is_err());
    assert!(RobotFile::parse(&missing).is_err());
    let wrong_type = ROBOT_TOML.replace("ticks_per_rev = 1440", "ticks_per_rev = 1440.5");
    assert!(robot_gen::render(&wrong_type).is_err());
    assert!(RobotFile::parse(&wrong_type).is_err());
}

fn lag_config() -> SimConfig {
    SimConfig {
        steps: 60,
        seed: 7,
        map_half: 10.0,
        motor_model: MotorModel::Lag,
        robot: RobotFile::builtin().diff_drive(),
        ..SimConfig::default()
    }
}

fn trace(cfg: &SimConfig, target: Target) -> String {
    let opts = RunOptions {
        target,
        ..RunOptions::default()
    };
    let out = sim::run_with(cfg, &opts, &mut |_, _| {}).expect("runs");
    trace_csv(&out.record)
}

#[test]
fn lag_runs_the_same_bits_in_process_and_over_the_link() {
    let cfg = lag_config();
    let direct = trace(&cfg, Target::Direct);
    assert_eq!(direct, trace(&cfg, Target::Sil));
    // The motor model changes the run (the tests above are not vacuous).
    let ideal = SimConfig {
        motor_model: MotorModel::Ideal,
        ..cfg
    };
    assert_ne!(direct, trace(&ideal, Target::Direct));
}

/// In QEMU the Cortex-M4F firmware steers the same lagging, PI-driven
/// wheels (the loop runs in the world, on x86, as the board's motor
/// subsystem): the same bits as in process.
#[test]
fn lag_runs_the_same_bits_in_qemu() {
    let Some(dir) = tests::qemu_release_dir("lag in QEMU") else {
        return;
    };
    let cfg = lag_config();
    assert_eq!(
        trace(&cfg, Target::Qemu(Some(dir.join(qemu::BOARD_BIN)))),
        trace(&cfg, Target::Sil)
    );
}

#[test]
fn config_toml_keeps_ideal_out_and_reproduces_lag() {
    assert!(!SimConfig::default().to_toml().contains("motor_model"));
    let cfg = lag_config();
    let text = cfg.to_toml();
    assert!(text.contains("motor_model = \"lag\""), "{text}");
    assert_eq!(SimConfig::from_toml(&text).unwrap(), cfg);
}
