"""Renormalised density gradient <grad rho>^L (Antuono et al. 2012), for the delta-SPH term.

L_i = [sum_j (r_j - r_i) (x) grad_i W_ij V_j]^-1 and <grad rho>_i = L_i sum_j (rho_j - rho_i) grad_i W_ij V_j.
The pass also stores F_ij V_j for every listed pair (grad_i W_ij V_j = F_ij V_j r_ij), which the
force pass of the same evaluation reuses instead of evaluating the kernel again.
"""

from numba import njit, prange

from engine.kernels.smoothing import kernel_f

# Where the correction matrix is ill-conditioned (free surface, a handful of
# neighbours) its inverse amplifies noise: there we fall back to L = I. A full
# support gives det(M) = 1; at a flat free surface it is about 0.5.
DET_MIN = 0.25


@njit(parallel=True, cache=True)
def volumes(n, m, rho, vol):
    for i in prange(n):
        vol[i] = m[i] / rho[i]


@njit(parallel=True, cache=True)
def density_gradient(first, n, x, z, rho, vol, nbr, nnb, h, kernel, gradx, gradz, pair_fv):
    for i in prange(first, n):
        m00 = m01 = m11 = 0.0
        gx = gz = 0.0
        xi = x[i]
        zi = z[i]
        rhoi = rho[i]
        for k in range(nnb[i]):
            j = nbr[i, k]
            dx = xi - x[j]
            dz = zi - z[j]
            fv = kernel_f(dx * dx + dz * dz, h, kernel) * vol[j]
            pair_fv[i, k] = fv
            # grad_i W = F r_ij ; (r_j - r_i) (x) grad_i W = -F r_ij (x) r_ij
            m00 -= fv * dx * dx
            m01 -= fv * dx * dz
            m11 -= fv * dz * dz
            drho = rho[j] - rhoi
            gx += drho * fv * dx
            gz += drho * fv * dz
        det = m00 * m11 - m01 * m01
        if det > DET_MIN:
            gradx[i] = (m11 * gx - m01 * gz) / det
            gradz[i] = (-m01 * gx + m00 * gz) / det
        else:
            gradx[i] = gx
            gradz[i] = gz
