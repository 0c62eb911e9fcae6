//! A free-running 64-bit tick counter on SysTick, for deterministic
//! instruction counts in QEMU (as on the M4F board; ARMv6-M has no atomic
//! add, so the wrap count is written by the SysTick exception only).
//!
//! SysTick runs on the core clock (`CLKSOURCE = 1`) from `RELOAD = 2^24 − 1`
//! down; its wrap exception adds one period to a software count. Under
//! `qemu-system-arm -icount shift=0` every guest instruction is one virtual
//! nanosecond and SysTick derives its count from virtual time, so ticks
//! convert to instructions exactly: `ticks · 10^9 / clock_hz` — 62.5 a tick
//! on the micro:bit's 16 MHz ([`MICROBIT_CLOCK_HZ`]), 40 on the mps2-an385's
//! 25 MHz ([`AN385_CLOCK_HZ`]) that the bench binary runs on.

use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::{SCB, SYST};
use cortex_m_rt::exception;

/// SysTick's reload value: the full 24-bit range.
const RELOAD: u32 = 0x00ff_ffff;

/// Ticks per SysTick period.
const PERIOD: u64 = RELOAD as u64 + 1;

/// The nRF51822's core clock as QEMU models it, Hz.
pub const MICROBIT_CLOCK_HZ: u32 = 16_000_000;

/// The mps2-an385's core clock as QEMU models it, Hz.
pub const AN385_CLOCK_HZ: u32 = 25_000_000;

/// Completed SysTick periods. Only the SysTick exception writes it (a load
/// and a store: the M0 has no atomic add, and nothing preempts the handler
/// to write it too).
static WRAPS: AtomicU32 = AtomicU32::new(0);

/// The core clock the count runs on, Hz (set by [`Cycles::start`]).
static CLOCK_HZ: AtomicU32 = AtomicU32::new(0);

/// The running counter; owns SysTick.
pub struct Cycles {
    _syst: SYST,
}

impl Cycles {
    /// Starts SysTick from zero on the core clock (`clock_hz`), with its
    /// wrap exception.
    pub fn start(mut syst: SYST, clock_hz: u32) -> Self {
        syst.disable_counter();
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        WRAPS.store(0, Ordering::Relaxed);
        CLOCK_HZ.store(clock_hz, Ordering::Relaxed);
        syst.enable_interrupt();
        syst.enable_counter();
        // Writing CVR clears it to 0; the counter loads RELOAD on its first
        // tick, without an exception. Count from that load.
        while SYST::get_current() == 0 {
            core::hint::spin_loop();
        }
        Cycles { _syst: syst }
    }

    /// Ticks since [`Cycles::start`].
    pub fn now(&self) -> u64 {
        now_ticks()
    }
}

/// Instructions since [`Cycles::start`] under `-icount shift=0`, to the tick,
/// wrapping at 2^32: the HIL node's step counter
/// (`HilNode::set_step_counter`). 0 before SysTick is started.
pub fn instructions() -> u32 {
    let hz = u64::from(CLOCK_HZ.load(Ordering::Relaxed));
    if hz == 0 {
        return 0;
    }
    (now_ticks().wrapping_mul(1_000_000_000) / hz) as u32
}

/// Ticks since [`Cycles::start`].
fn now_ticks() -> u64 {
    // With interrupts off the count cannot be bumped under us; a wrap that
    // happened but is not yet counted shows as a pending SysTick.
    cortex_m::interrupt::free(|_| {
        let wraps = u64::from(WRAPS.load(Ordering::Relaxed));
        let before = SYST::get_current();
        if SCB::is_pendst_pending() {
            let after = SYST::get_current();
            (wraps + 1) * PERIOD + u64::from(RELOAD - after)
        } else {
            wraps * PERIOD + u64::from(RELOAD - before)
        }
    })
}

#[exception]
fn SysTick() {
    WRAPS.store(
        WRAPS.load(Ordering::Relaxed).wrapping_add(1),
        Ordering::Relaxed,
    );
}
