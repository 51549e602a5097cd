"""Energy budget of a compression up to strain 0.1 from a turfsim compression state's series
(interval means, trapezoidal sums): punch work, stored energy (bending + LJ + kinetic),
mass-proportional damping (the integral of 2 a KE), and the rest (friction). Used in
docs/compression.md. The damping rate a is the model default unless given.

    python3 docs/scripts/energy_budget.py FILE.h5 [FILE.h5 ...] [--damping 33.1]
"""
import sys

import h5py
import numpy as np

args = sys.argv[1:]
a = 2 * 0.05 * 331.0
if "--damping" in args:
    i = args.index("--damping")
    a = float(args[i + 1])
    del args[i:i + 2]
for f in args:
    s = h5py.File(f, "r")["series"]
    e, t = s["strain_mean"][:], s["time_us"][:]
    force, z = s["punch_force_mean_pN"][:], s["punch_z_um"][:]
    ke, be, lj = (s[k][:] for k in ("kinetic_energy_mean_aJ", "bending_energy_mean_aJ", "lj_energy_mean_aJ"))
    i = int(np.searchsorted(e, 0.1))
    work = np.sum(0.5 * (force[1:i + 1] + force[:i]) * -np.diff(z[:i + 1]))
    damp = np.sum(2 * a * 0.5 * (ke[1:i + 1] + ke[:i]) * np.diff(t[:i + 1]))
    stored = (be[i] - be[0]) + (lj[i] - lj[0]) + (ke[i] - ke[0])
    rest = work - stored - damp
    print(f"{f}: work {work:.0f} aJ; stored {stored:.0f} ({stored / work:.0%}); "
          f"damping {damp:.0f} ({damp / work:.1%}); rest (friction) {rest:.0f} ({rest / work:.0%})")
