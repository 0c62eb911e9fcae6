//! Received bytes from a UART interrupt to the main loop, and the UARTs as
//! `embedded-io` 0.7 streams.
//!
//! The USART data register holds one byte: at 115,200 baud a byte arrives
//! every 87 µs, far more often than the 10 Hz control loop looks. So each
//! receive interrupt moves its byte into a [`ByteRing`], a single-producer
//! (that interrupt) single-consumer (the main loop) queue made only of
//! atomics, so neither side ever blocks the other and no `unsafe` is needed.
//! [`RingReader`] is the main loop's end as an [`embedded_io::Read`] +
//! [`embedded_io::ReadReady`], which is what `robot_drivers`'
//! `UartCamera` reads. [`BlockingTx`] is a USART transmitter as an
//! [`embedded_io::Write`], which is what `firmware::hil::HilNode` answers on.
//!
//! Bytes are never lost silently: a full ring, a USART overrun and a line
//! error (framing, noise, parity) are counted, and the reader reports each
//! new count once as an error.

use core::sync::atomic::{AtomicU32, AtomicU8, AtomicUsize, Ordering};
use stm32f4xx_hal::prelude::*;
use stm32f4xx_hal::serial;

/// A fixed-capacity byte queue between one interrupt (the producer) and the
/// main loop (the consumer). `N` must be a power of two.
pub struct ByteRing<const N: usize> {
    buf: [AtomicU8; N],
    /// Bytes ever pushed (wraps); only the producer stores it.
    head: AtomicUsize,
    /// Bytes ever popped (wraps); only the consumer stores it.
    tail: AtomicUsize,
    /// Bytes dropped because the ring was full.
    full_drops: AtomicU32,
    /// USART overruns (a byte lost in the peripheral).
    overruns: AtomicU32,
    /// Framing, noise and parity errors.
    line_errors: AtomicU32,
}

impl<const N: usize> ByteRing<N> {
    const MASK: usize = {
        assert!(N.is_power_of_two());
        N - 1
    };

    /// An empty ring.
    pub const fn new() -> Self {
        ByteRing {
            buf: [const { AtomicU8::new(0) }; N],
            head: AtomicUsize::new(0),
            tail: AtomicUsize::new(0),
            full_drops: AtomicU32::new(0),
            overruns: AtomicU32::new(0),
            line_errors: AtomicU32::new(0),
        }
    }

    /// Producer: appends a byte; counts it as dropped if the ring is full.
    pub fn push(&self, byte: u8) {
        let head = self.head.load(Ordering::Relaxed);
        let tail = self.tail.load(Ordering::Acquire);
        if head.wrapping_sub(tail) >= N {
            self.full_drops.fetch_add(1, Ordering::Relaxed);
            return;
        }
        self.buf[head & Self::MASK].store(byte, Ordering::Relaxed);
        self.head.store(head.wrapping_add(1), Ordering::Release);
    }

    /// Producer: records a receive error.
    pub fn record_error(&self, e: serial::Error) {
        match e {
            serial::Error::Overrun => self.overruns.fetch_add(1, Ordering::Relaxed),
            _ => self.line_errors.fetch_add(1, Ordering::Relaxed),
        };
    }

    /// Consumer: moves up to `out.len()` bytes out; returns how many.
    pub fn pop_into(&self, out: &mut [u8]) -> usize {
        let tail = self.tail.load(Ordering::Relaxed);
        let head = self.head.load(Ordering::Acquire);
        let n = head.wrapping_sub(tail).min(out.len());
        for (i, slot) in out[..n].iter_mut().enumerate() {
            *slot = self.buf[tail.wrapping_add(i) & Self::MASK].load(Ordering::Relaxed);
        }
        self.tail.store(tail.wrapping_add(n), Ordering::Release);
        n
    }

    /// Whether there is nothing to pop.
    pub fn is_empty(&self) -> bool {
        self.head.load(Ordering::Acquire) == self.tail.load(Ordering::Relaxed)
    }

    /// The loss counters: (ring full, USART overrun, line errors).
    pub fn losses(&self) -> (u32, u32, u32) {
        (
            self.full_drops.load(Ordering::Relaxed),
            self.overruns.load(Ordering::Relaxed),
            self.line_errors.load(Ordering::Relaxed),
        )
    }
}

/// Drains a USART receiver into a ring: every byte waiting, every error
/// counted. Called from the USART's interrupt.
pub fn drain_rx<U: serial::Instance, const N: usize>(
    rx: &mut serial::Rx<U, u8>,
    ring: &ByteRing<N>,
) {
    // At most a few bytes wait (the register holds one); bound the loop.
    for _ in 0..4 {
        match rx.read() {
            Ok(b) => ring.push(b),
            Err(stm32f4xx_hal::nb::Error::WouldBlock) => return,
            Err(stm32f4xx_hal::nb::Error::Other(e)) => ring.record_error(e),
        }
    }
}

/// Why a [`RingReader`] read failed: bytes were lost before the ones it
/// returns next.
#[derive(Clone, Copy, Debug, PartialEq, Eq, defmt::Format)]
pub enum RxError {
    /// Bytes were lost (ring full or USART overrun).
    Lost,
    /// A framing, noise or parity error (wrong baud rate, bad wiring).
    Line,
}

impl core::fmt::Display for RxError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            RxError::Lost => "received bytes were lost",
            RxError::Line => "framing, noise or parity error",
        })
    }
}

impl core::error::Error for RxError {}

impl embedded_io::Error for RxError {
    fn kind(&self) -> embedded_io::ErrorKind {
        match self {
            RxError::Lost => embedded_io::ErrorKind::Other,
            RxError::Line => embedded_io::ErrorKind::InvalidData,
        }
    }
}

/// The main loop's end of a [`ByteRing`], as an embedded-io reader.
pub struct RingReader<const N: usize> {
    ring: &'static ByteRing<N>,
    seen: (u32, u32, u32),
}

impl<const N: usize> RingReader<N> {
    /// A reader of `ring` (its past losses are not reported).
    pub fn new(ring: &'static ByteRing<N>) -> Self {
        RingReader {
            ring,
            seen: ring.losses(),
        }
    }

    /// Reports new losses once.
    fn check(&mut self) -> Result<(), RxError> {
        let now = self.ring.losses();
        let seen = core::mem::replace(&mut self.seen, now);
        if now.0 != seen.0 || now.1 != seen.1 {
            Err(RxError::Lost)
        } else if now.2 != seen.2 {
            Err(RxError::Line)
        } else {
            Ok(())
        }
    }
}

impl<const N: usize> embedded_io::ErrorType for RingReader<N> {
    type Error = RxError;
}

impl<const N: usize> embedded_io::ReadReady for RingReader<N> {
    fn read_ready(&mut self) -> Result<bool, RxError> {
        self.check()?;
        Ok(!self.ring.is_empty())
    }
}

impl<const N: usize> embedded_io::Read for RingReader<N> {
    /// Waits (sleeping) for at least one byte, then returns what is there.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, RxError> {
        if buf.is_empty() {
            return Ok(0);
        }
        loop {
            self.check()?;
            let n = self.ring.pop_into(buf);
            if n > 0 {
                return Ok(n);
            }
            crate::tick::sleep_unless(|| !self.ring.is_empty());
        }
    }
}

/// A USART transmitter as a blocking embedded-io writer.
#[cfg(feature = "hil-link")]
pub struct BlockingTx<U: serial::Instance> {
    tx: serial::Tx<U, u8>,
}

#[cfg(feature = "hil-link")]
impl<U: serial::Instance> BlockingTx<U> {
    /// The writer on `tx`.
    pub fn new(tx: serial::Tx<U, u8>) -> Self {
        BlockingTx { tx }
    }
}

#[cfg(feature = "hil-link")]
impl<U: serial::Instance> embedded_io::ErrorType for BlockingTx<U> {
    type Error = core::convert::Infallible;
}

#[cfg(feature = "hil-link")]
impl<U: serial::Instance> embedded_io::Write for BlockingTx<U> {
    /// Writes every byte, waiting for the transmit register each time
    /// (the USART reports no transmit errors).
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        for &b in buf {
            // Only `WouldBlock` can come back from a transmit.
            while self.tx.write(b).is_err() {}
        }
        Ok(buf.len())
    }

    /// Waits until the last byte has left the shift register.
    fn flush(&mut self) -> Result<(), Self::Error> {
        while self.tx.flush().is_err() {}
        Ok(())
    }
}
