//! The bearing camera's frame parser in `drivers`: arbitrary bytes, chunked
//! and whole (`robot_drivers::sensor::fuzz::sensor_frames`).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| robot_drivers::sensor::fuzz::sensor_frames(data));
