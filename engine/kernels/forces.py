"""Momentum and continuity rates of the fluid particles (method.md section 2).

du/dt = -(1/rho_i) sum (P_j + P_i) grad W V_j + alpha h c0 (rho0/rho_i) sum pi_ij grad W V_j + g
drho/dt = -rho_i sum (u_j - u_i).grad W V_j + delta h c0 sum psi_ij.grad W V_j

A half list visits each pair once; both ends get their share (the same scheme of
per-thread buffers as engine/kernels/density_gradient.py). A wall ghost g takes
<grad rho>_g := <grad rho>_j of its fluid partner: its density is the mirror's,
extrapolated hydrostatically, so the linear part cancels as it should.
"""

from numba import njit, prange

FLUID = 0
WALL = 1
OPEN = 2
DEAD = -1  # a deleted particle awaiting compaction at the next list rebuild
N_RATE_COMPONENTS = 6  # pressure x, z; viscous x, z; continuity; diffusion


@njit(parallel=True, cache=True)
def _rate_pairs(n, bounds, x, z, u, w, rho, p, vol, kind, gradx, gradz, nbr, nnb, pair_f, h, buf, uvg, wvg,
                wall_push_only):
    eps = 0.01 * h * h
    for c in prange(bounds.size - 1):
        b = buf[c]
        for comp in range(N_RATE_COMPONENTS):
            for i in range(n):
                b[comp, i] = 0.0
        for i in range(bounds[c], bounds[c + 1]):
            xi = x[i]
            zi = z[i]
            ui = u[i]
            wi = w[i]
            rhoi = rho[i]
            pi = p[i]
            vi = vol[i]
            wall_i = kind[i] == WALL
            gxi = gradx[i]
            gzi = gradz[i]
            fpx = fpz = fvx = fvz = cont = diff = 0.0
            for k in range(nnb[i]):
                f = pair_f[i, k]
                if f == 0.0:
                    continue
                j = nbr[i, k]
                dx = xi - x[j]
                dz = zi - z[j]
                r2 = dx * dx + dz * dz
                udotr = (ui - u[j]) * dx + (wi - w[j]) * dz
                psum = pi + p[j]
                # the viscous term sees a ghost's viscous velocity (uvg, wvg: its no-slip velocity when
                # walls are no-slip, else its free-slip u, w); continuity sees its free-slip u, w
                if wall_i:
                    sgr = 2.0 * (gradx[j] * dx + gradz[j] * dz)
                    vdotr = (uvg[i] - u[j]) * dx + (wvg[i] - w[j]) * dz
                    if wall_push_only and psum < 0.0:
                        psum = 0.0
                elif kind[j] == WALL:
                    sgr = 2.0 * (gxi * dx + gzi * dz)
                    vdotr = (ui - uvg[j]) * dx + (wi - wvg[j]) * dz
                    if wall_push_only and psum < 0.0:
                        psum = 0.0
                else:
                    sgr = (gxi + gradx[j]) * dx + (gzi + gradz[j]) * dz
                    vdotr = udotr
                pij = vdotr / (r2 + eps)
                drho2 = 2.0 * (rhoi - rho[j])
                fj = f * vol[j]
                fi = f * vi
                fpx += psum * fj * dx
                fpz += psum * fj * dz
                fvx += pij * fj * dx
                fvz += pij * fj * dz
                cont += udotr * fj
                diff += fj * (drho2 - sgr)
                b[0, j] -= psum * fi * dx
                b[1, j] -= psum * fi * dz
                b[2, j] -= pij * fi * dx
                b[3, j] -= pij * fi * dz
                b[4, j] += udotr * fi
                b[5, j] += fi * (sgr - drho2)
            b[0, i] += fpx
            b[1, i] += fpz
            b[2, i] += fvx
            b[3, i] += fvz
            b[4, i] += cont
            b[5, i] += diff


@njit(parallel=True, cache=True)
def _rate_finish(first, n, kind, rho, buf, h, c0, rho0, alpha, delta, gravity, ax, az, drho):
    visc_c = alpha * h * c0 * rho0
    diff_c = delta * h * c0
    nch = buf.shape[0]
    for i in prange(first, n):
        if kind[i] != FLUID:
            ax[i] = 0.0
            az[i] = 0.0
            drho[i] = 0.0
            continue
        fpx = fpz = fvx = fvz = cont = diff = 0.0
        for c in range(nch):
            fpx += buf[c, 0, i]
            fpz += buf[c, 1, i]
            fvx += buf[c, 2, i]
            fvz += buf[c, 3, i]
            cont += buf[c, 4, i]
            diff += buf[c, 5, i]
        inv_rho = 1.0 / rho[i]
        ax[i] = (-fpx + visc_c * fvx) * inv_rho
        az[i] = (-fpz + visc_c * fvz) * inv_rho - gravity
        drho[i] = rho[i] * cont + diff_c * diff


def fluid_rates(first, n, bounds, x, z, u, w, rho, p, vol, kind, gradx, gradz, nbr, nnb, pair_f, buf,
                h, c0, rho0, alpha, delta, gravity, ax, az, drho, uvg, wvg, ghost_tension=True):
    """Rates of fluid particles [first, n) from the half list and pair_f of density_gradient.

    uvg, wvg: the ghosts' velocity in the viscous term (engine.kernels.ghosts.update_ghosts), indexed
    as u, w over the ghosts. ghost_tension False: a fluid-ghost pair's pressure sum P_i + P_g is taken
    as max(P_i + P_g, 0), so a wall pushes and never pulls (numerics.ghost_tension)."""
    _rate_pairs(n, bounds, x, z, u, w, rho, p, vol, kind, gradx, gradz, nbr, nnb, pair_f, h, buf, uvg, wvg,
                not ghost_tension)
    _rate_finish(first, n, kind, rho, buf, h, c0, rho0, alpha, delta, gravity, ax, az, drho)
