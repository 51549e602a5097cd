"""Relative sliding speed |v_s| at every node-to-chord contact of a turfsim scene or state
file (h5py, numpy; brute force with periodic images in x and y), the quantity the friction
law acts on. Used in docs/compression.md ("Friction chatters at the paper's time step").

    python3 docs/scripts/sliding_speeds.py FILE.h5 [FILE.h5 ...]
"""
import sys

import h5py
import numpy as np

D, R2 = 0.020, 2.54e-3  # outer diameter and cut-off wall distance, um (model defaults)


def speeds(path):
    h = h5py.File(path, "r")
    g = h["tubes"]
    p, v, off = g["positions_um"][:], g["velocities_um_per_us"][:], g["node_offsets"][:]
    cell = h.attrs["cell_um"]
    tube = np.zeros(len(p), int)
    for t in range(len(off) - 1):
        tube[off[t]:off[t + 1]] = t
    s0 = np.array([i for t in range(len(off) - 1) for i in range(off[t], off[t + 1] - 1)])
    s1 = s0 + 1
    b0, d, ts = p[s0], p[s1] - p[s0], tube[s0]
    out = []
    for a in range(len(p)):
        pa = p[a] - b0
        pa[:, 0] -= cell[0] * np.round(pa[:, 0] / cell[0])
        pa[:, 1] -= cell[1] * np.round(pa[:, 1] / cell[1])
        t = np.clip((pa * d).sum(1) / (d * d).sum(1), 0, 1)
        diff = pa - t[:, None] * d
        dist = np.sqrt((diff ** 2).sum(1))
        for k in np.nonzero((dist - D < R2) & (ts != tube[a]))[0]:
            n = diff[k] / dist[k]
            vr = v[a] - (v[s0[k]] * (1 - t[k]) + v[s1[k]] * t[k])
            out.append(np.linalg.norm(vr - n * np.dot(vr, n)))
    return np.array(out)


for f in sys.argv[1:]:
    vs = speeds(f)
    q = np.percentile(vs, [10, 50, 90])
    print(f"{f}: {len(vs)} pairs, median |v_s| {q[1]:.3f} um/us (10-90 %: {q[0]:.3f}-{q[2]:.3f}), "
          f"below v_reg 1e-3: {(vs < 1e-3).sum()}")
