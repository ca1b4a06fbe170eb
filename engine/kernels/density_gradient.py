"""Renormalised density gradient <grad rho>^L (Antuono et al. 2012), for the delta-SPH term.

L_i = [sum_j (r_j - r_i) (x) grad_i W_ij V_j]^-1 and <grad rho>_i = L_i sum_j (rho_j - rho_i) grad_i W_ij V_j.

Pairs are visited once (a half list: j > i in row i) and each pair adds to both ends, except in a wall
ghost's row (ghosts are [0, first)): a ghost's own gradient is never used, so its row adds to its fluid
partners only.
Threads own contiguous row blocks and accumulate into their own buffer rows
(buf[c]), merged afterwards: no two threads write the same memory. The pass also
stores the kernel factor F_ij (grad_i W_ij = F_ij r_ij, symmetric in i, j) for
every listed pair, in a flat array (row after row, no padding); the force pass of the same
evaluation reuses it. Flat rather than in a table as wide as the longest row (51 slots for a mean of
20 in a developed wave): the passes stream 60 % fewer bytes of it, the gradient pass 6.3 -> 6.0 ms and the
force pass 4.8 -> 4.5 ms (paper-stokes at dx0 = 0.01 m, t = 3 s, 1 thread), and a developed wave's
memory per particle no longer follows its longest row.

Each row runs three loops: squared distances into pair_f[i], the kernel over that row
in place (engine.kernels.smoothing.kernel_f_row: a loop without gathers, which the
compiler vectorises, exp included), then the accumulation. Measured on paper-stokes
(29.6k particles, 1 thread) this cuts the pass by 40 % against calling exp pair by pair.

A listed pair beyond the support (in the Verlet skin) has F = 0 and adds exact zeros: the loops
do not branch on it. In a developed wave 5-10 % of the listed pairs lie in the skin, at random
places in each row, and the branch that skipped them cost more in mispredictions than the work it
saved (paper-stokes at dx0 = 0.01 m, t = 3 s, 33,040 particles, 1 thread: the gradient pass 6.6 ->
6.0 ms, the force pass 4.7 -> 4.4 ms, bit for bit the same). On the initial lattice, whose skin rings
are regular, the branch was cheaper (5.1 against 5.4 ms): the runs' state is the developed one.
"""

from numba import njit, prange

from engine.kernels.index import uid
from engine.kernels.smoothing import kernel_f_row

# Where the correction matrix is ill-conditioned (free surface, a handful of
# neighbours) its inverse amplifies noise: there we fall back to L = I. A full
# support gives det(M) = 1; at a flat free surface it is about 0.5.
DET_MIN = 0.25
N_GRAD_COMPONENTS = 5  # m00, m01, m11, gx, gz


@njit(parallel=True, cache=True)
def volumes(n, m, rho, vol):
    for i in prange(n):
        vol[i] = m[i] / rho[i]


@njit(cache=True, inline="always")
def _add_to_j(b, j, fi, dx, dz, drho):
    """A pair's share at its j end, fi = F V_i: the moment sums (the same sign as at i, r_ij (x) r_ij being
    even) and (rho_i - rho_j) F r_ji V_i = (rho_j - rho_i) F r_ij V_i."""
    b[0, j] -= fi * (dx * dx)
    b[1, j] -= fi * (dx * dz)
    b[2, j] -= fi * (dz * dz)
    b[3, j] += drho * fi * dx
    b[4, j] += drho * fi * dz


@njit(parallel=True, cache=True)
def _gradient_pairs(first, n, bounds, x, z, rho, vol, nbr, nnb, pair_off, h, kernel, buf, pair_f):
    for c in prange(bounds.size - 1):
        b = buf[c]
        for comp in range(N_GRAD_COMPONENTS):
            for i in range(n):
                b[comp, i] = 0.0
        for i in range(bounds[c], bounds[c + 1]):
            xi = x[i]
            zi = z[i]
            rhoi = rho[i]
            vi = vol[i]
            m00 = m01 = m11 = gx = gz = 0.0
            cnt = nnb[i]
            o = pair_off[i]
            f_row = pair_f[o:o + cnt]
            for k in range(cnt):
                j = uid(nbr[i, k])
                dx = xi - x[j]
                dz = zi - z[j]
                f_row[k] = dx * dx + dz * dz
            kernel_f_row(f_row, cnt, h, kernel)
            if i < first:
                # a wall ghost's row: only its fluid partners' sums (a ghost's own <grad rho> is not
                # computed; the force pass gives a ghost its partner's)
                for k in range(cnt):
                    f = f_row[k]
                    j = uid(nbr[i, k])
                    dx = xi - x[j]
                    dz = zi - z[j]
                    _add_to_j(b, j, f * vi, dx, dz, rho[j] - rhoi)
                continue
            for k in range(cnt):
                f = f_row[k]
                j = uid(nbr[i, k])
                dx = xi - x[j]
                dz = zi - z[j]
                qxx = dx * dx
                qxz = dx * dz
                qzz = dz * dz
                drho = rho[j] - rhoi
                fj = f * vol[j]
                fi = f * vi
                # (r_j - r_i) (x) grad_i W = -F r_ij (x) r_ij, the same for both ends
                m00 -= fj * qxx
                m01 -= fj * qxz
                m11 -= fj * qzz
                gx += drho * fj * dx
                gz += drho * fj * dz
                _add_to_j(b, j, fi, dx, dz, drho)
            b[0, i] += m00
            b[1, i] += m01
            b[2, i] += m11
            b[3, i] += gx
            b[4, i] += gz


@njit(parallel=True, cache=True)
def _gradient_finish(first, n, buf, gradx, gradz):
    nch = buf.shape[0]
    for i in prange(first, n):
        m00 = m01 = m11 = gx = gz = 0.0
        for c in range(nch):
            m00 += buf[c, 0, i]
            m01 += buf[c, 1, i]
            m11 += buf[c, 2, i]
            gx += buf[c, 3, i]
            gz += buf[c, 4, i]
        det = m00 * m11 - m01 * m01
        if det > DET_MIN:
            gradx[i] = (m11 * gx - m01 * gz) / det
            gradz[i] = (-m01 * gx + m00 * gz) / det
        else:
            gradx[i] = gx
            gradz[i] = gz


def density_gradient(first, n, bounds, x, z, rho, vol, nbr, nnb, pair_off, h, kernel, buf, pair_f, gradx, gradz):
    """<grad rho>^L of particles [first, n) from a half list over [0, n); fills pair_f, row i's pairs at
    pair_f[pair_off[i]:pair_off[i] + nnb[i]] (Simulation.layout_pairs)."""
    _gradient_pairs(first, n, bounds, x, z, rho, vol, nbr, nnb, pair_off, h, kernel, buf, pair_f)
    _gradient_finish(first, n, buf, gradx, gradz)
