#!/usr/bin/env bash
# Fuzz every parser of untrusted input and the SDK push API. Not run by CI: it needs
# nightly Rust and cargo-fuzz (installed here when missing) and runs for minutes.
#
#   bash scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]      (default 120 s, every target)
#
# Memory is limited as a phone would limit it: 512 MB resident, and no single allocation over
# 256 MB (libFuzzer reports either as a crash, with its input).
# Seed corpora come from the fixtures (and what the CLI makes of them) into fuzz/corpus/;
# libFuzzer grows them there. A crash leaves its input in fuzz/artifacts/<target>/: fix it, then
# copy the input to fuzz/regressions/<target>/ — `ffi/tests/fuzz_regressions.rs` replays every
# file there in the normal test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
SECS="${1:-120}"
shift || true
TARGETS="${*:-ilc_trace ilc_floor mcap_log geojson_plan map_bundle sdk_push}"
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked
rustup toolchain list | grep -q nightly || rustup toolchain install nightly --profile minimal

T="$(mktemp -d)"
trap 'rm -rf "$T"' EXIT
C=fuzz/corpus
mkdir -p "$C"/{ilc_trace,ilc_floor,mcap_log,geojson_plan,map_bundle,sdk_push}
MINI=fixtures/ilc-mini/site0/F0
cp "$MINI"/path_data_files/mini_a.txt "$C/ilc_trace/"
gunzip -c "$MINI"/path_data_files/mini_b.txt.gz >"$C/ilc_trace/mini_b.txt"
{ cat "$MINI/floor_info.json"; printf '\0'; cat "$MINI/geojson_map.json"; } >"$C/ilc_floor/mini"
cargo build --release --locked -q -p lodestone-mapping
target/release/lodestone import ilc "$MINI" --out "$T/imported" >/dev/null
cp "$T/imported/floorplan.geojson" "$C/geojson_plan/mini.geojson"
cp "$T/imported"/logs/*.mcap "$C/mcap_log/"
target/release/lodestone simulate --plan office --seconds 2 --out "$C/mcap_log/office-2s.mcap" >/dev/null
target/release/lodestone demo --out "$T/demo" >/dev/null
cp "$T/demo/floorplan.geojson" "$C/geojson_plan/office.geojson"
target/release/lodestone map build --floorplan "$T/demo/floorplan.geojson" --out "$C/map_bundle/office.lsmap" \
    "$T/demo/survey.mcap" >/dev/null
# The same map as a two-floor georeferenced venue.
target/release/lodestone map venue --out "$C/map_bundle/office-venue.lsmap" --origin 47.3769,8.5417 \
    0:Ground="$C/map_bundle/office.lsmap" 1:First="$C/map_bundle/office.lsmap" >/dev/null
# Each bundle's payload behind a valid checksum (first byte the format version: see
# fuzzing::map_bundle).
for b in office office-venue; do
    cargo run --release --locked -q -p lodestone-ffi --example bundle_payload -- "$C/map_bundle/$b.lsmap" \
        "$C/map_bundle/$b.payload"
done
head -c 4096 /dev/urandom >"$C/sdk_push/random" 2>/dev/null || true

# AddressSanitizer keeps freed memory in a quarantine (256 MB by default), which alone would
# put the process over the 512 MB limit; a small one keeps the limit about our allocations.
export ASAN_OPTIONS="${ASAN_OPTIONS:-quarantine_size_mb=32}"
echo "fuzzing ${SECS} s per target: $TARGETS"
# Longest input per target: text formats stay small (faster runs), logs and bundles do not.
max_len() { case "$1" in mcap_log | map_bundle) echo 1048576 ;; sdk_push) echo 8192 ;; *) echo 65536 ;; esac; }
for t in $TARGETS; do
    (cd fuzz && cargo +nightly fuzz run "$t" "corpus/$t" -- \
        -max_total_time="$SECS" -max_len="$(max_len "$t")" -rss_limit_mb=512 -malloc_limit_mb=256 \
        -print_final_stats=1) \
        >"$T/$t.log" 2>&1 || {
        mkdir -p fuzz/artifacts && cp "$T/$t.log" "fuzz/artifacts/$t.log"
        grep -E "panicked at|ERROR:|SUMMARY|in lodestone|crash-|oom-|timeout-" "$T/$t.log" | cut -c1-200 | head -20
        echo "FAILED: $t (input in fuzz/artifacts/$t/, log fuzz/artifacts/$t.log)"
        exit 1
    }
    runs=$(grep -oE 'Done [0-9]+ runs in [0-9]+ second' "$T/$t.log" | tail -1)
    cov=$(grep -oE 'cov: [0-9]+' "$T/$t.log" | tail -1)
    echo "$t: $runs(s), $cov, corpus $(ls "fuzz/corpus/$t" | wc -l) inputs, 0 crashes"
done
