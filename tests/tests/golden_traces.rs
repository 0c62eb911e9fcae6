//! Golden traces: short runs of every eval scenario (the camera ones as
//! `eval-camera-*`, shorter), colours only all round and with a camera,
//! the three simulation modes and a faulty link, held byte for byte against the `trace.csv` files committed under
//! `tests/golden/`, on `direct`, `sil` and the Cortex-M4F firmware in QEMU.
//!
//! They pin behaviour across refactors: a change that is meant to move code
//! without changing what it computes must leave every file as it is. A
//! change that is meant to change the filter re-records them, on purpose,
//! with `UPDATE_GOLDEN=1 cargo test -p tests --test golden_traces`, and the
//! diff of `tests/golden/` shows what changed.

use host_sim::config::{Correspondence, Mode, SimConfig};
use host_sim::eval::{self, EvalArgs};
use host_sim::link::LinkFaults;
use host_sim::output::trace_csv;
use host_sim::qemu;
use host_sim::sim::{self, RunOptions, Target};
use std::path::PathBuf;

/// Steps of each golden run: long enough to converge, resample, temper and
/// (in `kidnap`) lose and find the robot again; short enough for CI.
const STEPS: u32 = 80;
/// Steps of the eval's camera scenarios (colours only, narrow views: the
/// costlier runs in QEMU).
const CAMERA_STEPS: u32 = 40;

/// Every golden case: a name (the file's stem) and its configuration.
fn cases() -> Vec<(String, SimConfig, Option<LinkFaults>)> {
    let args = EvalArgs {
        steps: STEPS,
        ..EvalArgs::default()
    };
    // Every eval scenario; the camera ones (colours only, a narrow view,
    // with and without noise) in fewer steps, to keep the QEMU check short,
    // and as `eval-camera-*` (`camera-90` below is the older seed-4 case).
    let camera_args = EvalArgs {
        steps: CAMERA_STEPS,
        ..EvalArgs::default()
    };
    let mut out: Vec<(String, SimConfig, Option<LinkFaults>)> = eval::SCENARIOS
        .iter()
        .map(|sc| {
            if eval::CAMERA_SCENARIOS.contains(&sc.name) {
                (
                    format!("eval-{}", sc.name),
                    eval::scenario_config(&camera_args, sc, 3),
                    None,
                )
            } else {
                (
                    sc.name.to_string(),
                    eval::scenario_config(&args, sc, 3),
                    None,
                )
            }
        })
        .collect();
    let base = SimConfig {
        steps: STEPS,
        seed: 4,
        ..SimConfig::default()
    };
    out.push((
        "class-360".into(),
        SimConfig {
            correspondence: Correspondence::Class,
            ..base.clone()
        },
        None,
    ));
    out.push((
        "camera-90".into(),
        SimConfig {
            correspondence: Correspondence::Class,
            fov_deg: 90.0,
            ..base.clone()
        },
        None,
    ));
    out.push((
        "chosen".into(),
        SimConfig {
            mode: Mode::Chosen,
            waypoints: vec![[10.0, 0.0], [10.0, 10.0], [-20.0, 5.0]],
            ..base.clone()
        },
        None,
    ));
    out.push((
        "specific".into(),
        SimConfig {
            mode: Mode::Specific,
            commands: vec![[1.0, 0.2, 4.0], [0.5, -0.3, 4.0]],
            ..base.clone()
        },
        None,
    ));
    // Seed 5: chosen when seed 4's set-up did not survive these faults
    // (issue 18, since fixed); kept so the recorded trace stays put.
    out.push((
        "faults".into(),
        SimConfig { seed: 5, ..base },
        Some(LinkFaults {
            drop: 0.02,
            flip: 0.001,
            dup: 0.01,
            ..LinkFaults::NONE
        }),
    ));
    out
}

fn golden_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("golden")
        .join(format!("{name}.csv"))
}

fn updating() -> bool {
    std::env::var_os("UPDATE_GOLDEN").is_some()
}

/// Runs every case on `target` and compares (or, with `UPDATE_GOLDEN`,
/// records) its trace.
fn check(target: &Target) {
    let mut differ = Vec::new();
    for (name, cfg, faults) in cases() {
        if faults.is_some() && *target == Target::Direct {
            continue; // no link to fault
        }
        let out = sim::run_with(
            &cfg,
            &RunOptions {
                target: target.clone(),
                faults,
                ..RunOptions::default()
            },
            &mut |_, _| {},
        )
        .unwrap_or_else(|e| panic!("{name} on {}: {e}", target.name()));
        let trace = trace_csv(&out.record);
        let path = golden_path(&name);
        if updating() && *target == Target::Sil {
            std::fs::create_dir_all(path.parent().expect("golden dir")).expect("mkdir golden");
            std::fs::write(&path, &trace).expect("write golden trace");
            continue;
        }
        let want = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            panic!(
                "{}: {e} (record with UPDATE_GOLDEN=1 cargo test -p tests --test golden_traces)",
                path.display()
            )
        });
        if want != trace {
            let line = want
                .lines()
                .zip(trace.lines())
                .position(|(a, b)| a != b)
                .map_or(want.lines().count().min(trace.lines().count()), |i| i);
            differ.push(format!("{name} (first difference at line {})", line + 1));
        }
    }
    assert!(
        differ.is_empty(),
        "on {}, these traces differ from tests/golden/: {differ:?}",
        target.name()
    );
}

#[test]
fn sil_matches_the_golden_traces() {
    check(&Target::Sil);
}

#[test]
fn direct_matches_the_golden_traces() {
    if updating() {
        return; // sil records; direct and qemu are compared against it next run
    }
    check(&Target::Direct);
}

#[test]
fn qemu_matches_the_golden_traces() {
    if updating() {
        return;
    }
    let Some(dir) = tests::qemu_release_dir("golden traces") else {
        return;
    };
    check(&Target::Qemu(Some(dir.join(qemu::BOARD_BIN))));
}

#[test]
fn every_golden_file_has_a_case() {
    let names: Vec<String> = cases().into_iter().map(|c| c.0).collect();
    let dir = golden_path("x").parent().expect("dir").to_path_buf();
    for entry in std::fs::read_dir(&dir).expect("tests/golden exists") {
        let path = entry.expect("entry").path();
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_default()
            .to_string();
        assert!(
            names.contains(&stem),
            "{} has no case in golden_traces.rs",
            path.display()
        );
    }
}
