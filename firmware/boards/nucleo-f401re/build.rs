//! Puts `memory.x` where cortex-m-rt's `link.x` looks for it (a directory
//! on the linker's search path: this package's `OUT_DIR`), and turns the
//! repository's `robot.toml` into constants (`robot_gen.rs`) in
//! `$OUT_DIR/robot_consts.rs`.

use std::env;
use std::fs;
use std::path::PathBuf;

#[path = "robot_gen.rs"]
mod robot_gen;

const ROBOT_TOML: &str = "../../../robot.toml";

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("copy memory.x to OUT_DIR");
    println!("cargo:rustc-link-search={}", out.display());
    let text = fs::read_to_string(ROBOT_TOML).expect("read ../../../robot.toml");
    let consts = robot_gen::render(&text).unwrap_or_else(|e| panic!("{e}"));
    fs::write(out.join("robot_consts.rs"), consts).expect("write robot_consts.rs");
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed={ROBOT_TOML}");
    println!("cargo:rerun-if-changed=robot_gen.rs");
    println!("cargo:rerun-if-changed=build.rs");
}
