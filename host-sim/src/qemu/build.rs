//! Building the board firmware with the cargo that runs this process, the
//! enclosing cargo's environment cleared so the board's own configuration
//! applies.

use super::{io_err, BoardSpec, QemuError, M4F};
use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The board package directory, found from this crate's manifest directory
/// (`host-sim/` or `tests/`, both one level below the repository root).
pub fn board_dir() -> Result<PathBuf, QemuError> {
    board_dir_of(&M4F)
}

/// The package directory of `board`.
pub fn board_dir_of(board: &BoardSpec) -> Result<PathBuf, QemuError> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(board.dir);
    let manifest = dir.join("Cargo.toml");
    if !manifest.is_file() {
        return Err(QemuError::Missing(manifest));
    }
    dir.canonicalize()
        .map_err(io_err(format!("resolving {}", dir.display())))
}

/// Environment variables of an enclosing cargo run that would change how
/// the board builds (its target, target dir, linker flags): removed for the
/// inner `cargo build`. `RUSTFLAGS` in particular would replace the board's
/// `-Tlink.x`.
const CLEARED_ENV: &[&str] = &[
    "CARGO_TARGET_DIR",
    "CARGO_BUILD_TARGET",
    "CARGO_BUILD_TARGET_DIR",
    "CARGO_BUILD_RUSTFLAGS",
    "CARGO_ENCODED_RUSTFLAGS",
    "RUSTFLAGS",
];

/// Builds the board package (`cargo build [--release] [--features ...]`)
/// into `target_dir`, with the environment of an outer `cargo test`
/// (target, flags, profiles) cleared so the board's own configuration
/// applies. Cargo's output is captured; on failure its stderr is in the
/// error.
pub fn build_board(release: bool, features: &[&str], target_dir: &Path) -> Result<(), QemuError> {
    build_board_of(&M4F, release, features, target_dir)
}

/// [`build_board`] for `board`.
pub fn build_board_of(
    board: &BoardSpec,
    release: bool,
    features: &[&str],
    target_dir: &Path,
) -> Result<(), QemuError> {
    let dir = board_dir_of(board)?;
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| OsString::from("cargo"));
    let mut cmd = Command::new(&cargo);
    cmd.current_dir(&dir)
        .arg("build")
        .arg("--target-dir")
        .arg(target_dir);
    if release {
        cmd.arg("--release");
    }
    if !features.is_empty() {
        cmd.arg("--features").arg(features.join(","));
    }
    for var in CLEARED_ENV {
        cmd.env_remove(var);
    }
    for (key, _) in std::env::vars_os() {
        if key.to_str().is_some_and(|k| {
            k.starts_with("CARGO_PROFILE_")
                || k.starts_with("CARGO_TARGET_THUMBV7EM_NONE_EABIHF_")
                || k.starts_with("CARGO_TARGET_THUMBV6M_NONE_EABI_")
        }) {
            cmd.env_remove(key);
        }
    }
    let out = cmd.output().map_err(io_err(format!(
        "running {} build in {}",
        OsStr::new(&cargo).to_string_lossy(),
        dir.display()
    )))?;
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = stderr.lines().rev().take(40).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        return Err(QemuError::Build {
            status: out.status,
            stderr: tail.join("\n"),
        });
    }
    Ok(())
}

/// Builds the board firmware (`cargo build [--release]` in the board
/// package, into its own `target/`) and returns the ELF's path:
/// `firmware/boards/qemu-mps2-an386/target/thumbv7em-none-eabihf/{release,debug}/qemu-mps2-an386`.
///
/// Uses the cargo that runs this process (`$CARGO`) if there is one.
/// Cargo's output is captured; on failure its stderr is in the error.
pub fn build_firmware(release: bool) -> Result<PathBuf, QemuError> {
    build_firmware_of(&M4F, release)
}

/// [`build_firmware`] for `board`: its HIL node's ELF.
pub fn build_firmware_of(board: &BoardSpec, release: bool) -> Result<PathBuf, QemuError> {
    build_node_of(board, board.node_bin, release)
}

/// Builds `board` and returns the ELF of its binary `bin` (a HIL node:
/// [`BoardSpec::node_bin`], or the M0 board's
/// [`M0_FIXED_NODE_BIN`](super::M0_FIXED_NODE_BIN)).
pub fn build_node_of(board: &BoardSpec, bin: &str, release: bool) -> Result<PathBuf, QemuError> {
    let dir = board_dir_of(board)?;
    build_board_of(board, release, &[], &dir.join("target"))?;
    let elf = elf_path_of(board, release, bin)?;
    if elf.is_file() {
        Ok(elf)
    } else {
        Err(QemuError::Missing(elf))
    }
}

/// Where the board build puts binary `bin` (`BOARD_BIN` or `SELFTEST_BIN`).
pub fn elf_path(release: bool, bin: &str) -> Result<PathBuf, QemuError> {
    elf_path_of(&M4F, release, bin)
}

/// Where `board`'s build puts binary `bin`.
pub fn elf_path_of(board: &BoardSpec, release: bool, bin: &str) -> Result<PathBuf, QemuError> {
    Ok(board_dir_of(board)?
        .join("target")
        .join(board.target)
        .join(if release { "release" } else { "debug" })
        .join(bin))
}
