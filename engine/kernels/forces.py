"""Momentum and continuity rates of the fluid particles (method.md section 2).

du/dt = -(1/rho_i) sum (P_j + P_i) grad W V_j + alpha h c0 (rho0/rho_i) sum pi_ij grad W V_j + g
drho/dt = -rho_i sum (u_j - u_i).grad W V_j + delta h c0 sum psi_ij.grad W V_j
Ghost neighbours take <grad rho>_j := <grad rho>_i (their density is the mirror's,
extrapolated hydrostatically, so the linear part cancels as it should).
"""

from numba import njit, prange

FLUID = 0
WALL = 1
OPEN = 2
DEAD = -1  # a deleted particle awaiting compaction at the next list rebuild


@njit(parallel=True, cache=True)
def fluid_rates(first, n, x, z, u, w, rho, p, kind, gradx, gradz, nbr, nnb, pair_fv,
                h, c0, rho0, alpha, delta, gravity, ax, az, drho):
    """pair_fv[i, k] = F_ij V_j from the density-gradient pass of the same evaluation."""
    visc_c = alpha * h * c0 * rho0
    diff_c = delta * h * c0
    eps = 0.01 * h * h
    for i in prange(first, n):
        if kind[i] != FLUID:
            ax[i] = 0.0
            az[i] = 0.0
            drho[i] = 0.0
            continue
        xi = x[i]
        zi = z[i]
        ui = u[i]
        wi = w[i]
        rhoi = rho[i]
        pi = p[i]
        gxi = gradx[i]
        gzi = gradz[i]
        fpx = fpz = 0.0
        fvx = fvz = 0.0
        cont = 0.0
        diff = 0.0
        for k in range(nnb[i]):
            j = nbr[i, k]
            dx = xi - x[j]
            dz = zi - z[j]
            r2 = dx * dx + dz * dz
            fv = pair_fv[i, k]
            du = ui - u[j]
            dw = wi - w[j]
            udotr = du * dx + dw * dz
            pp = (pi + p[j]) * fv
            fpx += pp * dx
            fpz += pp * dz
            pij = udotr / (r2 + eps) * fv
            fvx += pij * dx
            fvz += pij * dz
            cont += udotr * fv
            if kind[j] == WALL:
                sgx = gxi + gxi
                sgz = gzi + gzi
            else:
                sgx = gxi + gradx[j]
                sgz = gzi + gradz[j]
            diff += fv * (2.0 * (rhoi - rho[j]) - (sgx * dx + sgz * dz))
        inv_rho = 1.0 / rhoi
        ax[i] = (-fpx + visc_c * fvx) * inv_rho
        az[i] = (-fpz + visc_c * fvz) * inv_rho - gravity
        drho[i] = rhoi * cont + diff_c * diff
