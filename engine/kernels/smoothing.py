"""Smoothing kernels W(r, h) in 2-D and their gradient factor.

`kernel_f` returns F with grad_i W_ij = F * (r_i - r_j); F <= 0.
Kernel ids: 0 Gaussian cut at 3h (the default), 1 Wendland C2 (support 2h).
"""

import math

from numba import njit

GAUSSIAN = 0
WENDLAND = 1
KERNEL_IDS = {"gaussian": GAUSSIAN, "wendland": WENDLAND}

_INV_PI = 1.0 / math.pi


def support_radius(kernel: int, h: float) -> float:
    return 3.0 * h if kernel == GAUSSIAN else 2.0 * h


@njit(cache=True, fastmath=False)
def kernel_w(r2, h, kernel):
    if kernel == GAUSSIAN:
        q2 = r2 / (h * h)
        if q2 >= 9.0:
            return 0.0
        return math.exp(-q2) * _INV_PI / (h * h)
    q = math.sqrt(r2) / h
    if q >= 2.0:
        return 0.0
    s = 1.0 - 0.5 * q
    return 7.0 / (4.0 * math.pi * h * h) * s * s * s * s * (2.0 * q + 1.0)


@njit(cache=True, fastmath=False)
def kernel_f(r2, h, kernel):
    if kernel == GAUSSIAN:
        q2 = r2 / (h * h)
        if q2 >= 9.0:
            return 0.0
        return -2.0 * math.exp(-q2) * _INV_PI / (h * h * h * h)
    q = math.sqrt(r2) / h
    if q >= 2.0:
        return 0.0
    s = 1.0 - 0.5 * q
    return -5.0 * 7.0 / (4.0 * math.pi * h * h) * s * s * s / (h * h)


@njit(cache=True, fastmath=False)
def kernel_wf(r2, h, kernel):
    """(W, F) together: the Gaussian shares its exponential."""
    if kernel == GAUSSIAN:
        q2 = r2 / (h * h)
        if q2 >= 9.0:
            return 0.0, 0.0
        w = math.exp(-q2) * _INV_PI / (h * h)
        return w, -2.0 * w / (h * h)
    return kernel_w(r2, h, kernel), kernel_f(r2, h, kernel)
