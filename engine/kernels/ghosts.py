"""Fixed ghost particles (Marrone et al. 2011): fields at each ghost's mirror point.

Fluid values at the mirror point r_m come from a first-order MLS interpolation of
the fluid (and open) particles around it; then
    P_g = P_m + rho_m g.(r_g - r_m),   u_g = u_m - 2 (u_m.n) n  (free slip),
    rho_g from the equation of state; a no-slip wall's ghosts also get u_g = -u_m for the viscous term.
One pass per ghost accumulates the moment matrix and the moments of P, u, w together:
f_m = e0^T A^-1 sum_j q_j W_j V_j f_j, so the kernel is evaluated once per pair.
The kernel of a ghost's row of neighbours is evaluated in a loop of its own
(engine.kernels.smoothing.kernel_w_row, vectorised), into a scratch row per block
of ghosts.
"""

import numpy as np
from numba import njit, prange

from engine.kernels.index import uid
from engine.kernels.mls import _LINEAR_DET_MIN, _MIN_SUPPORT
from engine.kernels.smoothing import kernel_w_row

GHOST_BLOCK = 64  # ghosts per parallel task (one scratch row each)


@njit(parallel=True, cache=True)
def update_ghosts(ng, xg, zg, xm, zm, nxg, nzg, mnbr, mnnb, x, z, u, w, rho, p, m,
                  h, kernel, rho0, c0, gravity, no_slip, uvg, wvg, dry_taper=0.0):
    """Overwrite p, rho, u, w of ghosts [0, ng) from their mirror points; u, w get the free-slip velocity.

    uvg, wvg (length >= ng): the ghosts' velocity for the viscous term, u_g = -u_m when no_slip, else
    the free-slip u, w. Continuity takes the free-slip velocity either way (as Marrone et al. 2011 and
    Adami et al. 2012 do), so a no-slip wall drags the fluid without compressing it. Writes only row g.

    dry_taper > 0 (numerics.ghost_dry_taper): where the mirror point's Shepard sum s = sum_j W_j V_j is below
    dry_taper, the ghost's P_m is scaled by s / dry_taper (the ghost_dry_taper field in engine/case.py says why).
    """
    inv_c2 = 1.0 / (c0 * c0)
    inv_h = 1.0 / h
    nblk = (ng + GHOST_BLOCK - 1) // GHOST_BLOCK
    for blk in prange(nblk):
        w_row = np.empty(mnbr.shape[1])
        for g in range(blk * GHOST_BLOCK, min((blk + 1) * GHOST_BLOCK, ng)):
            _update_ghost(g, xg, zg, xm, zm, nxg, nzg, mnbr, mnnb, x, z, u, w, rho, p, m, h, kernel, rho0,
                          gravity, no_slip, inv_c2, inv_h, w_row, uvg, wvg, dry_taper)


@njit(cache=True, inline="always")
def _update_ghost(g, xg, zg, xm, zm, nxg, nzg, mnbr, mnnb, x, z, u, w, rho, p, m, h, kernel, rho0,
                  gravity, no_slip, inv_c2, inv_h, w_row, uvg, wvg, dry_taper):
    """Fields of ghost g from its mirror point; w_row: scratch of the row's kernel values."""
    a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    p0 = p1 = p2 = u0 = u1 = u2 = w0 = w1 = w2 = 0.0
    plo = ulo = wlo = np.inf
    phi = uhi = whi = -np.inf
    x0 = xm[g]
    z0 = zm[g]
    cnt = mnnb[g]
    for k in range(cnt):
        j = uid(mnbr[g, k])
        ddx = x[j] - x0
        ddz = z[j] - z0
        w_row[k] = ddx * ddx + ddz * ddz
    kernel_w_row(w_row, cnt, h, kernel)
    for k in range(cnt):
        if w_row[k] == 0.0:
            continue
        j = uid(mnbr[g, k])
        ddx = x[j] - x0
        ddz = z[j] - z0
        wv = w_row[k] * m[j] / rho[j]
        if wv == 0.0:
            continue
        qx = ddx * inv_h
        qz = ddz * inv_h
        a00 += wv
        a01 += wv * qx
        a02 += wv * qz
        a11 += wv * qx * qx
        a12 += wv * qx * qz
        a22 += wv * qz * qz
        plo = min(plo, p[j])
        phi = max(phi, p[j])
        ulo = min(ulo, u[j])
        uhi = max(uhi, u[j])
        wlo = min(wlo, w[j])
        whi = max(whi, w[j])
        pj = p[j] * wv
        uj = u[j] * wv
        wj = w[j] * wv
        p0 += pj
        p1 += pj * qx
        p2 += pj * qz
        u0 += uj
        u1 += uj * qx
        u2 += uj * qz
        w0 += wj
        w1 += wj * qx
        w2 += wj * qz
    if a00 < _MIN_SUPPORT:
        b0 = b1 = b2 = 0.0  # no fluid at the mirror point (above the water): zero fields
    else:
        c00 = a11 * a22 - a12 * a12
        c01 = -(a01 * a22 - a12 * a02)
        c02 = a01 * a12 - a11 * a02
        det = a00 * c00 + a01 * c01 + a02 * c02
        if abs(det) < _LINEAR_DET_MIN * a00 * a00 * a00:
            b0, b1, b2 = 1.0 / a00, 0.0, 0.0  # Shepard: too few or one-sided neighbours
        else:
            b0, b1, b2 = c00 / det, c01 / det, c02 / det
    pm = b0 * p0 + b1 * p1 + b2 * p2
    um = b0 * u0 + b1 * u1 + b2 * u2
    wm = b0 * w0 + b1 * w1 + b2 * w2
    if a00 >= _MIN_SUPPORT:
        # bounded fit: no value outside the range of the particles it is fitted to. At a mirror
        # point inside the cloud a linear fit stays in range by itself; outside it (a thin film on a
        # slope, the mirror above the water) the linear fit extrapolates, and one compressed
        # particle's pressure made ghosts of -230 kPa that pulled the film into the slope
        # (paper-beach at dx0 = 0.04 m, t = 5.29 s; docs/method.md)
        pm = min(max(pm, plo), phi)
        um = min(max(um, ulo), uhi)
        wm = min(max(wm, wlo), whi)
        if a00 < dry_taper:
            pm *= a00 / dry_taper  # a mirror point sparser than a flat free surface's (a droplet, a thin film)
    rhom = rho0 + pm * inv_c2
    pg = pm - rhom * gravity * (zg[g] - zm[g])  # g = (0, -gravity)
    p[g] = pg
    rho[g] = rho0 + pg * inv_c2
    un = um * nxg[g] + wm * nzg[g]
    u[g] = um - 2.0 * un * nxg[g]
    w[g] = wm - 2.0 * un * nzg[g]
    if no_slip:
        uvg[g] = -um
        wvg[g] = -wm
    else:
        uvg[g] = u[g]
        wvg[g] = w[g]
