"""Particle snapshots: a compact, independent copy of the particle state at one instant.

`take_snapshot(P, t)` copies x, z, u, w, p, rho and kind of the mobile
particles [ng, n) (optionally the wall ghosts [0, ng) too, first; deleted particles left out) as float32
(kind as int8): about 25 bytes a particle, enough for pictures, VTK files and
band statistics, and safe to keep while the simulation goes on (nothing is
shared with the live arrays). Writing files is workflows/ business.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FIELDS = ("x", "z", "u", "w", "p", "rho")


@dataclass(frozen=True)
class Snapshot:
    t: float  # simulated time (s)
    x: np.ndarray  # m
    z: np.ndarray  # m, up from still water
    u: np.ndarray  # m/s
    w: np.ndarray  # m/s
    p: np.ndarray  # Pa
    rho: np.ndarray  # kg/m^3
    kind: np.ndarray  # int8: 0 fluid, 1 wall ghost, 2 open (engine.kernels.forces)
    n_ghosts: int  # ghosts included at the start of the arrays (0 when left out)

    @property
    def n(self) -> int:
        return int(self.x.size)

    @property
    def speed(self) -> np.ndarray:
        return np.hypot(self.u, self.w)


def take_snapshot(P, t: float, include_ghosts: bool = False, dtype=np.float32) -> Snapshot:
    """Copy of the particle state of P (an engine.simulation.Particles or anything with the same arrays)."""
    lo = 0 if include_ghosts else int(P.ng)
    hi = int(P.n)
    live = np.asarray(P.kind[lo:hi]) >= 0  # deleted particles (kind < 0) awaiting compaction are left out
    cols = [np.array(getattr(P, f)[lo:hi][live], dtype=dtype) for f in FIELDS]
    kind = np.array(P.kind[lo:hi][live], dtype=np.int8)
    return Snapshot(float(t), *cols, kind, int(live[: int(P.ng) - lo].sum()) if include_ghosts else 0)
