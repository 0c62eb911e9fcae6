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

use std::ffi::{OsStr, OsString};
use std::fmt;
use std::fs;
use std::io::{self, Read, Write};
use std::os::unix::fs::DirBuilderExt;
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::thread;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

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

/// How the board is started and talked to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct QemuOptions {
    /// `-icount shift=N`: with `Some(0)` (the default) one guest instruction
    /// is one virtual nanosecond, so the firmware's SysTick counts are
    /// deterministic. `None` runs QEMU in its default (wall-clock) mode.
    pub icount_shift: Option<u8>,
    /// How long to wait for QEMU to open the UART socket.
    pub connect_timeout: Duration,
    /// Read timeout of the UART stream (`None`: block forever). A read that
    /// times out fails with [`io::ErrorKind::WouldBlock`] or
    /// [`io::ErrorKind::TimedOut`].
    pub read_timeout: Option<Duration>,
    /// Write timeout of the UART stream (`None`: block forever).
    pub write_timeout: Option<Duration>,
    /// The QEMU binary; `None` uses [`find_qemu`].
    pub qemu: Option<PathBuf>,
    /// Extra arguments, appended before `-kernel`.
    pub extra_args: Vec<OsString>,
}

impl Default for QemuOptions {
    fn default() -> Self {
        QemuOptions {
            icount_shift: Some(0),
            connect_timeout: Duration::from_secs(10),
            read_timeout: Some(Duration::from_secs(30)),
            write_timeout: Some(Duration::from_secs(30)),
            qemu: None,
            extra_args: Vec::new(),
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
                write!(f, "building the {BOARD_BIN} firmware failed ({status})")?;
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

fn io_err(context: impl Into<String>) -> impl FnOnce(io::Error) -> QemuError {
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

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// A fresh private directory under the system temp dir, removed on drop.
#[derive(Debug)]
struct TempDir {
    path: PathBuf,
}

impl TempDir {
    fn new() -> io::Result<TempDir> {
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        // Unix socket paths are limited to ~108 bytes: fall back to /tmp
        // when $TMPDIR is deep.
        let mut base = std::env::temp_dir();
        if base.as_os_str().len() > 60 {
            base = PathBuf::from("/tmp");
        }
        let nanos = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        loop {
            let n = COUNTER.fetch_add(1, Ordering::Relaxed);
            let path = base.join(format!("qemu-board-{}-{n}-{nanos:08x}", std::process::id()));
            match fs::DirBuilder::new().mode(0o700).create(&path) {
                Ok(()) => return Ok(TempDir { path }),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(e),
            }
        }
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.path);
    }
}

/// The supervisor QEMU runs under (`sh -c SUPERVISOR qemu ARGS…`): it
/// starts QEMU, kills it when its own stdin (a pipe from the host) reaches
/// end of file, and exits with QEMU's status. Background jobs of a
/// non-interactive shell get `/dev/null` as stdin, hence the explicit fd 3.
const SUPERVISOR: &str = r#"exec 3<&0
"$0" "$@" </dev/null &
q=$!
( while read -r _; do :; done; kill -KILL "$q" 2>/dev/null ) <&3 &
w=$!
exec 3<&-
wait "$q"
s=$?
kill "$w" 2>/dev/null
exit "$s""#;

/// The firmware running in QEMU, connected by its UART0.
///
/// Read and write it like any byte stream; the timeouts are those of
/// [`QemuOptions`] and can be changed with [`QemuBoard::set_read_timeout`]
/// and [`QemuBoard::set_write_timeout`]. Dropping it kills QEMU.
#[derive(Debug)]
pub struct QemuBoard {
    child: Child,
    /// Closing this pipe tells the supervisor to kill QEMU.
    lifeline: Option<ChildStdin>,
    stream: UnixStream,
    status: Option<ExitStatus>,
    command: Vec<OsString>,
    dir: TempDir,
}

impl QemuBoard {
    /// Boots `elf` in QEMU's mps2-an386 and connects to its UART0.
    ///
    /// QEMU is started as
    /// `qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -display none
    /// -monitor none -semihosting-config enable=on,target=native
    /// -chardev socket,id=s0,path=SOCK,server=on,wait=on -serial chardev:s0
    /// [-icount shift=N] [extra args] -kernel ELF`, with its stdout and stderr
    /// (semihosting output and QEMU's own messages) captured to files, see
    /// [`QemuBoard::stdout`]. With `wait=on` the machine does not start until
    /// the host has connected, so no byte the firmware sends is lost.
    pub fn launch(elf: &Path, opts: &QemuOptions) -> Result<QemuBoard, QemuError> {
        if !elf.is_file() {
            return Err(QemuError::Missing(elf.to_path_buf()));
        }
        let qemu = match &opts.qemu {
            Some(q) if is_executable(q) => q.clone(),
            Some(q) => {
                return Err(QemuError::NotFound {
                    searched: format!("at {}", q.display()),
                })
            }
            None => find_qemu()?,
        };
        let dir = TempDir::new().map_err(io_err("creating a temporary directory"))?;
        let socket = dir.path.join("uart0.sock");
        let mut args: Vec<OsString> = [
            "-machine",
            "mps2-an386",
            "-cpu",
            "cortex-m4",
            "-display",
            "none",
            "-monitor",
            "none",
            "-semihosting-config",
            "enable=on,target=native",
            "-chardev",
        ]
        .iter()
        .map(OsString::from)
        .collect();
        let mut chardev = OsString::from("socket,id=s0,path=");
        chardev.push(socket.as_os_str());
        chardev.push(",server=on,wait=on");
        args.push(chardev);
        args.extend(["-serial", "chardev:s0"].map(OsString::from));
        if let Some(shift) = opts.icount_shift {
            args.push("-icount".into());
            args.push(format!("shift={shift}").into());
        }
        args.extend(opts.extra_args.iter().cloned());
        args.push("-kernel".into());
        args.push(elf.as_os_str().to_owned());

        let stdout = fs::File::create(dir.path.join("stdout"))
            .map_err(io_err("creating QEMU's stdout file"))?;
        let stderr = fs::File::create(dir.path.join("stderr"))
            .map_err(io_err("creating QEMU's stderr file"))?;
        let mut child = Command::new("/bin/sh")
            .arg("-c")
            .arg(SUPERVISOR)
            .arg(&qemu)
            .args(&args)
            .stdin(Stdio::piped())
            .stdout(stdout)
            .stderr(stderr)
            .spawn()
            .map_err(io_err(format!("starting {} under /bin/sh", qemu.display())))?;
        let lifeline = child.stdin.take();
        let mut command = vec![qemu.into_os_string()];
        command.extend(args);

        // From here on, an early return drops `guard`, which kills QEMU.
        let mut guard = Launching {
            child: Some(child),
            lifeline,
        };
        let stream = guard.connect(&socket, opts.connect_timeout, &dir.path)?;
        stream
            .set_read_timeout(opts.read_timeout)
            .map_err(io_err("setting the read timeout"))?;
        stream
            .set_write_timeout(opts.write_timeout)
            .map_err(io_err("setting the write timeout"))?;
        let (child, lifeline) = guard.defuse();
        Ok(QemuBoard {
            child,
            lifeline,
            stream,
            status: None,
            command,
            dir,
        })
    }

    /// The UART stream itself (to split reading and writing across
    /// threads, use [`UnixStream::try_clone`] on it).
    pub fn stream(&mut self) -> &mut UnixStream {
        &mut self.stream
    }

    /// Sets the UART read timeout (`None`: block forever).
    pub fn set_read_timeout(&self, timeout: Option<Duration>) -> io::Result<()> {
        self.stream.set_read_timeout(timeout)
    }

    /// Sets the UART write timeout (`None`: block forever).
    pub fn set_write_timeout(&self, timeout: Option<Duration>) -> io::Result<()> {
        self.stream.set_write_timeout(timeout)
    }

    /// Waits for QEMU to exit and returns its status: success when the
    /// firmware exited through semihosting with success, code 1 when it
    /// reported failure (a panic, say). Blocks until then; see
    /// [`QemuBoard::wait_timeout`].
    pub fn wait(&mut self) -> Result<ExitStatus, QemuError> {
        if let Some(s) = self.status {
            return Ok(s);
        }
        let s = self
            .child
            .wait()
            .map_err(io_err("waiting for QEMU to exit"))?;
        self.status = Some(s);
        Ok(s)
    }

    /// Waits at most `timeout` for QEMU to exit: `Ok(None)` if it is still
    /// running then (it keeps running; drop the board to kill it).
    pub fn wait_timeout(&mut self, timeout: Duration) -> Result<Option<ExitStatus>, QemuError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.try_wait()? {
                return Ok(Some(s));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            thread::sleep(Duration::from_millis(5));
        }
    }

    /// QEMU's exit status if it has exited, without blocking.
    pub fn try_wait(&mut self) -> Result<Option<ExitStatus>, QemuError> {
        if self.status.is_none() {
            self.status = self
                .child
                .try_wait()
                .map_err(io_err("polling QEMU's exit status"))?;
        }
        Ok(self.status)
    }

    /// Kills QEMU now (a no-op once it has exited) and reaps it.
    pub fn kill(&mut self) -> Result<ExitStatus, QemuError> {
        if let Some(s) = self.try_wait()? {
            return Ok(s);
        }
        // Closing the lifeline makes the supervisor kill QEMU and exit.
        self.lifeline = None;
        if let Some(s) = self.wait_timeout(Duration::from_secs(5))? {
            return Ok(s);
        }
        // The supervisor did not react: kill it the hard way.
        let _ = self.child.kill();
        self.wait()
    }

    /// Everything QEMU wrote to stdout so far: the firmware's semihosting
    /// output (`hprintln!`).
    pub fn stdout(&self) -> io::Result<String> {
        fs::read_to_string(self.dir.path.join("stdout"))
    }

    /// Everything QEMU wrote to stderr so far: the firmware's semihosting
    /// stderr (`heprintln!`, panic messages) and QEMU's own warnings.
    pub fn stderr(&self) -> io::Result<String> {
        fs::read_to_string(self.dir.path.join("stderr"))
    }

    /// The QEMU command line (binary first), for logs.
    pub fn command_line(&self) -> &[OsString] {
        &self.command
    }

    /// The Unix socket QEMU's UART0 listens on.
    pub fn socket_path(&self) -> PathBuf {
        self.dir.path.join("uart0.sock")
    }
}

impl Read for QemuBoard {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        self.stream.read(buf)
    }
}

impl Write for QemuBoard {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.stream.write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.stream.flush()
    }
}

impl Drop for QemuBoard {
    fn drop(&mut self) {
        let _ = self.stream.shutdown(std::net::Shutdown::Both);
        let _ = self.kill();
        // `dir` is dropped after this, removing the socket and the logs.
    }
}

/// QEMU while the host is still connecting: kills it if dropped.
struct Launching {
    child: Option<Child>,
    lifeline: Option<ChildStdin>,
}

impl Launching {
    /// Connects to `socket` as soon as QEMU listens on it.
    fn connect(
        &mut self,
        socket: &Path,
        timeout: Duration,
        dir: &Path,
    ) -> Result<UnixStream, QemuError> {
        let start = Instant::now();
        let stderr = || fs::read_to_string(dir.join("stderr")).unwrap_or_default();
        loop {
            if let Some(child) = self.child.as_mut() {
                if let Some(status) = child
                    .try_wait()
                    .map_err(io_err("polling QEMU's exit status"))?
                {
                    return Err(QemuError::ExitedEarly {
                        status,
                        stderr: stderr(),
                    });
                }
            }
            if socket.exists() {
                match UnixStream::connect(socket) {
                    Ok(s) => return Ok(s),
                    // Bound but not yet listening, or just being replaced.
                    Err(e)
                        if matches!(
                            e.kind(),
                            io::ErrorKind::ConnectionRefused | io::ErrorKind::NotFound
                        ) => {}
                    Err(e) => return Err(io_err(format!("connecting to {}", socket.display()))(e)),
                }
            }
            if start.elapsed() >= timeout {
                return Err(QemuError::ConnectTimeout {
                    socket: socket.to_path_buf(),
                    waited: start.elapsed(),
                    stderr: stderr(),
                });
            }
            thread::sleep(Duration::from_millis(10));
        }
    }

    fn defuse(mut self) -> (Child, Option<ChildStdin>) {
        let child = self.child.take().expect("Launching holds the child");
        (child, self.lifeline.take())
    }
}

impl Drop for Launching {
    fn drop(&mut self) {
        self.lifeline = None;
        if let Some(mut child) = self.child.take() {
            let deadline = Instant::now() + Duration::from_secs(5);
            while Instant::now() < deadline {
                if let Ok(Some(_)) = child.try_wait() {
                    return;
                }
                thread::sleep(Duration::from_millis(5));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The board package directory, found from this crate's manifest directory
/// (`host-sim/` or `tests/`, both one level below the repository root).
pub fn board_dir() -> Result<PathBuf, QemuError> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(BOARD_DIR);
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
    let dir = board_dir()?;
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
            k.starts_with("CARGO_PROFILE_") || k.starts_with("CARGO_TARGET_THUMBV7EM_NONE_EABIHF_")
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
    let dir = board_dir()?;
    build_board(release, &[], &dir.join("target"))?;
    let elf = elf_path(release, BOARD_BIN)?;
    if elf.is_file() {
        Ok(elf)
    } else {
        Err(QemuError::Missing(elf))
    }
}

/// Where the board build puts binary `bin` (`BOARD_BIN` or `SELFTEST_BIN`).
pub fn elf_path(release: bool, bin: &str) -> Result<PathBuf, QemuError> {
    Ok(board_dir()?
        .join("target")
        .join(BOARD_TARGET)
        .join(if release { "release" } else { "debug" })
        .join(bin))
}
