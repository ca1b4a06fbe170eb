"""Read a run's VTK series for the low-pressure layer on the bottom (docs/beach.md, session 22).

A reading aid kept with the docs, outside the four packages (it reads VTK through workflows, which
validation may not import). For each snapshot it prints, per 1 m strip from x = 0 to X_MAX, over the
fluid particles in the bottom 5 cm (z < -DEPTH + 0.05): the mean of r = (P - rho0 g (eta_local - z)) /
(rho0 g H), the residual of `boundary_pressure_noise` (validation.beach), then the particles and the mean
density there.

    python docs/probes/bottom_layer.py RUN DX0 DEPTH H X_MAX [EVERY]
    python docs/probes/bottom_layer.py runs/s20/beach01_40s 0.01 0.7 0.16 7      # paper-beach, 0.01 m
    python docs/probes/bottom_layer.py runs/s22/stokes02_snap 0.02 0.5 0.1 6.03 3 # paper-stokes, 0.02 m
"""
import json
import sys

import numpy as np

from wall_layer import residual
from workflows.snapshots import read_vtk


def main(run: str, dx0: float, depth: float, height: float, x_max: float, every: int = 1) -> None:
    series = json.load(open(f"{run}/snapshots/particles.vtk.series"))["files"]
    strips = np.arange(0.0, x_max, 1.0)
    print("t | mean r by 1 m strip from x = 0 | particles per strip | mean density")
    for f in series[::every]:
        d = read_vtk(f"{run}/snapshots/{f['name']}")
        a = d["arrays"]
        x, z = d["points"][:, 0].astype(float), d["points"][:, 2].astype(float)
        sel = (np.asarray(a["kind"]) == 0) & (x < x_max)
        x, z = x[sel], z[sel]
        p, rho = np.asarray(a["pressure"], float)[sel], np.asarray(a["density"], float)[sel]
        r = residual(x, z, p, dx0, height)
        cols = []
        for lo in strips:
            m = (x >= lo) & (x < lo + 1.0) & (z < -depth + 0.05)
            cols.append((f"{r[m].mean():+.2f}", f"{m.sum():4d}", f"{rho[m].mean():.1f}") if m.any() else ("-",) * 3)
        print(f"{f['time']:5.2f} | " + " | ".join(" ".join(c[k] for c in cols) for k in range(3)))


if __name__ == "__main__":
    a = sys.argv[1:]
    main(a[0], *map(float, a[1:5]), *(int(v) for v in a[5:6]))
