"""Particle snapshot files: legacy-VTK POLYDATA for ParaView and a pressure picture (PNG).

`write_vtk(snap, path)` writes one snapshot (engine.diagnostics.snapshot) as a
legacy VTK 3.0 POLYDATA file: the particles as points (x, 0, z) -- the tank's
vertical plane is x-z with y = 0, as 2-D SPH codes usually write it, so in
ParaView look along +y -- one vertex cell per point (so the Surface
representation shows them), and point data `pressure` (Pa), `density`
(kg/m^3), `speed` (m/s), `kind` (0 fluid, 1 wall ghost, 2 open) and the
vector `velocity` (u, 0, w). `write_vtk_series` adds the ParaView
`.vtk.series` file that gives each file its simulated time.
`pressure_figure(snaps, path)` draws particles coloured by pressure, one panel
per instant, like Zhu et al. (2021) Fig. 7.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from engine.diagnostics.snapshot import FIELDS as SNAPSHOT_FIELDS
from engine.diagnostics.snapshot import Snapshot
from workflows.netcdf import write_atomic_bytes


def vtk_bytes(snap: Snapshot, binary: bool = True, title: str | None = None) -> bytes:
    n = snap.n
    head = title or f"wavetank particles t = {snap.t:.6f} s"
    head = head.replace("\n", " ")[:255]
    pts = np.zeros((n, 3), dtype=np.float32)
    pts[:, 0] = snap.x
    pts[:, 2] = snap.z
    vel = np.zeros((n, 3), dtype=np.float32)
    vel[:, 0] = snap.u
    vel[:, 2] = snap.w
    cells = np.empty((n, 2), dtype=np.int32)
    cells[:, 0] = 1
    cells[:, 1] = np.arange(n, dtype=np.int32)
    scalars = [("pressure", "float", snap.p.astype(np.float32)),
               ("density", "float", snap.rho.astype(np.float32)),
               ("speed", "float", snap.speed.astype(np.float32)),
               ("kind", "int", snap.kind.astype(np.int32))]
    parts: list[bytes] = [f"# vtk DataFile Version 3.0\n{head}\n{'BINARY' if binary else 'ASCII'}\n"
                          "DATASET POLYDATA\n".encode()]

    def block(arr: np.ndarray, fmt: str) -> bytes:
        if binary:  # legacy VTK binary is big-endian
            return arr.astype(arr.dtype.newbyteorder(">")).tobytes() + b"\n"
        a2 = arr.reshape(arr.shape[0], -1) if arr.ndim > 1 else arr.reshape(-1, 1)
        return ("\n".join(" ".join(fmt % v for v in row) for row in a2) + "\n").encode()

    parts.append(f"POINTS {n} float\n".encode())
    parts.append(block(pts, "%.7g"))
    parts.append(f"VERTICES {n} {2 * n}\n".encode())
    parts.append(block(cells, "%d"))
    parts.append(f"POINT_DATA {n}\n".encode())
    for name, typ, arr in scalars:
        parts.append(f"SCALARS {name} {typ} 1\nLOOKUP_TABLE default\n".encode())
        parts.append(block(arr, "%d" if typ == "int" else "%.7g"))
    parts.append(b"VECTORS velocity float\n")
    parts.append(block(vel, "%.7g"))
    return b"".join(parts)


def write_vtk(snap: Snapshot, path: str | Path, binary: bool = True) -> Path:
    """One snapshot as a legacy VTK POLYDATA file (written atomically)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic_bytes(path, vtk_bytes(snap, binary))
    return path


def write_vtk_series(entries: list[tuple[str, float]], path: str | Path) -> Path:
    """A ParaView file-series (.vtk.series) naming each file (relative to it) with its time in s."""
    path = Path(path)
    doc = {"file-series-version": "1.0",
           "files": [{"name": name, "time": float(t)} for name, t in sorted(entries, key=lambda e: e[1])]}
    write_atomic_bytes(path, (json.dumps(doc, indent=1) + "\n").encode())
    return path


def save_snapshot(snap: Snapshot, path: str | Path) -> Path:
    """One snapshot as an .npz file (written atomically), for `load_snapshot`: a resumed run's pressure
    picture takes the instants an earlier session kept from these files."""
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


def read_vtk(path: str | Path) -> dict:
    """Read back a legacy VTK POLYDATA file of the layout `vtk_bytes` writes (a check of the
    structure, not a general VTK reader): header lines, points (n, 3) and the point-data arrays."""
    data = Path(path).read_bytes()
    pos = 0

    def line() -> str:
        nonlocal pos
        j = data.index(b"\n", pos)
        text = data[pos:j].decode("ascii")
        pos = j + 1
        return text

    version, title, fmt, dataset = line(), line(), line().strip(), line().strip()
    if not version.startswith("# vtk DataFile Version") or dataset != "DATASET POLYDATA":
        raise ValueError(f"{path}: not a legacy VTK POLYDATA file")
    binary = fmt == "BINARY"
    tokens: list[bytes] = []

    def values(count: int, typ: str) -> np.ndarray:
        nonlocal pos, tokens
        dt = np.dtype(">f4" if typ == "float" else ">i4")
        if binary:
            arr = np.frombuffer(data, dtype=dt, count=count, offset=pos)
            pos += count * 4
            if data[pos:pos + 1] == b"\n":
                pos += 1
            return arr.astype(dt.newbyteorder("="))
        out = []
        while len(out) < count:
            out.extend(line().split())
        return np.array(out[:count], dtype=np.float64 if typ == "float" else np.int64)

    out = {"version": version, "title": title, "format": fmt, "points": None, "vertices": None,
           "arrays": {}}
    n = None
    while pos < len(data):
        head = line().split()
        if not head:
            continue
        if head[0] == "POINTS":
            n = int(head[1])
            out["points"] = values(3 * n, head[2]).reshape(n, 3)
        elif head[0] == "VERTICES":
            out["vertices"] = values(int(head[2]), "int").reshape(int(head[1]), -1)
        elif head[0] == "POINT_DATA":
            if int(head[1]) != n:
                raise ValueError(f"{path}: POINT_DATA {head[1]} != POINTS {n}")
        elif head[0] == "SCALARS":
            if line().split()[0] != "LOOKUP_TABLE":
                raise ValueError(f"{path}: SCALARS {head[1]} without LOOKUP_TABLE")
            out["arrays"][head[1]] = values(n, head[2])
        elif head[0] == "VECTORS":
            out["arrays"][head[1]] = values(3 * n, head[2]).reshape(n, 3)
        else:
            raise ValueError(f"{path}: unexpected section {head[0]!r}")
    return out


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
