"""Fixed ghost particles (Marrone et al. 2011): fields at each ghost's mirror point.

Fluid values at the mirror point r_m come from a first-order MLS interpolation of
the fluid (and open) particles around it; then
    P_g = P_m + rho_m g.(r_g - r_m),   u_g = u_m - 2 (u_m.n) n  (free slip),
    rho_g from the equation of state.
"""

from numba import njit, prange

from engine.kernels.mls import linear_mls_weights
from engine.kernels.smoothing import kernel_w


@njit(parallel=True, cache=True)
def update_ghosts(ng, xg, zg, xm, zm, nxg, nzg, mnbr, mnnb, x, z, u, w, rho, p, m,
                  h, kernel, rho0, c0, gravity, no_slip):
    """Overwrite p, rho, u, w of ghosts [0, ng) from their mirror points. Writes only row g."""
    inv_c2 = 1.0 / (c0 * c0)
    for g in prange(ng):
        cnt = mnnb[g]
        b0, b1, b2 = linear_mls_weights(xm[g], zm[g], mnbr[g], cnt, x, z, rho, m, h, kernel)
        pm = 0.0
        um = 0.0
        wm = 0.0
        for k in range(cnt):
            j = mnbr[g, k]
            dxj = x[j] - xm[g]
            dzj = z[j] - zm[g]
            wv = kernel_w(dxj * dxj + dzj * dzj, h, kernel) * m[j] / rho[j]
            c = (b0 + b1 * dxj / h + b2 * dzj / h) * wv
            pm += c * p[j]
            um += c * u[j]
            wm += c * w[j]
        rhom = rho0 + pm * inv_c2
        pg = pm - rhom * gravity * (zg[g] - zm[g])  # g = (0, -gravity)
        p[g] = pg
        rho[g] = rho0 + pg * inv_c2
        if no_slip:
            u[g] = -um
            w[g] = -wm
        else:
            un = um * nxg[g] + wm * nzg[g]
            u[g] = um - 2.0 * un * nxg[g]
            w[g] = wm - 2.0 * un * nzg[g]
