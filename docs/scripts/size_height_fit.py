#!/usr/bin/env python3
"""The height law of the size study (issue 31 item 4, campaigns/size/height.toml).

Reads a campaign report's jobs.csv (`turfsim campaign report campaigns/size/height.toml
--db LEDGER --out DIR` writes DIR/jobs.csv) and fits, for each of sigma_b, E and the first
peak, the power law  y = c * H^p  by least squares in log-log, H the job's mean relaxed
height (um, the `mean_height_um` column) and y the job's value (MPa); jobs without a
finite, positive value are left out and counted. The interval of p is the report's
convention for fits: the wider of the least-squares 95 % Student-t interval and a 95 %
percentile bootstrap over the jobs, resampled within each height group (jobs whose mean
heights round to the same power of two: the study's heights double from one to the next).

    python3 docs/scripts/size_height_fit.py DIR/jobs.csv [--boot 2000] [--seed 1]
    python3 docs/scripts/size_height_fit.py --synthetic    # a check of the fit itself

--synthetic fits a made-up jobs.csv instead (written to a temporary file): six jobs at
each of the mean heights 4.1, 8.2, 16.3 and 32.5 um (3 % scatter), sigma_b = 0.2 H^0.5
and E = 30 MPa, each with 10 % noise, random.Random(3); the fit should return p near 0.5
and c near 0.2 for sigma_b and p near 0 for E.

Prints one line per observable: n, p [interval], c, and the exponent's reading (p > 0:
the value rises with height). The paper quotes Zbib et al. (2008) only for the statement
that the buckling stress "is strongly dependent on the turf height" (section 4.3) and
gives no functional form, so what is compared is the sign and size of p.
"""
import argparse
import csv
import math
import random
import sys

from statistics import mean

T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
       9: 2.262, 10: 2.228, 12: 2.179, 15: 2.131, 20: 2.086, 25: 2.060, 30: 2.042,
       40: 2.021, 60: 2.000, 120: 1.980}


def t95(df):
    """Two-sided 95 % Student-t quantile (table, the next smaller df where not listed)."""
    if df < 1:
        return math.nan
    keys = sorted(k for k in T95 if k <= df)
    return T95[keys[-1]] if df <= 120 else 1.960


def ols(xs, ys):
    """Slope, intercept and the slope's standard error of y = a + b x."""
    n = len(xs)
    mx, my = mean(xs), mean(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
    a = my - b * mx
    if n <= 2:
        return b, a, math.nan
    rss = sum((y - a - b * x) ** 2 for x, y in zip(xs, ys))
    return b, a, math.sqrt(rss / (n - 2) / sxx)


def synthetic_csv():
    """The made-up jobs.csv of --synthetic; returns its path."""
    import tempfile
    r = random.Random(3)
    f = tempfile.NamedTemporaryFile("w", suffix="_jobs.csv", delete=False, newline="")
    w = csv.writer(f)
    w.writerow(["job", "mean_height_um", "sigma_b_MPa", "E_MPa", "peak_stress_MPa"])
    for h0 in [4.1, 8.2, 16.3, 32.5]:
        for k in range(6):
            h = h0 * (1 + 0.03 * r.gauss(0, 1))
            w.writerow([f"j{h0}{k}", h, 0.2 * h ** 0.5 * (1 + 0.1 * r.gauss(0, 1)),
                        30 * (1 + 0.1 * r.gauss(0, 1)), "nan"])
    f.close()
    return f.name


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("jobs_csv", nargs="?")
    ap.add_argument("--synthetic", action="store_true", help="fit a made-up jobs.csv (see above)")
    ap.add_argument("--boot", type=int, default=2000, help="bootstrap resamples")
    ap.add_argument("--seed", type=int, default=1, help="bootstrap seed")
    a = ap.parse_args()
    if a.synthetic:
        a.jobs_csv = synthetic_csv()
    elif a.jobs_csv is None:
        ap.error("give a jobs.csv, or --synthetic")
    with open(a.jobs_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"{a.jobs_csv}: no jobs")
    rng = random.Random(a.seed)
    print(f"{a.jobs_csv}: {len(rows)} job(s); y = c H^p, H the mean relaxed height (um)")
    print("| observable | jobs | heights (um) | p [95 %] | interval | c |")
    print("|---|---|---|---|---|---|")
    for col, label in [("sigma_b_MPa", "sigma_b (MPa)"), ("E_MPa", "E (MPa)"),
                       ("peak_stress_MPa", "first peak (MPa)")]:
        pts = []
        for r in rows:
            try:
                h, y = float(r["mean_height_um"]), float(r[col])
            except (KeyError, ValueError):
                continue
            if h > 0 and y > 0 and math.isfinite(h) and math.isfinite(y):
                pts.append((math.log(h), math.log(y)))
        left = len(rows) - len(pts)
        if len({round(x / math.log(2)) for x, _ in pts}) < 2:
            print(f"| {label} | {len(pts)} ({left} left out) | - | needs two heights | - | - |")
            continue
        xs, ys = zip(*pts)
        p, lc, se = ols(xs, ys)
        t_lo, t_hi = p - t95(len(pts) - 2) * se, p + t95(len(pts) - 2) * se
        # Bootstrap within groups of the same height (log2 of the mean height, rounded).
        groups = {}
        for x, y in pts:
            groups.setdefault(round(x / math.log(2)), []).append((x, y))
        boots = []
        for _ in range(a.boot):
            s = [rng.choice(g) for g in groups.values() for _ in g]
            bx, by = zip(*s)
            if len(set(bx)) > 1:
                boots.append(ols(bx, by)[0])
        boots.sort()
        b_lo = boots[int(0.025 * len(boots))]
        b_hi = boots[int(0.975 * len(boots)) - 1]
        lo, hi, which = (t_lo, t_hi, "least squares") if t_hi - t_lo >= b_hi - b_lo \
            else (b_lo, b_hi, "bootstrap")
        hs = ", ".join(f"{math.exp(mean(x for x, _ in groups[g])):.1f}" for g in sorted(groups))
        note = f" ({left} left out)" if left else ""
        print(f"| {label} | {len(pts)}{note} | {hs} | {p:+.2f} [{lo:+.2f}, {hi:+.2f}] | "
              f"{which} | {math.exp(lc):.3g} |")


if __name__ == "__main__":
    main()
