//! The QEMU process: [`QemuBoard::launch`] boots an ELF under a supervisor
//! that takes QEMU down with the host, connects the board's UART socket, and
//! the board is then a byte stream until it is dropped.

use super::{find_qemu, io_err, is_executable, QemuError};
use std::ffi::OsString;
use std::fs;
use std::io::{self, Read, Write};
use std::os::unix::fs::DirBuilderExt;
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::thread;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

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
    /// The emulated machine (the M4F board's by default).
    pub machine: Machine,
}

/// The machines the boards run on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Machine {
    /// `mps2-an386`, a Cortex-M4F: `qemu-mps2-an386`.
    #[default]
    Mps2An386,
    /// `microbit`, the nRF51822's Cortex-M0 with 16 KB of RAM:
    /// `qemu-microbit`'s HIL node.
    Microbit,
    /// `mps2-an385`, a Cortex-M3 with 4 MiB of RAM: `qemu-microbit`'s bench
    /// (thumbv6m code, counted the same as on an M0).
    Mps2An385,
}

impl Machine {
    /// QEMU's arguments that select the machine (and its CPU).
    pub fn args(self) -> &'static [&'static str] {
        match self {
            Machine::Mps2An386 => &["-machine", "mps2-an386", "-cpu", "cortex-m4"],
            Machine::Microbit => &["-machine", "microbit"],
            Machine::Mps2An385 => &["-machine", "mps2-an385"],
        }
    }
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
            machine: Machine::default(),
        }
    }
}

/// A fresh private directory under the system temp dir, removed on drop.
#[derive(Debug)]
pub(super) struct TempDir {
    pub(super) path: PathBuf,
}

impl TempDir {
    pub(super) fn new() -> io::Result<TempDir> {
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
    /// Boots `elf` in QEMU (the machine of [`QemuOptions::machine`],
    /// mps2-an386 by default) and connects to its UART.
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
        let dir = TempDir::new().map_err(io_err("creating a temporary directory"))?;
        let socket = dir.path.join("uart0.sock");
        let mut chardev = OsString::from("socket,id=s0,path=");
        chardev.push(socket.as_os_str());
        chardev.push(",server=on,wait=on");
        let serial = vec![
            "-chardev".into(),
            chardev,
            "-serial".into(),
            "chardev:s0".into(),
        ];
        let (child, lifeline, command) = spawn(elf, opts, serial, None, &dir)?;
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

/// Boots `elf` with the board's UART on `serial` (QEMU arguments) under the
/// [`SUPERVISOR`], its stdout and stderr captured into `dir`.
pub(super) fn spawn(
    elf: &Path,
    opts: &QemuOptions,
    serial: Vec<OsString>,
    monitor: Option<&Path>,
    dir: &TempDir,
) -> Result<(Child, Option<ChildStdin>, Vec<OsString>), QemuError> {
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
    let mut args: Vec<OsString> = opts.machine.args().iter().map(OsString::from).collect();
    args.extend(
        [
            "-display",
            "none",
            "-semihosting-config",
            "enable=on,target=native",
        ]
        .iter()
        .map(OsString::from),
    );
    args.push("-monitor".into());
    match monitor {
        Some(sock) => {
            let mut m = OsString::from("unix:");
            m.push(sock.as_os_str());
            m.push(",server=on,wait=off");
            args.push(m);
        }
        None => args.push("none".into()),
    }
    args.extend(serial);
    if let Some(shift) = opts.icount_shift {
        args.push("-icount".into());
        args.push(format!("shift={shift}").into());
    }
    args.extend(opts.extra_args.iter().cloned());
    args.push("-kernel".into());
    args.push(elf.as_os_str().to_owned());

    let stdout =
        fs::File::create(dir.path.join("stdout")).map_err(io_err("creating QEMU's stdout file"))?;
    let stderr =
        fs::File::create(dir.path.join("stderr")).map_err(io_err("creating QEMU's stderr file"))?;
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
    Ok((child, lifeline, command))
}

/// QEMU while the host is still connecting (or, for [`QemuPty`](super::QemuPty),
/// for the board's whole life): kills it if dropped.
#[derive(Debug)]
pub(super) struct Launching {
    pub(super) child: Option<Child>,
    pub(super) lifeline: Option<ChildStdin>,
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

    pub(super) fn defuse(mut self) -> (Child, Option<ChildStdin>) {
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
