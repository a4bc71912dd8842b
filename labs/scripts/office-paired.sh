#!/usr/bin/env bash
# Two localizer settings paired walk by walk on the simulated office (the demo's walks of seeds
# 1..N, each a survey and a test walk): per walk, the mean tap error over FSEEDS filter seeds
# with setting A and with setting B, with and without Wi-Fi; prints both means and the mean of
# the differences B - A with its standard error over the walks. The office's walks differ far
# more than settings do (a ten-walk mean moves by half a metre without Wi-Fi with the draw,
# docs/experiments/the-offices-walk-draws.md), so only the pairing resolves a filter change there.
#
#   bash scripts/office-paired.sh "" "bias_walk=0.02"        # defaults against one change
#   N=60 FSEEDS=4 bash scripts/office-paired.sh "" "dir_w=0"
#
# About a minute at the defaults (N=30 walks, FSEEDS=2). A diagnostic, not a test.
set -euo pipefail
cd "$(dirname "$0")/../.."
a="${1?usage: office-paired.sh \"A settings\" \"B settings\"}"
b="${2?usage: office-paired.sh \"A settings\" \"B settings\"}"
n="${N:-30}"
cargo build --release -q -p lodestone-labs --example pf_floor
# shellcheck disable=SC2086 # the settings are word lists
FSEEDS="${FSEEDS:-2}" target/release/examples/pf_floor office "$n" $a -- $b | grep -v '^seed ' | python3 -c '
import math, re, statistics, sys
# Two lines, A then B: NAME  All: m [w1 w2 ...]  Off: m [w1 w2 ...]
rows = [[[float(v) for v in g.split()] for g in re.findall(r"\[([^]]*)\]", line)] for line in sys.stdin]
if len(rows) != 2 or len(rows[0][0]) < 2:
    sys.exit("office-paired.sh: needs two settings run on at least two walks (N >= 2)")
for k, label in enumerate(["with Wi-Fi", "without Wi-Fi"]):
    a, b = rows[0][k], rows[1][k]
    d = [y - x for x, y in zip(a, b)]
    se = statistics.stdev(d) / math.sqrt(len(d))
    print(f"{label}, {len(d)} walks: A {statistics.mean(a):.3f} m, B {statistics.mean(b):.3f} m; "
          f"B - A {statistics.mean(d):+.3f} m, standard error {se:.3f}")
'
