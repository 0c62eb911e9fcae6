//! A free-running 64-bit tick counter on SysTick, for deterministic
//! instruction counts in QEMU.
//!
//! SysTick runs on the core clock (`CLKSOURCE = 1`, 25 MHz on the mps2
//! boards) and counts down from `RELOAD = 2^24 − 1`; its wrap exception adds
//! one period to a software count, so [`Cycles::now`] is
//! `wraps · 2^24 + (RELOAD − CVR)`.
//!
//! Under `qemu-system-arm -icount shift=0` every guest instruction advances
//! virtual time by exactly 1 ns, and SysTick derives its count from virtual
//! time, so one tick is [`INSTRUCTIONS_PER_TICK`] (40) instructions and the
//! same code gives the same count on every run and every host. The
//! resolution is therefore 40 instructions. (The DWT cycle counter reads 0
//! in QEMU, so SysTick is the only counter there is.) Without `-icount`,
//! SysTick follows the host's wall clock and counts are not repeatable.
//!
//! Calibration (printed by `main` on every boot): `cortex_m::asm::delay(n)`
//! is `n + 1` iterations of `subs; bne`, i.e. `2n + 2` instructions, and
//! measures as `(2n + 2) / 40` ticks to within one tick.
//!
//! # Examples
//!
//! ```ignore
//! let mut c = cycles::Cycles::start(core_peripherals.SYST);
//! let t0 = c.now();
//! work();
//! let instructions = (c.now() - t0) * cycles::INSTRUCTIONS_PER_TICK;
//! ```

use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::{SCB, SYST};
use cortex_m_rt::exception;

/// SysTick's reload value: the full 24-bit range.
const RELOAD: u32 = 0x00ff_ffff;

/// Ticks per SysTick period.
const PERIOD: u64 = RELOAD as u64 + 1;

/// The core clock of the mps2-an386 as QEMU models it, Hz.
pub const CORE_CLOCK_HZ: u32 = 25_000_000;

/// Instructions per tick under `-icount shift=0` (1 ns per instruction,
/// 40 ns per 25 MHz tick).
pub const INSTRUCTIONS_PER_TICK: u64 = 1_000_000_000 / CORE_CLOCK_HZ as u64;

/// Completed SysTick periods, counted by the SysTick exception.
static WRAPS: AtomicU32 = AtomicU32::new(0);

/// The running counter; owns SysTick.
pub struct Cycles {
    _syst: SYST,
}

impl Cycles {
    /// Starts SysTick from zero on the core clock, with its wrap exception.
    pub fn start(mut syst: SYST) -> Self {
        syst.disable_counter();
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        WRAPS.store(0, Ordering::Relaxed);
        syst.enable_interrupt();
        syst.enable_counter();
        // Writing CVR clears it to 0; the counter loads RELOAD on its first
        // tick, without an exception. Start counting from that load, so a 0
        // read later always means the end of a period.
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

/// Instructions since [`Cycles::start`] under `-icount shift=0`, to the
/// tick (40 instructions), wrapping at 2^32: the HIL node's step counter
/// (`HilNode::set_step_counter`). 0 before SysTick is started.
pub fn instructions() -> u32 {
    now_ticks().wrapping_mul(INSTRUCTIONS_PER_TICK) as u32
}

/// Ticks since [`Cycles::start`] (a free function: it reads only SysTick
/// and the wrap count).
fn now_ticks() -> u64 {
    // With interrupts off the count cannot be bumped under us; a wrap
    // that happened but is not yet counted shows as a pending SysTick.
    cortex_m::interrupt::free(|_| {
        let wraps = u64::from(WRAPS.load(Ordering::Relaxed));
        let before = SYST::get_current();
        if SCB::is_pendst_pending() {
            // The wrap happened before this check, so a value read now
            // is from the new period.
            let after = SYST::get_current();
            (wraps + 1) * PERIOD + u64::from(RELOAD - after)
        } else {
            // No wrap before the check, so `before` is from the period
            // `wraps` counts.
            wraps * PERIOD + u64::from(RELOAD - before)
        }
    })
}

#[exception]
fn SysTick() {
    WRAPS.fetch_add(1, Ordering::Relaxed);
}
