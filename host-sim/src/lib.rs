//! # host-sim: the world behind the firmware's hardware traits
//!
//! The simulator plays everything the firmware cannot see: the true robot,
//! the landmark map, the wheel encoders and the bearing sensor. It runs the
//! firmware's [`firmware::app::App`] against them, records what happened and
//! writes a trace, a summary and the seed's figures.
//!
//! # Contents
//!
//! - A run: [`config`] (what to run), [`world`] (the simulated robot, map
//!   and sensors), [`sim`] (the world against the firmware on a target),
//!   [`record`], [`output`] and [`dataset`] (what a run writes), and
//!   [`robot_file`] (`robot.toml`: the robot the board is built for).
//! - The link to the firmware: [`link`] (transports, the fault injector,
//!   the protocol client) and [`qemu`] (the board in QEMU, and its build).
//! - Measuring: [`eval`] (scenarios over seeds against the bound of
//!   [`pcrb`], and the README's numbers), [`bench`](mod@bench) (the cost of a step,
//!   ELF sizes, budgets) and [`plots`] (the figures).
//! - [`docs`]: the generated blocks of `README.md` and `docs/`.
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod bench;
pub mod config;
pub mod dataset;
pub mod docs;
pub mod eval;
pub mod link;
pub mod mcap_export;
pub mod output;
pub mod pcrb;
pub mod pick;
pub mod plots;
pub mod qemu;
pub mod record;
pub mod robot_file;
pub mod sim;
pub mod viewer;
pub mod world;
