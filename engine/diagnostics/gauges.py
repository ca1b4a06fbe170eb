"""Wave gauges (kernel-sum free surface) and pressure probes (Shepard interpolation).

A gauge at x_g reports the height where the kernel-weighted fluid fraction
phi(z) = sum_j V_j W(r - r_j) along the vertical line x = x_g drops through 0.5,
scanning down from above the highest expected crest (method.md section 6).
"""

from numba import njit

from engine.kernels.forces import DEAD, WALL
from engine.kernels.smoothing import kernel_w


@njit(cache=True)
def _fraction(xq, zq, x, z, m, rho, kind, cell_start, sorted_idx, x_lo, z_lo, inv_cell, ncx, ncz, h, kernel, field,
              with_walls=False):
    """(sum V W, sum V W field) over the particles around (xq, zq): fluid and open ones, and the
    wall ghosts too when with_walls (a probe next to a wall would read low without them)."""
    cx = int((xq - x_lo) * inv_cell)
    cz = int((zq - z_lo) * inv_cell)
    s = 0.0
    sf = 0.0
    for ix in range(max(cx - 1, 0), min(cx + 2, ncx)):
        for iz in range(max(cz - 1, 0), min(cz + 2, ncz)):
            c = ix * ncz + iz
            for k in range(cell_start[c], cell_start[c + 1]):
                j = sorted_idx[k]
                if kind[j] == DEAD or (kind[j] == WALL and not with_walls):
                    continue
                wv = kernel_w((xq - x[j]) ** 2 + (zq - z[j]) ** 2, h, kernel) * m[j] / rho[j]
                s += wv
                sf += wv * field[j]
    return s, sf


@njit(cache=True)
def surface_levels(xg, z_from, z_to, dz, x, z, m, rho, kind, cell_start, sorted_idx,
                   x_lo, z_lo, inv_cell, ncx, ncz, h, kernel, out):
    """Free-surface height (z, m above still water) at each gauge; NaN where no water is found."""
    for g in range(xg.shape[0]):
        zq = z_from
        prev = 0.0
        out[g] = float("nan")
        while zq >= z_to:
            phi, _ = _fraction(xg[g], zq, x, z, m, rho, kind, cell_start, sorted_idx,
                               x_lo, z_lo, inv_cell, ncx, ncz, h, kernel, rho)
            if phi >= 0.5:
                out[g] = zq + dz * (phi - 0.5) / (phi - prev) if phi > prev else zq
                break
            prev = phi
            zq -= dz


@njit(cache=True)
def probe_values(xp, zp, x, z, m, rho, kind, field, cell_start, sorted_idx,
                 x_lo, z_lo, inv_cell, ncx, ncz, h, kernel, out):
    """Shepard-normalised field (pressure) at each probe, ghosts included."""
    for q in range(xp.shape[0]):
        s, sf = _fraction(xp[q], zp[q], x, z, m, rho, kind, cell_start, sorted_idx,
                          x_lo, z_lo, inv_cell, ncx, ncz, h, kernel, field, True)
        out[q] = sf / s if s > 1e-12 else float("nan")
