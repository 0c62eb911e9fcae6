//! The host-message frame decoder the node uses: arbitrary bytes into a
//! `FrameAccumulator`, every decoded message round-tripped
//! (`firmware::hil::fuzz::host_frames`).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| firmware::hil::fuzz::host_frames(data));
