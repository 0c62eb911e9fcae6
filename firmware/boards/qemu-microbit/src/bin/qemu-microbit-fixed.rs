//! # qemu-microbit-fixed: the fixed-point HIL node on the Cortex-M0
//!
//! `qemu-microbit` (see its docs) with the filter in fixed point
//! (`ParticleFilter<N, Fixed>`: I16F16 positions, binary-angle headings,
//! integer per-particle kernels): its `Hello` says `Fixed`, and
//! `host-sim --target qemu-m0 --arith fixed` drives it; its trace equals
//! `--target sil --arith fixed` byte for byte (tests/tests/qemu_m0.rs).
#![no_std]
#![no_main]

/// Particle capacity of this build (README.md: what 16 KB hold; fewer
/// than the float node's, its weighing pass's stack is deeper).
pub const PARTICLES: usize = 112;

qemu_microbit::node_main!(firmware::filter::Fixed, PARTICLES);
