"""Momentum and continuity rates of the fluid particles (method.md section 2).

du/dt = -(1/rho_i) sum (P_j + P_i) grad W V_j + alpha h c0 (rho0/rho_i) sum pi_ij grad W V_j + g
drho/dt = -rho_i sum (u_j - u_i).grad W V_j + delta h c0 sum psi_ij.grad W V_j

A half list visits each pair once; both ends get their share (the same scheme of
per-thread buffers as engine/kernels/density_gradient.py, and as there no branch on pairs in the
Verlet skin: their F = 0 adds exact zeros). A wall ghost g takes
<grad rho>_g := <grad rho>_j of its fluid partner: its density is the mirror's,
extrapolated hydrostatically, so the linear part cancels as it should.
"""

from numba import njit, prange

from engine.kernels.index import uid, uoff

FLUID = 0
WALL = 1
OPEN = 2
DEAD = -1  # a deleted particle awaiting compaction at the next list rebuild
N_RATE_COMPONENTS = 3  # rho (du/dt - g) in x, z; drho/dt


@njit(cache=True, inline="always")
def _pair(k, o, i, xi, zi, ui, wi, pi, x, z, u, w, p, nbr, pair_f):
    """Pair k of row i (its flat cache starting at o): F, j, r_ij, |r_ij|^2, (u_i - u_j).r_ij and P_i + P_j."""
    j = uid(nbr[i, k])
    dx = xi - x[j]
    dz = zi - z[j]
    return pair_f[uoff(o + k)], j, dx, dz, dx * dx + dz * dz, (ui - u[j]) * dx + (wi - w[j]) * dz, pi + p[j]


@njit(cache=True, inline="always")
def _pair_rates(b, j, f, dx, dz, r2, udotr, vdotr, psum, sgr, rhoi, vi, rho, vol, visc_c, eps, diff_c):
    """A pair's momentum and density rates: adds j's share to b[:, j] and returns i's. vdotr is the
    viscous term's (u_i - u_j).r_ij (a ghost's viscous velocity at a wall), sgr the two gradients' sum
    along r_ij, psum P_i + P_j."""
    rhoj = rho[j]
    # -(P_i + P_j) + alpha h c0 rho0 pi_ij, the same at both ends (grad W is odd in r_ij)
    mom = visc_c * vdotr / (r2 + eps) - psum
    # the diffusion's pair term at i is delta h c0 (2 (rho_i - rho_j) - sgr) F V_j
    dd = diff_c * 2.0 * (rhoi - rhoj)
    dsgr = diff_c * sgr
    fi = f * vi
    fj = f * vol[j]
    b[0, j] -= mom * fi * dx
    b[1, j] -= mom * fi * dz
    b[2, j] += fi * (rhoj * udotr + dsgr - dd)
    return mom * fj * dx, mom * fj * dz, fj * (rhoi * udotr + dd - dsgr)


@njit(parallel=True, cache=True)
def _rate_pairs(n, bounds, x, z, u, w, rho, p, vol, kind, gradx, gradz, nbr, nnb, pair_off, pair_f, h, buf, uvg, wvg,
                wall_push_only, visc_c, diff_c, wall_continuity):
    """buf[c] rows: rho_i (du/dt - g) in x and z, and drho/dt: the pair sums of both ends.

    A pair's pressure and viscous terms share the factor grad W V, so they are summed as one momentum
    factor, and continuity and diffusion as one density rate: three scattered sums per pair, not six
    (12 % off the pass, measured; equal to rounding).

    The wall ghosts are stored first ([0, ng), Simulation's layout) and the list is half (j > i) with
    ghost-ghost pairs left out, so a ghost meets fluid in its own row only and a fluid row holds no
    ghost: the row's kind picks one of two loops, and the fluid loop reads no kind[j] (6-8 % off the
    pass, bit for bit the same)."""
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
            gxi = gradx[i]
            gzi = gradz[i]
            mxi = mzi = dri = 0.0
            o = pair_off[i]
            if kind[i] == WALL:
                # the viscous term sees the ghost's viscous velocity (uvg, wvg: its no-slip velocity when
                # walls are no-slip, else its free-slip u, w); continuity sees its free-slip u, w, or zero
                # with wall_continuity. A ghost takes <grad rho> of its fluid partner (the module's docstring).
                uvi = uvg[i]
                wvi = wvg[i]
                if wall_continuity:
                    ui = wi = 0.0  # continuity takes the ghost at the wall's own velocity, zero
                for k in range(nnb[i]):
                    f, j, dx, dz, r2, udotr, psum = _pair(k, o, i, xi, zi, ui, wi, pi, x, z, u, w, p, nbr, pair_f)
                    vdotr = (uvi - u[j]) * dx + (wvi - w[j]) * dz
                    if wall_push_only and psum < 0.0:
                        psum = 0.0
                    sx, sz, sr = _pair_rates(b, j, f, dx, dz, r2, udotr, vdotr, psum,
                                             2.0 * (gradx[j] * dx + gradz[j] * dz), rhoi, vi, rho, vol,
                                             visc_c, eps, diff_c)
                    mxi += sx
                    mzi += sz
                    dri += sr
            else:
                for k in range(nnb[i]):
                    f, j, dx, dz, r2, udotr, psum = _pair(k, o, i, xi, zi, ui, wi, pi, x, z, u, w, p, nbr, pair_f)
                    sx, sz, sr = _pair_rates(b, j, f, dx, dz, r2, udotr, udotr, psum,
                                             (gxi + gradx[j]) * dx + (gzi + gradz[j]) * dz, rhoi, vi, rho, vol,
                                             visc_c, eps, diff_c)
                    mxi += sx
                    mzi += sz
                    dri += sr
            b[0, i] += mxi
            b[1, i] += mzi
            b[2, i] += dri


@njit(parallel=True, cache=True)
def _rate_finish(first, n, kind, rho, buf, gravity, ax, az, drho):
    nch = buf.shape[0]
    for i in prange(first, n):
        if kind[i] != FLUID:
            ax[i] = 0.0
            az[i] = 0.0
            drho[i] = 0.0
            continue
        mx = mz = dr = 0.0
        for c in range(nch):
            mx += buf[c, 0, i]
            mz += buf[c, 1, i]
            dr += buf[c, 2, i]
        inv_rho = 1.0 / rho[i]
        ax[i] = mx * inv_rho
        az[i] = mz * inv_rho - gravity
        drho[i] = dr


def fluid_rates(first, n, bounds, x, z, u, w, rho, p, vol, kind, gradx, gradz, nbr, nnb, pair_off, pair_f, buf,
                h, c0, rho0, alpha, delta, gravity, ax, az, drho, uvg, wvg, ghost_tension=True,
                ghost_continuity_wall=False):
    """Rates of fluid particles [first, n) from the half list and pair_f of density_gradient.

    uvg, wvg: the ghosts' velocity in the viscous term (engine.kernels.ghosts.update_ghosts), indexed
    as u, w over the ghosts. ghost_tension False: a fluid-ghost pair's pressure sum P_i + P_g is taken
    as max(P_i + P_g, 0), so a wall pushes and never pulls (numerics.experimental.ghost_tension).
    ghost_continuity_wall: continuity takes a ghost's velocity as the wall's, zero, instead of its free-slip
    mirror velocity (numerics.ghost_continuity)."""
    _rate_pairs(n, bounds, x, z, u, w, rho, p, vol, kind, gradx, gradz, nbr, nnb, pair_off, pair_f, h, buf, uvg, wvg,
                not ghost_tension, alpha * h * c0 * rho0, delta * h * c0, ghost_continuity_wall)
    _rate_finish(first, n, kind, rho, buf, gravity, ax, az, drho)
