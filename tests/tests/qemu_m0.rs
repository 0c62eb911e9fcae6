//! The Cortex-M0 board (`firmware/boards/qemu-microbit`, thumbv6m) in the
//! loop: a short `--target qemu-m0` run computes the same trace as the
//! in-process node (`sil`) byte for byte, for its float node (soft float)
//! and for its fixed-point node (`--arith fixed`); the host refuses a node
//! of the other arithmetic, and a configuration over the board's particle
//! or detection capacity, before it starts; and each node's RAM at that
//! capacity, `.bss` and the running node's deepest stack, fits the board's
//! 16 KB. Every run here has the board's sensor: at most
//! [`M0_MAX_DETECTIONS`] detections a step, on `sil` too, so both see the
//! same world.
//!
//! Skips loudly without `qemu-system-arm` unless `CI` is set (as the other
//! QEMU tests do).

use host_sim::config::{Correspondence, SimConfig};
use host_sim::output::trace_csv;
use host_sim::qemu::{self, QemuError};
use host_sim::sim::{self, Arith, SimError, Target};
use std::io::Write;
use std::path::PathBuf;
use std::sync::OnceLock;

/// The M0 float node's particle capacity (`PARTICLES` in the board's
/// `src/main.rs`).
const M0_PARTICLES: u32 = 144;

/// The M0 fixed-point node's (`src/bin/qemu-microbit-fixed.rs`).
const M0_FIXED_PARTICLES: u32 = 112;

/// The M0 board's detection capacity (its `firmware` feature
/// `max-detections-16`; the nodes' `Hello` says so).
const M0_MAX_DETECTIONS: u32 = 16;

/// `tests::cfg` with the board's sensor (at most [`M0_MAX_DETECTIONS`] a
/// step).
fn m0_cfg(steps: u32, seed: u64) -> SimConfig {
    SimConfig {
        max_detections: M0_MAX_DETECTIONS,
        ..tests::cfg(steps, seed)
    }
}

/// The RAM the M0 nodes link for (`memory-microbit.x`: the micro:bit v1's
/// 16 KB, QEMU's default).
const M0_RAM_BYTES: u64 = 16 * 1024;

/// What the nodes must leave free at their deepest (README.md's margin).
const M0_RAM_MARGIN_BYTES: u64 = 1024;

/// The deepest stack either node may reach (README.md: 7 828 B float,
/// 8 620 B fixed measured, with 16 detections a step and the update's
/// phases in frames of their own): a change that stacks them again fails
/// here, not only when it outgrows the RAM.
const M0_STACK_BUDGET_BYTES: u64 = 9 * 1024;

/// The fixed-point node's ELF (built with the float one by [`m0_elf`]), or
/// `None` where that skips.
fn m0_fixed_elf() -> Option<PathBuf> {
    let elf = m0_elf()?;
    let fixed = elf.with_file_name(qemu::M0_FIXED_NODE_BIN);
    assert!(fixed.is_file(), "{} was not built", fixed.display());
    Some(fixed)
}

/// Runs `c` on `target` in the arithmetic `arith`.
fn run_arith(c: &SimConfig, target: Target, arith: Arith) -> Result<sim::RunOutput, SimError> {
    let opts = sim::RunOptions {
        target,
        faults: None,
        arith,
    };
    sim::run_with(c, &opts, &mut |_, _| {})
}

/// Builds the M0 board once per test binary; its HIL node's ELF, or `None`
/// (after a loud message) without QEMU outside CI or with
/// `HOST_SIM_SKIP_QEMU` set.
fn m0_elf() -> Option<PathBuf> {
    static ELF: OnceLock<Option<PathBuf>> = OnceLock::new();
    ELF.get_or_init(|| {
        let skip = |why: String| {
            let _ = writeln!(
                std::io::stderr(),
                "\nSKIPPING the Cortex-M0 QEMU tests: {why} (under CI they must run)\n"
            );
            None
        };
        if std::env::var_os("HOST_SIM_SKIP_QEMU").is_some() && !tests::in_ci() {
            return skip("HOST_SIM_SKIP_QEMU is set".into());
        }
        match qemu::find_qemu() {
            Ok(_) => {}
            Err(e @ QemuError::NotFound { .. }) if !tests::in_ci() => return skip(e.to_string()),
            Err(e) => panic!("QEMU tests cannot run: {e}"),
        }
        Some(qemu::build_firmware_of(&qemu::M0, true).unwrap_or_else(|e| panic!("{e}")))
    })
    .clone()
}

#[test]
fn m0_trace_equals_sil_byte_for_byte() {
    let Some(elf) = m0_elf() else { return };
    // Short (CI has a budget): 25 steps at the capacity, ~3 s in QEMU.
    let mut c = m0_cfg(25, 3);
    c.particles = M0_PARTICLES;
    let m0 = tests::run_on(&c, Target::QemuM0(Some(elf)), None);
    let sil = tests::run_on(&c, Target::Sil, None);
    assert_eq!(m0.record.steps.len(), 25);
    // The sensor's capacity binds (40 landmarks all around): the board
    // and `sil` (built for 64) see the same 16 a step.
    assert!(m0
        .record
        .steps
        .iter()
        .any(|s| s.detections.len() == M0_MAX_DETECTIONS as usize));
    assert!(m0
        .record
        .steps
        .iter()
        .all(|s| s.detections.len() <= M0_MAX_DETECTIONS as usize));
    assert_eq!(trace_csv(&m0.record), trace_csv(&sil.record));
}

#[test]
fn m0_fixed_trace_equals_sil_fixed_byte_for_byte() {
    let Some(elf) = m0_fixed_elf() else { return };
    // Short, few particles (CI has a budget); enough steps for the filter
    // to resample and localise, so the integer kernels all run.
    let mut c = m0_cfg(30, 5);
    c.particles = 100;
    let m0 = run_arith(&c, Target::QemuM0(Some(elf)), Arith::Fixed).expect("qemu-m0 fixed");
    let sil = run_arith(&c, Target::Sil, Arith::Fixed).expect("sil fixed");
    let direct = run_arith(&c, Target::Direct, Arith::Fixed).expect("direct fixed");
    assert_eq!(m0.record.steps.len(), 30);
    assert!(
        m0.record.steps.iter().any(|s| s.resampled),
        "the run never resampled"
    );
    let m0_csv = trace_csv(&m0.record);
    assert_eq!(m0_csv, trace_csv(&sil.record));
    assert_eq!(m0_csv, trace_csv(&direct.record));
    // And it is another run than the float one: the arithmetic did change.
    let float = run_arith(&c, Target::Sil, Arith::Float).expect("sil float");
    assert_ne!(m0_csv, trace_csv(&float.record));
}

#[test]
fn a_node_of_the_other_arithmetic_is_refused_by_name() {
    let (Some(float_elf), Some(fixed_elf)) = (m0_elf(), m0_fixed_elf()) else {
        return;
    };
    let c = m0_cfg(3, 1);
    for (elf, asked, firmware) in [
        (float_elf, Arith::Fixed, "float"),
        (fixed_elf, Arith::Float, "fixed"),
    ] {
        match run_arith(&c, Target::QemuM0(Some(elf)), asked) {
            Err(e @ SimError::ArithMismatch { .. }) => {
                let msg = e.to_string();
                assert!(
                    msg.contains(&format!("--arith {}", asked.name()))
                        && msg.contains(&format!("computes in {firmware}")),
                    "{msg}"
                );
            }
            Err(e) => panic!("refused for the wrong reason: {e}"),
            Ok(_) => panic!("a {firmware} node ran an --arith {} run", asked.name()),
        }
    }
}

#[test]
fn over_capacity_is_refused_with_the_capacity_named() {
    let Some(elf) = m0_elf() else { return };
    let mut c = m0_cfg(5, 1);
    c.particles = M0_PARTICLES + 1;
    let opts = sim::RunOptions {
        target: Target::QemuM0(Some(elf)),
        ..sim::RunOptions::default()
    };
    match sim::run_with(&c, &opts, &mut |_, _| {}) {
        Err(e @ SimError::TooManyParticles { asked, capacity }) => {
            assert_eq!((asked, capacity), (M0_PARTICLES + 1, M0_PARTICLES));
            let msg = e.to_string();
            assert!(msg.contains("145") && msg.contains("144"), "{msg}");
        }
        Err(e) => panic!("refused for the wrong reason: {e}"),
        Ok(_) => panic!(
            "{} particles ran on a {M0_PARTICLES}-particle board",
            c.particles
        ),
    }
}

#[test]
fn a_sensor_over_the_detection_capacity_is_refused_naming_the_flag() {
    let Some(elf) = m0_elf() else { return };
    let mut c = m0_cfg(5, 1);
    c.particles = M0_PARTICLES;
    c.max_detections = M0_MAX_DETECTIONS + 1;
    let opts = sim::RunOptions {
        target: Target::QemuM0(Some(elf)),
        ..sim::RunOptions::default()
    };
    match sim::run_with(&c, &opts, &mut |_, _| {}) {
        Err(e @ SimError::TooManyDetections { asked, capacity }) => {
            assert_eq!((asked, u32::from(capacity)), (17, M0_MAX_DETECTIONS));
            let msg = e.to_string();
            assert!(
                msg.contains("--max-detections 17 exceeds the firmware's capacity of 16")
                    && msg.contains("run with --max-detections 16"),
                "{msg}"
            );
        }
        Err(e) => panic!("refused for the wrong reason: {e}"),
        Ok(_) => panic!("a 17-detection sensor ran on a 16-detection board"),
    }
}

/// The stack high-water mark the node reports (`Stats`' `stack_peak_bytes`:
/// the board paints its stack at reset and again once the node is built).
fn stack_peak(out: &sim::RunOutput) -> u64 {
    let peak = out
        .link
        .as_ref()
        .and_then(|l| l.firmware.as_ref())
        .and_then(|f| f.stack_peak_bytes)
        .unwrap_or_else(|| panic!("the M0 node reports no stack peak: {:?}", out.link));
    u64::from(peak)
}

#[test]
fn each_node_fits_its_ram_at_capacity() {
    let (Some(float_elf), Some(fixed_elf)) = (m0_elf(), m0_fixed_elf()) else {
        return;
    };
    // At the capacity, from a global start (the progressive-correction
    // stages run: this seed converges at step 2), colours only: README.md's
    // deepest case. Three steps.
    let mut c = m0_cfg(3, 2);
    c.correspondence = Correspondence::Class;
    let mut peaks = Vec::new();
    for (elf, arith, particles) in [
        (float_elf, Arith::Float, M0_PARTICLES),
        (fixed_elf, Arith::Fixed, M0_FIXED_PARTICLES),
    ] {
        c.particles = particles;
        let out = run_arith(&c, Target::QemuM0(Some(elf.clone())), arith).expect("qemu-m0 run");
        let peak = stack_peak(&out);
        let ram = host_sim::bench::elf_sizes(&elf)
            .unwrap_or_else(|e| panic!("{e}"))
            .static_ram();
        let _ = writeln!(
            std::io::stderr(),
            "M0 {} node at {particles} particles: .data+.bss {ram} B, stack peak {peak} B, \
             {} B of {M0_RAM_BYTES} free",
            arith.name(),
            M0_RAM_BYTES.saturating_sub(ram + peak)
        );
        // Something was measured: serving frames and stepping a filter
        // takes kilobytes.
        assert!(peak > 2048, "{}: stack peak {peak} B", arith.name());
        assert!(
            peak <= M0_STACK_BUDGET_BYTES,
            "{}: stack peak {peak} B > the budget of {M0_STACK_BUDGET_BYTES} B",
            arith.name()
        );
        assert!(
            ram + peak + M0_RAM_MARGIN_BYTES <= M0_RAM_BYTES,
            "{}: .bss {ram} B + stack {peak} B + margin {M0_RAM_MARGIN_BYTES} B > {M0_RAM_BYTES} B",
            arith.name()
        );
        peaks.push(peak);
    }
    // The board's README gives these numbers (its "stack, deepest" row):
    // a deterministic number there that no longer matches the code fails.
    let readme = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../firmware/boards/qemu-microbit/README.md"),
    )
    .expect("the M0 board's README");
    assert_eq!(
        readme_stack_row(&readme),
        Some(peaks.clone()),
        "firmware/boards/qemu-microbit/README.md's \"stack, deepest\" row (float, fixed) \
         no longer gives the measured stack peaks {peaks:?} B: update it (and its sums)"
    );
}

/// The float and fixed numbers of README.md's `| stack, deepest | a | b |`
/// row (digits with thin spaces, as the docs write them).
fn readme_stack_row(readme: &str) -> Option<Vec<u64>> {
    let row = readme
        .lines()
        .find(|l| l.starts_with("| stack, deepest |"))?;
    row.split('|')
        .skip(2)
        .take(2)
        .map(|cell| {
            let digits: String = cell.chars().filter(char::is_ascii_digit).collect();
            digits.parse().ok()
        })
        .collect()
}
