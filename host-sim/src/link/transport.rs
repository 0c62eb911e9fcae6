//! A [`Transport`] carries encoded frames to a firmware node and brings
//! its answers back, one frame at a time, as the link delivered them.
//!
//! Frame-level, like smoltcp's `phy::Device` is packet-level: a wrapper
//! (the [`FaultInjector`](super::FaultInjector)) can then damage a frame
//! without the reader above it losing count of the answers.
//!
//! # Examples
//!
//! ```
//! use hil_protocol::{encode_host, HostMsg, MAX_FRAME_LEN, PROTOCOL_VERSION};
//! use host_sim::link::{InProcess, Transport};
//!
//! let mut t = InProcess::<16>::new();
//! let mut buf = [0u8; MAX_FRAME_LEN];
//! let n = encode_host(&HostMsg::Hello { protocol_version: PROTOCOL_VERSION }, &mut buf).unwrap();
//! let sent = t.send(&buf[..n]).unwrap();
//! assert_eq!((sent.frames, sent.answers_due, sent.intact), (1, 1, true));
//! let answer = t.recv_frame().unwrap();
//! assert_eq!(answer.last(), Some(&0));
//! ```

use firmware::filter::{Arith, Float};
use firmware::hil::HilNode;
use std::collections::VecDeque;
use std::io;

/// Landmark capacity of the in-process node.
pub const SIL_LANDMARKS: usize = crate::config::MAX_LANDMARKS as usize;
/// Plan capacity of the in-process node.
pub const SIL_PLAN: usize = crate::config::MAX_PLAN;

/// What one [`Transport::send`] put on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sent {
    /// Frames that went out (a duplicating link sends more than it got).
    pub frames: u32,
    /// Non-empty frames the far end will see, each drawing one answer
    /// (SPEC.md §8).
    pub answers_due: usize,
    /// Whether at least one copy reached the far end as it was given.
    pub intact: bool,
}

impl Sent {
    /// What a faithful pipe makes of `bytes`: every frame as it is.
    pub fn faithful(bytes: &[u8]) -> Sent {
        Sent {
            frames: bytes.iter().filter(|b| **b == 0).count() as u32,
            answers_due: frames_in(bytes),
            intact: true,
        }
    }
}

/// How many answers bytes on the wire draw: one per non-empty frame in
/// them (a bit flip may have split one).
pub fn frames_in(bytes: &[u8]) -> usize {
    bytes.split(|b| *b == 0).filter(|f| !f.is_empty()).count()
}

/// A frame pipe to a firmware node.
pub trait Transport {
    /// Sends encoded frames (each ending in its `0x00`) and says what went
    /// out.
    fn send(&mut self, bytes: &[u8]) -> io::Result<Sent>;
    /// Receives the next frame the far end sent, delimiter included, as the
    /// link delivered it (blocking).
    fn recv_frame(&mut self) -> io::Result<Vec<u8>>;
    /// How long a board needs after acknowledging `Reboot` before it
    /// listens again (none in-process).
    fn reboot_settle(&self) -> std::time::Duration {
        std::time::Duration::from_millis(200)
    }
    /// Nanoseconds the far end's filter spent (predict, update, estimate),
    /// where this process can time it: the in-process node (`None`
    /// elsewhere: a board or QEMU measures its whole step, `step_cycles`).
    fn filter_ns(&self) -> Option<u64> {
        None
    }
}

/// Nanoseconds since the first call: the clock the in-process filter is
/// timed with (a plain `fn`, as the core's `App::set_filter_clock` takes).
pub(crate) fn host_clock_ns() -> u64 {
    static EPOCH: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    EPOCH
        .get_or_init(std::time::Instant::now)
        .elapsed()
        .as_nanos() as u64
}

impl<T: Transport + ?Sized> Transport for Box<T> {
    fn send(&mut self, bytes: &[u8]) -> io::Result<Sent> {
        (**self).send(bytes)
    }

    fn recv_frame(&mut self) -> io::Result<Vec<u8>> {
        (**self).recv_frame()
    }

    fn reboot_settle(&self) -> std::time::Duration {
        (**self).reboot_settle()
    }

    fn filter_ns(&self) -> Option<u64> {
        (**self).filter_ns()
    }
}

impl<T: Transport + ?Sized> Transport for &mut T {
    fn send(&mut self, bytes: &[u8]) -> io::Result<Sent> {
        (**self).send(bytes)
    }

    fn recv_frame(&mut self) -> io::Result<Vec<u8>> {
        (**self).recv_frame()
    }

    fn reboot_settle(&self) -> std::time::Duration {
        (**self).reboot_settle()
    }

    fn filter_ns(&self) -> Option<u64> {
        (**self).filter_ns()
    }
}

/// The firmware's HIL node linked into this process: the `sil` target.
/// Bytes sent are fed to the node at once; its answers wait in a queue.
/// Its filter is timed by this process's clock ([`Transport::filter_ns`]).
pub struct InProcess<const N: usize, A: Arith = Float> {
    node: Box<HilNode<N, SIL_LANDMARKS, SIL_PLAN, A>>,
    outbox: VecDeque<u8>,
    scratch: Vec<u8>,
    /// Filter time of the nodes a `Reboot` replaced, nanoseconds.
    filter_ns_before: u64,
}

impl<const N: usize, A: Arith> InProcess<N, A> {
    /// A fresh node.
    pub fn new() -> Self {
        let mut node = Box::new(HilNode::new());
        node.app_mut().set_filter_clock(Some(host_clock_ns));
        InProcess {
            node,
            outbox: VecDeque::new(),
            scratch: Vec::new(),
            filter_ns_before: 0,
        }
    }

    /// The node, to inspect what the link set up on it.
    pub fn node(&self) -> &HilNode<N, SIL_LANDMARKS, SIL_PLAN, A> {
        &self.node
    }
}

impl<const N: usize, A: Arith> Default for InProcess<N, A> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, A: Arith> Transport for InProcess<N, A> {
    fn send(&mut self, bytes: &[u8]) -> io::Result<Sent> {
        self.scratch.clear();
        // Writing into a Vec cannot fail.
        // Frame by frame, so a `Reboot` takes effect where a board's
        // would: the frames after it reach the fresh node.
        for frame in bytes.split_inclusive(|b| *b == 0) {
            let _ = self.node.receive(frame, &mut self.scratch);
            if self.node.reboot_requested() {
                let boot = self.node.boot() + 1;
                self.filter_ns_before += self.node.app().filter_time();
                *self.node = HilNode::new();
                self.node.set_boot(boot);
                self.node.app_mut().set_filter_clock(Some(host_clock_ns));
            }
        }
        self.outbox.extend(&self.scratch);
        Ok(Sent::faithful(bytes))
    }

    fn reboot_settle(&self) -> std::time::Duration {
        std::time::Duration::ZERO
    }

    fn filter_ns(&self) -> Option<u64> {
        Some(self.filter_ns_before + self.node.app().filter_time())
    }

    fn recv_frame(&mut self) -> io::Result<Vec<u8>> {
        match self.outbox.iter().position(|b| *b == 0) {
            Some(i) => Ok(self.outbox.drain(..=i).collect()),
            None => Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "the in-process firmware has no answer pending",
            )),
        }
    }
}

/// The firmware in QEMU: the `qemu` target.
pub struct QemuTransport(pub crate::qemu::QemuBoard);

impl QemuTransport {
    fn read_byte(&mut self) -> io::Result<u8> {
        let mut b = [0u8; 1];
        match io::Read::read(&mut self.0, &mut b) {
            Ok(0) => Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "QEMU closed the UART",
            )),
            Ok(_) => Ok(b[0]),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) =>
            {
                Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    "the firmware in QEMU did not answer in time",
                ))
            }
            Err(e) => Err(e),
        }
    }
}

impl Transport for QemuTransport {
    fn send(&mut self, bytes: &[u8]) -> io::Result<Sent> {
        io::Write::write_all(&mut self.0, bytes)?;
        io::Write::flush(&mut self.0)?;
        Ok(Sent::faithful(bytes))
    }

    /// Reads byte by byte up to the delimiter, so nothing past the frame
    /// is taken from the socket (a transport has nowhere to keep it): a
    /// frame is at most a few hundred bytes and QEMU's emulation dwarfs
    /// the system calls.
    fn recv_frame(&mut self) -> io::Result<Vec<u8>> {
        let mut frame = Vec::with_capacity(128);
        loop {
            let b = self.read_byte()?;
            frame.push(b);
            if b == 0 {
                return Ok(frame);
            }
        }
    }
}
