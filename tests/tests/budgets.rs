//! Performance budgets: the deterministic cost numbers of the firmware
//! against `budgets.toml` at the repository root.
//!
//! Measured here, every one the same on every run and every host:
//!
//! - `qemu_libm` / `qemu_micromath`: instructions per particle-step of one
//!   filter step (predict, update with resampling, estimate) for each case
//!   of the board's `bench` binary, run in QEMU under `-icount shift=0`
//!   (`host_sim::bench::run_qemu_bench`), with each math backend;
//! - `qemu_m0_float`: the same for the Cortex-M0 build (thumbv6m, soft
//!   float; `firmware/boards/qemu-microbit`'s bench on mps2-an385) at
//!   100 × 1, 400 × 1 and 400 × 10;
//! - `qemu_m0_fixed`: the same cases for the fixed-point filter
//!   (`ParticleFilter<N, Fixed>`, the board's `bench-fixed`);
//! - `board`: the HIL node ELF's `.text`, `.rodata` and static RAM, the
//!   Cortex-M4F's `size_of` of a 1000-particle node and filter, and the
//!   node's stack high-water mark in QEMU (its stack is painted at boot,
//!   `Stats` reports where the paint ends): after `Hello` and `GetStats`
//!   alone (the frame decoder and dispatch: [`stack_peaks`]) and after a
//!   100-step default run at 100 particles;
//! - `memory`: RAM bytes per particle, resampling scratch included.
//!
//! The test fails when any number is more than 10% over its budget (or has
//! none), and prints the table of measured against budget either way. No
//! wall-clock number is ever checked.
//!
//! Re-record (after an optimisation, say) with
//! `UPDATE_BUDGETS=1 cargo test -p tests --test budgets`, which rewrites
//! `budgets.toml` with what it measured (keeping budgets it could not
//! measure, e.g. without QEMU).
//!
//! Without `qemu-system-arm` the QEMU numbers are skipped loudly, unless
//! `CI` is set: in CI a missing QEMU fails.

use firmware::filter::ParticleFilter;
use host_sim::bench::{self, MathBackend, Metrics};
use host_sim::config::SimConfig;
use host_sim::link::{Client, QemuTransport};
use host_sim::qemu;
use host_sim::sim::Target;
use std::io::Write;
use std::path::{Path, PathBuf};

fn budgets_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("budgets.toml")
}

fn updating() -> bool {
    std::env::var("UPDATE_BUDGETS").is_ok_and(|v| !v.is_empty() && v != "0")
}

/// Straight to the stderr handle: the harness captures `eprintln!`, and the
/// table must be seen.
fn say(text: &str) {
    let _ = writeln!(std::io::stderr(), "{text}");
}

#[test]
fn a_particle_takes_at_most_20_bytes() {
    // Five words a particle (x, y, θ, log-weight, scratch for likelihoods
    // and replication counts) plus a fixed header of configuration and
    // counters.
    const N: usize = 1 << 20;
    let size = std::mem::size_of::<ParticleFilter<N>>();
    assert!(
        size <= 20 * N + 1024,
        "ParticleFilter<{N}> is {size} bytes: {:.3} bytes a particle",
        size as f64 / N as f64
    );
    assert!(bench::host_memory().ram_bytes_per_particle <= 20.001);
}

fn set(m: &mut Metrics, section: &str, name: &str, v: f64) {
    m.entry(section.to_string())
        .or_default()
        .insert(name.to_string(), v);
}

fn measure_qemu(dir: &Path, measured: &mut Metrics) {
    let report =
        bench::run_qemu_bench(&dir.join(bench::BENCH_BIN)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(report.math, MathBackend::Libm);
    for c in &report.cases {
        assert_eq!(
            c.totals.reinitialised, 0,
            "the scenario lost track at {} particles",
            c.particles
        );
    }
    bench::qemu_metrics(&report, measured);
    for (name, key) in [
        ("node_1000_particles_bytes", "hil_node_1024_64_64"),
        ("particle_filter_1024_bytes", "particle_filter_1024"),
    ] {
        let v = *report
            .sizes
            .get(key)
            .unwrap_or_else(|| panic!("the bench binary printed no {key}"));
        set(measured, "board", name, v as f64);
    }
    let node = bench::elf_sizes(&dir.join(qemu::BOARD_BIN)).unwrap_or_else(|e| panic!("{e}"));
    set(measured, "board", "hil_node_text_bytes", node.text as f64);
    set(
        measured,
        "board",
        "hil_node_rodata_bytes",
        node.rodata as f64,
    );
    set(
        measured,
        "board",
        "hil_node_static_ram_bytes",
        node.static_ram() as f64,
    );

    let (decode, run) = stack_peaks(&dir.join(qemu::BOARD_BIN));
    set(
        measured,
        "board",
        "hil_node_stack_decode_bytes",
        f64::from(decode),
    );
    set(
        measured,
        "board",
        "hil_node_stack_run_bytes",
        f64::from(run),
    );

    // The micromath build (its own target directory; about 45 s from cold).
    let mm_dir = bench::build_board(MathBackend::Micromath).unwrap_or_else(|e| panic!("{e}"));
    let mm =
        bench::run_qemu_bench(&mm_dir.join(bench::BENCH_BIN)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(mm.math, MathBackend::Micromath);
    bench::qemu_metrics(&mm, measured);

    // The Cortex-M0 build (thumbv6m, soft float: qemu-microbit's bench on
    // mps2-an385, the same instructions as an M0).
    let m0_dir = bench::build_m0_board().unwrap_or_else(|e| panic!("{e}"));
    let m0 = bench::run_qemu_bench_on(&m0_dir.join(bench::BENCH_BIN), qemu::M0.bench_machine)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m0.math, MathBackend::Libm);
    for c in &m0.cases {
        assert_eq!(
            c.totals.reinitialised, 0,
            "the M0 scenario lost track at {} particles",
            c.particles
        );
    }
    bench::qemu_metrics_in(&m0, "qemu_m0_float", measured);

    // The fixed-point filter on the same core (qemu-microbit's
    // bench-fixed: ParticleFilter<N, Fixed>).
    let fx = bench::run_qemu_bench_on(&m0_dir.join(bench::BENCH_FIXED_BIN), qemu::M0.bench_machine)
        .unwrap_or_else(|e| panic!("{e}"));
    for c in &fx.cases {
        assert_eq!(
            c.totals.reinitialised, 0,
            "the fixed-point M0 scenario lost track at {} particles",
            c.particles
        );
        // It exists to be cheaper than soft float: issue 14's target is
        // four times (7.6–13.8 today: docs/BENCHMARKS.md, phase 4).
        let (f, s) = (
            fx.step_instructions_per_particle_step(c),
            m0.step_instructions_per_particle_step(
                m0.case_with(c.particles, c.detections, c.correspondence, 0.0)
                    .unwrap_or_else(|| panic!("no float case {}", c.label())),
            ),
        );
        assert!(4.0 * f <= s, "{}: fixed {f:.0} vs float {s:.0}", c.label());
    }
    bench::qemu_metrics_in(&fx, "qemu_m0_fixed", measured);
}

/// The HIL node's stack high-water marks in QEMU, bytes: on a fresh boot
/// after `Hello` and `GetStats` (what receiving and answering a frame takes:
/// the decoder's stack), and after a 100-step default run at 100
/// particles (set-up, steps, the final `GetStats`).
fn stack_peaks(elf: &Path) -> (u32, u32) {
    let board = qemu::QemuBoard::launch(elf, &qemu::QemuOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let mut client = Client::new(Box::new(QemuTransport(board)), None);
    client.hello().unwrap_or_else(|e| panic!("{e}"));
    let decode = client
        .firmware_stats()
        .unwrap_or_else(|e| panic!("{e}"))
        .expect("the node answers GetStats")
        .stack_peak_bytes;
    drop(client);
    let cfg = SimConfig {
        particles: 100,
        ..tests::cfg(100, 5)
    };
    let out = tests::run_on(&cfg, Target::Qemu(Some(elf.to_path_buf())), None);
    let run = out
        .link
        .and_then(|l| l.firmware)
        .and_then(|f| f.stack_peak_bytes)
        .expect("the QEMU node reports its stack peak");
    assert!(decode > 0 && run >= decode, "stack peaks {decode} / {run}");
    (decode, run)
}

fn rustc_version() -> String {
    std::process::Command::new(std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into()))
        .arg("-V")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map_or_else(
            || "rustc (unknown version)".into(),
            |s| s.trim().to_string(),
        )
}

#[test]
fn costs_stay_within_budget() {
    let mut measured = Metrics::new();
    let mem = bench::host_memory();
    set(
        &mut measured,
        "memory",
        "ram_bytes_per_particle",
        (mem.ram_bytes_per_particle * 1000.0).round() / 1000.0,
    );
    let qemu_ran = match tests::qemu_release_dir("budgets") {
        Some(dir) => {
            measure_qemu(dir, &mut measured);
            true
        }
        None => false,
    };

    let path = budgets_path();
    let budgets = if path.is_file() {
        bench::read_budgets(&path).unwrap_or_else(|e| panic!("{e}"))
    } else {
        Metrics::new()
    };
    let rows = bench::compare_budgets(&measured, &budgets);
    let table = bench::budget_table(&rows);

    if updating() {
        // Keep what could not be measured this time.
        let mut next = budgets.clone();
        for (section, entries) in &measured {
            let s = next.entry(section.clone()).or_default();
            for (name, v) in entries {
                s.insert(name.clone(), *v);
            }
        }
        let header = [
            "Performance budgets: deterministic numbers only (QEMU instruction",
            "counts under -icount shift=0, ELF section sizes, type sizes), each",
            "\"lower is better\". `cargo test -p tests --test budgets` fails when a",
            "measured number is more than 10% over its budget here.",
            "",
            "Re-record: UPDATE_BUDGETS=1 cargo test -p tests --test budgets",
            "(docs/BENCHMARKS.md says what each number is).",
            "",
            "[qemu_libm], [qemu_micromath]: instructions per particle-step,",
            "  instructions_per_particle_step_p<particles>_d<detections>, with",
            "  _class (colours only) or _class_c10 (10 % confusion).",
            "[qemu_m0_float]: the same on the Cortex-M0 (thumbv6m, soft float).",
            "[board]: the HIL node ELF (qemu-mps2-an386), size_of on the M4F, and",
            "  the node's stack high-water mark in QEMU (after Hello: decode; after",
            "  a 100-step run at 100 particles: run), bytes.",
            "[memory]: RAM bytes per particle, resampling scratch included.",
        ];
        let recorded = format!("Recorded with {}.", rustc_version());
        let mut lines: Vec<&str> = header.to_vec();
        lines.push("");
        lines.push(&recorded);
        std::fs::write(&path, bench::format_budgets(&lines, &next))
            .unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
        say(&format!(
            "\nUPDATE_BUDGETS: wrote {}{}\n{table}",
            path.display(),
            if qemu_ran {
                ""
            } else {
                " (QEMU numbers not measured: kept as they were)"
            }
        ));
        return;
    }

    say(&format!(
        "\nbudgets ({}), tolerance {:.0}%:\n{table}",
        path.display(),
        bench::BUDGET_TOLERANCE * 100.0
    ));
    let failed: Vec<&str> = rows
        .iter()
        .filter(|r| r.fails())
        .map(|r| r.name.as_str())
        .collect();
    assert!(
        failed.is_empty(),
        "over budget (or without one): {}; if this is intended, re-record with \
         UPDATE_BUDGETS=1 cargo test -p tests --test budgets",
        failed.join(", ")
    );
}
