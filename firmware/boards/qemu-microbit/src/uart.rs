//! The nRF51822's UART, as an `embedded-io` byte stream: the HIL link.
//!
//! QEMU connects it to `-serial`, here a Unix socket the host talks to.
//! Registers (nRF51 Series Reference Manual, "UART"; base `0x4000_2000`):
//!
//! | offset  | name            | use here                                          |
//! |---------|-----------------|---------------------------------------------------|
//! | `0x000` | TASKS_STARTRX   | write 1: start the receiver                        |
//! | `0x008` | TASKS_STARTTX   | write 1: start the transmitter                     |
//! | `0x108` | EVENTS_RXDRDY   | 1: a byte is in RXD (cleared by writing 0)         |
//! | `0x11C` | EVENTS_TXDRDY   | 1: the byte written to TXD has gone (write 0)      |
//! | `0x124` | EVENTS_ERROR    | 1: ERRORSRC says what (write 0)                    |
//! | `0x480` | ERRORSRC        | 0 overrun, 1 parity, 2 framing, 3 break (W1C)      |
//! | `0x500` | ENABLE          | 4: enabled                                         |
//! | `0x518` | RXD             | the oldest received byte (reading pops it)        |
//! | `0x51C` | TXD             | the byte to send                                   |
//!
//! Events are sticky flags the firmware clears. Receiving: wait for RXDRDY,
//! clear it, then read RXD — the receive FIFO (6 bytes) sets RXDRDY again
//! while it holds more, so clearing before reading loses no byte. Sending:
//! clear TXDRDY, write TXD, wait for TXDRDY. In QEMU the chardev is not read
//! while the FIFO is full, so the host is back-pressured and no byte is
//! lost; on silicon an overrun sets ERRORSRC, which
//! [`Uart::read`](embedded_io::Read::read) reports once as
//! [`UartError::Overrun`].

use core::cell::Cell;
use critical_section::Mutex;

/// Base address of the UART.
pub const UART_BASE: usize = 0x4000_2000;

const TASKS_STARTRX: usize = 0x000;
const TASKS_STARTTX: usize = 0x008;
const EVENTS_RXDRDY: usize = 0x108;
const EVENTS_TXDRDY: usize = 0x11C;
const EVENTS_ERROR: usize = 0x124;
const ERRORSRC: usize = 0x480;
const ENABLE: usize = 0x500;
const RXD: usize = 0x518;
const TXD: usize = 0x51C;

const ENABLE_UART: u32 = 4;
const ERRORSRC_OVERRUN: u32 = 1 << 0;

/// Set once the UART has been handed out (no atomic swap on ARMv6-M: a
/// critical section instead).
static TAKEN: Mutex<Cell<bool>> = Mutex::new(Cell::new(false));

/// The UART's registers: the only code that touches them.
mod regs {
    /// The nRF51 UART register block.
    #[derive(Debug)]
    pub struct Regs(());

    impl Regs {
        /// The register block. Only [`super::Uart::take`] calls this, at
        /// most once, so one `Regs` owns the block.
        pub const fn new() -> Self {
            Regs(())
        }

        /// Reads the 32-bit register at `offset`.
        #[inline]
        pub fn read(&self, offset: usize) -> u32 {
            debug_assert!(offset <= super::TXD && offset % 4 == 0);
            #[allow(unsafe_code)]
            // SAFETY: `UART_BASE + offset` is one of the word-aligned UART
            // registers of the nRF51 memory map (offset is one of the
            // constants above), a device register that is always mapped.
            unsafe {
                core::ptr::read_volatile((super::UART_BASE + offset) as *const u32)
            }
        }

        /// Writes the 32-bit register at `offset`.
        #[inline]
        pub fn write(&mut self, offset: usize, value: u32) {
            debug_assert!(offset <= super::TXD && offset % 4 == 0);
            #[allow(unsafe_code)]
            // SAFETY: as in `read`; `&mut self` makes this the only writer.
            unsafe {
                core::ptr::write_volatile((super::UART_BASE + offset) as *mut u32, value)
            }
        }
    }
}

/// What can go wrong on the link.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UartError {
    /// A byte arrived while the receive FIFO was full and was lost.
    Overrun,
}

impl core::fmt::Display for UartError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            UartError::Overrun => f.write_str("UART receive overrun: a byte was lost"),
        }
    }
}

impl core::error::Error for UartError {}

impl embedded_io::Error for UartError {
    fn kind(&self) -> embedded_io::ErrorKind {
        match self {
            UartError::Overrun => embedded_io::ErrorKind::Other,
        }
    }
}

/// The UART, enabled for transmit and receive, polled.
#[derive(Debug)]
pub struct Uart {
    regs: regs::Regs,
}

impl Uart {
    /// Takes the UART and starts it; `None` if it was taken before.
    pub fn take() -> Option<Self> {
        let taken = critical_section::with(|cs| TAKEN.borrow(cs).replace(true));
        if taken {
            return None;
        }
        let mut regs = regs::Regs::new();
        regs.write(ENABLE, ENABLE_UART);
        regs.write(EVENTS_RXDRDY, 0);
        regs.write(EVENTS_TXDRDY, 0);
        regs.write(EVENTS_ERROR, 0);
        regs.write(ERRORSRC, 0xf);
        regs.write(TASKS_STARTRX, 1);
        regs.write(TASKS_STARTTX, 1);
        Some(Uart { regs })
    }

    fn rx_ready(&self) -> bool {
        self.regs.read(EVENTS_RXDRDY) != 0
    }

    /// Reports (and clears) a receive overrun.
    fn check_overrun(&mut self) -> Result<(), UartError> {
        if self.regs.read(EVENTS_ERROR) != 0 {
            let src = self.regs.read(ERRORSRC);
            self.regs.write(ERRORSRC, src);
            self.regs.write(EVENTS_ERROR, 0);
            if src & ERRORSRC_OVERRUN != 0 {
                return Err(UartError::Overrun);
            }
        }
        Ok(())
    }

    fn pop(&mut self) -> u8 {
        // Clear first: the FIFO raises RXDRDY again if it holds more.
        self.regs.write(EVENTS_RXDRDY, 0);
        (self.regs.read(RXD) & 0xff) as u8
    }

    fn put(&mut self, b: u8) {
        self.regs.write(EVENTS_TXDRDY, 0);
        self.regs.write(TXD, u32::from(b));
        while self.regs.read(EVENTS_TXDRDY) == 0 {
            core::hint::spin_loop();
        }
    }
}

impl embedded_io::ErrorType for Uart {
    type Error = UartError;
}

impl embedded_io::ReadReady for Uart {
    fn read_ready(&mut self) -> Result<bool, UartError> {
        self.check_overrun()?;
        Ok(self.rx_ready())
    }
}

impl embedded_io::Read for Uart {
    /// Blocks until a byte is there, then returns every byte the FIFO holds
    /// (up to `buf.len()`) without waiting for more.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, UartError> {
        if buf.is_empty() {
            return Ok(0);
        }
        self.check_overrun()?;
        while !self.rx_ready() {
            core::hint::spin_loop();
        }
        let mut n = 0;
        while n < buf.len() && self.rx_ready() {
            buf[n] = self.pop();
            n += 1;
        }
        Ok(n)
    }
}

impl embedded_io::Write for Uart {
    /// Sends every byte, each once the one before has gone (TXD holds one).
    fn write(&mut self, buf: &[u8]) -> Result<usize, UartError> {
        for &b in buf {
            self.put(b);
        }
        Ok(buf.len())
    }

    /// Every byte has gone when `write` returns.
    fn flush(&mut self) -> Result<(), UartError> {
        Ok(())
    }
}
