#!/usr/bin/env bash
# Runs every check and test of Lodestone. On a fresh machine it first installs what the
# tests need (the official Python MCAP reader, used as a second, independent reader of our
# logs; kotlinc from npm and JNA/JUnit from apt for the binding tests, see test-bindings.sh). Tests on the public ILC data read it from ../shared/data/ilc (or $LODESTONE_ILC_DIR)
# and skip with a message when it is absent.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== installing test tools"
if ! python3 -c "import mcap, zstandard" 2>/dev/null; then
    python3 -m pip install --quiet --disable-pip-version-check "mcap==1.6.0"
fi
# The Python reader is a hard requirement here: its tests fail instead of skipping.
export LODESTONE_REQUIRE_PYTHON=1

echo "== format and lints"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked --features lodestone-ffi/testing -- -D warnings

echo "== core without std (no_std + alloc), and its API docs"
cargo build -p lodestone-core --no-default-features --locked
RUSTDOCFLAGS="-D warnings" cargo doc -p lodestone-core --no-deps --locked

echo "== tests"
# uniffi-bindgen (the bindgen CLI) has no tests; building it in debug only costs minutes.
cargo test --workspace --locked --exclude uniffi-bindgen --features lodestone-ffi/testing

echo "== phone SDK bindings: Kotlin (desktop JVM, JNI batch path) and Python"
RUST_BACKTRACE=0 bash scripts/test-bindings.sh
