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
def predictor(first, n, kind, x, z, u, w, rho, p, ax, az, drho, x0, z0, u0, w0, rho_0, dt, rho0, c0):
    """Saves phi_n into x0, z0, u0, w0, rho_0 (every particle of [first, n)) and takes the half step, in
    one pass over the arrays (a separate copy pass before it cost 0.1-0.2 ms a step at 33k particles)."""
    half = 0.5 * dt
    c2 = c0 * c0
    for i in prange(first, n):
        xn = x[i]
        zn = z[i]
        un = u[i]
        wn = w[i]
        rn = rho[i]
        x0[i] = xn
        z0[i] = zn
        u0[i] = un
        w0[i] = wn
        rho_0[i] = rn
        if kind[i] == FLUID:
            x[i] = xn + half * un
            z[i] = zn + half * wn
            u[i] = un + half * ax[i]
            w[i] = wn + half * az[i]
            rho[i] = rn + half * drho[i]
            p[i] = c2 * (rho[i] - rho0)
        elif kind[i] == OPEN:
            x[i] = xn + half * un
            z[i] = zn + half * wn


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
