//! The QEMU board with its UART on a pseudo-terminal (`-serial pty`): the
//! way `--target serial` is tested without hardware.
//!
//! [`QemuPty::launch`] boots an ELF as [`QemuBoard::launch`] does, but QEMU
//! gives its UART0 a fresh `/dev/pts/N`, which it prints on its stdout
//! (`char device redirected to /dev/pts/N (label serial0)`);
//! [`QemuPty::pty`] is that path, for `--target serial --port`. The QEMU
//! monitor listens on a Unix socket, so a test can reset the machine in
//! the middle of a run ([`QemuPty::system_reset`]). Dropping it kills QEMU.
//!
//! [`QemuBoard::launch`]: super::QemuBoard::launch
//!
//! # Examples
//!
//! ```no_run
//! use host_sim::link::{Client, SerialOptions, SerialTransport};
//! use host_sim::qemu::{build_firmware, QemuOptions, QemuPty};
//!
//! let board = QemuPty::launch(&build_firmware(true)?, &QemuOptions::default())?;
//! let port = SerialTransport::open(&SerialOptions::new(board.pty()))?;
//! let mut client = Client::new(Box::new(port), None);
//! assert!(client.hello()?.particle_capacity > 0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use super::process::{spawn, Launching, TempDir};
use super::{io_err, QemuError};
use std::fs;
use std::io::{self, Read, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::thread;
use std::time::{Duration, Instant};

/// The firmware in QEMU, its UART0 on a pseudo-terminal.
#[derive(Debug)]
pub struct QemuPty {
    guard: Launching,
    pty: PathBuf,
    dir: TempDir,
}

impl QemuPty {
    /// Boots `elf` with `-serial pty` and waits (up to
    /// `opts.connect_timeout`) for QEMU to name the pseudo-terminal.
    /// `opts.read_timeout` and `opts.write_timeout` do not apply: the
    /// port's user sets its own.
    pub fn launch(elf: &Path, opts: &super::QemuOptions) -> Result<QemuPty, QemuError> {
        let dir = TempDir::new().map_err(io_err("creating a temporary directory"))?;
        let monitor = dir.path.join("monitor.sock");
        let serial = vec!["-serial".into(), "pty".into()];
        let (child, lifeline, _) = spawn(elf, opts, serial, Some(&monitor), &dir)?;
        let mut guard = Launching {
            child: Some(child),
            lifeline,
        };
        let start = Instant::now();
        let read = |name: &str| fs::read_to_string(dir.path.join(name)).unwrap_or_default();
        loop {
            if let Some(pty) = read("stdout")
                .lines()
                .find_map(|l| l.strip_prefix("char device redirected to "))
                .and_then(|rest| rest.split_whitespace().next())
            {
                return Ok(QemuPty {
                    pty: PathBuf::from(pty),
                    guard,
                    dir,
                });
            }
            if let Some(child) = guard.child.as_mut() {
                if let Some(status) = child
                    .try_wait()
                    .map_err(io_err("polling QEMU's exit status"))?
                {
                    return Err(QemuError::ExitedEarly {
                        status,
                        stderr: read("stderr"),
                    });
                }
            }
            if start.elapsed() >= opts.connect_timeout {
                return Err(QemuError::ConnectTimeout {
                    socket: dir.path.join("stdout"),
                    waited: start.elapsed(),
                    stderr: read("stderr"),
                });
            }
            thread::sleep(Duration::from_millis(10));
        }
    }

    /// The pseudo-terminal the board's UART0 is on.
    pub fn pty(&self) -> &Path {
        &self.pty
    }

    /// Resets the machine through the QEMU monitor (`system_reset`): the
    /// firmware boots again from its reset vector, its RAM as the reset
    /// left it, the pseudo-terminal unchanged.
    pub fn system_reset(&self) -> Result<(), QemuError> {
        let sock = self.dir.path.join("monitor.sock");
        let err = io_err(format!("resetting QEMU through {}", sock.display()));
        let mut m = UnixStream::connect(&sock).map_err(io_err("connecting to the QEMU monitor"))?;
        m.set_read_timeout(Some(Duration::from_secs(5)))
            .map_err(io_err("setting the monitor's timeout"))?;
        // The banner ends in the prompt; then the command, echoed.
        read_until(&mut m, b"(qemu) ").map_err(io_err("reading the monitor's banner"))?;
        m.write_all(b"system_reset\n").map_err(err)?;
        read_until(&mut m, b"(qemu) ").map_err(io_err("reading the monitor's answer"))?;
        Ok(())
    }

    /// Everything QEMU wrote to stdout so far (its pty line, then the
    /// firmware's semihosting output).
    pub fn stdout(&self) -> io::Result<String> {
        fs::read_to_string(self.dir.path.join("stdout"))
    }

    /// QEMU's exit status if it has exited, without blocking.
    pub fn try_wait(&mut self) -> Result<Option<ExitStatus>, QemuError> {
        match self.guard.child.as_mut() {
            Some(c) => c.try_wait().map_err(io_err("polling QEMU's exit status")),
            None => Ok(None),
        }
    }
}

/// Reads until `end` has been seen.
fn read_until(s: &mut UnixStream, end: &[u8]) -> io::Result<()> {
    let mut seen = Vec::new();
    let mut buf = [0u8; 256];
    while !seen.ends_with(end) {
        let n = s.read(&mut buf)?;
        if n == 0 {
            return Err(io::ErrorKind::UnexpectedEof.into());
        }
        seen.extend(&buf[..n]);
    }
    Ok(())
}
