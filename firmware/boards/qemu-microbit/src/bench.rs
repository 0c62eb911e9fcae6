//! The body of the `bench` binaries (`bench`: the float filter,
//! `bench-fixed`: the fixed-point one), generic over the arithmetic:
//! everything `src/bin/bench.rs` documents.

use cortex_m_semihosting::hprintln;
use firmware::bench_scenario::{self, Sensing};
use firmware::filter::{Arith, ParticleFilter};
use firmware::hil::HilNode;

use crate::{cycles, exit, fail};

/// `(particles, detections, measured steps, sensing)`, known ids: the
/// micro:bit fixed-point node's capacity at ten detections (112 × 10: what
/// issue 14's "400 × 10 at 5 Hz in a quarter of a 16 MHz nRF51" is at the
/// particles its 16 KB holds, `src/bin/qemu-microbit-fixed.rs`) and the
/// issue-14 cases (100 × 1, 400 × 1, 400 × 10), enough steps that each is
/// millions of instructions, so the 40-instruction tick and the clock reads
/// are far below 0.1%.
pub const CASES: [bench_scenario::Case; 4] = [
    (112, 10, 40, Sensing::KNOWN),
    (100, 1, 100, Sensing::KNOWN),
    (400, 1, 30, Sensing::KNOWN),
    (400, 10, 20, Sensing::KNOWN),
];

/// Capacity of the filter every case runs in.
pub const CAPACITY: usize = 400;

/// The math backend of this build.
const MATH: &str = "libm";

/// Runs the cases with `pf` (a filter in a static, of capacity
/// [`CAPACITY`]) and exits.
pub fn run<A: Arith>(pf: &mut ParticleFilter<CAPACITY, A>) -> ! {
    let Some(core) = cortex_m::Peripherals::take() else {
        fail("core peripherals taken twice");
    };
    let clock = cycles::Cycles::start(core.SYST, cycles::AN385_CLOCK_HZ);
    hprintln!(
        "bench: math={} instructions_per_tick={} arch=thumbv6m arith={}",
        MATH,
        1_000_000_000 / cycles::AN385_CLOCK_HZ,
        A::NAME
    );
    hprintln!(
        "sizes: particle_filter_400={} hil_node_200_48_16={}",
        core::mem::size_of::<ParticleFilter<400, A>>(),
        core::mem::size_of::<HilNode<200, 48, 16>>(),
    );
    let mut out = cortex_m_semihosting::hio::hstdout().unwrap_or_else(|()| fail("no semihosting"));
    match bench_scenario::report(pf, &CASES, || clock.now(), &mut out) {
        Ok(()) => {}
        Err(bench_scenario::ReportError::Setup(_)) => fail("scenario setup refused"),
        Err(bench_scenario::ReportError::Write) => fail("semihosting write failed"),
    }
    hprintln!("done");
    exit(true)
}
