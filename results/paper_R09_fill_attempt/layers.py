"""Mean speed and mean vertical velocity per 0.5 m layer of a settled column.

Usage: python3 layers.py DIR/settled.parquet [...]
"""

import sys

import numpy as np
import pyarrow.parquet as pq

for path in sys.argv[1:]:
    t = pq.read_table(path).to_pydict()
    z = np.array(t["z"])
    v = np.array([t["vx"], t["vy"], t["vz"]])
    speed = np.sqrt((v**2).sum(axis=0))
    print(f"{path}: top z = {z.max():.4f} m")
    for lo in np.arange(0.0, z.max(), 0.5):
        m = (z >= lo) & (z < lo + 0.5)
        if m.any():
            print(
                f"  z {lo:.1f}-{lo + 0.5:.1f} m: n = {m.sum():4d}, mean |v| = {speed[m].mean():.4f} m/s, "
                f"mean vz = {v[2][m].mean():+.4f} m/s"
            )
