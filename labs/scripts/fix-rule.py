#!/usr/bin/env python3
"""Leave-one-floor-out choice of the fix declaration (PhoneConfig fix_confidence,
fix_accuracy_m, fix_hold_s) from the global start's estimates that
`labs/examples/fix_study.rs` dumps: every candidate rule is applied to the estimates as
the localizer applies it; for each floor in turn the rule is chosen on the other floors
(the lowest p90 error after the fix among the rules that fix at least MIN_FIXED of the
walks, 0.9 by default; ties: the earlier median fix) and scored on the held-out floor.
`ALL=1` also prints every rule's figures over all floors.

    python3 labs/scripts/fix-rule.py est-seed0.csv [est-seed1.csv ...]
"""
import csv, itertools, math, os, statistics, sys
from collections import defaultdict

MIN_FIXED = float(os.environ.get("MIN_FIXED", "0.9"))
CONF = [0.5, 0.6, 0.7, 0.8, 0.9, 0.95]
ACC = [3.0, 4.0, 6.0, 10.0, 1e9]
HOLD = [0.0, 2.0, 5.0, 10.0, 20.0]


def load(paths):
    walks = defaultdict(lambda: {"E": [], "W": []})
    for i, p in enumerate(paths):
        for r in csv.DictReader(open(p)):
            w = walks[(i, r["floor"], r["trace"])]
            row = [float(r["t_s"]), float(r["x_m"]), float(r["y_m"])]
            if r["kind"] == "E":
                row += [float(r["accuracy_m"]), float(r["confidence"])]
            w[r["kind"]].append(row)
    out = []
    for (seed, floor, trace), w in walks.items():
        es, ws = w["E"], sorted(w["W"])[1:]
        scored = []
        j = -1
        for wt, wx, wy in ws:
            while j + 1 < len(es) and es[j + 1][0] <= wt:
                j += 1
            if j >= 0:
                scored.append((wt, math.hypot(es[j][1] - wx, es[j][2] - wy)))
        out.append((seed, floor, trace, es, scored))
    return out


def fix_time(es, conf, acc, hold):
    since = None
    for t, _, _, a, c in es:
        if c >= conf and a <= acc:
            since = t if since is None else since
            if t - since >= hold - 1e-9:
                return t
        else:
            since = None
    return None


def p90(v):
    v = sorted(v)
    if not v:
        return math.inf
    k = 0.9 * (len(v) - 1)
    lo = math.floor(k)
    return v[lo] + (v[min(lo + 1, len(v) - 1)] - v[lo]) * (k - lo)


def figures(walks, rule):
    """`rule`: one rule for every walk, or a function of the walk's floor giving its rule."""
    ttf, after, fixed = [], [], 0
    for seed, floor, trace, es, scored in walks:
        t = fix_time(es, *(rule(floor) if callable(rule) else rule))
        if t is None:
            continue
        fixed += 1
        ttf.append(t)
        after += [e for wt, e in scored if wt >= t]
    n = len(walks)
    return {
        "walks_fixed": fixed / n if n else 0.0,
        "ttf": statistics.median(ttf) if ttf else math.inf,
        "mean_after": statistics.mean(after) if after else math.inf,
        "p90_after": p90(after),
    }


walks = load(sys.argv[1:])
floors = sorted({w[1] for w in walks})
rules = list(itertools.product(CONF, ACC, HOLD))


def choose(train):
    scored = [(r, figures(train, r)) for r in rules]
    ok = [(r, f) for r, f in scored if f["walks_fixed"] >= MIN_FIXED - 1e-9] or scored
    return min(ok, key=lambda rf: (round(rf[1]["p90_after"], 6), rf[1]["ttf"]))


def row(name, rule, f):
    acc = "any" if rule[1] > 1e8 else f"{rule[1]:g}"
    print(f"| {name} | {rule[0]:g} / {acc} / {rule[2]:g} | {100*f['walks_fixed']:.0f} % | "
          f"{f['ttf']:.1f} | {f['mean_after']:.2f} | {f['p90_after']:.2f} |")


print(f"{len(walks)} walks ({len(sys.argv) - 1} seed files); rule chosen among those fixing >= {MIN_FIXED:.0%} of walks")
print("| held out | confidence / accuracy m / hold s | walks fixed | median time to fix s | mean after fix m | p90 after fix m |")
print("|---|---|---|---|---|---|")
held = {}
for fl in floors:
    held[fl], _ = choose([w for w in walks if w[1] != fl])
    row(fl, held[fl], figures([w for w in walks if w[1] == fl], held[fl]))
f = figures(walks, lambda fl: held[fl])
print(f"| pooled, each floor held out | | {100*f['walks_fixed']:.0f} % | {f['ttf']:.1f} | "
      f"{f['mean_after']:.2f} | {f['p90_after']:.2f} |")
rule, f = choose(walks)
row("all floors (the default)", rule, f)
if os.environ.get("ALL"):
    print("\nEvery rule over all floors:\n")
    for r in sorted(rules, key=lambda r: figures(walks, r)["p90_after"]):
        row("all", r, figures(walks, r))
