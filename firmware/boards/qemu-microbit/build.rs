//! Gives each binary its own `memory.x` (cortex-m-rt's `link.x` includes it
//! from the linker's search path): the HIL node links for the micro:bit's
//! nRF51822 (`memory-microbit.x`), the bench for QEMU's mps2-an385
//! (`memory-an385.x`). Each goes into its own directory under `OUT_DIR`,
//! and only that binary gets the directory on its search path.

use std::env;
use std::fs;
use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    for (bin, layout) in [
        ("qemu-microbit", "memory-microbit.x"),
        ("qemu-microbit-fixed", "memory-microbit.x"),
        ("bench", "memory-an385.x"),
        ("bench-fixed", "memory-an385.x"),
    ] {
        let dir = out.join(bin);
        fs::create_dir_all(&dir).expect("create a memory.x directory in OUT_DIR");
        fs::copy(layout, dir.join("memory.x")).expect("copy the memory layout to OUT_DIR");
        println!("cargo:rustc-link-arg-bin={bin}=-L{}", dir.display());
        println!("cargo:rerun-if-changed={layout}");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
