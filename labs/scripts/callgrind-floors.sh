#!/usr/bin/env bash
# The filter's instructions on every test walk of several floors, at an older revision and in
# the working tree: each version imports the floors, builds each floor's bundle from its
# surveys (the eval-floor split: traces sorted by id, every 5th a test walk) and localizes
# every test walk with `lodestone locate` under callgrind, counting only the replay
# (`--toggle-collect` on `phone::replay::replay`: the localizer's set-up and its pushes, not
# reading the log or opening the maps). Prints the instructions per floor and their sum for
# both, and the test walks' duration (for instructions per second of log).
#
#   bash labs/scripts/callgrind-floors.sh REV [FLOOR_DIR...]     (default: site1's five floors)
#
# About 25 minutes on 2 cores for site1 (two release builds, then two walks at a time);
# OLD_BIN and NEW_BIN name two `lodestone` binaries to compare instead of building REV and
# the working tree. A benchmark, not a test: CI does not run it.
set -euo pipefail
cd "$(dirname "$0")/../.."
rev="${1:?usage: callgrind-floors.sh REV [FLOOR_DIR...]}"
shift
floors=("$@")
if [ ${#floors[@]} -eq 0 ]; then
    for f in B1 F1 F2 F3 F4; do floors+=("../shared/data/ilc/site1/$f"); done
fi
command -v valgrind > /dev/null || { echo "callgrind-floors.sh: needs valgrind" >&2; exit 1; }
if [ -n "${OLD_BIN:-}" ] && [ -n "${NEW_BIN:-}" ]; then
    tmp="$(mktemp -d)"
    trap 'rm -rf "$tmp"' EXIT
    cp "$OLD_BIN" "$tmp/lodestone-old"
    cp "$NEW_BIN" "$tmp/lodestone-new"
else
    source labs/scripts/ab-build.sh
    ab_build "$rev" --bin lodestone
fi
for v in old new; do
    for floor in "${floors[@]}"; do
        name="$(basename "$(dirname "$floor")")-$(basename "$floor")"
        d="$tmp/$v/$name"
        mkdir -p "$d"
        "$tmp/lodestone-$v" import ilc "$floor" --out "$d" > /dev/null
        mapfile -t logs < <(ls "$d"/logs/*.mcap | sort)
        tests=() surveys=()
        for i in "${!logs[@]}"; do
            if (( i % 5 == 0 )); then tests+=("${logs[$i]}"); else surveys+=("${logs[$i]}"); fi
        done
        "$tmp/lodestone-$v" map build --floorplan "$d/floorplan.geojson" --out "$d/map.lsmap" "${surveys[@]}" > /dev/null
        printf '%s\n' "${tests[@]}" > "$d/tests"
    done
done
count() {  # count VERSION LOG MAP OUT: the replay's instructions
    valgrind --tool=callgrind --callgrind-out-file="$4" --toggle-collect='*phone*replay*replay*' \
        "$tmp/lodestone-$1" locate --map "$3" --log "$2" --out "$4.mcap" > /dev/null 2>&1
    callgrind_annotate "$4" 2> /dev/null | awk '/PROGRAM TOTALS/ {gsub(",", "", $1); print $1}'
}
export -f count
export tmp
for v in old new; do
    for floor in "${floors[@]}"; do
        name="$(basename "$(dirname "$floor")")-$(basename "$floor")"
        d="$tmp/$v/$name"
        n=0
        while read -r log; do
            echo "$v $d $log $n"
            n=$((n + 1))
        done < "$d/tests"
    done
done | xargs -P 2 -L 1 bash -c 'echo "$0 $(basename "$1") $(count "$0" "$2" "$1/map.lsmap" "$1/cg.$3")"' > "$tmp/counts"
python3 - "$tmp/counts" <<'PY'
import sys, collections
per = collections.defaultdict(int)
for line in open(sys.argv[1]):
    v, floor, n = line.split()
    per[(floor, v)] += int(n)
floors = sorted({f for f, _ in per})
print("| floor | instructions before (M) | now (M) | ratio |")
print("|---|---|---|---|")
for f in floors + ["all"]:
    o = sum(per[(g, "old")] for g in floors) if f == "all" else per[(f, "old")]
    n = sum(per[(g, "new")] for g in floors) if f == "all" else per[(f, "new")]
    print(f"| {f} | {o / 1e6:.1f} | {n / 1e6:.1f} | {n / o:.3f} |")
PY
