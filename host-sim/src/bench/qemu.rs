//! The QEMU measurement: the board's `bench` binary under `-icount
//! shift=0`, its printed SysTick counts parsed into instructions per
//! particle-step (deterministic).

use super::elf::{elf_json, elf_line, elf_sizes};
use super::host::host_memory;
use super::scenario::Totals;
use super::{BenchArgs, BenchCorrespondence, BenchError, MathBackend, Workload};
use crate::qemu::{self, QemuBoard, QemuOptions};
use serde_json::{json, Map as JsonMap, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The board's bench binary.
pub const BENCH_BIN: &str = "bench";
/// The M0 board's bench binary of the fixed-point filter.
pub const BENCH_FIXED_BIN: &str = "bench-fixed";

/// One case the board's bench binary measured (SysTick ticks).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QemuCase {
    /// Active particles.
    pub particles: u32,
    /// Detections a step.
    pub detections: u32,
    /// Warm-up steps.
    pub warmup: u32,
    /// What the sensor reported: ids, or colours only.
    pub correspondence: BenchCorrespondence,
    /// Colours only: the probability of a confused colour.
    pub class_confusion: f32,
    /// The sums over the measured steps, in ticks.
    pub totals: Totals,
}

impl QemuCase {
    /// `particles x detections`, with the sensing when colours only
    /// (`1000x40 class`, `1000x40 class confusion 0.1`).
    pub fn label(&self) -> String {
        case_label(
            self.particles,
            self.detections,
            self.correspondence,
            self.class_confusion,
        )
    }

    /// The budget key's suffix: empty for known ids, `_class` or
    /// `_class_c10` (confusion in percent).
    pub fn metric_suffix(&self) -> String {
        match self.correspondence {
            BenchCorrespondence::Known => String::new(),
            BenchCorrespondence::Class if self.class_confusion > 0.0 => {
                format!("_class_c{}", (self.class_confusion * 100.0).round() as u32)
            }
            BenchCorrespondence::Class => "_class".into(),
        }
    }
}

fn case_label(p: u32, d: u32, corr: BenchCorrespondence, confusion: f32) -> String {
    match corr {
        BenchCorrespondence::Known => format!("{p}x{d}"),
        BenchCorrespondence::Class if confusion > 0.0 => {
            format!("{p}x{d} class confusion {confusion}")
        }
        BenchCorrespondence::Class => format!("{p}x{d} class"),
    }
}

/// What one run of the board's bench binary printed.
#[derive(Clone, Debug, PartialEq)]
pub struct QemuReport {
    /// The board build's math backend.
    pub math: MathBackend,
    /// Instructions per SysTick tick (40 under `-icount shift=0`).
    pub instructions_per_tick: u64,
    /// Clock overhead: ticks for this many empty intervals.
    pub clock_intervals: u64,
    /// Ticks the empty intervals took.
    pub clock_ticks: u64,
    /// `size_of` on the Cortex-M4F, by name (`particle_filter_1024`, …).
    pub sizes: BTreeMap<String, u64>,
    /// Instructions per call of the math the filter uses, by name.
    pub primitives: BTreeMap<String, f64>,
    /// The measured cases.
    pub cases: Vec<QemuCase>,
}

impl QemuReport {
    /// Parses the bench binary's semihosting stdout.
    pub fn parse(stdout: &str) -> Result<QemuReport, BenchError> {
        let mut r = QemuReport {
            math: MathBackend::Libm,
            instructions_per_tick: 0,
            clock_intervals: 0,
            clock_ticks: 0,
            sizes: BTreeMap::new(),
            primitives: BTreeMap::new(),
            cases: Vec::new(),
        };
        let mut done = false;
        for line in stdout.lines() {
            let Some((tag, rest)) = line.split_once(": ") else {
                done |= line.trim() == "done";
                continue;
            };
            let kv: BTreeMap<&str, &str> = rest
                .split_whitespace()
                .filter_map(|f| f.split_once('='))
                .collect();
            let bad = |field: &str| BenchError::BadLine {
                field: field.to_string(),
                line: line.to_string(),
            };
            let num = |k: &str| -> Result<u64, BenchError> {
                kv.get(k).and_then(|v| v.parse().ok()).ok_or_else(|| bad(k))
            };
            match tag {
                "bench" => {
                    r.math = kv
                        .get("math")
                        .and_then(|m| MathBackend::parse(m))
                        .ok_or_else(|| bad("math"))?;
                    r.instructions_per_tick = num("instructions_per_tick")?;
                }
                "sizes" => {
                    for k in kv.keys() {
                        r.sizes.insert((*k).to_string(), num(k)?);
                    }
                }
                "clock" => {
                    r.clock_intervals = num("intervals")?;
                    r.clock_ticks = num("ticks")?;
                }
                "prim" => {
                    let name = kv.get("name").ok_or_else(|| bad("name"))?;
                    let calls = num("calls")?.max(1);
                    let ticks = num("ticks")?.saturating_sub(num("empty_ticks")?);
                    r.primitives.insert(
                        (*name).to_string(),
                        (ticks * r.instructions_per_tick) as f64 / calls as f64,
                    );
                }
                "case" => {
                    let small = |k: &str| num(k).map(|v| v as u32);
                    // Absent in the known-id cases: ids, no confusion.
                    let correspondence = match kv.get("correspondence") {
                        None | Some(&"known") => BenchCorrespondence::Known,
                        Some(&"class") => BenchCorrespondence::Class,
                        Some(_) => return Err(bad("correspondence")),
                    };
                    let class_confusion = match kv.get("class_confusion_pct") {
                        None => 0.0,
                        Some(_) => num("class_confusion_pct")? as f32 / 100.0,
                    };
                    r.cases.push(QemuCase {
                        particles: small("particles")?,
                        detections: small("detections")?,
                        warmup: small("warmup")?,
                        correspondence,
                        class_confusion,
                        totals: Totals {
                            steps: small("steps")?,
                            predict: num("predict")?,
                            update: num("update")?,
                            estimate: num("estimate")?,
                            resampled: small("resampled")?,
                            staged: small("staged")?,
                            reinitialised: small("reinitialised")?,
                            position_error_mm: small("position_error_mm")?,
                        },
                    });
                }
                _ => {}
            }
        }
        if !done || r.instructions_per_tick == 0 || r.cases.is_empty() {
            return Err(BenchError::Incomplete(stdout.trim().to_string()));
        }
        Ok(r)
    }

    /// Instructions one clock interval (two reads) costs.
    pub fn clock_overhead_instructions(&self) -> f64 {
        (self.clock_ticks * self.instructions_per_tick) as f64 / self.clock_intervals.max(1) as f64
    }

    /// Instructions per particle-step of `ticks` (a phase's sum over the
    /// case's steps), less the clock's own cost.
    pub fn instructions_per_particle_step(&self, case: &QemuCase, ticks: u64) -> f64 {
        let steps = f64::from(case.totals.steps);
        let instr = (ticks * self.instructions_per_tick) as f64;
        (instr - steps * self.clock_overhead_instructions()).max(0.0)
            / (steps * f64::from(case.particles))
    }

    /// Instructions per particle-step of the whole step (predict, update,
    /// estimate) of `case`.
    pub fn step_instructions_per_particle_step(&self, case: &QemuCase) -> f64 {
        let t = &case.totals;
        [t.predict, t.update, t.estimate]
            .iter()
            .map(|&ticks| self.instructions_per_particle_step(case, ticks))
            .sum()
    }

    /// The known-id case with these parameters.
    pub fn case(&self, particles: u32, detections: u32) -> Option<&QemuCase> {
        self.case_with(particles, detections, BenchCorrespondence::Known, 0.0)
    }

    /// The case with these parameters and sensing.
    pub fn case_with(
        &self,
        particles: u32,
        detections: u32,
        correspondence: BenchCorrespondence,
        class_confusion: f32,
    ) -> Option<&QemuCase> {
        self.cases.iter().find(|c| {
            c.particles == particles
                && c.detections == detections
                && c.correspondence == correspondence
                && (c.class_confusion - class_confusion).abs() < 1e-4
        })
    }

    fn case_json(&self, c: &QemuCase) -> Value {
        let t = &c.totals;
        let ipps = |ticks| self.instructions_per_particle_step(c, ticks);
        json!({
            "particles": c.particles,
            "detections": c.detections,
            "correspondence": c.correspondence.name(),
            "class_confusion": c.class_confusion,
            "steps": t.steps,
            "warmup_steps": c.warmup,
            "instructions_per_particle_step": self.step_instructions_per_particle_step(c),
            "instructions_per_step":
                self.step_instructions_per_particle_step(c) * f64::from(c.particles),
            "phases_instructions_per_particle_step": {
                "predict": ipps(t.predict),
                "update": ipps(t.update),
                "estimate": ipps(t.estimate),
            },
            "resampled_steps": t.resampled,
            "staged_steps": t.staged,
            "reinitialised_steps": t.reinitialised,
            "position_error_m": f64::from(t.position_error_mm) / 1000.0,
        })
    }
}

/// The board's target directory for a math backend: `target/` for libm
/// (shared with [`qemu::build_firmware`]), `target/micromath/` for
/// micromath, so the two builds do not thrash each other.
pub fn board_target_dir(math: MathBackend) -> Result<PathBuf, BenchError> {
    let t = qemu::board_dir()?.join("target");
    Ok(match math {
        MathBackend::Libm => t,
        MathBackend::Micromath => t.join("micromath"),
    })
}

/// Builds the board (release, every binary) with the given math backend and
/// returns the directory holding the ELFs.
pub fn build_board(math: MathBackend) -> Result<PathBuf, BenchError> {
    if math == MathBackend::Libm {
        let elf = qemu::build_firmware(true)?;
        return match elf.parent() {
            Some(dir) => Ok(dir.to_path_buf()),
            None => Err(BenchError::Qemu(qemu::QemuError::Missing(elf))),
        };
    }
    let target_dir = board_target_dir(math)?;
    qemu::build_board(true, &["micromath"], &target_dir)?;
    Ok(target_dir.join(qemu::BOARD_TARGET).join("release"))
}

/// Builds the Cortex-M0 board (`qemu-microbit`, release, every binary) and
/// returns the directory holding the ELFs.
pub fn build_m0_board() -> Result<PathBuf, BenchError> {
    let elf = qemu::build_firmware_of(&qemu::M0, true)?;
    match elf.parent() {
        Some(dir) => Ok(dir.to_path_buf()),
        None => Err(BenchError::Qemu(qemu::QemuError::Missing(elf))),
    }
}

/// Boots the board's bench ELF in QEMU (`-icount shift=0`), waits for it to
/// finish and parses what it printed.
pub fn run_qemu_bench(elf: &Path) -> Result<QemuReport, BenchError> {
    run_qemu_bench_on(elf, qemu::Machine::Mps2An386)
}

/// [`run_qemu_bench`] on `machine` (the M0 board's bench runs on
/// [`qemu::Machine::Mps2An385`]).
pub fn run_qemu_bench_on(elf: &Path, machine: qemu::Machine) -> Result<QemuReport, BenchError> {
    const TIMEOUT_S: u64 = 900;
    let opts = QemuOptions {
        machine,
        ..QemuOptions::default()
    };
    let mut board = QemuBoard::launch(elf, &opts)?;
    let status = board.wait_timeout(Duration::from_secs(TIMEOUT_S))?;
    let stdout = board.stdout().map_err(BenchError::Stdout)?;
    match status {
        Some(s) if s.success() => QemuReport::parse(&stdout),
        Some(status) => Err(BenchError::BenchFailed {
            status,
            stderr: board.stderr().unwrap_or_default(),
            stdout,
        }),
        None => Err(BenchError::Timeout {
            seconds: TIMEOUT_S,
            stdout,
        }),
    }
}

pub(crate) fn bench_qemu(args: &BenchArgs) -> Result<String, BenchError> {
    if args.steps.is_some() {
        return Err(BenchError::StepsOnQemu);
    }
    if args.workload != Workload::Tracking || args.fov_deg != 360.0 {
        return Err(BenchError::QemuTrackingOnly);
    }
    let math = args.math.unwrap_or(MathBackend::Libm);
    let m0 = args.target == super::BenchTarget::QemuM0;
    let board = if m0 { &qemu::M0 } else { &qemu::M4F };
    let (elf, node_elf) = match &args.firmware {
        Some(elf) => (elf.clone(), elf.with_file_name(board.node_bin)),
        None => {
            let dir = if m0 {
                build_m0_board()?
            } else {
                build_board(math)?
            };
            let bin = if args.arith == crate::sim::Arith::Fixed {
                BENCH_FIXED_BIN
            } else {
                BENCH_BIN
            };
            (dir.join(bin), dir.join(board.node_bin))
        }
    };
    let report = run_qemu_bench_on(&elf, board.bench_machine)?;
    if report.math != math {
        return Err(BenchError::WrongMath {
            elf,
            built: report.math,
            asked: math,
        });
    }
    let case = report
        .case_with(
            args.particles,
            args.detections,
            args.correspondence,
            args.class_confusion,
        )
        .ok_or_else(|| BenchError::NoCase {
            asked: case_label(
                args.particles,
                args.detections,
                args.correspondence,
                args.class_confusion,
            ),
            available: report.cases.iter().map(QemuCase::label).collect(),
        })?;
    let node_sizes = elf_sizes(&node_elf).ok();
    let bench_sizes = elf_sizes(&elf)?;
    let host = host_memory();
    if args.json {
        let mut v = report.case_json(case);
        if let Value::Object(m) = &mut v {
            let mut top = JsonMap::new();
            top.insert("target".into(), json!(args.target.name()));
            top.insert("math".into(), json!(report.math.name()));
            top.append(m);
            top.insert(
                "cases".into(),
                Value::Array(report.cases.iter().map(|c| report.case_json(c)).collect()),
            );
            top.insert(
                "primitives_instructions_per_call".into(),
                json!(report.primitives),
            );
            top.insert(
                "clock_overhead_instructions".into(),
                json!(report.clock_overhead_instructions()),
            );
            top.insert("sizes_m4f".into(), json!(report.sizes));
            top.insert(
                "sizes_host".into(),
                json!({
                    "particle_filter_1024": host.particle_filter_1024,
                    "hil_node_1024_64_64": host.hil_node_1024_64_64,
                    "hil_node_16384_256_1024": host.hil_node_16384_256_1024,
                }),
            );
            top.insert(
                "ram_bytes_per_particle".into(),
                json!(host.ram_bytes_per_particle),
            );
            top.insert("elf_bench".into(), elf_json(&bench_sizes));
            if let Some(n) = &node_sizes {
                top.insert("elf_hil_node".into(), elf_json(n));
            }
            v = Value::Object(top);
        }
        return Ok(serde_json::to_string_pretty(&v)?);
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} ({}, -icount shift=0), {} math: {}: \
         {:.1} instructions per particle-step",
        args.target.name(),
        if m0 && args.arith == crate::sim::Arith::Fixed {
            "Cortex-M0 code, thumbv6m fixed point, on mps2-an385"
        } else if m0 {
            "Cortex-M0 code, thumbv6m soft float, on mps2-an385"
        } else {
            "Cortex-M4F"
        },
        report.math.name(),
        case.label(),
        report.step_instructions_per_particle_step(case)
    );
    let _ = writeln!(
        s,
        "{:>9} {:>10} {:>12} {:>6} {:>12} {:>10} {:>10} {:>10} {:>10}",
        "particles",
        "detections",
        "sensing",
        "steps",
        "instr/p-step",
        "predict",
        "update",
        "estimate",
        "resampled"
    );
    for c in &report.cases {
        let t = &c.totals;
        let ipps = |ticks| report.instructions_per_particle_step(c, ticks);
        let _ = writeln!(
            s,
            "{:>9} {:>10} {:>12} {:>6} {:>12.1} {:>10.1} {:>10.1} {:>10.1} {:>7}/{}",
            c.particles,
            c.detections,
            match c.metric_suffix().as_str() {
                "" => "ids",
                s => s.trim_start_matches('_'),
            },
            t.steps,
            report.step_instructions_per_particle_step(c),
            ipps(t.predict),
            ipps(t.update),
            ipps(t.estimate),
            t.resampled,
            t.steps
        );
    }
    let prims: Vec<String> = report
        .primitives
        .iter()
        .map(|(k, v)| format!("{k} {v:.0}"))
        .collect();
    let _ = writeln!(s, "instructions per call: {}", prims.join(", "));
    let sizes: Vec<String> = report
        .sizes
        .iter()
        .map(|(k, v)| format!("{k} {v} B"))
        .collect();
    let _ = writeln!(
        s,
        "size_of on the {}: {}",
        if m0 { "M0" } else { "M4F" },
        sizes.join(", ")
    );
    let _ = writeln!(
        s,
        "size_of on this host: particle_filter_1024 {} B, hil_node_1024_64_64 {} B, \
         hil_node_16384_256_1024 {} B; {:.3} bytes per particle",
        host.particle_filter_1024,
        host.hil_node_1024_64_64,
        host.hil_node_16384_256_1024,
        host.ram_bytes_per_particle
    );
    let _ = writeln!(s, "bench ELF: {}", elf_line(&bench_sizes));
    if let Some(n) = &node_sizes {
        let _ = write!(s, "HIL node ELF: {}", elf_line(n));
    }
    Ok(s.trim_end().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_bench_output() {
        let out = "bench: math=libm instructions_per_tick=40\n\
                   sizes: particle_filter_1024=20596 hil_node_1024_64_64=25408\n\
                   clock: intervals=1000 ticks=400\n\
                   prim: name=atan2 calls=1000 ticks=2512 empty_ticks=401\n\
                   case: particles=100 detections=1 warmup=20 steps=200 predict=1000 update=2000 estimate=3000 resampled=16 staged=0 reinitialised=0 position_error_mm=158\n\
                   case: particles=100 detections=1 correspondence=class class_confusion_pct=10 warmup=20 steps=200 predict=1 update=2 estimate=3 resampled=0 staged=0 reinitialised=0 position_error_mm=1\n\
                   done\n";
        let r = QemuReport::parse(out).unwrap();
        assert_eq!(r.math, MathBackend::Libm);
        assert_eq!(r.sizes["particle_filter_1024"], 20596);
        assert!((r.primitives["atan2"] - 84.44).abs() < 1e-9);
        let c = r.case(100, 1).unwrap();
        assert_eq!(c.totals.update, 2000);
        // 6000 ticks = 240000 instructions, less 200 × 16 of clock, over 20000.
        assert!(
            (r.step_instructions_per_particle_step(c) - (240_000.0 - 3.0 * 3200.0) / 20_000.0)
                .abs()
                < 1e-9
        );
        // The colour-only case is its own, named by its sensing.
        let class = r
            .case_with(100, 1, BenchCorrespondence::Class, 0.1)
            .unwrap();
        assert_eq!(class.totals.update, 2);
        assert_eq!(class.metric_suffix(), "_class_c10");
        assert_eq!(c.metric_suffix(), "");
        assert!(QemuReport::parse("bench: math=libm instructions_per_tick=40\n").is_err());
    }
}
