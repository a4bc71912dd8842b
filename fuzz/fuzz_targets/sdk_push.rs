//! `lodestone_ffi::fuzzing::sdk_push` under libFuzzer.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| lodestone_ffi::fuzzing::sdk_push(data));
