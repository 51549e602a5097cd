#!/usr/bin/env python3
"""Convergence tables of issue 12 (docs/convergence.md) from compression states.

Each setting is a group of compression states (HDF5, `scene compress`, `scene sweep` or a
campaign's final `2-compress-*.ckpt`); every state is measured with
`turfsim scene measure --json` (optionally `--coarsen K`). Per setting: the mean of each
observable over the group with its 95 % Student-t interval (mean +- t_{0.975,n-1} s /
sqrt(n)), and the mean wall time per run (from the `.wall_s` file `scene sweep` writes
beside each state, when there is one). When the groups are paired (the same turfs, in the
same order), also the turf-by-turf relative differences from the first group, mean and
Student-t interval, in per cent; when they are not (other turfs), each group's mean against
the first's with the Welch interval, and the ratio of their standard deviations.

    convergence_table.py [--turfsim BIN] [--paired [--x X1,X2,...]] --group LABEL FILE... [--group ...]
    convergence_table.py [--turfsim BIN] --coarsen 1,2,4,8 FILE...

With `--x` (one number per group: the setting's value, e.g. dt in ps) a third table gives
the trend: per turf the least-squares slope of the observable against x over all groups,
relative to the turf's first-group value (% per unit of x), and its mean over turfs with
a Student-t interval. It uses every run at once, so it resolves a steady dependence that
the pairwise differences, each from one pair per turf, leave inside their intervals.

The second form is the sample-interval study: the same runs measured as if sampled every
K intervals (paired by construction). Prints Markdown tables.
"""

import argparse
import json
import math
import os
import subprocess
import sys

# Two-sided 95 % Student-t quantiles t_{0.975, df}, df = 1..30 (standard tables).
T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
        2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
        2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042]

OBS = [
    ("E (MPa)", "modulus_mpa", 2),
    ("first peak (MPa)", "peak_stress_mpa", 3),
    ("peak strain", "peak_strain", 4),
    ("load drop", "load_drop", 3),
    ("sigma_b (MPa)", "sigma_b_mpa", 4),
    ("lambda (um)", "wavelength_um", 3),
]


def bare(name):
    """The observable's name without its unit (differences and trends are in %)."""
    return name.split(" (")[0]


def t975(df):
    return T975[df - 1] if df <= 30 else 1.96 + 2.4 / df


def finite(v):
    return [x for x in v if x is not None and math.isfinite(x)]


def interval(v):
    v = finite(v)
    n = len(v)
    if n == 0:
        return None
    m = sum(v) / n
    if n == 1:
        return (m, None, 1)
    s = math.sqrt(sum((x - m) ** 2 for x in v) / (n - 1))
    return (m, t975(n - 1) * s / math.sqrt(n), n)


def fmt(iv, d):
    if iv is None:
        return "-"
    m, h, n = iv
    if h is None:
        return f"{m:.{d}f} (n=1)"
    return f"{m:.{d}f} +- {h:.{d}f}"


def measure(binary, path, k=1):
    args = [binary, "scene", "measure", path, "--json"]
    if k != 1:
        args += ["--coarsen", str(k)]
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def wall(path):
    w = os.path.splitext(path)[0] + ".wall_s"
    try:
        with open(w) as f:
            return float(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def trend(groups, xs):
    ref = groups[0][1]
    print()
    print("| trend, % of the first group per unit of x | turfs | "
          + " | ".join(bare(o[0]) for o in OBS) + " |")
    print("|" + "---|" * (len(OBS) + 2))
    cells = []
    n_turfs = min(len(ms) for _, ms in groups)
    for _, key, _ in OBS:
        slopes = []
        for t in range(n_turfs):
            pts = [(x, ms[t].get(key)) for x, (_, ms) in zip(xs, groups)]
            pts = [(x, y) for x, y in pts if y is not None and math.isfinite(y)]
            y0 = ref[t].get(key)
            if len(pts) < 3 or y0 is None or not math.isfinite(y0) or y0 == 0:
                continue
            mx = sum(x for x, _ in pts) / len(pts)
            my = sum(y for _, y in pts) / len(pts)
            sxx = sum((x - mx) ** 2 for x, _ in pts)
            sxy = sum((x - mx) * (y - my) for x, y in pts)
            slopes.append(100.0 * sxy / sxx / abs(y0))
        cells.append(fmt(interval(slopes), 1))
    print(f"| slope | {n_turfs} | " + " | ".join(cells) + " |")


def differences(title, unit, groups, cell, count):
    """A table of each group after the first against the first: `cell(ref, ms, key)` is one
    observable's cell, `count(ref, ms)` the number of `unit` (pairs, runs) the row compares."""
    ref_label, ref = groups[0]
    print()
    print(f"| {title.format(ref_label)} | {unit} | "
          + " | ".join(bare(o[0]) for o in OBS) + " |")
    print("|" + "---|" * (len(OBS) + 2))
    for label, ms in groups[1:]:
        cells = [cell(ref, ms, key) for _, key, _ in OBS]
        print(f"| {label} | {count(ref, ms)} | " + " | ".join(cells) + " |")


def welch_cell(ref, ms, key):
    """The mean of `ms` against that of `ref`, in % of the latter, with the Welch 95 %
    interval (degrees of freedom rounded down, as `analysis::ensemble::welch_interval`),
    and the ratio of the standard deviations."""
    a, b = finite([m.get(key) for m in ref]), finite([m.get(key) for m in ms])
    if len(a) < 2 or len(b) < 2:
        return "-"
    ma, mb = sum(a) / len(a), sum(b) / len(b)
    va = sum((x - ma) ** 2 for x in a) / (len(a) - 1)
    vb = sum((x - mb) ** 2 for x in b) / (len(b) - 1)
    qa, qb = va / len(a), vb / len(b)
    se = math.sqrt(qa + qb)
    if se == 0 or ma == 0:
        return "-"
    df = (qa + qb) ** 2 / (qa ** 2 / (len(a) - 1) + qb ** 2 / (len(b) - 1))
    h = t975(max(1, int(math.floor(df)))) * se
    return (f"{100 * (mb - ma) / abs(ma):+.0f} +- {100 * h / abs(ma):.0f}, "
            f"sd x {math.sqrt(vb / va) if va > 0 else float('nan'):.2f}")


def paired_cell(ref, ms, key):
    """The turf-by-turf relative differences from `ref`, mean and Student-t interval, %."""
    rel = []
    for a, b in zip(ref, ms):
        x, y = a.get(key), b.get(key)
        if x is None or y is None or not math.isfinite(x) or not math.isfinite(y) or x == 0:
            continue
        rel.append(100.0 * (y - x) / abs(x))
    return fmt(interval(rel), 1)


def table(groups, paired, walls):
    """groups: list of (label, [measurement dicts]); walls: list of [seconds or None]."""
    head = "| setting | runs | " + " | ".join(o[0] for o in OBS) + " | wall per run (s) |"
    print(head)
    print("|" + "---|" * (len(OBS) + 3))
    for (label, ms), ws in zip(groups, walls):
        cells = [fmt(interval([m.get(key) for m in ms]), d) for _, key, d in OBS]
        wv = [w for w in ws if w is not None]
        wcell = f"{sum(wv) / len(wv):.0f}" if wv else "-"
        print(f"| {label} | {len(ms)} | " + " | ".join(cells) + f" | {wcell} |")
    if len(groups) < 2:
        return
    if paired:
        differences("paired difference from {}, %", "pairs", groups, paired_cell,
                    lambda ref, ms: min(len(ref), len(ms)))
    else:
        differences("against {} (Welch 95 %, unpaired), % and sd ratio", "runs", groups, welch_cell,
                    lambda ref, ms: len(ms))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--turfsim", default="turfsim")
    ap.add_argument("--paired", action="store_true")
    ap.add_argument("--coarsen")
    ap.add_argument("--x", help="numeric value of each group's setting, comma-separated")
    ap.add_argument("--group", nargs="+", action="append", metavar=("LABEL", "FILE"))
    ap.add_argument("files", nargs="*")
    a = ap.parse_args()
    if a.coarsen:
        ks = [int(k) for k in a.coarsen.split(",")]
        groups = [(f"sample every {k} x 200 steps", [measure(a.turfsim, f, k) for f in a.files]) for k in ks]
        table(groups, True, [[None] * len(a.files)] * len(ks))
        return
    if not a.group:
        sys.exit("give --group LABEL FILE... (or --coarsen K,... FILE...)")
    groups, walls = [], []
    for g in a.group:
        label, files = g[0], g[1:]
        if not files:
            sys.exit(f"group {label} has no files")
        groups.append((label, [measure(a.turfsim, f) for f in files]))
        walls.append([wall(f) for f in files])
    table(groups, a.paired, walls)
    if a.x:
        xs = [float(x) for x in a.x.split(",")]
        if len(xs) != len(groups) or not a.paired:
            sys.exit("--x needs --paired and one value per group")
        trend(groups, xs)


if __name__ == "__main__":
    main()
