#!/usr/bin/env bash
# The localizer's CPU against an older revision's, on one machine at one time: builds REV in a
# temporary git worktree and the working tree as it is, then runs `lodestone eval-floor
# --method pf --threads 1` of each in turn RUNS times (interleaved, so that a machine that
# slows down or speeds up meanwhile affects both alike) and prints the least and the median
# `cpu_s` (the filter only, map building apart) of each, and their ratios. Single runs on a
# shared machine vary by up to 40 %: compare the least and the medians, never one run.
#
#   bash scripts/cpu-ab.sh REV [RUNS (6)] [WIFI: all|throttled|off (all)]
#   FLOOR=path/to/floor bash scripts/cpu-ab.sh 545ed37     (default ../shared/data/ilc/site1/F1)
#
# About 25 s per run on site1/F1 (most of it building the maps): 5 minutes at six runs each.
# A benchmark, not a test: CI does not run it.
set -euo pipefail
cd "$(dirname "$0")/../.."
rev="${1:?usage: cpu-ab.sh REV [RUNS] [WIFI]}"
runs="${2:-6}"
wifi="${3:-all}"
floor="${FLOOR:-../shared/data/ilc/site1/F1}"
[ -d "$floor" ] || { echo "no floor directory at $floor (the public dataset is not here)" >&2; exit 1; }
source labs/scripts/ab-build.sh
ab_build "$rev" --bin lodestone
for i in $(seq 1 "$runs"); do
  for v in old new; do
    "$tmp/lodestone-$v" eval-floor "$floor" --method pf --threads 1 --wifi "$wifi" --json "$tmp/$v-$i.json" > /dev/null
    python3 -c "import json,sys; print(sys.argv[1], json.load(open(sys.argv[2]))['cpu_s'])" "$v" "$tmp/$v-$i.json" >> "$tmp/cpu"
  done
done
python3 - "$tmp/cpu" "$rev" "$wifi" <<'PY'
import statistics, sys
runs = {"old": [], "new": []}
for line in open(sys.argv[1]):
    v, c = line.split()
    runs[v].append(float(c))
least = {v: min(c) for v, c in runs.items()}
median = {v: statistics.median(c) for v, c in runs.items()}
for v, name in (("old", sys.argv[2]), ("new", "working tree")):
    print(f"{name:>14}: cpu_s least {least[v]:.3f} s, median {median[v]:.3f} s  ({' '.join(f'{c:.3f}' for c in runs[v])})")
print(f"new / old (wifi {sys.argv[3]}): least {least['new'] / least['old']:.3f}, median {median['new'] / median['old']:.3f}")
PY
