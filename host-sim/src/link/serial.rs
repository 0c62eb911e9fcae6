//! The firmware on a serial port: the `serial` target, a board's UART (the
//! NUCLEO's ST-LINK virtual COM port, `/dev/ttyACM0`) or a QEMU board's
//! UART on a pseudo-terminal (`-serial pty`, `/dev/pts/N`).
//!
//! The same frames as [`QemuTransport`](super::QemuTransport), over the
//! [`serialport`] crate (built without its libudev port enumeration, so it
//! needs no system library). The port is opened exclusively (`TIOCEXCL` and
//! an exclusive `flock`), raw, 8N1, no flow control; opening clears what
//! the port had buffered and sends a lone frame delimiter, so a firmware
//! left mid-frame by an earlier run starts the first frame clean.
//!
//! Unlike the in-process and QEMU pipes, a real port can go silent: every
//! read has a timeout, and a port that says nothing for that long fails the
//! run with [`io::ErrorKind::TimedOut`] and a message naming the port.
//!
//! # Examples
//!
//! ```no_run
//! use host_sim::link::{Client, SerialOptions, SerialTransport};
//! let port = SerialTransport::open(&SerialOptions::new("/dev/ttyACM0"))?;
//! let mut client = Client::new(Box::new(port), None);
//! println!("{:?}", client.hello()?);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use super::transport::{Sent, Transport};
use std::collections::VecDeque;
use std::fmt;
use std::io::{self, Read, Write};
use std::path::PathBuf;
use std::time::Duration;

/// The baud rate of the boards' HIL builds.
pub const DEFAULT_BAUD: u32 = 115_200;

/// How long a port may stay silent when an answer is due, by default.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(5);

/// How to open a port.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SerialOptions {
    /// The device, `/dev/ttyACM0` or `/dev/pts/N`.
    pub port: PathBuf,
    /// Bits per second (a pseudo-terminal ignores it).
    pub baud: u32,
    /// Longest silence while an answer is due.
    pub timeout: Duration,
}

impl SerialOptions {
    /// `port` at [`DEFAULT_BAUD`] with [`DEFAULT_TIMEOUT`].
    pub fn new(port: impl Into<PathBuf>) -> Self {
        SerialOptions {
            port: port.into(),
            baud: DEFAULT_BAUD,
            timeout: DEFAULT_TIMEOUT,
        }
    }
}

/// Why a port could not be opened.
#[derive(Debug)]
#[non_exhaustive]
pub enum SerialError {
    /// No such device.
    Missing(PathBuf),
    /// Another program holds the port (it is opened exclusively).
    Busy(PathBuf),
    /// Opening or setting up the port failed otherwise.
    Open {
        /// The device.
        port: PathBuf,
        /// What the serial layer said.
        source: serialport::Error,
    },
}

impl fmt::Display for SerialError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SerialError::Missing(p) => write!(
                f,
                "serial port {} does not exist (is the board plugged in? `ls /dev/ttyACM*`)",
                p.display()
            ),
            SerialError::Busy(p) => write!(
                f,
                "serial port {} is busy: another program has it open",
                p.display()
            ),
            SerialError::Open { port, source } => {
                write!(f, "cannot open serial port {}: {source}", port.display())
            }
        }
    }
}

impl std::error::Error for SerialError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SerialError::Open { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// A firmware node on a serial port.
pub struct SerialTransport {
    port: Box<dyn serialport::SerialPort>,
    name: PathBuf,
    timeout: Duration,
    /// Bytes read past the last frame handed out.
    inbox: VecDeque<u8>,
}

impl SerialTransport {
    /// Opens the port (see the module docs).
    pub fn open(opts: &SerialOptions) -> Result<SerialTransport, SerialError> {
        let path = opts.port.to_string_lossy();
        let port = serialport::new(path, opts.baud)
            .timeout(opts.timeout)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .open()
            .map_err(|e| classify(&opts.port, e))?;
        let mut t = SerialTransport {
            port,
            name: opts.port.clone(),
            timeout: opts.timeout,
            inbox: VecDeque::new(),
        };
        let open_err = |port: &PathBuf| {
            let port = port.clone();
            move |e: io::Error| SerialError::Open {
                port,
                source: e.into(),
            }
        };
        t.port
            .clear(serialport::ClearBuffer::All)
            .map_err(|e| SerialError::Open {
                port: opts.port.clone(),
                source: e,
            })?;
        // An empty frame draws no answer (SPEC.md §8) and ends whatever
        // the firmware's decoder held.
        t.port.write_all(&[0]).map_err(open_err(&opts.port))?;
        t.port.flush().map_err(open_err(&opts.port))?;
        Ok(t)
    }

    /// The device this transport talks to.
    pub fn port_name(&self) -> &std::path::Path {
        &self.name
    }

    fn fill(&mut self) -> io::Result<()> {
        let mut buf = [0u8; 256];
        match self.port.read(&mut buf) {
            Ok(0) => Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                format!("serial port {} closed", self.name.display()),
            )),
            Ok(n) => {
                self.inbox.extend(&buf[..n]);
                Ok(())
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock
                ) =>
            {
                Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    format!(
                        "serial port {} was silent for {:?} while an answer was due \
                         (is the board running its HIL build, at this baud rate?)",
                        self.name.display(),
                        self.timeout
                    ),
                ))
            }
            Err(e) => Err(io::Error::new(
                e.kind(),
                format!("serial port {}: {e}", self.name.display()),
            )),
        }
    }
}

/// Names the usual ways opening fails.
fn classify(port: &std::path::Path, e: serialport::Error) -> SerialError {
    match e.kind() {
        serialport::ErrorKind::Io(io::ErrorKind::NotFound) => SerialError::Missing(port.into()),
        // serialport reports a held lock (TIOCEXCL or flock) as NoDevice.
        serialport::ErrorKind::NoDevice if port.exists() => SerialError::Busy(port.into()),
        serialport::ErrorKind::NoDevice => SerialError::Missing(port.into()),
        _ => SerialError::Open {
            port: port.into(),
            source: e,
        },
    }
}

impl Transport for SerialTransport {
    fn send(&mut self, bytes: &[u8]) -> io::Result<Sent> {
        self.port.write_all(bytes)?;
        // Out of the OS buffer, onto the wire, before the answer is awaited.
        self.port.flush()?;
        Ok(Sent::faithful(bytes))
    }

    fn recv_frame(&mut self) -> io::Result<Vec<u8>> {
        loop {
            if let Some(i) = self.inbox.iter().position(|b| *b == 0) {
                return Ok(self.inbox.drain(..=i).collect());
            }
            self.fill()?;
        }
    }
}
