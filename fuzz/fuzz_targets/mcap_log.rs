//! `lodestone_ffi::fuzzing::mcap_log` under libFuzzer.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| lodestone_ffi::fuzzing::mcap_log(data));
