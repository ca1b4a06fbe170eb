"""Read a beach run's VTK series for what forms next to its walls (docs/beach.md, session 23).

A reading aid kept with the docs, outside the four packages, like bottom_layer.py beside it. Two readings,
both over the fluid particles below z = -0.15 m in 0.5 m bins of x from 2 m (the wall's line from the run's
own case: its case.yaml, or its checkpoint's while it runs; the flat floor, then the slope from the toe):

    python docs/probes/wall_layer.py residual RUN T1,T2,...   # mean r within 2.5 dx0 of the wall, by x
    python docs/probes/wall_layer.py packing RUN T1,T2,...    # packing and density by distance to the wall
    python docs/probes/wall_layer.py rows RUN T1,T2,...       # the floor's first rows, 1.5 m seaward of the toe

`residual`: r = (P - rho0 g (eta_local - z)) / (rho0 g H), the residual of `boundary_pressure_noise`, averaged
over the snapshots nearest to t and t + T/2, so that the wave's first harmonic cancels.
`packing`: the kernel number density sum_j W_ij dx0^2 (W the Gaussian at the run's h, for every run) over every
neighbour (fluid, open and ghost; 1 on the initial lattice) against the evolved density rho_i, by distance to the
wall's line, on the slope (x >= toe + 0.2 m) and on the flat's last 2 m. Where the two part, the density no longer follows the particles' spacing.
`rows`: the fluid particles of x in [toe - 1.5, toe - 0.05) m by distance to the floor's line, in dx0/4 bins
to 2 dx0, and the least distance (the lattice starts its first row at dx0/2).

    python docs/probes/wall_layer.py residual runs/s19/beach02_40s_taper05 3,9,15,21,26,30
    python docs/probes/wall_layer.py packing runs/s19/beach02_40s_taper05 2,12,24
"""
import json
import os
import sys
from functools import lru_cache

import numpy as np

from engine.case import CaseSpec
from engine.kernels.smoothing import GAUSSIAN, kernel_w_row, support_radius
from engine.scene.build import build_scene, layout
from engine.scene.walls import nearest_on_polyline
from validation.beach import G, RHO0, _local_surface
from workflows.snapshots import read_vtk
from workflows.specs import resolve

EDGES = np.arange(2.0, 10.01, 0.5)
BAND_DX = 2.5


def residual(x, z, p, dx, height):
    """r = (P - rho0 g (eta_local - z)) / (rho0 g H) of the particles (x, z, p), the noise figure's residual."""
    return (p - RHO0 * G * (_local_surface(x, z, x.min(), x.max(), dx) - z)) / (RHO0 * G * height)


def case_of(run):
    """The run's resolved case: its case.yaml, or while it is still going its checkpoint's."""
    if os.path.exists(f"{run}/case.yaml"):
        return resolve(f"{run}/case.yaml")
    state = np.load(f"{run}/checkpoint.npz")
    return CaseSpec.model_validate_json(str(state["case"]))


@lru_cache(maxsize=2)
def _read(path):
    """A snapshot file, read once for the instants next to each other (t + T/2 of one, t of the next)."""
    return read_vtk(path)


def _snapshot(run, series, t):
    f = min(series, key=lambda f: abs(f["time"] - t))
    d = _read(f"{run}/snapshots/{f['name']}")
    a = d["arrays"]
    return f["time"], d["points"][:, [0, 2]].astype(float), np.asarray(a["kind"]), a


def _residual_bins(xz, kind, a, poly, dx, height):
    sel = (kind == 0) & (xz[:, 0] < EDGES[-1] + 1)
    x, z = xz[sel, 0], xz[sel, 1]
    p = np.asarray(a["pressure"], float)[sel]
    r = residual(x, z, p, dx, height)
    near = (nearest_on_polyline(x, z, poly)[0] < BAND_DX * dx) & (z < -0.15)
    out = []
    for lo in EDGES[:-1]:
        m = near & (x >= lo) & (x < lo + 0.5)
        out.append(r[m].mean() if m.sum() > 2 else np.nan)
    return np.array(out)


def _packing(xz, kind, a, poly, dx, sc, toe):
    """Each selected fluid particle's sum_j W_ij dx0^2, W the engine's Gaussian at the run's h whatever kernel
    the run used: one ruler for every run, so that a Wendland run's packing reads on the same scale."""
    rho = np.asarray(a["density"], float)
    fl = np.where((kind == 0) & (xz[:, 0] > toe - 2) & (xz[:, 0] < EDGES[-1]) & (xz[:, 1] < -0.15))[0]
    rc = support_radius(GAUSSIAN, sc.h)
    q = xz[(xz[:, 0] > toe - 2 - rc) & (xz[:, 0] < EDGES[-1] + rc)]
    pack = np.empty(fl.size)
    for c in range(0, fl.size, 500):
        w = ((xz[fl[c:c + 500], None, :] - q[None, :, :]) ** 2).sum(-1)
        kernel_w_row(w.reshape(-1), w.size, sc.h, GAUSSIAN)  # squared distances -> W, in place
        pack[c:c + 500] = w.sum(1) * dx * dx
    sd = nearest_on_polyline(xz[fl, 0], xz[fl, 1], poly)[0] / dx
    return xz[fl, 0], sd, pack, rho[fl]


def main(what: str, run: str, times: str) -> None:
    spec = case_of(run)
    sc, lay = build_scene(spec), layout(spec)
    dx, height, period = spec.resolution.dx, spec.wave.height, spec.wave.period
    series = json.load(open(f"{run}/snapshots/particles.vtk.series"))["files"]
    for t in (float(v) for v in times.split(",")):
        if what == "residual":
            got = [_snapshot(run, series, tt) for tt in (t, t + 0.5 * period)]
            r = 0.5 * sum(_residual_bins(xz, k, a, sc.walls, dx, height) for _, xz, k, a in got)
            print(f"{got[0][0]:5.1f},{got[1][0]:5.1f} | " + " ".join(f"{v:+.2f}" for v in r))
        elif what == "rows":
            tt, xz, k, a = _snapshot(run, series, t)
            m = (k == 0) & (xz[:, 0] >= lay.toe_x - 1.5) & (xz[:, 0] < lay.toe_x - 0.05)
            d = nearest_on_polyline(xz[m, 0], xz[m, 1], sc.walls)[0] / dx
            counts = np.histogram(d, bins=np.arange(0, 2.01, 0.25))[0]
            print(f"{tt:5.1f} | " + " ".join(f"{c:4d}" for c in counts) + f" | least {d.min():.3f} dx0")
        else:
            tt, xz, k, a = _snapshot(run, series, t)
            x, sd, pack, rho = _packing(xz, k, a, sc.walls, dx, sc, lay.toe_x)
            print(f"t = {tt:.1f} s: [distance to the wall, dx0) slope: n, packing, rho/rho0 | flat's last 2 m: the same")
            for lo, hi in [(0, 0.5), (0.5, 1), (1, 1.5), (1.5, 2.5), (2.5, 4), (4, 8)]:
                cols = []
                for m in ((x >= lay.toe_x + 0.2), (x < lay.toe_x)):
                    m = m & (sd >= lo) & (sd < hi)
                    cols.append(f"{m.sum():4d} {pack[m].mean():.4f} {rho[m].mean() / RHO0:.4f}" if m.any() else "   -")
                print(f"  [{lo}, {hi}) " + " | ".join(cols))


if __name__ == "__main__":
    main(*sys.argv[1:4])
