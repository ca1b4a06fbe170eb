"""Fully nonlinear regular waves: the stream-function theory of Rienecker & Fenton (1981).

In a frame moving with the wave (X = x - c t, Y up from the bed) the flow is steady, and

    psi(X, Y) = -c Y + sum_j B_j sinh(j k Y) / cosh(j k d) cos(j k X),   j = 1..N

satisfies Laplace's equation and the bed condition psi(X, 0) = 0. The unknowns k, c, Q, R, the surface
elevations eta_m at N + 1 points over half a wavelength (k X_m = m pi / N) and B_1..B_N are found by
Newton's method from: the surface is a streamline, psi(X_m, d + eta_m) = -Q; Bernoulli holds on it,
(u_m^2 + w_m^2) / 2 + g eta_m = R (u_m, w_m the moving-frame velocity); the mean of eta is zero (the
mean level is the still water level d); eta_0 - eta_N = H; and k c T = 2 pi. The mean flow in the
moving frame is -c, so the Eulerian mean current in the fixed frame is zero below the trough: Stokes'
first definition of the celerity, the one the second-order theory of engine.waves.stokes uses, so the
two differ only in what that theory truncates. The height is reached in a few steps for robustness.

In the fixed frame (theta = k x - omega t):

    eta = sum_n E_n cos(n theta)
    u   = sum_j j k B_j cosh(j k (z + d)) / cosh(j k d) cos(j theta)
    w   = sum_j j k B_j sinh(j k (z + d)) / cosh(j k d) sin(j theta)
    P   = -rho g z + rho (R - ((u - c)^2 + w^2) / 2)            (Bernoulli, steady in the moving frame)

`solve` returns these coefficients packed in one float64 array for the compiled kernels of
engine.waves.theory: [c, R, E_1..E_N, B_1..B_N]. Plain NumPy; cached per wave.
"""

import functools
import math

import numpy as np

from .stokes import G, wavenumber

N_MODES = 20  # Fourier modes: H/L up to ~0.1 converges to ~1e-10 of H (tests/test_stream.py)


@functools.lru_cache(maxsize=64)
def _solve_cached(height: float, period: float, depth: float, g: float, n: int) -> tuple:
    omega = 2.0 * math.pi / period
    k0 = wavenumber(period, depth, g)
    c0 = omega / k0
    m = np.arange(n + 1)
    j = np.arange(1, n + 1)
    kx = np.outer(m * math.pi / n, j)
    cs, sn = np.cos(kx), np.sin(kx)
    wts = np.ones(n + 1)
    wts[0] = wts[-1] = 0.5

    def residual(v, h_target):
        k, c, q, r = v[0], v[1], v[2], v[3]
        eta = v[4:5 + n]
        b = v[5 + n:]
        y = depth + eta
        # cosh(j k Y) / cosh(j k d) and sinh(...) / cosh(j k d) without overflow in deep water
        jk = j * k
        e = np.exp(np.outer(eta, jk)) / (1.0 + np.exp(-2.0 * jk * depth))
        qq = np.exp(-2.0 * np.outer(y, jk))
        ch, sh = e * (1.0 + qq), e * (1.0 - qq)
        psi = -c * y + (sh * cs) @ b
        um = -c + (ch * cs) @ (j * k * b)
        wm = (sh * sn) @ (j * k * b)
        return np.concatenate([psi + q, 0.5 * (um * um + wm * wm) + g * eta - r,
                               [(wts * eta).sum() / n, eta[0] - eta[-1] - h_target, k * c * period - 2.0 * math.pi]])

    a = 0.5 * height
    v = np.concatenate([[k0, c0, c0 * depth, 0.5 * c0 * c0], np.zeros(n + 1), np.zeros(n)])
    steps = max(2, int(math.ceil(8.0 * height * k0)))  # more steps for steeper waves
    with np.errstate(all="ignore"):  # a diverging iteration ends in the residual test below
        try:
            for s in range(1, steps + 1):
                h_s = height * s / steps
                if s == 1:  # the linear wave of the first step's height
                    v[4:5 + n] = 0.5 * h_s * np.cos(m * math.pi / n)
                    v[5 + n] = 0.5 * h_s * c0 / math.tanh(k0 * depth)
                for _ in range(40):
                    f = residual(v, h_s)
                    jac = np.empty((f.size, v.size))
                    for i in range(v.size):
                        dv = 1e-7 * max(1.0, abs(v[i]))
                        vp = v.copy()
                        vp[i] += dv
                        jac[:, i] = (residual(vp, h_s) - f) / dv
                    dvec = np.linalg.solve(jac, -f)
                    v = v + dvec
                    if not np.all(np.isfinite(v)) or np.abs(dvec).max() < 1e-14 * max(1.0, a):
                        break
            res = float(np.abs(residual(v, height)).max())
        except np.linalg.LinAlgError:
            res = math.inf
    if not (res < 1e-9 * max(1.0, g * height)):
        raise ValueError(f"the stream-function solution did not converge (residual {res:.2e}); "
                         "the wave is too close to breaking for this theory")
    k, c, r = float(v[0]), float(v[1]), float(v[3])
    eta = v[4:5 + n]
    th = np.arange(n + 1) * math.pi / n
    e = np.array([2.0 * (wts * eta * np.cos(p * th)).sum() / n for p in range(1, n + 1)])
    e[-1] *= 0.5  # the last cosine coefficient of a trapezoidal cosine series counts half
    coeffs = np.concatenate([[c, r], e, v[5 + n:]])
    coeffs.setflags(write=False)
    return k, coeffs, res


def solve(height: float, period: float, depth: float, g: float = G, n: int = N_MODES) -> tuple[float, np.ndarray]:
    """(k, coefficients) of the stream-function wave of height H (m), period T (s) in depth d (m).

    Raises ValueError when Newton's method does not reach the boundary conditions (a wave too near
    breaking); the returned array is read-only and shared between calls with the same wave."""
    k, coeffs, _ = _solve_cached(float(height), float(period), float(depth), float(g), int(n))
    return k, coeffs


def residual(height: float, period: float, depth: float, g: float = G, n: int = N_MODES) -> float:
    """Largest residual of the collocation equations at the solution (m^2/s or m^2/s^2)."""
    return _solve_cached(float(height), float(period), float(depth), float(g), int(n))[2]
