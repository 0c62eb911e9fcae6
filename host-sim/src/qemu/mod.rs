//! The QEMU board: the real cross-compiled firmware, running in
//! `qemu-system-arm -machine mps2-an386`, as a byte stream to the host.
//!
//! [`QemuBoard::launch`] boots an ELF headless with semihosting (the
//! firmware's exit status becomes QEMU's, its `hprintln!` output QEMU's
//! stdout) and connects the board's UART0 to a Unix socket in a fresh
//! temporary directory. The board then *is* a [`std::io::Read`] +
//! [`std::io::Write`] stream with configurable timeouts; [`QemuBoard::wait`]
//! gives the exit status. [`build_firmware`] builds the board binary.
//!
//! QEMU never outlives its `QemuBoard`: dropping the board (also while
//! unwinding from a panic or returning an error) kills QEMU and removes the
//! temporary directory, and QEMU runs under a small `/bin/sh` supervisor
//! that kills it as soon as the host's end of a pipe closes, so even a host
//! that aborts or is killed takes QEMU with it.
//!
//! # Examples
//!
//! ```no_run
//! use host_sim::qemu::{build_firmware, QemuBoard, QemuOptions};
//! use std::io::{BufRead, BufReader, Write};
//! use std::time::Duration;
//!
//! let elf = build_firmware(true)?;
//! let mut board = QemuBoard::launch(&elf, &QemuOptions::default())?;
//! let mut line = String::new();
//! BufReader::new(&mut board).read_line(&mut line)?; // the self-test line
//! board.write_all(b"ping\x04")?; // echoed, then EOT ends the run
//! let status = board.wait_timeout(Duration::from_secs(10))?;
//! assert!(status.is_some_and(|s| s.success()));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod build;
mod process;
mod pty;

pub use build::{
    board_dir, board_dir_of, build_board, build_board_of, build_firmware, build_firmware_of,
    build_node_of, elf_path, elf_path_of,
};
pub use process::{Machine, QemuBoard, QemuOptions};
pub use pty::QemuPty;

use std::ffi::OsString;
use std::fmt;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::time::Duration;

/// The QEMU binary looked for on `PATH`.
pub const QEMU_BINARY: &str = "qemu-system-arm";

/// The Debian/Ubuntu package that provides [`QEMU_BINARY`].
pub const QEMU_APT_PACKAGE: &str = "qemu-system-arm";

/// Environment variable that, when set, names the QEMU binary to use
/// instead of searching `PATH`.
pub const QEMU_ENV: &str = "QEMU_SYSTEM_ARM";

/// The board package, relative to the repository root.
pub const BOARD_DIR: &str = "firmware/boards/qemu-mps2-an386";

/// The board's build target.
pub const BOARD_TARGET: &str = "thumbv7em-none-eabihf";

/// The board binary's name.
pub const BOARD_BIN: &str = "qemu-mps2-an386";
/// The board's self-test binary (fixed filter scenario, then a UART echo).
pub const SELFTEST_BIN: &str = "selftest";

/// A board package that runs in QEMU: where it is, what it builds for, and
/// on which machine its binaries boot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoardSpec {
    /// The package, relative to the repository root.
    pub dir: &'static str,
    /// Its build target.
    pub target: &'static str,
    /// Its HIL node binary.
    pub node_bin: &'static str,
    /// The machine the HIL node boots on.
    pub node_machine: Machine,
    /// Extra QEMU arguments for the HIL node's machine.
    pub node_args: &'static [&'static str],
    /// The machine its `bench` binary boots on.
    pub bench_machine: Machine,
}

/// The Cortex-M4F board (`--target qemu`).
pub const M4F: BoardSpec = BoardSpec {
    dir: BOARD_DIR,
    target: BOARD_TARGET,
    node_bin: BOARD_BIN,
    node_machine: Machine::Mps2An386,
    node_args: &[],
    bench_machine: Machine::Mps2An386,
};

/// The Cortex-M0 board (`--target qemu-m0`): the HIL node on QEMU's
/// micro:bit as it boots, with the micro:bit v1's 16 KB of RAM (the nodes
/// built for 16 detections a step:
/// firmware/boards/qemu-microbit/README.md), the bench on mps2-an385 (the
/// same thumbv6m code, 4 MiB).
pub const M0: BoardSpec = BoardSpec {
    dir: "firmware/boards/qemu-microbit",
    target: "thumbv6m-none-eabi",
    node_bin: "qemu-microbit",
    node_machine: Machine::Microbit,
    node_args: &[],
    bench_machine: Machine::Mps2An385,
};

/// The M0 board's fixed-point HIL node (`ParticleFilter<N, Fixed>`:
/// `--target qemu-m0 --arith fixed`); [`M0`]'s `node_bin` is the float one.
pub const M0_FIXED_NODE_BIN: &str = "qemu-microbit-fixed";

impl BoardSpec {
    /// Options that boot this board's HIL node.
    pub fn node_options(&self) -> QemuOptions {
        QemuOptions {
            machine: self.node_machine,
            extra_args: self.node_args.iter().map(OsString::from).collect(),
            ..QemuOptions::default()
        }
    }
}

/// What went wrong launching, building or waiting for the board.
#[derive(Debug)]
#[non_exhaustive]
pub enum QemuError {
    /// `qemu-system-arm` is not installed (or not where it was said to be).
    NotFound {
        /// Where it was looked for.
        searched: String,
    },
    /// An I/O operation failed.
    Io {
        /// What was being done.
        context: String,
        /// The error.
        source: io::Error,
    },
    /// QEMU exited before the host could connect to its UART socket.
    ExitedEarly {
        /// QEMU's exit status.
        status: ExitStatus,
        /// What QEMU wrote on stderr.
        stderr: String,
    },
    /// QEMU did not open its UART socket in time.
    ConnectTimeout {
        /// The socket that never accepted a connection.
        socket: PathBuf,
        /// How long the host waited.
        waited: Duration,
        /// What QEMU wrote on stderr meanwhile.
        stderr: String,
    },
    /// `cargo build` of the board failed.
    Build {
        /// The command's exit status.
        status: ExitStatus,
        /// The end of cargo's stderr.
        stderr: String,
    },
    /// A file that should exist does not (the board package or the built ELF).
    Missing(PathBuf),
}

impl fmt::Display for QemuError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            QemuError::NotFound { searched } => write!(
                f,
                "{QEMU_BINARY} not found ({searched}); install the apt package \
                 `{QEMU_APT_PACKAGE}` (apt-get install -y {QEMU_APT_PACKAGE}, or run \
                 scripts/ensure-qemu.sh), or set {QEMU_ENV} to the binary"
            ),
            QemuError::Io { context, source } => write!(f, "{context}: {source}"),
            QemuError::ExitedEarly { status, stderr } => {
                write!(f, "QEMU exited ({status}) before the UART socket opened")?;
                write_stderr(f, stderr)
            }
            QemuError::ConnectTimeout {
                socket,
                waited,
                stderr,
            } => {
                write!(
                    f,
                    "QEMU's UART socket {} did not accept a connection within {waited:?}",
                    socket.display()
                )?;
                write_stderr(f, stderr)
            }
            QemuError::Build { status, stderr } => {
                write!(f, "building the board firmware failed ({status})")?;
                write_stderr(f, stderr)
            }
            QemuError::Missing(path) => write!(f, "{} does not exist", path.display()),
        }
    }
}

fn write_stderr(f: &mut fmt::Formatter<'_>, stderr: &str) -> fmt::Result {
    let stderr = stderr.trim();
    if stderr.is_empty() {
        Ok(())
    } else {
        write!(f, "; stderr:\n{stderr}")
    }
}

impl std::error::Error for QemuError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            QemuError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

pub(crate) fn io_err(context: impl Into<String>) -> impl FnOnce(io::Error) -> QemuError {
    let context = context.into();
    move |source| QemuError::Io { context, source }
}

/// Finds `qemu-system-arm`: the file named by `$QEMU_SYSTEM_ARM` if set,
/// else the first executable of that name on `PATH`.
pub fn find_qemu() -> Result<PathBuf, QemuError> {
    if let Some(p) = std::env::var_os(QEMU_ENV) {
        let p = PathBuf::from(p);
        return if is_executable(&p) {
            Ok(p)
        } else {
            Err(QemuError::NotFound {
                searched: format!("{QEMU_ENV}={}", p.display()),
            })
        };
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .map(|dir| dir.join(QEMU_BINARY))
        .find(|p| is_executable(p))
        .ok_or_else(|| QemuError::NotFound {
            searched: "on PATH".into(),
        })
}

pub(crate) fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}
