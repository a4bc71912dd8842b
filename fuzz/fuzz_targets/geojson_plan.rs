//! `lodestone_ffi::fuzzing::geojson_plan` under libFuzzer.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| lodestone_ffi::fuzzing::geojson_plan(data));
