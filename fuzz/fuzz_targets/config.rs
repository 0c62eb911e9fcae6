//! The configuration decoder: arbitrary bytes as a `WireConfig`, and an
//! accepted one set up and stepped (`firmware::hil::fuzz::config`).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| firmware::hil::fuzz::config(data));
