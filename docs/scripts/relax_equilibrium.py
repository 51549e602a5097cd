#!/usr/bin/env python3
"""Does the relaxation reach the equilibrium criterion, and is the turf still changing?

Reads relax checkpoints (HDF5, `series` group as turfsim writes it) and prints one Markdown
row per grid point (seed density, cone angle): the ratio of the interval-mean kinetic
energy to the interval-mean bending energy at the end of the relaxation (the quantity of
`relax.until_equilibrium`, threshold `equilibrium_ke_fraction` = 1e-4 by default), how many
turfs would have stopped on the criterion (three samples in a row at or below the
threshold) and when, and the relative change of the interval-mean LJ and bending energies
over the last part of the relaxation (from --from-us to the end).

    python3 docs/scripts/relax_equilibrium.py ~/camp/paper/jobs/*/1-relax-*.ckpt
"""

import argparse
import collections
import math

import h5py
import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("ckpt", nargs="+", help="relax checkpoints (the stage's last one)")
    ap.add_argument("--threshold", type=float, default=1e-4,
                    help="kinetic / bending energy ratio of the criterion (default 1e-4)")
    ap.add_argument("--from-us", type=float, default=0.14,
                    help="start of the window of the energy changes, us (default 0.14)")
    a = ap.parse_args()
    rows = collections.defaultdict(list)
    for path in a.ckpt:
        with h5py.File(path, "r") as f:
            g = f["generation"].attrs
            s = f["series"]
            t = s["time_us"][:]
            ke = s["kinetic_energy_mean_aJ"][:]
            be = s["bending_energy_mean_aJ"][:]
            lj = s["lj_energy_mean_aJ"][:]
            key = (float(g["seed_density_per_um2"]), math.degrees(float(g["cone_angle_rad"])))
        r = ke / np.abs(be)
        fired = None
        for i in range(2, len(r)):
            if (r[i - 2:i + 1] <= a.threshold).all():
                fired = float(t[i])
                break
        i0 = int(np.argmin(np.abs(t - a.from_us)))
        rows[key].append({
            "end_us": float(t[-1]),
            "ratio": float(r[-1]),
            "fired": fired,
            "dlj": (lj[-1] - lj[i0]) / abs(lj[-1]),
            "dbe": (be[-1] - be[i0]) / abs(be[-1]),
        })
    print(f"| rho_S (/um^2) | alpha (deg) | turfs | KE / E_b at the end | stops at {a.threshold:g} "
          f"| LJ energy change from {a.from_us:g} us to the end | bending energy change |")
    print("|---|---|---|---|---|---|---|")
    rng = lambda xs, f: f"{f(min(xs))} to {f(max(xs))}"
    for key in sorted(rows):
        v = rows[key]
        ratio = rng([x["ratio"] for x in v], lambda x: f"{x:.1e}")
        fired = [x["fired"] for x in v if x["fired"] is not None]
        stops = f"{len(fired)} of {len(v)}" + (f" (from {min(fired):.3f} us)" if fired else "")
        dlj = rng([100 * x["dlj"] for x in v], lambda x: f"{x:+.1f} %")
        dbe = rng([100 * x["dbe"] for x in v], lambda x: f"{x:+.1f} %")
        print(f"| {key[0]:g} | {key[1]:.1f} | {len(v)} | {ratio} | {stops} | {dlj} | {dbe} |")


if __name__ == "__main__":
    main()
