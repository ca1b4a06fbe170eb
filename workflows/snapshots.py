"""Particle snapshot files: VTK XML UnstructuredGrid (.vtu) for ParaView and a pressure picture (PNG).

`write_vtk(snap, path)` writes one snapshot (engine.diagnostics.snapshot) as a
binary, zlib-compressed .vtu file: the particles as points (x, 0, z) -- the
tank's vertical plane is x-z with y = 0, as 2-D SPH codes usually write it, so
in ParaView look along +y -- one vertex cell per point (so the Surface
representation shows them), and point data `pressure` (Pa), `density`
(kg/m^3), `speed` (m/s), `kind` (0 fluid, 1 wall ghost, 2 open) and the
vector `velocity` (u, 0, w). `write_vtk_series` adds the ParaView
`.vtu.series` file that gives each file its simulated time.
`pressure_figure(snaps, path)` draws particles coloured by pressure, one panel
per instant, like Zhu et al. (2021) Fig. 7.

meshio writes them rather than pyevtk because it also reads them back (`meshio.read`); both write
60,000 particles in about 0.2 s, meshio's zlib-compressed file (2.1 MB) a third smaller than pyevtk's.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path

import meshio
import numpy as np

from engine.diagnostics.snapshot import FIELDS as SNAPSHOT_FIELDS
from engine.diagnostics.snapshot import Snapshot
from workflows.netcdf import write_atomic_bytes

VTK_SUFFIX = ".vtu"
SERIES_NAME = "particles.vtu.series"  # ParaView picks the reader from the name before .series


def vtk_mesh(snap: Snapshot) -> meshio.Mesh:
    """The snapshot as a meshio point cloud: points (x, 0, z), one vertex cell each, the point data."""
    n = snap.n
    pts = np.zeros((n, 3), dtype=np.float32)
    pts[:, 0] = snap.x
    pts[:, 2] = snap.z
    vel = np.zeros((n, 3), dtype=np.float32)
    vel[:, 0] = snap.u
    vel[:, 2] = snap.w
    point_data = {"pressure": snap.p.astype(np.float32), "density": snap.rho.astype(np.float32),
                  "speed": snap.speed.astype(np.float32), "kind": snap.kind.astype(np.int32),
                  "velocity": vel}
    return meshio.Mesh(pts, [("vertex", np.arange(n, dtype=np.int32).reshape(-1, 1))], point_data=point_data)


def write_vtk(snap: Snapshot, path: str | Path) -> Path:
    """One snapshot as a binary .vtu file, written to a temporary file beside it and renamed into place,
    so that ParaView or a resumed run never sees half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o644)  # mkstemp makes 0600; results are meant to be shared
        os.close(fd)
        meshio.write(tmp, vtk_mesh(snap), file_format="vtu", binary=True, compression="zlib")
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_vtk_series(entries: list[tuple[str, float]], path: str | Path) -> Path:
    """A ParaView file-series (.vtu.series) naming each file (relative to it) with its time in s."""
    path = Path(path)
    doc = {"file-series-version": "1.0",
           "files": [{"name": name, "time": float(t)} for name, t in sorted(entries, key=lambda e: e[1])]}
    write_atomic_bytes(path, (json.dumps(doc, indent=1) + "\n").encode())
    return path


def save_snapshot(snap: Snapshot, path: str | Path) -> Path:
    """One snapshot as an .npz file (written atomically), for `load_snapshot`: a resumed run's pressure
    picture takes the instants an earlier process kept from these files."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    np.savez(buf, t=np.float64(snap.t), n_ghosts=np.int64(snap.n_ghosts), kind=snap.kind,
             **{f: getattr(snap, f) for f in SNAPSHOT_FIELDS})
    write_atomic_bytes(path, buf.getvalue())
    return path


def load_snapshot(path: str | Path) -> Snapshot:
    with np.load(Path(path), allow_pickle=False) as d:
        return Snapshot(float(d["t"]), *(d[f] for f in SNAPSHOT_FIELDS), d["kind"], int(d["n_ghosts"]))


def pressure_figure(snaps: list[Snapshot], path: str | Path, x_range: tuple[float, float] | None = None,
                    z_range: tuple[float, float] | None = None, title: str | None = None,
                    p_range: tuple[float, float] | None = None) -> Path:
    """Particles coloured by pressure (Pa), one panel per snapshot, equal aspect, one colour bar.

    Fluid and open particles are coloured; wall ghosts are drawn grey (the
    beach and the bottom). x_range / z_range (m) crop the view; p_range fixes
    the colour scale (default 0 .. the largest fluid pressure shown).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not snaps:
        raise ValueError("pressure_figure needs at least one snapshot")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    allx = np.concatenate([s.x for s in snaps])
    allz = np.concatenate([s.z for s in snaps])
    xr = x_range or (float(allx.min()), float(allx.max()))
    zr = z_range or (float(allz.min()), float(allz.max()))
    if p_range is None:
        pmax = max(float(s.p[(s.kind != 1) & (s.x >= xr[0]) & (s.x <= xr[1])].max(initial=0.0)) for s in snaps)
        p_range = (0.0, pmax if pmax > 0 else 1.0)
    width_in = 12.0
    panel_h = max(width_in * (zr[1] - zr[0]) / (xr[1] - xr[0]), 0.8) + 0.45
    fig, axes = plt.subplots(len(snaps), 1, figsize=(width_in + 1.4, panel_h * len(snaps) + 0.6),
                             squeeze=False, sharex=True)
    # marker about one particle spacing wide (points^2)
    dxs = np.diff(np.unique(np.round(snaps[0].x[snaps[0].kind == 1], 6)))
    dx = float(np.median(dxs)) if dxs.size else (xr[1] - xr[0]) / 500
    size = max((72.0 * width_in * dx / (xr[1] - xr[0])) ** 2, 0.05)
    sc = None
    for ax, s in zip(axes[:, 0], snaps):
        vis = (s.x >= xr[0] - dx) & (s.x <= xr[1] + dx) & (s.z >= zr[0] - dx) & (s.z <= zr[1] + dx)
        wall = vis & (s.kind == 1)
        wet = vis & (s.kind != 1)
        ax.scatter(s.x[wall], s.z[wall], s=size, c="0.6", marker="s", linewidths=0, rasterized=True)
        sc = ax.scatter(s.x[wet], s.z[wet], s=size, c=s.p[wet], cmap="turbo", vmin=p_range[0],
                        vmax=p_range[1], marker="o", linewidths=0, rasterized=True)
        ax.set_aspect("equal")
        ax.set_xlim(*xr)
        ax.set_ylim(*zr)
        ax.set_ylabel("z (m)")
        ax.set_title(f"t = {s.t:.2f} s", fontsize=9, loc="left")
    axes[-1, 0].set_xlabel("x (m)")
    cb = fig.colorbar(sc, ax=axes[:, 0].tolist(), fraction=0.025, pad=0.01)
    cb.set_label("pressure (Pa)")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path
