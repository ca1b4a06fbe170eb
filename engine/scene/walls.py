"""Wall polylines: signed distance, nearest points, mirror points, and ghost lattices.

A wall is an open polyline with the fluid on its left (normals are the segment
directions turned counter-clockwise). Each ghost belongs to its nearest wall
segment; a ghost nearest to a vertex (a corner) mirrors through that vertex.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def segment_normals(poly: np.ndarray) -> np.ndarray:
    d = np.diff(poly, axis=0)
    d /= np.linalg.norm(d, axis=1)[:, None]
    return np.stack([-d[:, 1], d[:, 0]], axis=1)


def nearest_on_polyline(px: np.ndarray, pz: np.ndarray, poly: np.ndarray):
    """Signed distance (positive on the fluid side), nearest point and unit normal for points."""
    nrm = segment_normals(poly)
    best = np.full(px.shape, np.inf)
    near = np.zeros((px.size, 2))
    sign_n = np.zeros((px.size, 2))
    for s in range(len(poly) - 1):
        a, b = poly[s], poly[s + 1]
        ab = b - a
        t = ((px - a[0]) * ab[0] + (pz - a[1]) * ab[1]) / (ab @ ab)
        tc = np.clip(t, 0.0, 1.0)
        qx, qz = a[0] + tc * ab[0], a[1] + tc * ab[1]
        dist = np.hypot(px - qx, pz - qz)
        # pseudo-normal: the segment's inside it; at a vertex the mean of the two segments'
        pn = np.tile(nrm[s], (px.size, 1))
        at_a, at_b = tc <= 0.0, tc >= 1.0
        if s > 0:
            pn[at_a] = nrm[s] + nrm[s - 1]
        if s < len(poly) - 2:
            pn[at_b] = nrm[s] + nrm[s + 1]
        better = dist < best - 1e-14
        best = np.where(better, dist, best)
        near[better] = np.stack([qx, qz], axis=1)[better]
        sign_n[better] = pn[better]
    side = np.sign((px - near[:, 0]) * sign_n[:, 0] + (pz - near[:, 1]) * sign_n[:, 1])
    side[side == 0] = 1.0
    return side * best, near


@njit(cache=True)
def nearest_segment(xi, zi, seg, seg_n):
    """(s, signed distance) of the segment whose interior lies nearest to (xi, zi), the distance
    positive on the side seg_n points to; (-1, 0.0) when the point projects onto no interior (only
    the segment interiors decide: a vertex is never crossed alone)."""
    best = 1e300
    sd = 0.0
    s_best = -1
    for s in range(seg.shape[0] - 1):
        ax, az = seg[s, 0], seg[s, 1]
        abx, abz = seg[s + 1, 0] - ax, seg[s + 1, 1] - az
        t = ((xi - ax) * abx + (zi - az) * abz) / (abx * abx + abz * abz)
        if t < 0.0 or t > 1.0:
            continue
        qx, qz = ax + t * abx, az + t * abz
        d2 = (xi - qx) ** 2 + (zi - qz) ** 2
        if d2 < best:
            best = d2
            sd = (xi - qx) * seg_n[s, 0] + (zi - qz) * seg_n[s, 1]
            s_best = s
    return s_best, sd


@njit(cache=True)
def behind_walls(first, n, x, z, kind, fluid_kind, seg, seg_n, tol):
    """(count, i_deepest, depth): the fluid particles whose signed distance to the nearest wall
    segment is below -tol, the one deepest behind (-1 when none) and how deep (m, >= 0)."""
    count = 0
    worst_i = -1
    worst = 0.0
    for i in range(first, n):
        if kind[i] != fluid_kind:
            continue
        s_best, sd = nearest_segment(x[i], z[i], seg, seg_n)
        if s_best >= 0 and sd < -tol:
            count += 1
            if -sd > worst:
                worst = -sd
                worst_i = i
    return count, worst_i, worst


@njit(cache=True)
def count_behind_walls(first, n, x, z, kind, fluid_kind, seg, seg_n, tol):
    """Fluid particles whose signed distance to the nearest wall segment is below -tol."""
    return behind_walls(first, n, x, z, kind, fluid_kind, seg, seg_n, tol)[0]


@njit(cache=True)
def hold_off_walls(first, n, x, z, u, w, kind, fluid_kind, seg, seg_n, d_min):
    """No-penetration: a fluid particle closer than d_min to the nearest wall segment's line (or
    behind it), over that segment's interior, is put back at d_min on the fluid side and loses the
    part of its velocity that points into the wall. Returns how many particles were moved.

    The ghost layer's repulsion comes from the mirror point's fields; in a film thinner than a ghost's
    depth (the backwash on a beach) the mirror point is dry, the ghost holds nothing and a particle can
    pass through the slope (paper-beach diverged so at its first backwash, docs/method.md)."""
    moved = 0
    for i in range(first, n):
        if kind[i] != fluid_kind:
            continue
        s_best, sd = nearest_segment(x[i], z[i], seg, seg_n)
        if s_best < 0 or sd >= d_min:
            continue
        nx, nz = seg_n[s_best, 0], seg_n[s_best, 1]
        x[i] += (d_min - sd) * nx
        z[i] += (d_min - sd) * nz
        un = u[i] * nx + w[i] * nz
        if un < 0.0:
            u[i] -= un * nx
            w[i] -= un * nz
        moved += 1
    return moved
