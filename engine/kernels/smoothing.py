"""Smoothing kernels W(r, h) in 2-D and their gradient factor.

`kernel_f` returns F with grad_i W_ij = F * (r_i - r_j); F <= 0.
Kernel ids: 0 Gaussian cut at 3h (the default), 1 Wendland C2 (support 2h).

`kernel_f_row` / `kernel_w_row` turn a row of squared distances into F or W in place,
for the pair passes. They give the same kernel as `kernel_f` / `kernel_w` but compute
the Gaussian's exponential with `exp_neg`, plain arithmetic that the compiler turns
into SIMD code (libm's exp is an opaque call: one at a time, and the caller's
registers are spilled around it). `exp_neg` is accurate to 1 ulp, as libm's exp is;
the two differ in the last bit for about one argument in ten.
"""

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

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


@intrinsic
def _bits_as_float64(typingctx, bits):
    """Reinterpret an int64 as the float64 with the same bits (no conversion)."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


# Cody-Waite split of ln 2 (fdlibm): k * _LN2_HI is exact for |k| < 2^11
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e+00


@njit(cache=True, inline="always")
def exp_neg(y):
    """exp(-y) for 0 <= y <= 700, to 1 ulp: exp(-y) = 2^-k exp(r), k = round(y / ln 2),
    r = k ln 2 - y in [-ln2/2, ln2/2], exp(r) by its Taylor series to r^13 (truncation
    error below 1e-17), 2^-k built from its exponent bits."""
    kf = math.floor(y * _INV_LN2 + 0.5)
    r = (kf * _LN2_HI - y) + kf * _LN2_LO
    p = 1.0 + r * (1.0 + r * (1.0 / 2.0 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (
        1.0 / 720.0 + r * (1.0 / 5040.0 + r * (1.0 / 40320.0 + r * (1.0 / 362880.0 + r * (
            1.0 / 3628800.0 + r * (1.0 / 39916800.0 + r * (1.0 / 479001600.0 + r * (1.0 / 6227020800.0)))))))))))))
    return p * _bits_as_float64((np.int64(1023) - np.int64(kf)) << 52)


@njit(cache=True, inline="always")
def kernel_f_row(r2, cnt, h, kernel):
    """r2[:cnt] (squared distances) -> F in place (grad_i W_ij = F r_ij); 0 beyond the support."""
    if kernel == GAUSSIAN:
        for k in range(cnt):  # kernel_f's expression, exp aside
            q2 = r2[k] / (h * h)
            e = exp_neg(min(q2, 9.0))
            r2[k] = -2.0 * e * _INV_PI / (h * h * h * h) if q2 < 9.0 else 0.0
    else:
        for k in range(cnt):
            r2[k] = kernel_f(r2[k], h, kernel)


@njit(cache=True, inline="always")
def kernel_w_row(r2, cnt, h, kernel):
    """r2[:cnt] (squared distances) -> W in place; 0 beyond the support."""
    if kernel == GAUSSIAN:
        for k in range(cnt):  # kernel_w's expression, exp aside
            q2 = r2[k] / (h * h)
            e = exp_neg(min(q2, 9.0))
            r2[k] = e * _INV_PI / (h * h) if q2 < 9.0 else 0.0
    else:
        for k in range(cnt):
            r2[k] = kernel_w(r2[k], h, kernel)
