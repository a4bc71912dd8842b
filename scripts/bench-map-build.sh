#!/usr/bin/env bash
# Wall time and peak memory of `lodestone map build` on a public-dataset floor's survey traces
# (the eval-floor split: sorted traces, every 5th a test walk), then `map eval` on the test
# traces. Writes only to a temporary directory.
#
#   bash scripts/bench-map-build.sh [FLOOR_DIR]   (default ../shared/data/ilc/site1/F1)
set -euo pipefail
cd "$(dirname "$0")/.."
floor="${1:-../shared/data/ilc/site1/F1}"
[ -d "$floor" ] || { echo "no floor directory at $floor" >&2; exit 1; }
cargo build --release -q -p lodestone-mapping
bin=target/release/lodestone
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
"$bin" import ilc "$floor" --out "$tmp/floor" > /dev/null
mapfile -t logs < <(ls "$tmp/floor/logs"/*.mcap | sort)
tests=(); surveys=()
for i in "${!logs[@]}"; do
  if (( i % 5 == 0 )); then tests+=("${logs[$i]}"); else surveys+=("${logs[$i]}"); fi
done
echo "${#surveys[@]} survey logs, ${#tests[@]} test logs"
/usr/bin/time -f "map build: %e s wall, %M KB peak memory" \
  "$bin" map build --floorplan "$tmp/floor/floorplan.geojson" --out "$tmp/map.lsmap" "${surveys[@]}"
ls -l "$tmp/map.lsmap" | awk '{printf "bundle: %.2f MB\n", $5 / 1e6}'
"$bin" map eval "$tmp/map.lsmap" "${tests[@]}"
