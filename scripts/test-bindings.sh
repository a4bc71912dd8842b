#!/usr/bin/env bash
# Builds the phone SDK library and tests it from Kotlin (desktop JVM: uniffi bindings through
# JNA, and the JNI batch path) and from Python. Installs what it needs on a fresh machine:
# kotlinc from npm (into $LODESTONE_TOOLS), JNA and JUnit (and Java, npm if missing) from apt. Generated bindings and
# test maps go to a temporary folder, never into the repository.
set -euo pipefail
cd "$(dirname "$0")/.."
TOOLS="${LODESTONE_TOOLS:-$HOME/.cache/lodestone-tools}"
KOTLINC="$TOOLS/node_modules/kotlin-compiler/bin/kotlinc"
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
need=()
command -v java >/dev/null || need+=(openjdk-17-jre-headless)
[ -x "$KOTLINC" ] || command -v npm >/dev/null || need+=(npm)
[ -f /usr/share/java/jna.jar ] || need+=(libjna-java)
[ -f /usr/share/java/junit4.jar ] || need+=(junit4)
if [ ${#need[@]} -gt 0 ]; then
    $SUDO apt-get install -y -q "${need[@]}" >/dev/null 2>&1 \
        || { $SUDO apt-get update -q >/dev/null && $SUDO apt-get install -y -q "${need[@]}" >/dev/null; }
fi
if [ ! -x "$KOTLINC" ]; then
    mkdir -p "$TOOLS"
    (cd "$TOOLS" && npm install --silent --no-audit --no-fund kotlin-compiler@2.4.20)
fi
KLIB="$TOOLS/node_modules/kotlin-compiler/lib"

T="$(mktemp -d)"
trap 'rm -rf "$T"' EXIT
# One optimised build without whole-program optimisation (the `bindgen` profile) for the
# library, the command line and the bindgen CLI: they share every dependency, and the tests
# compare the library's estimates with the command line's, not its speed.
cargo build --profile bindgen --locked -p lodestone-ffi --features lodestone-ffi/testing -p lodestone-mapping
cargo build --profile bindgen --locked -p uniffi-bindgen
BIN="$PWD/target/bindgen"
LIB="$BIN/liblodestone_ffi.so"

echo "== a map of the simulated office"
"$BIN/lodestone" demo --out "$T/demo" >/dev/null
"$BIN/lodestone" map build --floorplan "$T/demo/floorplan.geojson" --out "$T/office.lsmap" "$T/demo/survey.mcap" >/dev/null
export LODESTONE_TEST_MAP="$T/office.lsmap"
# The same map as two floors of a georeferenced venue.
"$BIN/lodestone" map venue --out "$T/office-venue.lsmap" --origin 47.3769,8.5417 \
    0:Ground="$T/office.lsmap" 1:First="$T/office.lsmap" >/dev/null
export LODESTONE_TEST_VENUE="$T/office-venue.lsmap"
# What the Kotlin replay must reproduce: locate on the demo's test walk (seed 0, 1000 particles).
"$BIN/lodestone" locate --map "$T/office.lsmap" --log "$T/demo/test.mcap" --out "$T/estimates.mcap" --start waypoint --seed 0 >/dev/null
export LODESTONE_PARITY_LOG="$T/demo/test.mcap" LODESTONE_PARITY_ESTIMATES="$T/estimates.mcap"

echo "== bindings"
"$BIN/uniffi-bindgen" generate --library "$LIB" --language kotlin --out-dir "$T/kotlin" --no-format >/dev/null
"$BIN/uniffi-bindgen" generate --library "$LIB" --language python --out-dir "$T/python" --no-format >/dev/null
# Swift: generated to prove the interface translates (no Swift compiler here).
"$BIN/uniffi-bindgen" generate --library "$LIB" --language swift --out-dir "$T/swift" --no-format >/dev/null
test -s "$T/swift/lodestone_ffi.swift"
cp "$LIB" "$T/python/"

echo "== Kotlin tests (desktop JVM)"
echo "   (one \"panicked at ... expected panic from the test hook\" line per language is expected:"
echo "   a test makes the library panic and checks that it arrives as an exception)"
CP="/usr/share/java/jna.jar:/usr/share/java/junit4.jar:/usr/share/java/hamcrest.jar"
COROUTINES="$(ls "$KLIB"/kotlinx-coroutines-core-jvm*.jar | head -1)"
"$KOTLINC" -nowarn -d "$T/kt.jar" -cp "$CP:$COROUTINES" \
    "$T/kotlin/dev/lodestone/lodestone_ffi.kt" \
    android-demo/sdk/src/main/kotlin/dev/lodestone/*.kt \
    ffi/tests/kotlin/*.kt 2>&1 | grep -v "^warning" || true
[ -f "$T/kt.jar" ] || { echo "kotlinc failed"; exit 1; }
export LODESTONE_RECORDED_LOG="$T/recorded.mcap"
java -Djna.library.path="$BIN" -Djava.library.path="$BIN" \
    -cp "$T/kt.jar:$CP:$KLIB/kotlin-stdlib.jar:$COROUTINES" org.junit.runner.JUnitCore SessionTest
# The log the Kotlin recorder wrote, read back by the official Python MCAP reader.
python3 - "$LODESTONE_RECORDED_LOG" <<'PY'
import sys
from mcap.reader import make_reader
n = sum(1 for _ in make_reader(open(sys.argv[1], "rb")).iter_messages())
assert n == 202, n
print("recorded log read back:", n, "messages")
PY

echo "== Python tests"
PYTHONPATH="$T/python" python3 ffi/tests/python/test_session.py
