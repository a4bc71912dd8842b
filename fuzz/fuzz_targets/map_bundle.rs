//! `lodestone_ffi::fuzzing::map_bundle` under libFuzzer.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| lodestone_ffi::fuzzing::map_bundle(data));
