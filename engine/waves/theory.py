"""One interface to the wave theories for the boundary, the gauges' reference and the tests.

A wave is the tuple (height, period, depth, k, order, t_ramp, coeffs) that the compiled kernels take
splatted: order 1 = Airy, 2 = second-order Stokes (engine.waves.stokes, coeffs unused), STREAM = the
stream-function wave (engine.waves.stream, coeffs = [c, R, E_1..E_N, B_1..B_N], k its own wavenumber).
Every field is multiplied by the start-up ramp, as in engine.waves.stokes.
"""

import math

import numpy as np
from numba import njit

from . import stream
from .stokes import (G, STREAM_ORDER, eta, pressure, ramp, theory_order, u_depth_factors, u_velocity_at, velocity,
                     wavenumber)

STREAM = STREAM_ORDER
"""The order code of the stream-function theory (engine.waves.stream)."""

NO_COEFFS = np.zeros(1)
NO_COEFFS.setflags(write=False)  # read-only like stream.solve's coefficients: one compiled specialisation


def wave_model(height: float, period: float, depth: float, theory, g: float = G) -> tuple[float, int, np.ndarray]:
    """(k, order, coeffs) of a wave: the linear k and no coefficients for Airy and Stokes 2; the
    stream-function solution's k and coefficients for 'stream_function'."""
    order = theory_order(theory)
    if order == STREAM:
        k, coeffs = stream.solve(height, period, depth, g)
        return k, STREAM, coeffs
    return wavenumber(period, depth, g), order, NO_COEFFS


def wave_tuple(spec_wave, depth: float, g: float = G) -> tuple:
    """The splattable tuple of a case's wave (engine.case.WaveSpec) in water of depth d."""
    w = spec_wave
    k, order, coeffs = wave_model(w.height, w.period, depth, w.theory, g)
    return (w.height, w.period, depth, k, order, w.ramp_periods * w.period, coeffs)


@njit(cache=True)
def _n_modes(coeffs):
    return (coeffs.shape[0] - 2) // 2


@njit(cache=True)
def _stream_eta(theta, coeffs):
    n = _n_modes(coeffs)
    value = 0.0
    for p in range(1, n + 1):
        value += coeffs[1 + p] * math.cos(p * theta)
    return value


@njit(cache=True)
def _stream_uw(theta, z, depth, k, coeffs):
    """Unramped fixed-frame (u, w) of the stream-function wave; ratios in overflow-free form."""
    n = _n_modes(coeffs)
    y = z + depth
    u = 0.0
    w = 0.0
    for j in range(1, n + 1):
        jk = j * k
        e = math.exp(jk * z) / (1.0 + math.exp(-2.0 * jk * depth))
        q = math.exp(-2.0 * jk * y)
        bj = jk * coeffs[1 + n + j]
        u += bj * e * (1.0 + q) * math.cos(j * theta)
        w += bj * e * (1.0 - q) * math.sin(j * theta)
    return u, w


@njit(cache=True)
def wave_eta(x, t, height, period, depth, k, order, t_ramp, coeffs):
    """Free-surface elevation (m above still water) at x (m), time t (s)."""
    if order != STREAM:
        return eta(x, t, height, period, depth, k, order, t_ramp)
    theta = k * x - 2.0 * math.pi / period * t
    return _stream_eta(theta, coeffs) * ramp(t, t_ramp)


@njit(cache=True)
def wave_velocity(x, z, t, height, period, depth, k, order, t_ramp, coeffs):
    """Orbital velocity (u, w) in m/s at x, z (m, up from still water), time t."""
    if order != STREAM:
        return velocity(x, z, t, height, period, depth, k, order, t_ramp)
    r = ramp(t, t_ramp)
    u, w = _stream_uw(k * x - 2.0 * math.pi / period * t, z, depth, k, coeffs)
    return u * r, w * r


@njit(cache=True)
def wave_u(x, z, t, height, period, depth, k, order, t_ramp, coeffs):
    """The horizontal velocity alone (m/s): what the relaxation zones and open particles need."""
    r, den1, q = wave_u_factors(t, depth, k, order, t_ramp)
    return wave_u_at(x, z, t, height, period, depth, k, order, coeffs, r, den1, q)


@njit(cache=True, inline="always")
def wave_u_factors(t, depth, k, order, t_ramp):
    """(r, den1, q): what wave_u needs besides the point, for loops over many points at one time t: the
    ramp at t and, for Airy and Stokes, the depth factors (engine.waves.stokes.u_depth_factors). Taking
    them out of a zone's loop halved its cost (docs/performance.md, session 15)."""
    r = ramp(t, t_ramp)
    if order == STREAM:
        return r, 1.0, 0.0
    den1, q = u_depth_factors(k, depth)
    return r, den1, q


@njit(cache=True, inline="always")
def wave_u_at(x, z, t, height, period, depth, k, order, coeffs, r, den1, q):
    """wave_u at (x, z) with (r, den1, q) = wave_u_factors(t, depth, k, order, t_ramp)."""
    if r == 0.0:
        return 0.0
    if order != STREAM:
        return u_velocity_at(x, z, t, height, period, k, order, r, den1, q)
    u, _ = _stream_uw(k * x - 2.0 * math.pi / period * t, z, depth, k, coeffs)
    return u * r


@njit(cache=True)
def wave_pressure(x, z, t, height, period, depth, k, order, t_ramp, coeffs, rho, g):
    """Gauge pressure (Pa) at x, z, t: hydrostatic plus the ramped wave part; 0 above the surface."""
    if order != STREAM:
        return pressure(x, z, t, height, period, depth, k, order, t_ramp, rho, g)
    if z > wave_eta(x, t, height, period, depth, k, order, t_ramp, coeffs):
        return 0.0
    theta = k * x - 2.0 * math.pi / period * t
    u, w = _stream_uw(theta, z, depth, k, coeffs)
    c = coeffs[0]
    dyn = rho * (coeffs[1] - 0.5 * ((u - c) * (u - c) + w * w))
    return max(-rho * g * z + ramp(t, t_ramp) * dyn, 0.0)


@njit(cache=True)
def wave_eta_series(x, t_arr, height, period, depth, k, order, t_ramp, coeffs):
    """Gauge time series: eta at fixed x (m) for each time of t_arr (s)."""
    out = np.empty(t_arr.shape[0], dtype=np.float64)
    for i in range(t_arr.shape[0]):
        out[i] = wave_eta(x, t_arr[i], height, period, depth, k, order, t_ramp, coeffs)
    return out

