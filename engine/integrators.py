"""Monaghan (1989) predictor-corrector, second order, one neighbour list per step.

predictor:  phi_{n+1/2} = phi_n + dt/2 F(phi_n)
corrector:  phi_{n+1}   = phi_n + dt   F(phi_{n+1/2})  (= 2 phi*_{n+1/2} - phi_n),
            r_{n+1} = r_n + dt (u_n + u_{n+1}) / 2.
Only fluid particles integrate the governing equations; open particles move with
their prescribed velocity; ghosts never move.
"""

from numba import njit, prange

from engine.kernels.forces import FLUID, OPEN


@njit(parallel=True, cache=True)
def save_state(first, n, x, z, u, w, rho, x0, z0, u0, w0, rho_0):
    for i in prange(first, n):
        x0[i] = x[i]
        z0[i] = z[i]
        u0[i] = u[i]
        w0[i] = w[i]
        rho_0[i] = rho[i]


@njit(parallel=True, cache=True)
def predictor(first, n, kind, x, z, u, w, rho, p, ax, az, drho, x0, z0, u0, w0, rho_0, dt, rho0, c0):
    half = 0.5 * dt
    c2 = c0 * c0
    for i in prange(first, n):
        if kind[i] == FLUID:
            x[i] = x0[i] + half * u0[i]
            z[i] = z0[i] + half * w0[i]
            u[i] = u0[i] + half * ax[i]
            w[i] = w0[i] + half * az[i]
            rho[i] = rho_0[i] + half * drho[i]
            p[i] = c2 * (rho[i] - rho0)
        elif kind[i] == OPEN:
            x[i] = x0[i] + half * u0[i]
            z[i] = z0[i] + half * w0[i]


@njit(parallel=True, cache=True)
def corrector(first, n, kind, x, z, u, w, rho, p, ax, az, drho, x0, z0, u0, w0, rho_0, dt, rho0, c0):
    c2 = c0 * c0
    for i in prange(first, n):
        if kind[i] == FLUID:
            un = u0[i] + dt * ax[i]
            wn = w0[i] + dt * az[i]
            x[i] = x0[i] + 0.5 * dt * (u0[i] + un)
            z[i] = z0[i] + 0.5 * dt * (w0[i] + wn)
            u[i] = un
            w[i] = wn
            rho[i] = rho_0[i] + dt * drho[i]
            p[i] = c2 * (rho[i] - rho0)
        elif kind[i] == OPEN:
            x[i] = x0[i] + dt * u0[i]
            z[i] = z0[i] + dt * w0[i]
