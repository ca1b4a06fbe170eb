"""Slow NumPy twins of the engine's njit kernels (the stumpy pattern).

Each twin restates method.md's formula directly: brute-force pair loops over
every particle (no neighbour list), dense linear algebra from numpy.linalg.
They are written for clarity, not speed, and are only called on a few dozen
to a few thousand particles by tests/test_kernels.py.
"""

from __future__ import annotations

import math

import numpy as np

GAUSSIAN, WENDLAND = 0, 1
FLUID, WALL, OPEN = 0, 1, 2


# ------------------------------------------------------------------ kernels

def support(kernel: int, h: float) -> float:
    return 3.0 * h if kernel == GAUSSIAN else 2.0 * h


def kernel_w(r, h, kernel):
    """W(r, h) in 2-D for an array of distances r."""
    r = np.asarray(r, dtype=np.float64)
    q = r / h
    if kernel == GAUSSIAN:
        return np.where(q < 3.0, np.exp(-q * q) / (math.pi * h * h), 0.0)
    s = np.clip(1.0 - 0.5 * q, 0.0, None)
    return np.where(q < 2.0, 7.0 / (4.0 * math.pi * h * h) * s**4 * (2.0 * q + 1.0), 0.0)


def kernel_dwdr(r, h, kernel):
    """dW/dr, written from the analytic derivative (independent of the engine's F form)."""
    r = np.asarray(r, dtype=np.float64)
    q = r / h
    if kernel == GAUSSIAN:
        return np.where(q < 3.0, -2.0 * q / h * np.exp(-q * q) / (math.pi * h * h), 0.0)
    s = np.clip(1.0 - 0.5 * q, 0.0, None)
    # d/dq [s^4 (2q + 1)] = -2 s^3 (2q + 1) + 2 s^4 = -5 q s^3
    return np.where(q < 2.0, 7.0 / (4.0 * math.pi * h * h) * (-5.0 * q * s**3) / h, 0.0)


def kernel_f(r, h, kernel):
    """F with grad_i W_ij = F (r_i - r_j), i.e. F = (dW/dr) / r."""
    r = np.asarray(r, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        f = kernel_dwdr(r, h, kernel) / r
    # the r -> 0 limits
    lim = -2.0 / (math.pi * h**4) if kernel == GAUSSIAN else -35.0 / (4.0 * math.pi * h**4)
    return np.where(r > 0, f, lim)


def kernel_sum(px, pz, x, z, vol, h, kernel):
    """Sum_j V_j W(|r - r_j|) at each point (px, pz)."""
    px, pz = np.atleast_1d(px), np.atleast_1d(pz)
    r = np.hypot(px[:, None] - x[None, :], pz[:, None] - z[None, :])
    return (kernel_w(r, h, kernel) * vol[None, :]).sum(axis=1)


# ------------------------------------------------------------ neighbours

def neighbours(qx, qz, x, z, rc, kind=None, skip_kind=None, exclude_self=False):
    """Sorted neighbour index lists within rc (strict <), brute force."""
    out = []
    for q in range(len(qx)):
        d2 = (x - qx[q]) ** 2 + (z - qz[q]) ** 2
        sel = d2 < rc * rc
        if kind is not None and skip_kind is not None:
            sel &= kind != skip_kind
        if exclude_self:
            sel[q] = False
        out.append(np.sort(np.flatnonzero(sel)))
    return out


# ------------------------------------------------- renormalised gradient

DET_MIN = 0.25  # same threshold as engine/kernels/density_gradient.py (a flat surface gives ~0.5)


def renorm_matrix(i, x, z, rho, m, h, kernel, skip=()):
    """M_i = sum_j (r_j - r_i) (x) grad_i W_ij V_j over all j != i (L_i = M_i^-1)."""
    j = np.array([k for k in range(len(x)) if k != i and k not in skip], dtype=np.int64)
    rij = np.stack([x[i] - x[j], z[i] - z[j]], axis=1)
    r = np.linalg.norm(rij, axis=1)
    grad = kernel_f(r, h, kernel)[:, None] * rij * (m[j] / rho[j])[:, None]
    return np.einsum("ka,kb->ab", -rij, grad), j, grad


def density_gradient(first, n, x, z, rho, m, h, kernel):
    """<grad rho>^L_i for i in [first, n); L = I where det M <= DET_MIN (free surface)."""
    out = np.zeros((len(x), 2))
    dets = np.zeros(len(x))
    for i in range(first, n):
        M, j, grad = renorm_matrix(i, x, z, rho, m, h, kernel)
        g = ((rho[j] - rho[i])[:, None] * grad).sum(axis=0)
        det = np.linalg.det(M)
        dets[i] = det
        out[i] = np.linalg.solve(M, g) if det > DET_MIN else g
    return out[:, 0], out[:, 1], dets


# ------------------------------------------------------------------- MLS

def _moments(x0, z0, nb, x, z, rho, m, h, kernel, order):
    dx = (x[nb] - x0) / h
    dz = (z[nb] - z0) / h
    wv = kernel_w(np.hypot(x[nb] - x0, z[nb] - z0), h, kernel) * m[nb] / rho[nb]
    cols = [np.ones_like(dx), dx, dz]
    if order == 2:
        cols += [dx * dx, dx * dz, dz * dz]
    q = np.stack(cols, axis=1)
    return q, wv, (q * wv[:, None]).T @ q


def linear_mls_weights(x0, z0, nb, x, z, rho, m, h, kernel):
    """(b0, b1, b2): f(r0) = sum_j (b0 + b1 dx_j/h + b2 dz_j/h) W_j V_j f_j  (first column of A^-1)."""
    q, wv, a = _moments(x0, z0, nb, x, z, rho, m, h, kernel, 1)
    if a[0, 0] < 0.05:
        return 0.0, 0.0, 0.0
    if abs(np.linalg.det(a)) < 1e-3 * a[0, 0] ** 3:
        return 1.0 / a[0, 0], 0.0, 0.0
    b = np.linalg.solve(a, np.array([1.0, 0.0, 0.0]))
    return float(b[0]), float(b[1]), float(b[2])


def mls(x0, z0, nb, x, z, rho, m, f, h, kernel, order):
    """(value, df/dx, df/dz) of the MLS fit of `order` (1 or 2) at (x0, z0): q(r0)^T A^-1 B F."""
    q, wv, a = _moments(x0, z0, nb, x, z, rho, m, h, kernel, order)
    coef = np.linalg.solve(a, (q * (wv * f[nb])[:, None]).sum(axis=0))
    return float(coef[0]), float(coef[1] / h), float(coef[2] / h)


# ------------------------------------------------------------------ ghosts

def update_ghosts(ng, xm, zm, nx, nz, x, z, u, w, rho, p, m, h, kernel, rho0, c0, gravity):
    """(p, rho, u, w) of ghosts [0, ng) from linear-MLS values at their mirror points (free slip),
    each held within the range of the fitted particles' values."""
    pg, rg, ug, wg = (np.zeros(ng) for _ in range(4))
    rc = support(kernel, h)
    mobile = np.arange(ng, len(x))
    for g in range(ng):
        nb = mobile[np.hypot(x[mobile] - xm[g], z[mobile] - zm[g]) < rc]
        b0, b1, b2 = linear_mls_weights(xm[g], zm[g], nb, x, z, rho, m, h, kernel)
        wv = kernel_w(np.hypot(x[nb] - xm[g], z[nb] - zm[g]), h, kernel) * m[nb] / rho[nb]
        c = (b0 + b1 * (x[nb] - xm[g]) / h + b2 * (z[nb] - zm[g]) / h) * wv
        pm, um, wm = c @ p[nb], c @ u[nb], c @ w[nb]
        if wv.sum() >= 0.05:  # bounded: within the range of the values it is fitted to
            f = nb[wv > 0]
            pm, um, wm = (float(np.clip(v, a[f].min(), a[f].max())) for v, a in ((pm, p), (um, u), (wm, w)))
        rhom = rho0 + pm / c0**2
        pg[g] = pm + rhom * (-gravity) * (z[g] - zm[g])  # P_g = P_m + rho_m g.(r_g - r_m), g = (0, -gravity)
        rg[g] = rho0 + pg[g] / c0**2
        un = um * nx[g] + wm * nz[g]
        ug[g] = um - 2.0 * un * nx[g]
        wg[g] = wm - 2.0 * un * nz[g]
    return pg, rg, ug, wg


# ------------------------------------------------------------ fluid rates

def fluid_rates(first, n, x, z, u, w, rho, p, m, kind, gradx, gradz, h, kernel, c0, rho0, alpha, delta, gravity):
    """(ax, az, drho) of method.md section 2, pair by pair over all j within the support.

    du/dt = -(1/rho_i) sum (P_j + P_i) grad W V_j + alpha h c0 (rho0/rho_i) sum pi_ij grad W V_j + g
    drho/dt = -rho_i sum (u_j - u_i).grad W V_j + delta h c0 sum psi_ij.grad W V_j,
    psi_ij = 2 (rho_j - rho_i)(r_j - r_i)/|r_j - r_i|^2 - (<grad rho>_i + <grad rho>_j),
    with <grad rho>_j := <grad rho>_i for ghost neighbours.
    """
    N = len(x)
    ax, az, dr = np.zeros(N), np.zeros(N), np.zeros(N)
    rc = support(kernel, h)
    for i in range(first, n):
        if kind[i] != FLUID:
            continue
        ri = np.array([x[i], z[i]])
        vi = np.array([u[i], w[i]])
        gi = np.array([gradx[i], gradz[i]])
        acc = np.zeros(2)
        visc = np.zeros(2)
        cont = 0.0
        diff = 0.0
        for j in range(N):
            if j == i:
                continue
            rj = np.array([x[j], z[j]])
            rji = rj - ri
            r = float(np.linalg.norm(rji))
            if r >= rc:
                continue
            gradW = float(kernel_f(r, h, kernel)) * (ri - rj)
            Vj = m[j] / rho[j]
            vj = np.array([u[j], w[j]])
            acc += -(p[j] + p[i]) * gradW * Vj
            pi_ij = (vj - vi) @ rji / (r * r + 0.01 * h * h)
            visc += pi_ij * gradW * Vj
            cont += (vj - vi) @ gradW * Vj
            gj = gi if kind[j] == WALL else np.array([gradx[j], gradz[j]])
            psi = 2.0 * (rho[j] - rho[i]) * rji / (r * r) - (gi + gj)
            diff += psi @ gradW * Vj
        a = acc / rho[i] + alpha * h * c0 * (rho0 / rho[i]) * visc + np.array([0.0, -gravity])
        ax[i], az[i] = a
        dr[i] = -rho[i] * cont + delta * h * c0 * diff
    return ax, az, dr
