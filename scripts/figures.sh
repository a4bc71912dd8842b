#!/usr/bin/env bash
# Prints the README's table of current figures: `eval-floor` on site1's five floors in five
# modes (seed 0), beside the peers' mean errors on the same waypoints. About 7 minutes on
# 2 cores.
#   bash scripts/figures.sh [ILC_DIR]        ILC_DIR defaults to $LODESTONE_ILC_DIR or ../shared/data/ilc
#   bash scripts/figures.sh --venue [ILC_DIR]  the floor table instead: site1 as one venue, the
#                                            floor unknown (about 2 minutes)
# $LODESTONE is the binary (default: a release build); $FIGURES_DIR keeps the JSON results
# (default: a temporary directory); results already there are reused.
set -euo pipefail
cd "$(dirname "$0")/.."
VENUE=0
if [ "${1:-}" = "--venue" ]; then VENUE=1; shift; fi
ILC="${1:-${LODESTONE_ILC_DIR:-../shared/data/ilc}}"
if [ ! -d "$ILC/site1" ]; then
    echo "figures.sh: $ILC/site1 not found (the ILC 2.0 data: README, 'The command line on the public data')" >&2
    exit 1
fi
if [ -z "${LODESTONE:-}" ]; then
    cargo build --release -p lodestone-mapping --locked -q
    LODESTONE=target/release/lodestone
fi
OUT="${FIGURES_DIR:-$(mktemp -d)}"
mkdir -p "$OUT"
FLOORS="B1 F1 F2 F3 F4"
if [ "$VENUE" = 1 ]; then
    for mode in "vun:" "vthr:--wifi throttled"; do
        name="${mode%%:*}"
        json="$OUT/$name.json"
        [ -s "$json" ] && continue
        # shellcheck disable=SC2086
        "$LODESTONE" eval-floor --venue "$ILC/site1" --floor unknown --method pf ${mode#*:} --json "$json.tmp" >/dev/null
        mv "$json.tmp" "$json"
    done
    python3 - "$OUT" <<'PY'
import json, statistics, sys
out = sys.argv[1]
runs = {m: json.load(open(f"{out}/{m}.json")) for m in ("vun", "vthr")}
print("| floor | right floor, every scan | time to floor s | pf, floor unknown | right floor, throttled "
      "| pf, throttled, floor unknown |")
print("|---|---|---|---|---|---|")
for i, name in enumerate([f["floor"].split("/")[-1] for f in runs["vun"]["per_floor"]] + ["pooled"]):
    r = {m: (runs[m]["per_floor"][i] if name != "pooled" else runs[m]) for m in runs}
    pct = lambda m: f"{100 * r[m]['floor_accuracy']:.1f} %"
    print(f"| {name} | {pct('vun')} | {r['vun']['time_to_floor_s']:.1f} | {r['vun']['mean_m']:.2f} | "
          f"{pct('vthr')} | {r['vthr']['mean_m']:.2f} |")
PY
    exit 0
fi
dirs=()
for floor in $FLOORS; do dirs+=("$ILC/site1/$floor"); done
# One multi-floor run per mode: its per_floor entries are the single-floor results.
for mode in "pdr:--method pdr" "pf:--method pf" "thr:--method pf --wifi throttled" \
    "off:--method pf --wifi off" "unk:--method pf --start unknown"; do
    name="${mode%%:*}"
    json="$OUT/$name.json"
    [ -s "$json" ] && continue
    # shellcheck disable=SC2086
    "$LODESTONE" eval-floor "${dirs[@]}" ${mode#*:} --json "$json.tmp" >/dev/null
    mv "$json.tmp" "$json"
done
python3 - "$OUT" "$ILC/peers/site1-per-waypoint.csv" $FLOORS <<'PY'
import csv, json, statistics, sys
out, peers_csv, floors = sys.argv[1], sys.argv[2], sys.argv[3:]
peers = {}
with open(peers_csv) as f:
    for row in csv.DictReader(f):
        for col in ("P_cal", "R_wifi"):
            peers.setdefault((row["floor"], col), []).append(float(row[col]))
runs = {}
for m in ("pdr", "pf", "thr", "off", "unk"):
    for f in json.load(open(f"{out}/{m}.json"))["per_floor"]:
        runs[(f["floor"].split("/")[-1], m)] = f
def errors(fl, m):
    return [e for t in runs[(fl, m)]["per_trace"] for e in t["errors_m"]]
def p90(v):
    # Linear interpolation between ranks, as the JSON's p90_m (numpy's default).
    v = sorted(v)
    r = 0.9 * (len(v) - 1)
    lo = int(r)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (r - lo)
def fix(fls):
    # Unknown start: the share of walks with a declared fix and the p90 error after it.
    walks = [t for fl in fls for t in runs[(fl, "unk")]["per_trace"]]
    fixed = sum(t["time_to_fix_s"] is not None for t in walks)
    after = [e for t in walks for e in t["errors_after_fix_m"]]
    return f"{100 * fixed / len(walks):.0f} %, {p90(after):.2f}"
print("| floor | waypoints | pdr | P_cal | pf, every scan | R_wifi | pf, throttled | pf, no Wi-Fi "
      "| pf, unknown start (walks fixed, p90 after the fix) |")
print("|---|---|---|---|---|---|---|---|---|")
rows = [(fl, [fl]) for fl in floors] + [("pooled", floors)]
for name, fls in rows:
    e = {m: [x for fl in fls for x in errors(fl, m)] for m in ("pdr", "pf", "thr", "off", "unk")}
    peer = {c: [x for fl in fls for x in peers[(f"site1/{fl}", c)]] for c in ("P_cal", "R_wifi")}
    mean = lambda v: f"{statistics.fmean(v):.2f}"
    print(f"| {name} | {len(e['pf'])} | {mean(e['pdr'])} | {mean(peer['P_cal'])} | "
          f"{mean(e['pf'])} ({p90(e['pf']):.2f}) | {mean(peer['R_wifi'])} | {mean(e['thr'])} | "
          f"{mean(e['off'])} | {mean(e['unk'])} ({fix(fls)}) |")
PY
