//! `lodestone_ffi::fuzzing::ilc_floor` under libFuzzer.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| lodestone_ffi::fuzzing::ilc_floor(data));
