#!/usr/bin/env bash
# Benchmark of the two phone-facing paths on the desktop JVM: events per second for per-sample
# uniffi calls, uniffi batches and JNI batches (ffi/benches/kotlin/SensorBench.kt). Needs what
# scripts/test-bindings.sh installs. Usage: bash scripts/bench-bindings.sh [SECONDS_OF_DATA [tracking]]
set -euo pipefail
cd "$(dirname "$0")/.."
TOOLS="${LODESTONE_TOOLS:-$HOME/.cache/lodestone-tools}"
KOTLINC="$TOOLS/node_modules/kotlin-compiler/bin/kotlinc"
KLIB="$TOOLS/node_modules/kotlin-compiler/lib"
[ -x "$KOTLINC" ] || { echo "run scripts/test-bindings.sh once first (installs kotlinc)"; exit 1; }
T="$(mktemp -d)"
trap 'rm -rf "$T"' EXIT
cargo build --release --locked -p lodestone-ffi --features lodestone-ffi/testing -p lodestone-mapping
cargo build --profile bindgen --locked -p uniffi-bindgen
LIB="$PWD/target/release/liblodestone_ffi.so"
target/release/lodestone demo --out "$T/demo" >/dev/null
target/release/lodestone map build --floorplan "$T/demo/floorplan.geojson" --out "$T/office.lsmap" "$T/demo/survey.mcap" >/dev/null
target/bindgen/uniffi-bindgen generate --library "$LIB" --language kotlin --out-dir "$T/kotlin" --no-format >/dev/null
CP="/usr/share/java/jna.jar:$(ls "$KLIB"/kotlinx-coroutines-core-jvm*.jar | head -1)"
"$KOTLINC" -nowarn -d "$T/bench.jar" -cp "$CP" "$T/kotlin/dev/lodestone/lodestone_ffi.kt" \
    android-demo/sdk/src/main/kotlin/dev/lodestone/*.kt ffi/benches/kotlin/SensorBench.kt 2>&1 | grep -v "^warning" || true
LODESTONE_TEST_MAP="$T/office.lsmap" java -Djna.library.path="$PWD/target/release" \
    -Djava.library.path="$PWD/target/release" -cp "$T/bench.jar:$CP:$KLIB/kotlin-stdlib.jar" SensorBenchKt "${1:-600}" ${2:-}
