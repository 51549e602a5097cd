#!/usr/bin/env python3
"""Read a turfsim scene or stage-state HDF5 file with h5py alone (no turfsim code) and
print a JSON summary on stdout. Used by tests/io.rs to check interoperability, and an
example of the layout in docs/files.md.

Usage: python3 tests/py/read_scene.py FILE
Exit status 3 (and a message on stderr) when h5py or numpy is not importable.
"""
import json
import sys

try:
    import h5py
    import numpy as np
except ImportError as e:  # the Rust test says so on this status (and fails under CI=true)
    print(f"h5py/numpy not importable: {e}", file=sys.stderr)
    sys.exit(3)
import tomllib


def fl(x):
    """Floats travel as repr strings: exact (shortest round-trip) whatever JSON parser reads them."""
    return repr(float(x))


def attr_str(x):
    return x.decode() if isinstance(x, bytes) else str(x)


def main(path):
    with h5py.File(path, "r") as f:
        fmt = attr_str(f.attrs["format"])
        if fmt not in ("turfsim-scene", "turfsim-state"):
            sys.exit(f"{path}: not a turfsim file (format {fmt!r})")
        t = f["tubes"]
        off = t["node_offsets"][()]
        loff = t["lambda_offsets"][()]
        pos = t["positions_um"][()]
        tan = t["tangents"][()]
        lam = t["lambda_pN"][()]
        # Tube i: pos[off[i]:off[i+1]], lambda[loff[i]:loff[i+1]].
        tubes = [
            {
                "n_nodes": int(off[i + 1] - off[i]),
                "n_lambda": int(loff[i + 1] - loff[i]),
                "elem_len_um": fl(t["elem_len_um"][i]),
                "base_bc": int(t["base_bc"][i]),
                "top_bc": int(t["top_bc"][i]),
                "first_position_um": [fl(x) for x in pos[off[i]]],
                "last_tangent": [fl(x) for x in tan[off[i + 1] - 1]],
                "lambda_last_pN": fl(lam[loff[i + 1] - 1]),
            }
            for i in range(len(off) - 1)
        ]
        params = tomllib.loads(attr_str(f.attrs["params_toml"]))
        out = {
            "format": fmt,
            "format_version": int(f.attrs["format_version"]),
            "time_us": fl(f.attrs["time_us"]),
            "step": int(f.attrs["step"]),
            "cell_um": [fl(x) for x in f.attrs["cell_um"]],
            "units_positions": attr_str(t["positions_um"].attrs["units"]),
            "positions_shape": list(pos.shape),
            "bending_stiffness_toml": fl(params["bending_stiffness_pn_um2"]),
            "bending_stiffness_attr": fl(f["params"].attrs["bending_stiffness_pn_um2"]),
            "seed": int(f["generation"].attrs["seed"]),
            "punch_z_um": fl(f["punch"].attrs["z_um"]) if "punch" in f else None,
            "tubes": tubes,
        }
        if fmt == "turfsim-state":
            s = f["series"]
            out["stage"] = attr_str(f.attrs["stage"])
            out["n_samples"] = int(s.attrs["n_samples"])
            out["series_time_us"] = [fl(x) for x in s["time_us"][()]]
            out["series_units_stress"] = attr_str(s["stress_Pa"].attrs["units"])
            out["snapshot_labels"] = [
                attr_str(f["snapshots"][k].attrs["label"]) for k in sorted(f["snapshots"])
            ]
    print(json.dumps(out))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: read_scene.py FILE")
    main(sys.argv[1])
