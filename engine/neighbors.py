"""Cell-linked neighbour search: counting sort into cells, then a fixed-width list.

The grid is fixed for a run (the scene's bounding box); a particle outside it
is reported as escaped. `nbr[i, :nnb[i]]` holds i's neighbours within rc.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from engine.kernels.index import uid


class CellGrid:
    """A fixed uniform grid of square cells (cell size >= the search radius)."""

    def __init__(self, x_lo: float, x_hi: float, z_lo: float, z_hi: float, cell: float):
        self.x_lo, self.z_lo, self.cell = x_lo, z_lo, cell
        self.ncx = max(1, int(math.ceil((x_hi - x_lo) / cell)))
        self.ncz = max(1, int(math.ceil((z_hi - z_lo) / cell)))
        self.x_hi = x_lo + self.ncx * cell
        self.z_hi = z_lo + self.ncz * cell
        self.cell_start = np.zeros(self.ncx * self.ncz + 1, dtype=np.int64)
        self.cursor = np.zeros(self.ncx * self.ncz, dtype=np.int64)


@njit(cache=True)
def bin_particles(x, z, n, x_lo, z_lo, inv_cell, ncx, ncz, cell_id, cell_start, cursor, sorted_idx):
    """Counting sort of particles [0, n) into cells (column-major: cells along x are far apart
    in memory, cells along z adjacent). Returns the number of particles outside the grid."""
    ncell = ncx * ncz
    for c in range(ncell + 1):
        cell_start[c] = 0
    out = 0
    for i in range(n):
        fx = (x[i] - x_lo) * inv_cell
        fz = (z[i] - z_lo) * inv_cell
        if not (fx >= 0.0 and fx < ncx and fz >= 0.0 and fz < ncz):  # also catches NaN
            cell_id[i] = -1
            out += 1
            continue
        c = int(fx) * ncz + int(fz)
        cell_id[i] = c
        cell_start[c + 1] += 1
    for c in range(ncell):
        cell_start[c + 1] += cell_start[c]
        cursor[c] = cell_start[c]
    for i in range(n):
        c = cell_id[i]
        if c >= 0:
            sorted_idx[cursor[c]] = i
            cursor[c] += 1
    return out


@njit(parallel=True, cache=True)
def build_list(qx, qz, q_first, q_last, x, z, kind, skip_kind, keep_mask, cell_start, sorted_idx,
               x_lo, z_lo, inv_cell, ncx, ncz, rc2, exclude_self, half, wall_kind, ordered, nbr, nnb):
    """For each query point q in [q_first, q_last): the particles j within rc with
    kind[j] != skip_kind and bit kind[j] + 1 of keep_mask set (kind_mask; -1 keeps every kind).

    half: the queries are the particles themselves and each pair is listed once, in the row
    of its lower index (j > q), wall-wall pairs left out (symmetric pair evaluation).
    ordered (with half): the particles that are not of wall_kind are stored in cell order after
    all those of wall_kind (Simulation's layout right after its reordering), so every particle of a
    cell whose id is below q's has a lower index than a query q not of wall_kind: those cells are
    not scanned. The list is the same, row for row and in the same order; the build scans
    about half the cells (6.2 -> 5.2 ms at 33k particles of a developed wave, 2 threads, measured).

    Writes only row q. nnb[q] may exceed nbr.shape[1]: the caller then grows nbr and rebuilds.
    """
    maxn = nbr.shape[1]
    for q in prange(q_first, q_last):
        xq = qx[q]
        zq = qz[q]
        cx = int((xq - x_lo) * inv_cell)
        cz = int((zq - z_lo) * inv_cell)
        cnt = 0
        c_low = cx * ncz + cz if (half and ordered and kind[q] != wall_kind) else -1
        for ix in range(max(cx - 1, 0), min(cx + 2, ncx)):
            for iz in range(max(cz - 1, 0), min(cz + 2, ncz)):
                c = ix * ncz + iz
                if c < c_low:
                    continue
                for k in range(cell_start[c], cell_start[c + 1]):
                    j = uid(sorted_idx[k])
                    if kind[j] == skip_kind or not (keep_mask >> (kind[j] + 1)) & 1:
                        continue
                    if exclude_self and j == q:
                        continue
                    if half and (j <= q or (kind[q] == wall_kind and kind[j] == wall_kind)):
                        continue
                    dx = xq - x[j]
                    dz = zq - z[j]
                    if dx * dx + dz * dz < rc2:
                        if cnt < maxn:
                            nbr[q, cnt] = j
                        cnt += 1
        nnb[q] = cnt


def kind_mask(kinds) -> int:
    """build_list's keep_mask for particle kinds (ints >= -1): bit k + 1 for kind k; -1 for every kind."""
    if isinstance(kinds, int):
        kinds = () if kinds < 0 else (kinds,)
    return -1 if not kinds else sum(1 << (int(k) + 1) for k in set(kinds))


class NeighborList:
    """Owns the fixed-width neighbour table and grows it when a row overflows."""

    def __init__(self, capacity: int, width: int = 64):
        self.nbr = np.zeros((capacity, width), dtype=np.int32)
        self.nnb = np.zeros(capacity, dtype=np.int32)

    def build(self, qx, qz, q_first, q_last, x, z, kind, skip_kind, grid: CellGrid, sorted_idx, rc, exclude_self,
              keep_kind: int | tuple[int, ...] = -1, half: bool = False, wall_kind: int = 1,
              ordered: bool = False):
        """keep_kind: a kind or a tuple of kinds to list alone (-1: every kind but skip_kind)."""
        keep_mask = kind_mask(keep_kind)
        if self.nbr.shape[0] < qx.shape[0]:
            self.nbr = np.zeros((qx.shape[0], self.nbr.shape[1]), dtype=np.int32)
            self.nnb = np.zeros(qx.shape[0], dtype=np.int32)
        while True:
            build_list(qx, qz, q_first, q_last, x, z, kind, skip_kind, keep_mask, grid.cell_start, sorted_idx,
                       grid.x_lo, grid.z_lo, 1.0 / grid.cell, grid.ncx, grid.ncz, rc * rc, exclude_self,
                       half, wall_kind, ordered, self.nbr, self.nnb)
            most = int(self.nnb[q_first:q_last].max()) if q_last > q_first else 0
            if most <= self.nbr.shape[1]:
                return most
            self.nbr = np.zeros((self.nbr.shape[0], most + 16), dtype=np.int32)


@njit(parallel=True, cache=True)
def max_displacement2(first, n, x, z, x_ref, z_ref):
    """Largest squared displacement since the last list build."""
    d2 = 0.0
    for i in prange(first, n):
        d = (x[i] - x_ref[i]) ** 2 + (z[i] - z_ref[i]) ** 2
        d2 = max(d2, d)
    return d2


def balanced_chunks(nnb: np.ndarray, n: int, nchunks: int) -> np.ndarray:
    """Bounds of nchunks contiguous row blocks of [0, n) with about equal pair counts."""
    cum = np.cumsum(nnb[:n], dtype=np.int64)
    total = int(cum[-1]) if n else 0
    targets = (np.arange(1, nchunks) * total) // nchunks
    inner = np.searchsorted(cum, targets, side="left") + 1
    return np.concatenate([[0], np.minimum(inner, n), [n]]).astype(np.int64)
