"""One interface to the wave theories for the boundary, the gauges' reference and the tests.

A wave is the tuple (height, period, depth, k, order, t_ramp, coeffs) that the compiled kernels take
splatted: order 1 = Airy, 2 = second-order Stokes (engine.waves.stokes, coeffs unused), STREAM = the
stream-function wave (engine.waves.stream, coeffs = [c, R, E_1..E_N, B_1..B_N], k its own wavenumber),
IRREGULAR = a sea of N linear components (engine.waves.irregular, Wheeler-stretched; coeffs =
pack_sea(components), height and period Hs and Tp, k the peak's linear wavenumber).
Every field is multiplied by the start-up ramp, as in engine.waves.stokes.
The boundary's kernels (engine.boundary.relaxation, open_zone) inline these; numba's on-disk cache checks
only the file of the function it compiled, so a change of the dispatch here reaches them only with a change
of their files or a cleared cache.
"""

import math

import numpy as np
from numba import njit

from . import irregular, stream
from .irregular import sea_eta_r, sea_pressure_at, sea_u_at, sea_velocity_at
from .stokes import (G, STREAM_ORDER, eta, eta_r, pressure_r, ramp, stokes_volume_flux, theory_order,
                     u_depth_factors, u_velocity_at, velocity, wavenumber)

STREAM = STREAM_ORDER
"""The order code of the stream-function theory (engine.waves.stream)."""

IRREGULAR = 10
"""The order code of an irregular sea (engine.waves.irregular): coeffs = pack_sea(components)."""

NO_COEFFS = np.zeros(1)
NO_COEFFS.setflags(write=False)  # read-only like stream.solve's coefficients: one compiled specialisation


# `theory: auto` takes the lowest order whose wave stays this close to the stream function's (the fully
# nonlinear solution of the same H, T, d): the surface over a wavelength within AUTO_SURFACE_TOL of H (half
# the 2 % MAE_a a validated wave is held to, so the theory's own error spends at most half of it), the
# celerity within AUTO_CELERITY_TOL (so that over four wavelengths its phase falls behind by at most 1 % of
# a period, half the 2 % MAE_p).
AUTO_SURFACE_TOL = 0.01
AUTO_CELERITY_TOL = 0.0025
AUTO_CANDIDATES = ("airy", "stokes2")


def _truncated_eta(theta: np.ndarray, height: float, depth: float, k: float, order: int) -> np.ndarray:
    """Airy's (order 1) or second-order Stokes' (order 2) surface at phase theta (Dean & Dalrymple)."""
    out = 0.5 * height * np.cos(theta)
    if order == 2:
        L = 2.0 * math.pi / k
        kd = k * depth
        out = out + math.pi * height ** 2 / (8.0 * L) * math.cosh(kd) * (2.0 + math.cosh(2.0 * kd)) \
            / math.sinh(kd) ** 3 * np.cos(2.0 * theta)
    return out


def choose_theory(height: float, period: float, depth: float, g: float = G) -> dict:
    """What `wave.theory: auto` runs for (H, T, d): {"theory", "reason", "surface_error", "celerity_error"}
    of the theory chosen (errors against the stream function, as fractions of H and of its celerity).

    The candidates are Airy, then second-order Stokes, each only inside its validity (Ursell number);
    the stream function itself when neither holds the tolerances."""
    from .stokes import check_wave

    k_sf, coeffs = stream.solve(height, period, depth, g)
    n = (coeffs.shape[0] - 2) // 2
    theta = np.linspace(0.0, 2.0 * math.pi, 721)
    eta_sf = sum(coeffs[1 + p] * np.cos(p * theta) for p in range(1, n + 1))
    c_sf = float(coeffs[0])
    k_lin = wavenumber(period, depth, g)
    c_lin = 2.0 * math.pi / period / k_lin
    tried = []
    for name in AUTO_CANDIDATES:
        order = theory_order(name)
        try:
            check_wave(height, period, depth, name, False, g)
        except ValueError:
            tried.append(f"{name}: outside its validity (Ursell number)")
            continue
        surface = float(np.max(np.abs(_truncated_eta(theta, height, depth, k_lin, order) - eta_sf)) / height)
        celerity = abs(c_lin - c_sf) / c_sf
        if surface <= AUTO_SURFACE_TOL and celerity <= AUTO_CELERITY_TOL:
            return {"theory": name, "surface_error": surface, "celerity_error": celerity,
                    "reason": f"{name} is within {AUTO_SURFACE_TOL:.2%} of H in surface ({surface:.2%}) and "
                              f"{AUTO_CELERITY_TOL:.2%} in celerity ({celerity:.2%}) of the stream function"
                              + (f"; {'; '.join(tried)}" if tried else "")}
        tried.append(f"{name}: surface {surface:.2%} of H, celerity {celerity:.2%}")
    return {"theory": "stream_function", "surface_error": 0.0, "celerity_error": 0.0,
            "reason": f"stream_function: no lower order within {AUTO_SURFACE_TOL:.2%} of H in surface and {AUTO_CELERITY_TOL:.2%} "
                      f"in celerity ({'; '.join(tried)})"}


def resolve_theory(theory: str, height: float, period: float, depth: float, g: float = G) -> str:
    """The theory a wave runs with: `theory` itself, or choose_theory's for 'auto'."""
    return choose_theory(height, period, depth, g)["theory"] if theory == "auto" else theory


def wave_model(height: float, period: float, depth: float, theory, g: float = G) -> tuple[float, int, np.ndarray]:
    """(k, order, coeffs) of a wave: the linear k and no coefficients for Airy and Stokes 2; the
    stream-function solution's k and coefficients for 'stream_function'; 'auto' as choose_theory picks."""
    if theory == "auto":
        theory = resolve_theory(theory, height, period, depth, g)
    order = theory_order(theory)
    if order == STREAM:
        k, coeffs = stream.solve(height, period, depth, g)
        return k, STREAM, coeffs
    return wavenumber(period, depth, g), order, NO_COEFFS


def sea_components(spec_wave, depth: float, g: float = G) -> irregular.Components:
    """The components of an irregular wave (engine.case.WaveSpec with theory irregular) at depth d (m)."""
    w = spec_wave
    if w.spectrum == "table":
        return irregular.table_components([c.frequency for c in w.table], [c.amplitude for c in w.table],
                                          [c.phase for c in w.table], depth, g)
    if w.spectrum == "focused":
        return irregular.focused_components(w.crest, w.tp, depth, w.focus_x, w.focus_t, w.components, "jonswap",
                                            w.gamma, w.f_min, w.f_max, g)
    return irregular.random_components(w.hs, w.tp, depth, w.components, w.seed, w.spectrum, w.gamma, w.f_min,
                                       w.f_max, g)


def pack_sea(comp: irregular.Components) -> np.ndarray:
    """The coeffs of an IRREGULAR wave, one read-only float64 array [N, omega(N), k(N), amp(N), phase(N),
    den1(N), q(N)]: the components and their depth factors (irregular.sea_depth_factors), computed once."""
    den1, q = irregular.sea_depth_factors(comp.k, comp.depth)
    out = np.concatenate(([float(comp.omega.size)], comp.omega, comp.k, comp.amp, comp.phase, den1, q))
    out.setflags(write=False)
    return out


def unpack_sea(coeffs: np.ndarray) -> tuple:
    """(omega, k, amp, phase) of pack_sea's array: the arrays irregular's kernels take (kernel_args)."""
    n = int(coeffs[0])
    return tuple(coeffs[1 + j * n: 1 + (j + 1) * n] for j in range(4))


def wave_tuple(spec_wave, depth: float, g: float = G) -> tuple:
    """The splattable tuple of a case's wave (engine.case.WaveSpec) in water of depth d."""
    w = spec_wave
    if w.theory == "irregular":
        coeffs = pack_sea(sea_components(w, depth, g))
        return (w.height, w.period, depth, wavenumber(w.period, depth, g), IRREGULAR, w.ramp_periods * w.period,
                coeffs)
    k, order, coeffs = wave_model(w.height, w.period, depth, w.theory, g)
    return (w.height, w.period, depth, k, order, w.ramp_periods * w.period, coeffs)


def volume_flux(wave: tuple, g: float = G) -> float:
    """The wave's mean (Stokes) volume flux in m^2/s per metre of crest: g H^2 / (8 c) of a regular wave
    (engine.waves.stokes.stokes_volume_flux), the sum over a sea's components (irregular.sea_volume_flux)."""
    height, period, depth, _, order, _, coeffs = wave
    if order == IRREGULAR:
        omega, k, amp, _ = unpack_sea(coeffs)
        return irregular.sea_volume_flux(omega, k, amp, g)
    return stokes_volume_flux(height, period, depth, g)


@njit(cache=True, inline="always")
def _sea(coeffs):
    """The views (omega, k, amp, phase, den1, q) of pack_sea's array."""
    n = int(coeffs[0])
    return (coeffs[1:1 + n], coeffs[1 + n:1 + 2 * n], coeffs[1 + 2 * n:1 + 3 * n], coeffs[1 + 3 * n:1 + 4 * n],
            coeffs[1 + 4 * n:1 + 5 * n], coeffs[1 + 5 * n:1 + 6 * n])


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
    return wave_eta_r(x, t, height, period, depth, k, order, ramp(t, t_ramp), coeffs)


@njit(cache=True)
def wave_eta_r(x, t, height, period, depth, k, order, r, coeffs):
    """:func:`wave_eta` with the ramp factor r given (:func:`front_ramp`)."""
    if order == IRREGULAR:
        om, kk, amp, ph, _, _ = _sea(coeffs)
        return sea_eta_r(x, t, om, kk, amp, ph, r)
    if order != STREAM:
        return eta_r(x, t, height, period, depth, k, order, r)
    theta = k * x - 2.0 * math.pi / period * t
    return _stream_eta(theta, coeffs) * r


@njit(cache=True, inline="always")
def front_ramp(x, t, t_ramp, x0, inv_c):
    """The ramp of a wave train that starts at x0 at t = 0 and whose front travels at 1 / inv_c (the group
    velocity): ramp(t - (x - x0) inv_c, t_ramp) beyond x0, the plain ramp before it (inv_c = 0: everywhere).

    The absorbing side of a tank takes its target through it: with the plain ramp R2 and the outflow
    prescribe the wave before it arrives, and send that wave back into the tank as a reflection."""
    return ramp(t - max(x - x0, 0.0) * inv_c, t_ramp)


@njit(cache=True)
def wave_velocity(x, z, t, height, period, depth, k, order, t_ramp, coeffs):
    """Orbital velocity (u, w) in m/s at x, z (m, up from still water), time t."""
    if order == IRREGULAR:
        om, kk, amp, ph, den1, q = _sea(coeffs)
        return sea_velocity_at(x, z, t, om, kk, amp, ph, depth, ramp(t, t_ramp), den1, q)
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
    them out of a zone's loop halved its cost (measured on the relaxation zones)."""
    r = ramp(t, t_ramp)
    if order == STREAM or order == IRREGULAR:  # a sea's depth factors are packed in its coeffs
        return r, 1.0, 0.0
    den1, q = u_depth_factors(k, depth)
    return r, den1, q


@njit(cache=True, inline="always")
def wave_u_at(x, z, t, height, period, depth, k, order, coeffs, r, den1, q):
    """wave_u at (x, z) with (r, den1, q) = wave_u_factors(t, depth, k, order, t_ramp)."""
    if r == 0.0:
        return 0.0
    if order == IRREGULAR:
        om, kk, amp, ph, den1c, qc = _sea(coeffs)
        return sea_u_at(x, z, t, om, kk, amp, ph, depth, r, den1c, qc)
    if order != STREAM:
        return u_velocity_at(x, z, t, height, period, k, order, r, den1, q)
    u, _ = _stream_uw(k * x - 2.0 * math.pi / period * t, z, depth, k, coeffs)
    return u * r


@njit(cache=True)
def wave_pressure(x, z, t, height, period, depth, k, order, t_ramp, coeffs, rho, g):
    """Gauge pressure (Pa) at x, z, t: hydrostatic plus the ramped wave part; 0 above the surface."""
    return wave_pressure_r(x, z, t, height, period, depth, k, order, ramp(t, t_ramp), coeffs, rho, g)


@njit(cache=True)
def wave_pressure_r(x, z, t, height, period, depth, k, order, r, coeffs, rho, g):
    """:func:`wave_pressure` with the ramp factor r given (:func:`front_ramp`)."""
    if order == IRREGULAR:
        om, kk, amp, ph, _, q = _sea(coeffs)
        return sea_pressure_at(x, z, t, om, kk, amp, ph, depth, r, q, rho, g)
    if order != STREAM:
        return pressure_r(x, z, t, height, period, depth, k, order, r, rho, g)
    if z > wave_eta_r(x, t, height, period, depth, k, order, r, coeffs):
        return 0.0
    theta = k * x - 2.0 * math.pi / period * t
    u, w = _stream_uw(theta, z, depth, k, coeffs)
    c = coeffs[0]
    dyn = rho * (coeffs[1] - 0.5 * ((u - c) * (u - c) + w * w))
    return max(-rho * g * z + r * dyn, 0.0)


@njit(cache=True)
def wave_eta_series(x, t_arr, height, period, depth, k, order, t_ramp, coeffs):
    """Gauge time series: eta at fixed x (m) for each time of t_arr (s)."""
    out = np.empty(t_arr.shape[0], dtype=np.float64)
    for i in range(t_arr.shape[0]):
        out[i] = wave_eta(x, t_arr[i], height, period, depth, k, order, t_ramp, coeffs)
    return out

