#!/usr/bin/env bash
# Cross-validation over a floor's survey walks — how every localizer setting was chosen: the
# surveys of the eval-floor split (the test walks are never read) split into five folds, each
# fold's walks localized with maps built from the other four, seeds 0, 1 and 2; prints the
# mean (and p90) of the 15 runs' mean errors. Settings are pf_floor's NAME=VALUE pairs and
# environment diagnostics pass through, e.g.
#
#   bash scripts/cv-surveys.sh                      # the defaults (site1/F1: 3.207 m, p90 6.90)
#   bash scripts/cv-surveys.sh mag=0.2              # one setting changed
#   WALK_R=3 bash scripts/cv-surveys.sh             # a pf_floor diagnostic
#   TTF=1 bash scripts/cv-surveys.sh global=1       # also the time to fix (global start)
#   FLOOR=path/to/floor bash scripts/cv-surveys.sh  (default ../shared/data/ilc/site1/F1)
#
# About 2.5 minutes on 2 cores for site1/F1 (two folds at a time, maps built once per fold).
set -euo pipefail
cd "$(dirname "$0")/../.."
source labs/scripts/cv-common.sh
for f in 0 1 2 3 4; do
  FOLD=$f "$bin" "$floor" validate seed=0 "$@" -- seed=1 "$@" -- seed=2 "$@" > "$tmp/fold$f" &
  if (( f % 2 == 1 )); then wait; fi
done
wait
cat "$tmp"/fold* | grep " mean " | awk '
  { for (i = 1; i < NF; i++) { if ($i == "mean") m += $(i + 1); if ($i == "p90") p += $(i + 1) } n++ }
  END { if (n != 15) { print "expected 15 runs, got " n > "/dev/stderr"; exit 1 }
        printf "CV mean %.3f m, p90 %.2f m (5 folds x seeds 0-2)\n", m / n, p / n }'
# With TTF=1 (pf_floor prints each walk's time to fix): the median over all walks and seeds,
# a walk never fixed counting as the longest, and how many walks were never fixed.
if [ -n "${TTF:-}" ]; then
  cat "$tmp"/fold* | grep '^TTF ' | cut -d' ' -f2 | sed 's/^none$/inf/' | sort -g | awk '
    { t[NR] = $1; if ($1 == "inf") never++ }
    END { printf "CV time to fix: median %s s over %d walk runs, %d never fixed\n", t[int((NR + 1) / 2)], NR, never }'
fi
