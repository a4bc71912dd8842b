#!/usr/bin/env bash
# Paired cross-validation of two localizer settings over a floor's survey walks: the folds of
# `scripts/cv-surveys.sh` (test walks never read), each fold's walks localized with settings A
# and with settings B at the same seeds (0-5 unless SEEDS is set), and per walk run the
# difference of the mean errors B - A. Walks differ far more than settings do, so the paired
# difference resolves effects of a few centimetres that the plain CV's ±0.05 m cannot; its
# standard error is printed with it (walk runs of one walk at different seeds are not
# independent, so read it as a lower bound), and the standard error of the walks' mean
# differences over their seeds beside it.
#
#   bash scripts/cv-paired.sh "" "wcell=1"                    # defaults against one change
#   bash scripts/cv-paired.sh "wifi=throttled" "wifi=throttled steps=3"
#   SEEDS="0 1 2" FLOOR=path/to/floor bash scripts/cv-paired.sh "" "nu=8"
#   A_BIN=/path/to/old/pf_floor bash scripts/cv-paired.sh "" ""  # another build as A (map changes)
#
# About a minute on 2 cores for site1/F1 (two folds at a time, maps built once per fold).
set -euo pipefail
cd "$(dirname "$0")/../.."
a="${1?usage: cv-paired.sh \"A settings\" \"B settings\"}"
b="${2?usage: cv-paired.sh \"A settings\" \"B settings\"}"
seeds="${SEEDS:-0 1 2 3 4 5}"
source labs/scripts/cv-common.sh
# runs BIN FOLD SETTINGS...: binary BIN on fold FOLD, each of the settings at each seed in
# turn (one group each, `--` between groups).
runs() {
  local bin="$1" f="$2" args=() s x
  shift 2
  for s in $seeds; do
    # shellcheck disable=SC2086 # the settings are word lists
    for x in "$@"; do args+=(seed="$s" $x --); done
  done
  unset 'args[${#args[@]}-1]'
  FOLD=$f PER_WALK=1 "$bin" "$floor" validate "${args[@]}"
}
for f in 0 1 2 3 4; do
  # A and B from one binary alternate in one file; with A_BIN, each has its own.
  if [ -n "${A_BIN:-}" ]; then
    { runs "$A_BIN" $f "$a" > "$tmp/fold$f.a"; runs "$bin" $f "$b" > "$tmp/fold$f.b"; } &
  else
    runs "$bin" $f "$a" "$b" > "$tmp/fold$f" &
  fi
  if (( f % 2 == 1 )); then wait; fi
done
wait
python3 - "$tmp" <<'PY'
import glob, math, re, statistics, sys
def read_runs(name):
    runs, walks = [], []
    for line in open(name):
        m = re.match(r"walk +\d+: pf \[([^\]]*)\]", line)
        if m:
            walks.append([float(x) for x in m.group(1).split()])
        elif " mean " in line and " cpu " in line:
            runs.append(walks)
            walks = []
    return runs
pairs = []  # (A's walk mean, B's walk mean) per walk run
for f in range(5):
    name = f"{sys.argv[1]}/fold{f}"
    if glob.glob(name + ".a"):
        ras, rbs = read_runs(name + ".a"), read_runs(name + ".b")
        if len(ras) != len(rbs):
            sys.exit(f"{name}: A and B ran {len(ras)} and {len(rbs)} times")
    else:
        runs = read_runs(name)
        if len(runs) % 2:
            sys.exit(f"{name}: an odd number of runs")
        ras, rbs = runs[::2], runs[1::2]
    for ra, rb in zip(ras, rbs):
        pairs += [(sum(x) / len(x), sum(y) / len(y), (f, w)) for w, (x, y) in enumerate(zip(ra, rb)) if x and y]
if len(pairs) < 2:
    sys.exit("fewer than two walk runs scored")
d = [y - x for x, y, _ in pairs]
se = statistics.stdev(d) / math.sqrt(len(d))
# Each walk's mean difference over its seeds: the standard error over the walks does not count
# a walk's runs at several seeds as independent evidence.
by_walk = {}
for x, y, key in pairs:
    by_walk.setdefault(key, []).append(y - x)
wd = [statistics.mean(v) for v in by_walk.values()]
se_walks = statistics.stdev(wd) / math.sqrt(len(wd)) if len(wd) > 1 else float("nan")
print(f"{len(d)} walk runs: A {statistics.mean(x for x, _, _ in pairs):.3f} m, "
      f"B {statistics.mean(y for _, y, _ in pairs):.3f} m (means of walk means); "
      f"B - A {statistics.mean(d):+.3f} m, standard error {se:.3f} ({se_walks:.3f} over "
      f"{len(wd)} walks); B better on {sum(v < 0 for v in d)}, worse on {sum(v > 0 for v in d)}")
PY
