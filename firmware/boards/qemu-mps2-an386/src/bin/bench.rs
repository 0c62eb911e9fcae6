//! # bench: deterministic instruction counts of the filter on the Cortex-M4F
//!
//! The board's third binary. It runs the fixed scenario of
//! [`bench_scenario`] (the same file `host-sim bench` and the criterion
//! benches compile) for each of the compiled-in [`CASES`], timing
//! predict, update (with resampling) and estimate with SysTick
//! ([`cycles`]). Under `qemu-system-arm -icount shift=0` a tick is exactly
//! 40 instructions, so every count is the same on every run and every host
//! (`host-sim bench --target qemu` and `tests/tests/budgets.rs` read them).
//!
//! Everything goes to semihosting stdout as `key=value` lines, raw ticks
//! only (the host does the division):
//!
//! ```text
//! bench: math=libm instructions_per_tick=40
//! sizes: particle_filter_1024=… hil_node_1024_64_64=… hil_node_16384_256_1024=…
//! clock: intervals=1000 ticks=…
//! prim: name=atan2 calls=1000 ticks=… empty_ticks=…
//! measure: particles=1000 detections=40
//! case: particles=1000 detections=40 warmup=20 steps=20 predict=… update=… estimate=… resampled=… staged=… reinitialised=… position_error_mm=…
//! case: particles=1000 detections=40 correspondence=class class_confusion_pct=10 warmup=20 steps=20 …
//! done
//! ```
//!
//! then exits with success. UART0 is not used.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use firmware::bench_scenario::{self, Sensing};
use firmware::filter::ParticleFilter;
use firmware::hil::HilNode;

use qemu_mps2_an386::{cycles, exit, fail};

/// Capacity of the filter every case runs in.
const CAPACITY: usize = 1024;

/// Colours only, 10 % confused.
const CONFUSED: Sensing = Sensing::class_with_confusion(0.1);

/// `(particles, detections, measured steps, sensing)`: enough steps that
/// each case is millions of instructions, so the 40-instruction tick and
/// the clock reads are far below 0.1%. Known ids first, then colours
/// only (`--correspondence class`), with and without confusion.
const CASES: [bench_scenario::Case; 7] = [
    (100, 1, 200, Sensing::KNOWN),
    (1000, 1, 50, Sensing::KNOWN),
    (1000, 40, 20, Sensing::KNOWN),
    (1000, 40, 20, Sensing::CLASS),
    (1000, 40, 20, CONFUSED),
    (1000, 10, 40, Sensing::CLASS),
    (1000, 10, 40, CONFUSED),
];

/// The math backend of this build.
const MATH: &str = if cfg!(feature = "micromath") {
    "micromath"
} else {
    "libm"
};

#[entry]
fn main() -> ! {
    let Some(core) = cortex_m::Peripherals::take() else {
        fail("core peripherals taken twice");
    };
    let clock = cycles::Cycles::start(core.SYST);
    hprintln!(
        "bench: math={} instructions_per_tick={}",
        MATH,
        cycles::INSTRUCTIONS_PER_TICK
    );
    hprintln!(
        "sizes: particle_filter_1024={} hil_node_1024_64_64={} hil_node_16384_256_1024={}",
        core::mem::size_of::<ParticleFilter<1024>>(),
        core::mem::size_of::<HilNode<1024, 64, 64>>(),
        core::mem::size_of::<HilNode<16384, 256, 1024>>(),
    );

    // The filter lives in a static (20 KiB), not on main's stack.
    let Some(pf) = cortex_m::singleton!(: ParticleFilter<CAPACITY> =
        ParticleFilter::new(firmware::filter::FilterConfig::default()))
    else {
        fail("filter taken twice");
    };
    let mut out = cortex_m_semihosting::hio::hstdout().unwrap_or_else(|()| fail("no semihosting"));
    match bench_scenario::report(pf, &CASES, || clock.now(), &mut out) {
        Ok(()) => {}
        Err(bench_scenario::ReportError::Setup(_)) => fail("scenario setup refused"),
        Err(bench_scenario::ReportError::Write) => fail("semihosting write failed"),
    }
    hprintln!("done");
    exit(true)
}
