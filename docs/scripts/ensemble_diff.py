#!/usr/bin/env python3
"""Difference of two ensembles of one grid point, from two reports' compression_jobs.csv:
mean of B - mean of A per observable with its 95 % Welch interval (Welch-Satterthwaite
degrees of freedom rounded down, as the report's Fig. 10 comparison).

    ensemble_diff.py A.csv B.csv RHO_S ALPHA_DEG [--labels A B]

Needs scipy (`pip install scipy`) for the t quantile. Failed measurements (NaN) are left
out, as in the report.
"""

import argparse
import csv
import math

from scipy import stats

OBSERVABLES = [
    ("E_MPa", "E (MPa)"),
    ("peak_stress_MPa", "first peak (MPa)"),
    ("sigma_b_MPa", "sigma_b (MPa)"),
    ("load_drop", "load drop (1)"),
    ("lambda_mean_um", "lambda (um)"),
]


def values(path, rho, alpha, key):
    out = []
    for r in csv.DictReader(open(path)):
        if float(r["rho_s_per_um2"]) == rho and float(r["alpha_deg"]) == alpha:
            try:
                x = float(r[key])
            except ValueError:
                continue
            if math.isfinite(x):
                out.append(x)
    return out


def mean_var(x):
    m = sum(x) / len(x)
    return m, sum((v - m) ** 2 for v in x) / (len(x) - 1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("rho", type=float)
    ap.add_argument("alpha", type=float)
    ap.add_argument("--labels", nargs=2, default=["A", "B"])
    x = ap.parse_args()
    la, lb = x.labels
    print(f"| observable | {la} mean (n) | {lb} mean (n) | {lb} - {la} [95 % Welch] | relative |")
    print("|---|---|---|---|---|")
    for key, name in OBSERVABLES:
        a, b = values(x.a, x.rho, x.alpha, key), values(x.b, x.rho, x.alpha, key)
        if len(a) < 2 or len(b) < 2:
            print(f"| {name} | n {len(a)} | n {len(b)} | - | - |")
            continue
        (ma, va), (mb, vb) = mean_var(a), mean_var(b)
        sa, sb = va / len(a), vb / len(b)
        se = math.sqrt(sa + sb)
        df = (sa + sb) ** 2 / (sa**2 / (len(a) - 1) + sb**2 / (len(b) - 1))
        t = stats.t.ppf(0.975, max(1, math.floor(df)))
        d = mb - ma
        print(f"| {name} | {ma:.4g} ({len(a)}) | {mb:.4g} ({len(b)}) | "
              f"{d:+.3g} [{d - t * se:+.3g}, {d + t * se:+.3g}] | {100 * d / ma:+.1f} % |")


if __name__ == "__main__":
    main()
