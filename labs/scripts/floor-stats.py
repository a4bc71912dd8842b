#!/usr/bin/env python3
"""Floor figures of `floor_study` dumps (one CSV per setting): share of scored waypoints on the
walk's floor (pooled and per floor), walks whose floor settled right, median time until it did,
mean position error, and the share of scored waypoints within the accuracy radius.

    python3 labs/scripts/floor-stats.py floors-a.csv floors-b.csv
"""
import collections
import csv
import statistics
import sys


def ordinal(floor):
    """site1/B1 -> -1, site1/F1 -> 0, site1/F2 -> 1 (the ILC outline's floor_num as an ordinal)."""
    name = floor.rsplit("/", 1)[-1]
    n = int(name[1:])
    return -n if name[0] == "B" else n - 1


for fn in sys.argv[1:]:
    walks = collections.defaultdict(list)
    for r in csv.DictReader(open(fn)):
        walks[(r["floor"], r["trace"])].append(r)
    per = collections.defaultdict(lambda: [0, 0])
    errors, covered, times, settled = [], 0, [], 0
    for (floor, _), rows in walks.items():
        o = str(ordinal(floor))
        est = [r for r in rows if r["kind"] == "E"]
        wrong = [i for i, r in enumerate(est) if r["est_floor"] != o]
        if not wrong:
            times.append(float(est[0]["t_s"]) if est else 0.0)
            settled += 1
        elif wrong[-1] + 1 < len(est):
            times.append(float(est[wrong[-1] + 1]["t_s"]))
            settled += 1
        for r in rows:
            if r["kind"] == "W":
                per[floor][1] += 1
                per[floor][0] += r["est_floor"] == o
                errors.append(float(r["error_m"]))
                covered += float(r["error_m"]) <= float(r.get("accuracy_m") or "inf")
    right = sum(v[0] for v in per.values()) / sum(v[1] for v in per.values())
    floors = " ".join(f"{k.rsplit('/', 1)[-1]} {v[0] / v[1]:.3f}" for k, v in sorted(per.items()))
    print(
        f"{fn}: right floor {100 * right:.2f} % ({floors}); settled {settled}/{len(walks)}, "
        f"median {statistics.median(times):.1f} s; mean error {sum(errors) / len(errors):.3f} m; "
        f"within accuracy {100 * covered / len(errors):.1f} %"
    )
