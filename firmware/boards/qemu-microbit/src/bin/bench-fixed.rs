//! # bench-fixed: `bench` (see its docs) for the fixed-point filter
//!
//! The same cases and output, `arith=fixed` on the `bench:` line, with
//! `ParticleFilter<400, Fixed>`.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use firmware::filter::{FilterConfig, Fixed, ParticleFilter};
use qemu_microbit::bench::{run, CAPACITY};
use qemu_microbit::fail;

#[entry]
fn main() -> ! {
    // The filter lives in a static, not on main's stack.
    let Some(pf) = cortex_m::singleton!(: ParticleFilter<CAPACITY, Fixed> =
        ParticleFilter::new(FilterConfig::default()))
    else {
        fail("filter taken twice");
    };
    run(pf)
}
