//! # qemu-microbit: the float HIL node on the Cortex-M0
//!
//! The core's `App` (float filter, every `f32` operation a software
//! routine) behind `hil-protocol` frames on the nRF51 UART: the library's
//! [`qemu_microbit::node`] loop, driven by `host-sim --target qemu-m0`. The
//! fixed-point node is `src/bin/qemu-microbit-fixed.rs`.
//!
//! 32 KB of RAM (the nRF51822 QFAC; the float step needs more stack than
//! the micro:bit's 16 KB hold) bound the capacity; README.md has the
//! arithmetic.
#![no_std]
#![no_main]

/// Particle capacity of this build (the host's `--particles` may not exceed
/// it; the node says so in its `Hello`). README.md: what 32 KB hold.
pub const PARTICLES: usize = 512;

qemu_microbit::node_main!(firmware::filter::Float, PARTICLES);
