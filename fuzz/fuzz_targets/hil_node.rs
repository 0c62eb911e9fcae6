//! The firmware's whole frame handling: arbitrary bytes, in arbitrary
//! chunks, into a configured `HilNode` (`firmware::hil::fuzz::hil_node`):
//! the node is set up once and cloned for every input
//! (`firmware::hil::fuzz::hil_node_from`).
#![no_main]
use firmware::hil::fuzz::{configured_node, hil_node_from, FuzzNode};
use std::sync::OnceLock;

static BASE: OnceLock<FuzzNode> = OnceLock::new();

libfuzzer_sys::fuzz_target!(|data: &[u8]| hil_node_from(BASE.get_or_init(configured_node), data));
