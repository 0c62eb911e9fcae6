//! Helpers shared by the workspace integration tests in `tests/tests/`.

use host_sim::config::SimConfig;
use host_sim::output::Summary;
use host_sim::qemu::{self, QemuError};
use host_sim::record::RunRecord;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Runs a configuration in-process and summarises it.
pub fn run_sil(cfg: &SimConfig) -> (RunRecord, Summary) {
    let rec = host_sim::sim::run(cfg, &mut |_, _| {}).expect("simulation runs");
    let summary = Summary::of(&rec, cfg, true);
    (rec, summary)
}

/// The default configuration with `steps` steps from `seed`.
pub fn cfg(steps: u32, seed: u64) -> SimConfig {
    SimConfig {
        steps,
        seed,
        ..SimConfig::default()
    }
}

/// Runs a configuration on `target`, over a faulty link if `faults` says so.
pub fn run_on(
    cfg: &SimConfig,
    target: host_sim::sim::Target,
    faults: Option<host_sim::link::LinkFaults>,
) -> host_sim::sim::RunOutput {
    let opts = host_sim::sim::RunOptions {
        target,
        faults,
        arith: host_sim::sim::Arith::Float,
    };
    host_sim::sim::run_with(cfg, &opts, &mut |_, _| {})
        .unwrap_or_else(|e| panic!("run failed: {e}"))
}

/// Whether we run in CI (`CI` set to anything but empty, `0` or `false`),
/// where a missing QEMU is an error.
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "0" && v != "false")
}

/// Builds the QEMU board firmware once per test binary and returns its
/// target directory's release folder; `None` (after a loud message on
/// stderr) when `qemu-system-arm` is missing outside CI, or when
/// `HOST_SIM_SKIP_QEMU` is set (`scripts/ci.sh --quick`).
pub fn qemu_release_dir(what: &str) -> Option<&'static Path> {
    static DIR: OnceLock<Option<PathBuf>> = OnceLock::new();
    DIR.get_or_init(|| {
        let skip = |why: String| {
            // Straight to the stderr handle: the harness captures
            // `eprintln!`, and a skip must be seen.
            let _ = writeln!(
                std::io::stderr(),
                "\n==================================================================\n\
                 SKIPPING the QEMU tests ({what}): {why}\n\
                 (under CI a missing QEMU fails these tests)\n\
                 ==================================================================\n"
            );
            None
        };
        if std::env::var_os("HOST_SIM_SKIP_QEMU").is_some() && !in_ci() {
            return skip("HOST_SIM_SKIP_QEMU is set".into());
        }
        match qemu::find_qemu() {
            Ok(_) => {}
            Err(e @ QemuError::NotFound { .. }) if !in_ci() => return skip(e.to_string()),
            Err(e) => panic!("QEMU tests cannot run: {e}"),
        }
        let elf = qemu::build_firmware(true).unwrap_or_else(|e| panic!("{e}"));
        Some(elf.parent().map(Path::to_path_buf).unwrap_or_default())
    })
    .as_deref()
}
