//! The firmware's whole frame handling: arbitrary bytes, in arbitrary
//! chunks, into a configured `HilNode` (`firmware::hil::fuzz::hil_node`).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| firmware::hil::fuzz::hil_node(data));
