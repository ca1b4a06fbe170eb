"""Moving-least-squares reconstruction at a point from scattered particles.

`linear_mls_weights` gives the corrected-kernel coefficients of a first-order MLS
(basis 1, x, z) so that f(r0) = sum_j (b0 + b1 dx_j/h + b2 dz_j/h) W_j V_j f_j.
`quadratic_mls` reconstructs value and gradient with q = [1, x, z, x^2, xz, z^2]
(method.md section 4), falling back to linear and then Shepard when the moment
matrix is ill-conditioned (few neighbours, near the free surface).
`quadratic_mls2` does the same for two fields at one point: the moment matrix and
its elimination are shared, each field gets exactly what `quadratic_mls` gives it.
"""

import numpy as np
from numba import njit

from engine.kernels.smoothing import kernel_w

# Scale-free conditioning thresholds: coordinates are in units of h, weights
# normalised by the kernel sum, so a full support gives O(1) determinants.
_MIN_SUPPORT = 0.05  # sum W V below this: (almost) no fluid around the point
_LINEAR_DET_MIN = 1e-3
_QUAD_RCOND_MIN = 1e-7


@njit(cache=True)
def linear_mls_weights(x0, z0, nbrs, cnt, x, z, rho, m, h, kernel):
    a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    for k in range(cnt):
        j = nbrs[k]
        dx = (x[j] - x0) / h
        dz = (z[j] - z0) / h
        wv = kernel_w((x[j] - x0) ** 2 + (z[j] - z0) ** 2, h, kernel) * m[j] / rho[j]
        a00 += wv
        a01 += wv * dx
        a02 += wv * dz
        a11 += wv * dx * dx
        a12 += wv * dx * dz
        a22 += wv * dz * dz
    if a00 < _MIN_SUPPORT:
        return 0.0, 0.0, 0.0  # no fluid here: zero field
    # first column of the inverse of the symmetric 3x3 moment matrix (cofactors)
    c00 = a11 * a22 - a12 * a12
    c01 = -(a01 * a22 - a12 * a02)
    c02 = a01 * a12 - a11 * a02
    det = a00 * c00 + a01 * c01 + a02 * c02
    if abs(det) < _LINEAR_DET_MIN * a00 * a00 * a00:
        return 1.0 / a00, 0.0, 0.0  # Shepard fallback: too few or one-sided neighbours
    return c00 / det, c01 / det, c02 / det


@njit(cache=True)
def _solve_sym(a, b, n):
    """Gaussian elimination with partial pivoting on the leading n x n block of a, for the right-hand
    sides b[:n, k] (each column gets the same operations); returns (x, ok)."""
    mat = a[:n, :n].copy()
    rhs = b[:n].copy()
    nr = rhs.shape[1]
    scale = 0.0
    for i in range(n):
        scale = max(scale, abs(mat[i, i]))
    for col in range(n):
        piv = col
        for r in range(col + 1, n):
            if abs(mat[r, col]) > abs(mat[piv, col]):
                piv = r
        if abs(mat[piv, col]) < _QUAD_RCOND_MIN * scale:
            return rhs, False
        if piv != col:
            for c in range(n):
                mat[col, c], mat[piv, c] = mat[piv, c], mat[col, c]
            for k in range(nr):
                rhs[col, k], rhs[piv, k] = rhs[piv, k], rhs[col, k]
        for r in range(col + 1, n):
            f = mat[r, col] / mat[col, col]
            for c in range(col, n):
                mat[r, c] -= f * mat[col, c]
            for k in range(nr):
                rhs[r, k] -= f * rhs[col, k]
    for r in range(n - 1, -1, -1):
        for k in range(nr):
            s = rhs[r, k]
            for c in range(r + 1, n):
                s -= mat[r, c] * rhs[c, k]
            rhs[r, k] = s / mat[r, r]
    return rhs, True


@njit(cache=True)
def _quadratic_fit(x0, z0, nbrs, cnt, x, z, rho, m, f, g, nf, h, kernel):
    """The MLS of quadratic_mls for nf = 1 (f) or 2 (f and g) fields in one pass: (out, order) with
    out[k] = (value, d/dx, d/dz) of field k; order 2, 1 or 0 (Shepard), -1 none (out zero)."""
    a = np.zeros((6, 6))
    bv = np.zeros((6, nf))
    q = np.zeros(6)
    out = np.zeros((nf, 3))
    for k in range(cnt):
        j = nbrs[k]
        dx = (x[j] - x0) / h
        dz = (z[j] - z0) / h
        wv = kernel_w((x[j] - x0) ** 2 + (z[j] - z0) ** 2, h, kernel) * m[j] / rho[j]
        q[0] = 1.0
        q[1] = dx
        q[2] = dz
        q[3] = dx * dx
        q[4] = dx * dz
        q[5] = dz * dz
        for r in range(6):
            bv[r, 0] += wv * q[r] * f[j]
            if nf == 2:
                bv[r, 1] += wv * q[r] * g[j]
            for c in range(6):
                a[r, c] += wv * q[r] * q[c]
    if a[0, 0] < _MIN_SUPPORT:
        return out, -1
    # f^h(r) = q(r)^T A^-1 B F; at r0, q(r0) = e0 and dq/dx = e1 / h, dq/dz = e2 / h
    for order, nb in ((2, 6), (1, 3)):
        coef, ok = _solve_sym(a, bv, nb)
        if ok:
            for k in range(nf):
                out[k, 0] = coef[0, k]
                out[k, 1] = coef[1, k] / h
                out[k, 2] = coef[2, k] / h
            return out, order
    for k in range(nf):
        out[k, 0] = bv[0, k] / a[0, 0]
    return out, 0


@njit(cache=True)
def quadratic_mls(x0, z0, nbrs, cnt, x, z, rho, m, f, h, kernel):
    """(value, df/dx, df/dz, order used) of field f at (x0, z0); order 2, 1 or 0 (Shepard), -1 none."""
    out, order = _quadratic_fit(x0, z0, nbrs, cnt, x, z, rho, m, f, f, 1, h, kernel)
    return out[0, 0], out[0, 1], out[0, 2], order


@njit(cache=True)
def quadratic_mls2(x0, z0, nbrs, cnt, x, z, rho, m, f, g, h, kernel):
    """quadratic_mls of fields f and g at (x0, z0) in one pass:
    (f value, df/dx, df/dz, g value, dg/dx, dg/dz, order used)."""
    out, order = _quadratic_fit(x0, z0, nbrs, cnt, x, z, rho, m, f, g, 2, h, kernel)
    return out[0, 0], out[0, 1], out[0, 2], out[1, 0], out[1, 1], out[1, 2], order
