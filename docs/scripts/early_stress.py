#!/usr/bin/env python3
"""The stress of a grid point's compressions before strain 0.003, against the first peak
the report gives (README, "E is undefined at alpha = pi/8").

    early_stress.py REPORT_DIR JOBS_DIR ALPHA_DEG

REPORT_DIR: a `campaign report` output (its compression_jobs.csv); JOBS_DIR: the ledger's
jobs folder (each job's last 2-compress-*.ckpt is read with h5py). Prints per density:
the realizations, the largest interval-mean stress up to strain 0.003 (MPa), the first
peak of the report (MPa), their ratio per realization, and the ends stuck at strain 0.005.
"""

import csv
import glob
import os
import sys

import h5py
import numpy as np


def main():
    report, jobs, alpha = sys.argv[1], sys.argv[2], float(sys.argv[3])
    rows = [r for r in csv.DictReader(open(os.path.join(report, "compression_jobs.csv")))
            if float(r["alpha_deg"]) == alpha]
    by_rho = {}
    for r in rows:
        ckpt = sorted(glob.glob(os.path.join(jobs, r["job"], "2-compress-*.ckpt")))[-1]
        s = h5py.File(ckpt, "r")["series"]
        e, st, stuck = s["strain_mean"][:], s["stress_mean_Pa"][:] * 1e-6, s["stuck_ends"][:]
        i = np.where(e > 0)[0]
        early = st[i][e[i] <= 0.003].max()
        peak = float(r["peak_stress_MPa"])
        ends = stuck[i][np.searchsorted(e[i], 0.005)]
        by_rho.setdefault(float(r["rho_s_per_um2"]), []).append((early, peak, early / peak, ends))
    print("| rho_S (1/um^2) | realizations | max stress to strain 0.003 (MPa) | first peak (MPa) "
          "| ratio | ends stuck at 0.005 |")
    print("|---|---|---|---|---|---|")
    for rho in sorted(by_rho):
        v = np.array(by_rho[rho])
        print(f"| {rho:g} | {len(v)} | {v[:, 0].min():.2f}-{v[:, 0].max():.2f} | "
              f"{v[:, 1].min():.2f}-{v[:, 1].max():.2f} | {v[:, 2].min():.1f}-{v[:, 2].max():.1f} "
              f"(median {np.median(v[:, 2]):.1f}) | {v[:, 3].min():.0f}-{v[:, 3].max():.0f} |")


if __name__ == "__main__":
    main()
