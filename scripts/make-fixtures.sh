#!/usr/bin/env bash
# Regenerates every generated fixture. Deterministic: a test checks that the committed files
# equal a fresh run byte for byte.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 fixtures/ilc-mini/make.py
cargo build --release -q -p lodestone-mapping
bin=target/release/lodestone
# Keep these argument lists in sync with mapping-tool/tests/cli.rs (SIM_FIXTURES).
"$bin" simulate --plan office --seconds 20 --carry hand --imu-hz 50 --seed 1 --out fixtures/sim/office-hand-20s.mcap
"$bin" simulate --plan office --seconds 20 --carry pocket --imu-hz 100 --seed 2 --out fixtures/sim/office-pocket-20s.mcap
"$bin" simulate --plan office --seconds 20 --carry hand --imu-hz 16 --wifi-interval-s 5 --seed 3 --out fixtures/sim/office-hand-16hz-20s.mcap
