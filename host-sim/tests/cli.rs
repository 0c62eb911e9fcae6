//! The command line: good runs write every output; bad input exits
//! non-zero with one line naming the problem and writes nothing.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_host-sim"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("host-sim-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn run(args: &[&str], out: &Path) -> Output {
    bin()
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("binary runs")
}

#[test]
fn a_random_run_writes_every_output() {
    let out = scratch("ok");
    let o = run(&["run", "random", "--steps", "40", "--seed", "3"], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let line = String::from_utf8_lossy(&o.stdout);
    assert_eq!(line.lines().count(), 1, "{line}");
    assert!(line.contains("random seed 3"));
    for f in ["trace.csv", "map.csv", "config.toml", "summary.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert_eq!(trace.lines().count(), 41);
    let map = std::fs::read_to_string(out.join("map.csv")).unwrap();
    assert_eq!(map.lines().count(), 41);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "mode",
        "seed",
        "steps",
        "particles",
        "landmarks",
        "obs",
        "converged_step",
        "position_rmse_m",
        "heading_rmse_deg",
        "final_position_error_m",
        "final_heading_error_deg",
        "mean_step_us",
        "filter_us_per_step",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}");
    }
    assert_eq!(summary["steps"], 40);
    assert_eq!(summary["seed"], 3);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn config_toml_reproduces_the_run() {
    let a = scratch("repro-a");
    let b = scratch("repro-b");
    let o = run(
        &[
            "run",
            "random",
            "--steps",
            "30",
            "--seed",
            "9",
            "--bearing-noise-deg",
            "3",
        ],
        &a,
    );
    assert!(o.status.success());
    let cfg = a.join("config.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    assert!(
        text.contains("slip_sigma") && text.contains("bearing_noise_deg = 3.0"),
        "{text}"
    );
    let o = run(&["run", "random", "--config", cfg.to_str().unwrap()], &b);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(a.join("trace.csv")).unwrap(),
        std::fs::read(b.join("trace.csv")).unwrap()
    );
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn chosen_and_specific_modes_take_lists_and_files() {
    let out = scratch("modes");
    let o = run(&["run", "chosen", "--waypoints", "5,0;5,5"], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let file = scratch("cmds.txt");
    std::fs::write(&file, "# v, w, t\n1,0,2\n0.5,0.5,2\n").unwrap();
    let o = run(
        &["run", "specific", "--commands", file.to_str().unwrap()],
        &out,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert_eq!(trace.lines().count(), 41, "4 s at 0.1 s");
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_file(&file);
}

#[test]
fn bad_input_is_one_line_non_zero_and_writes_nothing() {
    let bad_toml = scratch("bad.toml");
    std::fs::write(&bad_toml, "particels = 3\n").unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["run", "random", "--obs", "some"], "some"),
        (vec!["run", "random", "--particles", "0"], "--particles"),
        (vec!["run", "random", "--particles", "200000"], "capacity"),
        (vec!["run", "random", "--particles", "-5"], "-5"),
        (vec!["run", "random", "--landmarks", "0"], "empty map"),
        (vec!["run", "random", "--landmarks", "1000"], "capacity"),
        (vec!["run", "random", "--map-half", "NaN"], "--map-half"),
        (
            vec!["run", "random", "--bearing-noise-deg", "nan"],
            "--bearing-noise-deg",
        ),
        (vec!["run", "random", "--fov-deg", "720"], "--fov-deg"),
        // A negative number reaches the range check, not clap's "unexpected
        // argument '-9'".
        (
            vec!["run", "random", "--fov-deg", "-90"],
            "--fov-deg must be in (0, 360], got -90",
        ),
        (
            vec!["run", "random", "--bearing-noise-deg", "-2"],
            "--bearing-noise-deg",
        ),
        (vec!["run", "random", "--steps", "-1"], "--steps"),
        // A file that is not there is named as one, not parsed as a list.
        (
            vec!["run", "chosen", "--waypoints", "/nonexistent/wp.txt"],
            "cannot read /nonexistent/wp.txt",
        ),
        (vec!["run", "random", "--dt", "0"], "--dt"),
        (vec!["run", "random", "--frobnicate"], "frobnicate"),
        (vec!["run", "chosen"], "--waypoints"),
        (vec!["run", "chosen", "--waypoints", "1,2;3"], "waypoint 2"),
        (
            vec!["run", "chosen", "--waypoints", "1,2;NaN,3"],
            "not finite",
        ),
        (
            vec!["run", "chosen", "--waypoints", "1,2;99,3"],
            "outside the map",
        ),
        (
            vec!["run", "specific", "--commands", "1,0"],
            "command segment 1",
        ),
        (
            vec!["run", "specific", "--commands", "1,0,-2"],
            "negative duration",
        ),
        (
            vec!["run", "random", "--config", "/nonexistent/x.toml"],
            "cannot read config",
        ),
        (
            vec!["run", "random", "--config", bad_toml.to_str().unwrap()],
            "particels",
        ),
    ];
    for (args, needle) in cases {
        let out = scratch("bad");
        let o = run(&args, &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert_eq!(
            err.trim_end().lines().count(),
            1,
            "{args:?}: not one line: {err}"
        );
        assert!(err.contains(needle), "{args:?}: `{needle}` not in `{err}`");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
    let _ = std::fs::remove_file(&bad_toml);
}

/// Lists whose first number is negative are lists, not flags: the README's
/// own waypoints start at x = -20 as often as not.
#[test]
fn lists_may_start_with_a_minus_sign() {
    for args in [
        ["run", "chosen", "--waypoints", "-20,5;10,0"],
        ["run", "specific", "--commands", "-0.5,0,1"],
    ] {
        let out = scratch("neg");
        let o = run(&[&args[..], &["--steps", "20", "--quiet"]].concat(), &out);
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let _ = std::fs::remove_dir_all(&out);
    }
}

#[test]
fn help_explains_the_modes() {
    let o = bin().args(["run", "--help"]).output().unwrap();
    assert!(o.status.success());
    let h = String::from_utf8_lossy(&o.stdout);
    for word in ["random", "chosen", "specific"] {
        assert!(h.contains(word), "{h}");
    }
    let o = bin().args(["run", "random", "--help"]).output().unwrap();
    let h = String::from_utf8_lossy(&o.stdout);
    for flag in [
        "--seed",
        "--particles",
        "--obs",
        "--fov-deg",
        "--config",
        "--out",
    ] {
        assert!(h.contains(flag), "{flag} missing from help");
    }
}

/// `--target serial`: a missing, a busy and a silent port each stop the
/// run before it starts, with one line naming the port and the problem.
#[test]
fn serial_port_missing_busy_or_silent_is_one_line() {
    use serialport::{SerialPort, TTYPort};
    // A pseudo-terminal pair stands in for a board that never answers.
    let (_master, slave) = TTYPort::pair().expect("a pseudo-terminal");
    let silent = slave.name().expect("the slave's name");
    drop(slave);
    // Another program holding a port has it locked.
    let (_master2, slave2) = TTYPort::pair().expect("a pseudo-terminal");
    let busy = slave2.name().expect("the slave's name");
    drop(slave2);
    let _holder = serialport::new(&busy, 115_200)
        .open_native()
        .expect("open the port");
    let serial = |port: &str| {
        vec![
            "run".to_string(),
            "random".into(),
            "--steps".into(),
            "5".into(),
            "--target".into(),
            "serial".into(),
            "--timeout".into(),
            "0.3".into(),
            "--port".into(),
            port.into(),
        ]
    };
    let cases = [
        (
            serial("/dev/no-such-tty"),
            "/dev/no-such-tty does not exist",
        ),
        (serial(&busy), "is busy"),
        (serial(&silent), "was silent for 300ms"),
        (
            vec![
                "run".into(),
                "random".into(),
                "--target".into(),
                "serial".into(),
            ],
            "--port",
        ),
    ];
    for (args, needle) in cases {
        let out = scratch("serial");
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = run(&args, &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert_eq!(
            err.trim_end().lines().count(),
            1,
            "{args:?}: not one line: {err}"
        );
        assert!(err.contains(needle), "{args:?}: `{needle}` not in `{err}`");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
}
