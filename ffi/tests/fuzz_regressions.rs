//! Every input that ever crashed a fuzz target (`fuzz/regressions/<target>/`), replayed through
//! the target's body (`lodestone_ffi::fuzzing`), plus each body on the fixtures, on cut and
//! bit-flipped fixtures, and on seeded random bytes — a small deterministic fuzz pass in the
//! normal test suite. The long runs are `scripts/fuzz.sh`.

use lodestone_ffi::fuzzing;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn regressions(target: &str) -> Vec<Vec<u8>> {
    let dir = root().join("fuzz/regressions").join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect())
        .unwrap_or_default();
    files.sort();
    files
        .iter()
        .filter(|p| p.file_name().is_some_and(|n| n != ".gitkeep"))
        .map(|p| std::fs::read(p).unwrap())
        .collect()
}

/// A small xorshift: the same bytes on every run.
fn noise(seed: u64, n: usize) -> Vec<u8> {
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect()
}

/// The input, cut at several places and with bytes flipped.
fn mutants(base: &[u8]) -> Vec<Vec<u8>> {
    let mut out = vec![base.to_vec()];
    for k in 1..8 {
        out.push(base[..base.len() * k / 8].to_vec());
        let mut m = base.to_vec();
        for (i, r) in noise(k as u64, 16).into_iter().enumerate() {
            if !m.is_empty() {
                let at = (i * 7919 + k * 104_729) % m.len();
                m[at] ^= r | 1;
            }
        }
        out.push(m);
    }
    out
}

/// Runs a target's body on every saved crash input of the target, then on `more`.
fn replay(target: &str, body: fn(&[u8]), more: impl IntoIterator<Item = Vec<u8>>) {
    for input in regressions(target).into_iter().chain(more) {
        body(&input);
    }
}

fn fixture(p: &str) -> Vec<u8> {
    std::fs::read(root().join(p)).unwrap()
}

#[test]
fn ilc_trace_regressions_and_mutants() {
    replay(
        "ilc_trace",
        fuzzing::ilc_trace,
        mutants(&fixture("fixtures/ilc-mini/site0/F0/path_data_files/mini_a.txt")),
    );
}

#[test]
fn ilc_floor_regressions_and_mutants() {
    let mut base = fixture("fixtures/ilc-mini/site0/F0/floor_info.json");
    base.push(0);
    base.extend(fixture("fixtures/ilc-mini/site0/F0/geojson_map.json"));
    replay("ilc_floor", fuzzing::ilc_floor, mutants(&base));
}

#[test]
fn mcap_log_regressions_and_mutants() {
    replay("mcap_log", fuzzing::mcap_log, mutants(&fixture("fixtures/sim/office-hand-16hz-20s.mcap")));
}

#[test]
fn geojson_plan_regressions_and_mutants() {
    let plan = lodestone_core::sim::office::office_plan();
    let text = lodestone_core::geojson::floorplan_to_geojson(&plan).to_string();
    replay("geojson_plan", fuzzing::geojson_plan, mutants(text.as_bytes()));
}

#[test]
fn map_bundle_regressions_and_mutants() {
    let bundle = lodestone_ffi::soak::office_bundle().unwrap();
    let mut framed = vec![1u8];
    framed.extend(lodestone_core::bundle::MapBundle::payload_of(&bundle).unwrap());
    replay("map_bundle", fuzzing::map_bundle, mutants(&bundle).into_iter().chain(mutants(&framed)));
}

#[test]
fn sdk_push_regressions_and_random_call_sequences() {
    replay("sdk_push", fuzzing::sdk_push, (0..256).map(|s| noise(s, 2048)));
}
