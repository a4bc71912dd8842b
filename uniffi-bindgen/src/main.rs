//! `cargo run -p uniffi-bindgen -- generate --library target/release/liblodestone_ffi.so
//! --language kotlin --out-dir OUT` (see scripts/test-bindings.sh).
fn main() {
    uniffi::uniffi_bindgen_main()
}
