"""Where a particle's rates come from: its forces and density rate split by the kind of its neighbours.

    python -m validation.pair_split beach01 --box 10.9 11.5 0.10 0.25
    python -m validation.pair_split CHECKPOINT.npz --fastest 5

The engine sums each fluid particle's pressure force, viscous force, continuity and δ-SPH diffusion over all
its neighbours at once (engine/kernels/forces.py). When a run goes wrong at a wall (a droplet driven up a slope,
a film pulled through it) the question is which neighbours do it: the fluid, the open particles or the wall's
ghosts. This evaluates a checkpoint's state once and sums each term of method.md section 2 over each kind of
neighbour apart, in NumPy, pair by pair, with the engine's kernel, ghost fields and volumes. The parts add up
to the engine's own rates (tests/test_pair_split.py), and the pressure force is also given along and across
the nearest wall segment (its normal points into the fluid).

One JSON object per selected fluid particle; nothing is written. The state is loaded for this one evaluation:
the observers and records saved with it are stood in for, not run.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from engine.case import CaseSpec
from engine.checkpoint import load_state
from engine.kernels.forces import FLUID, OPEN, WALL
from engine.kernels.smoothing import kernel_f, support_radius
from engine.scene.walls import nearest_segment
from engine.simulation import Simulation

KINDS = {"fluid": FLUID, "open": OPEN, "ghost": WALL}


def rate_split(sim: Simulation, idx) -> list[dict]:
    """The rates of fluid particles idx of sim (after sim.evaluate()) split by neighbour kind.

    Per particle: `pressure`, `viscous` (m/s², x and z), `continuity`, `diffusion` (kg/m³/s), each a dict by kind,
    their `total` beside the engine's (`engine`: ax, az with gravity, drho), and the pressure force by kind
    along and across the nearest wall (`pressure_wall`, `wall_distance_m`) where a wall segment is nearest."""
    P, sc = sim.P, sim.scene
    n = P.n
    x, z, u, w, rho, p, vol, kind = P.x[:n], P.z[:n], P.u[:n], P.w[:n], P.rho[:n], P.p[:n], P.vol[:n], P.kind[:n]
    gx, gz = P.gradx[:n], P.gradz[:n]
    ng = sc.ng
    # the viscous term sees the ghosts' no-slip velocity (or their free-slip one), continuity their free-slip one
    # or, with numerics.ghost_continuity `wall`, the wall's own, zero
    uv, wv = u.copy(), w.copy()
    uv[:ng], wv[:ng] = sim.visc_ug[:ng], sim.visc_wg[:ng]
    uc, wc = u, w
    if sim.ghost_continuity_wall:
        uc, wc = u.copy(), w.copy()
        uc[:ng], wc[:ng] = 0.0, 0.0
    h, rs = sim.h, support_radius(sim.kernel, sim.h)
    eps = 0.01 * h * h
    visc_c = sim.alpha * h * sim.c0 * sim.rho0
    diff_c = sim.delta * h * sim.c0
    out = []
    for i in np.atleast_1d(np.asarray(idx, dtype=np.int64)):
        if kind[i] != FLUID:
            raise ValueError(f"particle {i} is not a fluid particle (kind {kind[i]})")
        dx, dz = x[i] - x, z[i] - z
        r2 = dx * dx + dz * dz
        nb = np.nonzero((r2 < rs * rs) & (np.arange(n) != i) & (kind >= 0))[0]
        dx, dz, r2 = dx[nb], dz[nb], r2[nb]
        fv = np.array([kernel_f(v, h, sim.kernel) for v in r2]) * vol[nb]
        kj = kind[nb]
        wall = kj == WALL
        psum = p[i] + p[nb]
        if not sim.spec.numerics.ghost_tension:  # a wall that only pushes (engine/kernels/forces.py)
            psum = np.where(wall, np.maximum(psum, 0.0), psum)
        press = -psum * fv / rho[i]
        vdotr = np.where(wall, (u[i] - uv[nb]) * dx + (w[i] - wv[nb]) * dz, (u[i] - u[nb]) * dx + (w[i] - w[nb]) * dz)
        visc = visc_c * vdotr / (r2 + eps) * fv / rho[i]
        udotr = (u[i] - uc[nb]) * dx + (w[i] - wc[nb]) * dz
        cont = rho[i] * udotr * fv
        sgr = np.where(wall, 2.0 * (gx[i] * dx + gz[i] * dz), (gx[i] + gx[nb]) * dx + (gz[i] + gz[nb]) * dz)
        diff = diff_c * fv * (2.0 * (rho[i] - rho[nb]) - sgr)
        rec: dict = {"i": int(i), "x": float(x[i]), "z": float(z[i]), "u": float(u[i]), "w": float(w[i]),
                     "rho": float(rho[i]), "p": float(p[i]),
                     "neighbours": {k: int((kj == v).sum()) for k, v in KINDS.items()},
                     "pressure": {}, "viscous": {}, "continuity": {}, "diffusion": {}}
        for k, v in KINDS.items():
            sel = kj == v
            rec["pressure"][k] = [float((press * dx)[sel].sum()), float((press * dz)[sel].sum())]
            rec["viscous"][k] = [float((visc * dx)[sel].sum()), float((visc * dz)[sel].sum())]
            rec["continuity"][k] = float(cont[sel].sum())
            rec["diffusion"][k] = float(diff[sel].sum())
        if wall.any():
            pg = p[nb][wall]
            rec["ghost_p_range"] = [float(pg.min()), float(pg.max())]
        rec["total"] = {"ax": float((press * dx).sum() + (visc * dx).sum()),
                        "az": float((press * dz).sum() + (visc * dz).sum()) - sim.gravity,
                        "drho": float(cont.sum() + diff.sum())}
        rec["engine"] = {"ax": float(P.ax[i]), "az": float(P.az[i]), "drho": float(P.drho[i])}
        if sc.walls.shape[0]:
            s, d = nearest_segment(x[i], z[i], sc.walls, sc.wall_normals)
            if s >= 0:
                nx, nz = sc.wall_normals[s]
                tx, tz = nz, -nx  # along the segment, from its first point to its second
                rec["wall_distance_m"] = float(d)
                rec["pressure_wall"] = {k: {"along": fx * tx + fz * tz, "across": fx * nx + fz * nz}
                                        for k, (fx, fz) in rec["pressure"].items()}
        out.append(rec)
    return out


def load_for_split(path: str | Path) -> Simulation:
    """A Simulation holding the checkpoint at path (a file or a run directory), its rates evaluated once."""
    p = Path(path)
    if p.is_dir():
        p = p / "checkpoint.npz"
    if not p.is_file():
        raise ValueError(f"no checkpoint at {p}")
    with np.load(p, allow_pickle=False) as data:
        state = {k: data[k] for k in data.files}
    sim = Simulation(CaseSpec.model_validate_json(str(state["case"])))
    # stand-ins for what the run had attached: this state is evaluated once, never run on
    for name in (str(s) for s in np.atleast_1d(state["observers"]) if np.size(state["observers"])):
        sim.add_observer(name, 1.0, lambda s: None)
    for name in (str(s) for s in np.atleast_1d(state.get("records", ())) if np.size(state.get("records", ()))):
        sim.add_record(name, lambda: {}, lambda d: None)
    load_state(sim, state)
    sim.evaluate()
    return sim


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint", help="a checkpoint.npz, or a run directory holding one")
    sel = ap.add_mutually_exclusive_group(required=True)
    sel.add_argument("--box", nargs=4, type=float, metavar=("X0", "X1", "Z0", "Z1"),
                     help="the fluid particles inside this box (m)")
    sel.add_argument("--fastest", type=int, metavar="K", help="the K fastest fluid particles")
    args = ap.parse_args(argv)
    try:
        sim = load_for_split(args.checkpoint)
    except (ValueError, KeyError, OSError) as e:
        print(f"pair_split: {args.checkpoint}: {e}", file=sys.stderr)
        return 2
    P = sim.P
    fluid = np.nonzero(P.kind[: P.n] == FLUID)[0]
    if args.box is not None:
        x0, x1, z0, z1 = args.box
        idx = fluid[(P.x[fluid] >= x0) & (P.x[fluid] <= x1) & (P.z[fluid] >= z0) & (P.z[fluid] <= z1)]
    else:
        speed = np.hypot(P.u[fluid], P.w[fluid])
        idx = fluid[np.argsort(-speed)[: max(args.fastest, 0)]]
    print(json.dumps({"t": sim.t, "case": sim.spec.name, "particles": int(idx.size)}))
    for rec in rate_split(sim, idx):
        print(json.dumps(rec))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
