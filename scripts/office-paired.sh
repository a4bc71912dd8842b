#!/usr/bin/env bash
# Two localizer settings paired walk by walk on the simulated office (the demo's walks of seeds
# 1..N, each a survey and a test walk): per walk, the mean tap error over FSEEDS filter seeds
# with setting A and with setting B, with and without Wi-Fi; prints both means and the mean of
# the differences B - A with its standard error over the walks. The office's walks differ far
# more than settings do (a ten-walk mean moves by half a metre without Wi-Fi with the draw,
# ARCHITECTURE "The office's walk draws"), so only the pairing resolves a filter change there.
#
#   bash scripts/office-paired.sh "" "bias_walk=0.02"        # defaults against one change
#   N=60 FSEEDS=4 bash scripts/office-paired.sh "" "dir_w=0"
#
# About a minute at the defaults (N=30 walks, FSEEDS=2). A diagnostic, not a test.
set -euo pipefail
cd "$(dirname "$0")/.."
a="${1?usage: office-paired.sh \"A settings\" \"B settings\"}"
b="${2?usage: office-paired.sh \"A settings\" \"B settings\"}"
n="${N:-30}"
cargo build --release -q -p lodestone-mapping --example pf_floor
# shellcheck disable=SC2086 # the settings are word lists
FSEEDS="${FSEEDS:-2}" target/release/examples/pf_floor office "$n" $a -- $b | grep -v '^seed ' | awk '
  # Each line: NAME  All: m [w1 w2 ...]  Off: m [w1 w2 ...]
  {
    line = $0; k = 0
    while (match(line, /\[[^]]*\]/)) {
      k++; cnt = split(substr(line, RSTART + 1, RLENGTH - 2), v, " ")
      for (i = 1; i <= cnt; i++) x[NR, k, i] = v[i]
      nw = cnt; line = substr(line, RSTART + RLENGTH)
    }
  }
  END {
    if (nw < 2) { print "office-paired.sh: needs at least two walks (N >= 2)" > "/dev/stderr"; exit 1 }
    split("with Wi-Fi,without Wi-Fi", label, ",")
    for (k = 1; k <= 2; k++) {
      sa = sb = sd = sdd = 0
      for (i = 1; i <= nw; i++) {
        d = x[2, k, i] - x[1, k, i]; sa += x[1, k, i]; sb += x[2, k, i]; sd += d; sdd += d * d
      }
      m = sd / nw; var = (sdd - nw * m * m) / (nw - 1) / nw; se = sqrt(var > 0 ? var : 0)
      printf "%s, %d walks: A %.3f m, B %.3f m; B - A %+.3f m, standard error %.3f\n", label[k], nw, sa / nw, sb / nw, m, se
    }
  }'
