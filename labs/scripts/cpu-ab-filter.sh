#!/usr/bin/env bash
# The localizer's filter CPU against an older revision's, both measured at the same time:
# builds `examples/pf_floor` at REV (in a temporary git worktree) and in the working tree, then
# runs the two side by side ROUNDS times, each pinned to its own core (swapped every round),
# each reporting the least CPU of REPEAT (15) replays of the test walks (maps built once per
# run, outside the timing). A shared machine's speed drifts by tens of per cent within minutes;
# two runs at the same time drift alike, so compare each round's pair. Needs two cores and
# taskset.
#
#   bash scripts/cpu-ab-filter.sh REV [ROUNDS (4)] [pf_floor NAME=VALUE settings...]
#   FLOOR=path/to/floor REPEAT=30 bash scripts/cpu-ab-filter.sh 701c5f8
#
# About 45 s per round on site1/F1. A benchmark, not a test: CI does not run it.
set -euo pipefail
cd "$(dirname "$0")/../.."
rev="${1:?usage: cpu-ab-filter.sh REV [ROUNDS] [settings...]}"
rounds="${2:-4}"
shift $(( $# >= 2 ? 2 : 1 ))
floor="${FLOOR:-../shared/data/ilc/site1/F1}"
repeat="${REPEAT:-15}"
[ -d "$floor" ] || { echo "no floor directory at $floor (the public dataset is not here)" >&2; exit 1; }
(( $(nproc) >= 2 )) && command -v taskset > /dev/null || { echo "needs two cores and taskset" >&2; exit 1; }
source labs/scripts/ab-build.sh
ab_build "$rev" --example pf_floor
run() {  # run VERSION CORE [settings...]
  local v="$1" core="$2"
  shift 2
  REPEAT="$repeat" taskset -c "$core" "$tmp/pf_floor-$v" "$floor" "$@" 2>/dev/null | grep -o 'cpu [0-9.]* ms/s' | head -1 | cut -d' ' -f2 > "$tmp/cpu-$v"
}
for i in $(seq 1 "$rounds"); do
  run old $(( i % 2 )) "$@" & run new $(( (i + 1) % 2 )) "$@" & wait
  echo "$(cat "$tmp/cpu-old") $(cat "$tmp/cpu-new")" >> "$tmp/pairs"
done
python3 - "$tmp/pairs" "$rev" <<'PY'
import statistics, sys
pairs = [tuple(map(float, l.split())) for l in open(sys.argv[1])]
for o, n in pairs:
    print(f"{sys.argv[2]} {o:.3f} ms/s, working tree {n:.3f} ms/s: {n / o:.3f}")
r = [n / o for o, n in pairs]
print(f"new / old: median of the pairs {statistics.median(r):.3f} (from {min(r):.3f} to {max(r):.3f})")
PY
