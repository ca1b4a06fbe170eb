"""Regular-wave theory for the wave tank: linear (Airy) and second-order Stokes.

Formulas follow method.md section 5 (Dean & Dalrymple): linear dispersion
omega^2 = g k tanh(k d), phase theta = k x - omega t with x = 0 at the inflow
open boundary, z measured upwards from the still water level (bed at z = -d).

    eta = (H/2) cos(theta)
          + (pi H^2 / (8 L)) cosh(kd) (2 + cosh 2kd) / sinh^3(kd) cos(2 theta)
    u   = (H/2) omega cosh k(z+d) / sinh kd cos(theta)
          + (3/4) (pi H / L)^2 c cosh 2k(z+d) / sinh^4 kd cos(2 theta)
    w   = (H/2) omega sinh k(z+d) / sinh kd sin(theta)
          + (3/4) (pi H / L)^2 c sinh 2k(z+d) / sinh^4 kd sin(2 theta)

Order 1 keeps only the first-order (Airy) terms.  All field values are
multiplied by a half-cosine start-up ramp.

The scalar kernels (``ramp``, ``eta``, ``velocity``) are ``numba.njit`` so the
SPH engine can call them inside its own compiled (prange) loops.  They do no
argument checking; validate a wave once with :func:`check_wave` before use.
Hyperbolic ratios are evaluated in exponential form, so the kernels neither
overflow in deep water (large kd) nor lose accuracy in shallow water.

Units: SI throughout (m, s, m/s, 1/m).
"""

import math

import numpy as np
from numba import njit

G = 9.81
"""Gravitational acceleration, m/s^2 (method.md section 1)."""

URSELL_LIMIT = 8.0 * math.pi ** 2 / 3.0
"""Upper Ursell number H L^2 / d^3 for second-order Stokes theory (~26.3)."""

MICHE_COEFFICIENT = 0.142
"""Miche's breaking limit: H / L <= 0.142 tanh(k d)."""

MCCOWAN_LIMIT = 0.78
"""McCowan's breaking limit: H / d <= 0.78."""


# ---------------------------------------------------------------------------
# Dispersion and derived linear quantities (plain Python, float64)
# ---------------------------------------------------------------------------

def _require_positive(**values):
    for name, value in values.items():
        v = float(value)
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")


def wavenumber(period, depth, g=G):
    """Wavenumber k (1/m) from linear dispersion omega^2 = g k tanh(k d).

    period in s, depth in m.  Newton iteration on y = k d starting from
    Eckart's (1952) approximation y0 / sqrt(tanh y0), y0 = omega^2 d / g,
    iterated until the relative change is below 1e-14 (the residual of the
    dispersion relation is then at round-off, well below 1e-12).
    """
    _require_positive(period=period, depth=depth, g=g)
    omega = 2.0 * math.pi / float(period)
    d = float(depth)
    y0 = omega * omega * d / g           # deep-water k0 * d
    y = y0 / math.sqrt(math.tanh(y0))    # Eckart's guess, within ~5 %
    for _ in range(100):
        th = math.tanh(y)
        sech2 = 1.0 / math.cosh(y) ** 2 if y < 350.0 else 0.0
        f = y * th - y0
        fp = th + y * sech2
        dy = f / fp
        y -= dy
        if abs(dy) <= 1e-14 * y:
            break
    else:  # pragma: no cover - Newton converges in a handful of steps
        raise RuntimeError("dispersion relation did not converge")
    return y / d


def wavelength(period, depth, g=G):
    """Wavelength L = 2 pi / k (m) from linear dispersion."""
    return 2.0 * math.pi / wavenumber(period, depth, g)


def phase_velocity(period, depth, g=G):
    """Phase speed c = L / T (m/s) from linear dispersion."""
    return wavelength(period, depth, g) / float(period)


def _n_factor(kd):
    """n = c_g / c = 1/2 (1 + 2kd / sinh 2kd)."""
    two_kd = 2.0 * kd
    ratio = two_kd / math.sinh(two_kd) if two_kd < 700.0 else 0.0
    return 0.5 * (1.0 + ratio)


def group_velocity(period, depth, g=G):
    """Linear group velocity c_g = n c (m/s), n = 1/2 (1 + 2kd / sinh 2kd)."""
    k = wavenumber(period, depth, g)
    c = 2.0 * math.pi / float(period) / k
    return _n_factor(k * float(depth)) * c


def deep_water_group_velocity(period, g=G):
    """Deep-water group velocity c_g0 = g T / (4 pi) (m/s)."""
    _require_positive(period=period)
    return g * float(period) / (4.0 * math.pi)


def shoaling_coefficient(period, depth, g=G):
    """Linear shoaling coefficient K_s = sqrt(c_g0 / c_g) (dimensionless).

    H(depth) = K_s H0, with H0 the deep-water height.
    """
    return math.sqrt(deep_water_group_velocity(period, g) / group_velocity(period, depth, g))


def deep_water_height(height, period, depth, g=G):
    """Deep-water equivalent height H0 = H / K_s (m) of a wave of height H at depth d."""
    _require_positive(height=height)
    return float(height) / shoaling_coefficient(period, depth, g)


def ursell(height, period, depth, g=G):
    """Ursell number U = H L^2 / d^3 (dimensionless), L from linear dispersion."""
    _require_positive(height=height, period=period, depth=depth)
    L = wavelength(period, depth, g)
    return float(height) * L * L / float(depth) ** 3


def miche_limit_height(period, depth, g=G):
    """Miche's breaking height H_max = 0.142 tanh(k d) L (m)."""
    k = wavenumber(period, depth, g)
    return MICHE_COEFFICIENT * math.tanh(k * float(depth)) * 2.0 * math.pi / k


def stokes_volume_flux(height, period, depth, g=G):
    """The second-order Stokes wave's mean volume flux g H^2 / (8 c) (m^2/s per metre of crest, in
    the wave's direction; the mass flux is rho times it, references.md)."""
    _require_positive(height=height)
    return g * float(height) ** 2 / (8.0 * phase_velocity(period, depth, g))


def mass_transport_velocity(height, period, depth, g=G):
    """Return-current velocity U_r = -g H^2 / (8 c d) (m/s) in a closed flume.

    It balances the second-order Stokes mass flux M = rho g H^2 / (8 c) per
    metre of crest (references.md); negative = against the wave direction.
    """
    return -stokes_volume_flux(height, period, depth, g) / float(depth)


STREAM_ORDER = 9
"""The order code of the stream-function theory (engine.waves.stream; kernels in engine.waves.theory)."""

_THEORY_ORDER = {"airy": 1, "linear": 1, "stokes1": 1, "1": 1,
                 "stokes2": 2, "stokes": 2, "stokes-2": 2, "stokes_2": 2, "2": 2,
                 "stream_function": STREAM_ORDER, "stream": STREAM_ORDER}


def theory_order(theory):
    """Map a theory name ('airy'/'linear', 'stokes2', 'stream_function') or an int (1, 2) to its order
    code (STREAM_ORDER for the stream-function theory)."""
    if isinstance(theory, (int, np.integer)) and not isinstance(theory, bool):
        key = str(int(theory))
    else:
        key = str(theory).strip().lower()
    if key not in _THEORY_ORDER:
        raise ValueError(f"unknown wave theory {theory!r}; use 'airy' (order 1), 'stokes2' (order 2) "
                         "or 'stream_function'")
    return _THEORY_ORDER[key]


def check_wave(height, period, depth, theory="stokes2", allow_outside_validity=False, g=G):
    """Check a regular wave against breaking and validity limits.

    The stream-function theory has no Ursell limit: its check is that its solution converges.

    Raises ValueError for non-positive inputs, for waves past McCowan's
    limit H/d > 0.78 or past Miche's limit H/L > 0.142 tanh(kd) (these break
    and are always refused), and, unless ``allow_outside_validity`` is True,
    for an Ursell number H L^2/d^3 above 8 pi^2 / 3 (~26.3), where the
    Stokes expansion (and a fortiori its linear truncation) is not valid.
    Returns a list of warning strings (empty when the wave is fine); with
    ``allow_outside_validity`` an Ursell exceedance becomes a warning.
    """
    _require_positive(height=height, period=period, depth=depth)
    order = theory_order(theory)
    H, T, d = float(height), float(period), float(depth)
    name = {1: "Airy (linear)", 2: "second-order Stokes"}.get(order, "stream-function")
    warnings = []
    if H / d > MCCOWAN_LIMIT:
        raise ValueError(
            f"wave breaks: H/d = {H / d:.4f} exceeds McCowan's limit {MCCOWAN_LIMIT} "
            f"(H = {H} m, d = {d} m)")
    k = wavenumber(T, d, g)
    L = 2.0 * math.pi / k
    steep_max = MICHE_COEFFICIENT * math.tanh(k * d)
    if H / L > steep_max:
        raise ValueError(
            f"wave breaks: steepness H/L = {H / L:.4f} exceeds Miche's limit "
            f"0.142 tanh(kd) = {steep_max:.4f} (H_max = {steep_max * L:.4f} m)")
    if order == STREAM_ORDER:
        # fully nonlinear up to breaking: the check is that Newton's method converged
        from .stream import solve

        solve(H, T, d, g)
        return warnings
    u = H * L * L / d ** 3
    if u > URSELL_LIMIT:
        msg = (f"Ursell number H L^2/d^3 = {u:.2f} exceeds {URSELL_LIMIT:.1f} (8 pi^2/3), "
               f"the validity limit of {name} theory; consider cnoidal/stream-function theory")
        if not allow_outside_validity:
            raise ValueError(msg + " (pass allow_outside_validity=True to run anyway)")
        warnings.append(msg)
    return warnings


# ---------------------------------------------------------------------------
# Compiled kernels
# ---------------------------------------------------------------------------

@njit(cache=True)
def ramp(t, t_ramp):
    """Half-cosine start-up ramp: 0 for t < 0, 0.5 (1 - cos(pi t / t_ramp)) while
    0 <= t < t_ramp, 1 afterwards.  t_ramp <= 0 means no ramp (always 1)."""
    if t_ramp <= 0.0:
        return 1.0
    if t < 0.0:
        return 0.0
    if t >= t_ramp:
        return 1.0
    return 0.5 * (1.0 - math.cos(math.pi * t / t_ramp))


@njit(cache=True)
def _eta2_factor(kd):
    """cosh(kd) (2 + cosh 2kd) / sinh^3(kd) in overflow-free form (-> 2 as kd -> inf)."""
    q = math.exp(-2.0 * kd)
    one_minus_q = -math.expm1(-2.0 * kd)
    return 2.0 * (1.0 + q) * (1.0 + 4.0 * q + q * q) / one_minus_q ** 3


@njit(cache=True)
def _first_order_ratios(k, z, depth):
    """(cosh k(z+d) / sinh kd, sinh k(z+d) / sinh kd), overflow-free."""
    den = -math.expm1(-2.0 * k * depth)
    a = math.exp(k * z)
    b = math.exp(-k * (z + 2.0 * depth))
    return (a + b) / den, (a - b) / den


@njit(cache=True)
def _second_order_ratios(k, z, depth):
    """(cosh 2k(z+d) / sinh^4 kd, sinh 2k(z+d) / sinh^4 kd), overflow-free."""
    den = (-math.expm1(-2.0 * k * depth)) ** 4
    a = math.exp(2.0 * k * (z - depth))
    b = math.exp(-2.0 * k * (z + 3.0 * depth))
    return 8.0 * (a + b) / den, 8.0 * (a - b) / den


@njit(cache=True)
def eta(x, t, height, period, depth, k, order, t_ramp):
    """Free-surface elevation (m above still water) at x (m), time t (s).

    k is the linear wavenumber (1/m, see :func:`wavenumber`); order 1 = Airy,
    order >= 2 = second-order Stokes; multiplied by ramp(t, t_ramp).
    """
    return eta_r(x, t, height, period, depth, k, order, ramp(t, t_ramp))


@njit(cache=True)
def eta_r(x, t, height, period, depth, k, order, r):
    """:func:`eta` with the ramp factor r given (a travelling front's, engine.waves.theory.front_ramp)."""
    omega = 2.0 * math.pi / period
    theta = k * x - omega * t
    value = 0.5 * height * math.cos(theta)
    if order >= 2:
        # pi H^2 / (8 L) = k H^2 / 16
        value += k * height * height / 16.0 * _eta2_factor(k * depth) * math.cos(2.0 * theta)
    return value * r


@njit(cache=True)
def velocity(x, z, t, height, period, depth, k, order, t_ramp):
    """Orbital velocity (u, w) in m/s at x (m), z (m, up from still water), time t (s).

    Formulas of method.md section 5, evaluated as written at any z (also above
    the still water level, where they are an extrapolation); multiplied by
    ramp(t, t_ramp).  order 1 = Airy, order >= 2 = second-order Stokes.
    """
    omega = 2.0 * math.pi / period
    theta = k * x - omega * t
    ch, sh = _first_order_ratios(k, z, depth)
    a1 = 0.5 * height * omega
    u = a1 * ch * math.cos(theta)
    w = a1 * sh * math.sin(theta)
    if order >= 2:
        # (3/4) (pi H / L)^2 c = (3/16) H^2 k omega
        a2 = 0.1875 * height * height * k * omega
        ch2, sh2 = _second_order_ratios(k, z, depth)
        u += a2 * ch2 * math.cos(2.0 * theta)
        w += a2 * sh2 * math.sin(2.0 * theta)
    r = ramp(t, t_ramp)
    return u * r, w * r


@njit(cache=True)
def u_velocity(x, z, t, height, period, depth, k, order, t_ramp):
    """The horizontal velocity u of :func:`velocity` alone (m/s): one exponential and one cosine of the
    point's position, and two of the depth alone (u_depth_factors), instead of the pair's ten
    transcendentals. The relaxation zones and open particles need only u, at every particle of the
    zones in every step; loops over many points take u_velocity_at with the depth factors and ramp given."""
    r = ramp(t, t_ramp)
    if r == 0.0:
        return 0.0
    den1, q = u_depth_factors(k, depth)
    return u_velocity_at(x, z, t, height, period, k, order, r, den1, q)


@njit(cache=True, inline="always")
def u_depth_factors(k, depth):
    """(1 - exp(-2kd), exp(-2kd)): the factors of u_velocity_at that depend on the depth alone."""
    return -math.expm1(-2.0 * k * depth), math.exp(-2.0 * k * depth)


@njit(cache=True, inline="always")
def u_velocity_at(x, z, t, height, period, k, order, r, den1, q):
    """u_velocity with its ramp r = ramp(t, t_ramp) and depth factors (den1, q) = u_depth_factors(k, d)
    given, for loops over many particles at one time: cosh k(z+d) / sinh kd = (a + q/a) / den1 with
    a = exp(kz)."""
    omega = 2.0 * math.pi / period
    c = math.cos(k * x - omega * t)
    a = math.exp(k * z)
    b = q / a  # exp(-k (z + 2d))
    u = 0.5 * height * omega * (a + b) / den1 * c
    if order >= 2:
        ch2 = 8.0 * (a * a + b * b) * q / (den1 * den1 * den1 * den1)
        u += 0.1875 * height * height * k * omega * ch2 * (2.0 * c * c - 1.0)
    return u * r


@njit(cache=True)
def pressure(x, z, t, height, period, depth, k, order, t_ramp, rho, g):
    """Pressure (Pa, gauge) at x, z (m, up from still water), time t: hydrostatic plus the wave's
    dynamic part, second-order Stokes (Dean & Dalrymple):
      P = -rho g z + rho g (H/2) cosh k(z+d)/cosh kd cos th
          + (3/4) rho g (pi H^2/L)/sinh 2kd [cosh 2k(z+d)/sinh^2 kd - 1/3] cos 2th
          - (1/4) rho g (pi H^2/L)/sinh 2kd [cosh 2k(z+d) - 1];
    the wave part multiplied by ramp(t, t_ramp); 0 above the theoretical surface eta(x, t)."""
    return pressure_r(x, z, t, height, period, depth, k, order, ramp(t, t_ramp), rho, g)


@njit(cache=True)
def pressure_r(x, z, t, height, period, depth, k, order, r, rho, g):
    """:func:`pressure` with the ramp factor r given."""
    if z > eta_r(x, t, height, period, depth, k, order, r):
        return 0.0
    omega = 2.0 * math.pi / period
    theta = k * x - omega * t
    # cosh k(z+d)/cosh kd, overflow-free
    ch = (math.exp(k * z) + math.exp(-k * (z + 2.0 * depth))) / (1.0 + math.exp(-2.0 * k * depth))
    p = -rho * g * z + r * rho * g * 0.5 * height * ch * math.cos(theta)
    if order >= 2:
        kd = k * depth
        a = rho * g * k * height * height / 2.0 / math.sinh(2.0 * kd)  # rho g (pi H^2 / L) / sinh 2kd
        c2 = math.cosh(2.0 * k * (z + depth))
        p += r * (0.75 * a * (c2 / math.sinh(kd) ** 2 - 1.0 / 3.0) * math.cos(2.0 * theta)
                  - 0.25 * a * (c2 - 1.0))
    return max(p, 0.0)


@njit(cache=True)
def eta_array(x_arr, t, height, period, depth, k, order, t_ramp):
    """eta at each x of x_arr (m) at one time t (s); returns a new float64 array."""
    out = np.empty(x_arr.shape[0], dtype=np.float64)
    for i in range(x_arr.shape[0]):
        out[i] = eta(x_arr[i], t, height, period, depth, k, order, t_ramp)
    return out


@njit(cache=True)
def eta_series(x, t_arr, height, period, depth, k, order, t_ramp):
    """Gauge time series: eta at fixed x (m) for each time of t_arr (s)."""
    out = np.empty(t_arr.shape[0], dtype=np.float64)
    for i in range(t_arr.shape[0]):
        out[i] = eta(x, t_arr[i], height, period, depth, k, order, t_ramp)
    return out


@njit(cache=True)
def velocity_arrays(x_arr, z_arr, t, height, period, depth, k, order, t_ramp):
    """(u, w) at points (x_arr[i], z_arr[i]) (m) at time t (s); new float64 arrays."""
    n = x_arr.shape[0]
    u = np.empty(n, dtype=np.float64)
    w = np.empty(n, dtype=np.float64)
    for i in range(n):
        ui, wi = velocity(x_arr[i], z_arr[i], t, height, period, depth, k, order, t_ramp)
        u[i] = ui
        w[i] = wi
    return u, w
