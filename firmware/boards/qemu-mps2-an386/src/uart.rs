//! CMSDK APB UART0 of the mps2-an386, as an `embedded-io` byte stream.
//!
//! The HIL link: QEMU connects UART0 to `-serial`, here a Unix socket the
//! host talks to. Registers (ARM CMSDK APB UART, base `0x4000_4000`):
//!
//! | offset | name     | bits used here                                         |
//! |--------|----------|--------------------------------------------------------|
//! | `0x00` | DATA     | `[7:0]` byte received / byte to send                   |
//! | `0x04` | STATE    | 0 TX full, 1 RX full, 2 TX overrun, 3 RX overrun (W1C)  |
//! | `0x08` | CTRL     | 0 TX enable, 1 RX enable (interrupts stay off)         |
//! | `0x10` | BAUDDIV  | baud divisor, at least 16                              |
//!
//! Both directions hold one byte. Reads block until a byte is there; writes
//! block while the transmit holding register is full. In QEMU the chardev
//! is not read while RX is full, so the host is back-pressured and no byte
//! is ever lost; on silicon a byte that arrives while RX is full sets the RX
//! overrun flag, which [`Uart0::read`](embedded_io::Read::read) reports once
//! as [`UartError::RxOverrun`].
//!
//! # Examples
//!
//! ```ignore
//! use embedded_io::{Read, Write};
//! let mut uart = uart::Uart0::take().unwrap();
//! uart.write_all(b"hello\n")?;
//! let mut b = [0u8; 1];
//! uart.read(&mut b)?;
//! ```

use core::sync::atomic::{AtomicBool, Ordering};

/// Base address of UART0.
pub const UART0_BASE: usize = 0x4000_4000;

const DATA: usize = 0x00;
const STATE: usize = 0x04;
const CTRL: usize = 0x08;
const BAUDDIV: usize = 0x10;

const STATE_TX_FULL: u32 = 1 << 0;
const STATE_RX_FULL: u32 = 1 << 1;
const STATE_TX_OVERRUN: u32 = 1 << 2;
const STATE_RX_OVERRUN: u32 = 1 << 3;
const CTRL_TX_EN: u32 = 1 << 0;
const CTRL_RX_EN: u32 = 1 << 1;

/// The smallest divisor the CMSDK UART accepts (QEMU warns below it). The
/// emulated line has no baud rate: bytes move as fast as the socket does.
const MIN_BAUDDIV: u32 = 16;

/// Set once UART0 has been handed out.
static TAKEN: AtomicBool = AtomicBool::new(false);

/// The registers of one CMSDK APB UART: the only code that touches them.
mod regs {
    /// A CMSDK APB UART register block at a fixed address.
    #[derive(Debug)]
    pub struct Regs {
        base: usize,
    }

    impl Regs {
        /// The register block at `base`.
        ///
        /// Only [`super::Uart0::take`] calls this, with [`super::UART0_BASE`],
        /// at most once, so one `Regs` owns the block.
        pub const fn new(base: usize) -> Self {
            Regs { base }
        }

        /// Reads the 32-bit register at `offset`.
        #[inline]
        pub fn read(&self, offset: usize) -> u32 {
            debug_assert!(offset <= super::BAUDDIV && offset % 4 == 0);
            #[allow(unsafe_code)]
            // SAFETY: `base + offset` is one of the word-aligned UART0
            // registers of the mps2-an386 memory map (offset is one of the
            // constants above), a device register that is always mapped.
            // Reads have no side effect that breaks Rust's model (DATA pops
            // the received byte, which is what the caller asked for), and
            // volatile keeps each access.
            unsafe {
                core::ptr::read_volatile((self.base + offset) as *const u32)
            }
        }

        /// Writes the 32-bit register at `offset`.
        #[inline]
        pub fn write(&mut self, offset: usize, value: u32) {
            debug_assert!(offset <= super::BAUDDIV && offset % 4 == 0);
            #[allow(unsafe_code)]
            // SAFETY: as for `read`; the register block is device memory no
            // Rust object aliases, and `&mut self` makes this the only
            // writer (one `Regs` exists for UART0).
            unsafe {
                core::ptr::write_volatile((self.base + offset) as *mut u32, value)
            }
        }
    }
}

/// Why a UART transfer failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum UartError {
    /// A byte arrived while the previous one was still unread and was lost.
    RxOverrun,
}

impl core::fmt::Display for UartError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            UartError::RxOverrun => f.write_str("UART receive overrun: a byte was lost"),
        }
    }
}

impl core::error::Error for UartError {}

impl embedded_io::Error for UartError {
    fn kind(&self) -> embedded_io::ErrorKind {
        match self {
            UartError::RxOverrun => embedded_io::ErrorKind::Other,
        }
    }
}

/// UART0, enabled for transmit and receive, polled.
#[derive(Debug)]
pub struct Uart0 {
    regs: regs::Regs,
}

impl Uart0 {
    /// Takes UART0 and enables it; `None` if it was taken before.
    pub fn take() -> Option<Self> {
        if TAKEN.swap(true, Ordering::AcqRel) {
            return None;
        }
        let mut regs = regs::Regs::new(UART0_BASE);
        regs.write(CTRL, 0);
        regs.write(BAUDDIV, MIN_BAUDDIV);
        // Clear stale overrun flags (write one to clear).
        regs.write(STATE, STATE_TX_OVERRUN | STATE_RX_OVERRUN);
        regs.write(CTRL, CTRL_TX_EN | CTRL_RX_EN);
        Some(Uart0 { regs })
    }

    fn state(&self) -> u32 {
        self.regs.read(STATE)
    }

    fn rx_ready(&self) -> bool {
        self.state() & STATE_RX_FULL != 0
    }

    fn tx_ready(&self) -> bool {
        self.state() & STATE_TX_FULL == 0
    }

    /// Reports (and clears) a receive overrun.
    fn check_overrun(&mut self) -> Result<(), UartError> {
        if self.state() & STATE_RX_OVERRUN != 0 {
            self.regs.write(STATE, STATE_RX_OVERRUN);
            return Err(UartError::RxOverrun);
        }
        Ok(())
    }

    fn pop(&mut self) -> u8 {
        // Only the low byte of DATA is the character.
        (self.regs.read(DATA) & 0xff) as u8
    }
}

impl embedded_io::ErrorType for Uart0 {
    type Error = UartError;
}

impl embedded_io::ReadReady for Uart0 {
    fn read_ready(&mut self) -> Result<bool, UartError> {
        self.check_overrun()?;
        Ok(self.rx_ready())
    }
}

impl embedded_io::Read for Uart0 {
    /// Blocks until a byte is there, then returns every byte that is there
    /// without waiting for more (the one-byte holding register: usually one).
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

impl embedded_io::WriteReady for Uart0 {
    fn write_ready(&mut self) -> Result<bool, UartError> {
        Ok(self.tx_ready())
    }
}

impl embedded_io::Write for Uart0 {
    /// Blocks until the transmitter takes the first byte, then hands it as
    /// many more as it takes without waiting.
    fn write(&mut self, buf: &[u8]) -> Result<usize, UartError> {
        let Some((&first, rest)) = buf.split_first() else {
            return Ok(0);
        };
        while !self.tx_ready() {
            core::hint::spin_loop();
        }
        self.regs.write(DATA, u32::from(first));
        let mut n = 1;
        for &b in rest {
            if !self.tx_ready() {
                break;
            }
            self.regs.write(DATA, u32::from(b));
            n += 1;
        }
        Ok(n)
    }

    /// Blocks until the last byte has left the holding register.
    fn flush(&mut self) -> Result<(), UartError> {
        while !self.tx_ready() {
            core::hint::spin_loop();
        }
        Ok(())
    }
}
