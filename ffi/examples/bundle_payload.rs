//! Writes a map bundle's uncompressed payload prefixed by its format version (1: one floor, 2:
//! a venue) — the framed input of the `map_bundle` fuzz target (`scripts/fuzz.sh` seeds its corpus with it).
//!
//! `cargo run -p lodestone-ffi --example bundle_payload -- IN.lsmap OUT`

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, output] = args.as_slice() else { panic!("usage: bundle_payload IN.lsmap OUT") };
    let bytes = std::fs::read(input).expect("read the bundle");
    let (version, payload) = lodestone_core::bundle::MapBundle::payload_of(&bytes).expect("a valid bundle");
    let mut out = vec![version as u8];
    out.extend(payload);
    std::fs::write(output, out).expect("write the payload");
}
