"""Irregular seas as a linear superposition of components, and focused wave groups.

A sea is N linear components i with frequency f_i (Hz), omega_i = 2 pi f_i, wavenumber k_i from linear
dispersion omega_i^2 = g k_i tanh(k_i d) (engine.waves.stokes.wavenumber), amplitude a_i (m) and phase
phi_i (rad), travelling in +x:

    eta(x, t) = r sum_i a_i cos(theta_i),   theta_i = k_i x - omega_i t - phi_i

with r the start-up ramp factor (engine.waves.stokes.ramp, or a travelling front's,
engine.waves.theory.front_ramp), given to the *_r kernels as in engine.waves.theory.

Kinematics and pressure use Wheeler (1970) stretching, the usual choice for irregular kinematics above
z = 0: the linear profile is evaluated at the stretched level zs = (z - eta) d / (d + eta), which runs
from -d at the bed to 0 at the surface, so the linear surface conditions hold at z = eta itself
(w(eta) = d eta / dt, total pressure 0) and no component's exp(k z) grows above the still water level.
Above the surface the velocity is the surface value and the pressure is 0.

Spectra (one-sided, m^2/Hz): JONSWAP (Hasselmann et al. 1973) in Hs, Tp and the Bretschneider / ITTC
Pierson-Moskowitz form (JONSWAP's gamma = 1 shape), each normalised numerically so that
4 sqrt(m0) = Hs over the band [f_min, f_max] exactly (see :func:`jonswap`).

The compiled kernels take the components as float64 arrays (omega, k, amp, phase) and do no argument
checking: build the components with :func:`random_components`, :func:`focused_components` or
:func:`table_components`, which check them. Units: SI (m, s, Hz, rad/s, 1/m, Pa).
"""

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .stokes import G, MICHE_COEFFICIENT, _require_positive, ramp, wavenumber

COMPONENTS_MIN = 2
"""Fewest components of a sea: one component is a regular wave (engine.waves.stokes)."""

COMPONENTS_MAX = 2000
"""Most components of a sea, a cost cap: every zone particle sums all of them in every step. 2000 equal
bins over the default band repeat only after 800 Tp, longer than any tank record."""

F_MIN_FACTOR = 0.5
"""Default lower band edge f_min = 0.5 fp: S(0.5 fp) is 2e-7 of the peak's and the energy below it
2e-9 of m0 (PM and JONSWAP alike), so nothing is lost."""

F_MAX_FACTOR = 3.0
"""Default upper band edge f_max = 3 fp: keeps 99.0 % (gamma 3.3) / 98.5 % (PM) of the untruncated
m0 (the band is renormalised, so Hs holds), and the shortest component's wavelength at L_p / 9 in deep
water (L ~ 1 / f^2), which the particle spacing must still resolve."""

N_DEFAULT = 200
"""Default number of components: bins of 0.0125 fp over the default band, about six per peak width
(sigma fp = 0.07 fp), and a sea that repeats only after 1/df = 80 Tp."""

SIGMA_A = 0.07
SIGMA_B = 0.09
"""JONSWAP peak widths below (f <= fp) and above the peak (Hasselmann et al. 1973)."""

SPECTRA = ("jonswap", "pierson_moskowitz")
_SPECTRUM_NAMES = {"jonswap": "jonswap", "pierson_moskowitz": "pierson_moskowitz", "pm": "pierson_moskowitz",
                   "pierson-moskowitz": "pierson_moskowitz", "bretschneider": "pierson_moskowitz",
                   "ittc": "pierson_moskowitz"}

# composite Gauss-Legendre rule for the band integrals: 8 nodes per panel, exact for degree 15, at least
# _PANELS panels over the band, so the narrow JONSWAP peak (width 0.07 fp) spans many panels
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_PANELS = 512


# ---------------------------------------------------------------------------
# Spectra (plain Python, numpy)
# ---------------------------------------------------------------------------

def spectrum_name(spectrum):
    """The canonical name ('jonswap' or 'pierson_moskowitz') of a spectrum name or alias ('pm', 'ittc')."""
    key = str(spectrum).strip().lower()
    if key not in _SPECTRUM_NAMES:
        raise ValueError(f"spectrum: unknown spectrum {spectrum!r}; use one of {', '.join(SPECTRA)}")
    return _SPECTRUM_NAMES[key]


def frequency_band(tp, f_min=None, f_max=None):
    """(f_min, f_max) in Hz: the given edges, or F_MIN_FACTOR fp and F_MAX_FACTOR fp (fp = 1 / Tp)."""
    _require_positive(tp=tp)
    fp = 1.0 / float(tp)
    lo = F_MIN_FACTOR * fp if f_min is None else float(f_min)
    hi = F_MAX_FACTOR * fp if f_max is None else float(f_max)
    _require_positive(f_min=lo, f_max=hi)
    if not hi > lo:
        raise ValueError(f"f_max: the band needs f_max > f_min, got f_min = {lo} Hz, f_max = {hi} Hz")
    return lo, hi


def _shape(f, fp, gamma, sigma_a, sigma_b):
    """Unnormalised JONSWAP shape f^-5 exp(-5/4 (fp/f)^4) gamma^exp(-(f - fp)^2 / (2 sigma^2 fp^2)),
    0 at f <= 0; gamma = 1 is the Pierson-Moskowitz shape."""
    f = np.asarray(f, dtype=np.float64)
    out = np.zeros(f.shape)
    pos = f > 0.0
    fs = f[pos]
    out[pos] = fs ** -5 * np.exp(-1.25 * (fp / fs) ** 4)
    if gamma != 1.0:
        sigma = np.where(fs <= fp, sigma_a, sigma_b)
        out[pos] *= gamma ** np.exp(-((fs - fp) ** 2) / (2.0 * sigma * sigma * fp * fp))
    return out


def _integral(func, lo, hi, panels=_PANELS):
    """Integral of the vectorised func over [lo, hi] by composite 8-point Gauss-Legendre."""
    edges = np.linspace(lo, hi, panels + 1)
    mid = 0.5 * (edges[1:] + edges[:-1])
    half = 0.5 * (edges[1:] - edges[:-1])
    x = mid[:, None] + half[:, None] * _GL_X[None, :]
    return float(np.sum(func(x) * _GL_W[None, :] * half[:, None]))


def _check_gamma(gamma):
    g = float(gamma)
    if not (math.isfinite(g) and g >= 1.0):
        raise ValueError(f"gamma: the peak enhancement must be a finite number >= 1, got {gamma!r}")
    return g


def jonswap(f, hs, tp, gamma=3.3, f_min=None, f_max=None, sigma_a=SIGMA_A, sigma_b=SIGMA_B):
    """JONSWAP spectral density S(f) (m^2/Hz) at f (Hz) for significant wave height hs (m), peak period
    tp (s) and peak enhancement gamma (Hasselmann et al. 1973, in the Hs, Tp form of Goda 1988):

        S(f) = C f^-5 exp(-5/4 (fp/f)^4) gamma^exp(-(f - fp)^2 / (2 sigma^2 fp^2)),  fp = 1/Tp,

    sigma = sigma_a for f <= fp, sigma_b above. Normalisation: C is computed numerically (composite
    Gauss-Legendre, error ~1e-12) so that the integral of S over [f_min, f_max] (frequency_band's
    defaults 0.5 fp .. 3 fp) is Hs^2 / 16 exactly; over the full axis C is within 0.3 % of Goda's fit
    C = beta_J Hs^2 fp^4, beta_J = 0.0624 / (0.230 + 0.0336 gamma - 0.185 / (1.9 + gamma)), which is
    thereby not needed. S is the formula's value at every f > 0, also outside the band."""
    _require_positive(hs=hs, tp=tp)
    gamma = _check_gamma(gamma)
    _require_positive(sigma_a=sigma_a, sigma_b=sigma_b)
    lo, hi = frequency_band(tp, f_min, f_max)
    fp = 1.0 / float(tp)

    def shape(x):
        return _shape(x, fp, gamma, float(sigma_a), float(sigma_b))

    c = float(hs) ** 2 / 16.0 / _integral(shape, lo, hi)
    return c * shape(f)


def pierson_moskowitz(f, hs, tp, f_min=None, f_max=None):
    """Pierson-Moskowitz spectral density S(f) (m^2/Hz) in the Bretschneider / ITTC two-parameter form
    S(f) = (5/16) Hs^2 fp^4 f^-5 exp(-5/4 (fp/f)^4), fp = 1/Tp (JONSWAP with gamma = 1), whose integral
    over (0, inf) is Hs^2 / 16; rescaled, as :func:`jonswap`, so that its integral over [f_min, f_max]
    is Hs^2 / 16 exactly (by 1 / 0.985 over the default band)."""
    return jonswap(f, hs, tp, 1.0, f_min, f_max)


def spectral_density(spectrum, f, hs, tp, gamma=3.3, f_min=None, f_max=None):
    """S(f) (m^2/Hz) of the named spectrum ('jonswap' with gamma, or 'pierson_moskowitz')."""
    name = spectrum_name(spectrum)
    if name == "jonswap":
        return jonswap(f, hs, tp, gamma, f_min, f_max)
    return pierson_moskowitz(f, hs, tp, f_min, f_max)


# ---------------------------------------------------------------------------
# Components (plain Python)
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Components:
    """The components of a sea at depth d: freq (Hz), omega (rad/s), k (1/m), amp (m), phase (rad),
    read-only float64 arrays of equal length, and depth (m). kernel_args() gives the kernels'
    (omega, k, amp, phase)."""

    freq: np.ndarray
    omega: np.ndarray
    k: np.ndarray
    amp: np.ndarray
    phase: np.ndarray
    depth: float

    def kernel_args(self):
        """(omega, k, amp, phase): the arrays the compiled kernels take."""
        return self.omega, self.k, self.amp, self.phase

    @property
    def m0(self):
        """Zeroth moment sum a_i^2 / 2 (m^2) of the components."""
        return float(0.5 * np.sum(self.amp ** 2))


def _frozen(a):
    a = np.ascontiguousarray(a, dtype=np.float64).copy()
    a.setflags(write=False)  # one compiled specialisation for every sea, and no accidental edits
    return a


def check_component_count(n):
    """Raise ValueError unless the number of components n is an integer within
    [COMPONENTS_MIN, COMPONENTS_MAX]."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise ValueError(f"components: the number of components must be an integer, got {n!r}")
    if not COMPONENTS_MIN <= int(n) <= COMPONENTS_MAX:
        raise ValueError(f"components: {int(n)} components is outside [{COMPONENTS_MIN}, {COMPONENTS_MAX}]")
    return int(n)


def check_sea(hs, tp, depth, g=G):
    """Raise ValueError when a sea of significant wave height hs (m), peak period tp (s) at depth (m)
    breaks at its peak: Miche's limit Hs / L_p <= 0.142 tanh(k_p d), with k_p, L_p = 2 pi / k_p from
    linear dispersion at Tp. Returns Hs over that limiting height (< 1 when the sea is accepted)."""
    _require_positive(hs=hs, tp=tp, depth=depth)
    k = wavenumber(tp, depth, g)
    L = 2.0 * math.pi / k
    steep_max = MICHE_COEFFICIENT * math.tanh(k * float(depth))
    ratio = float(hs) / L / steep_max
    if ratio > 1.0:
        raise ValueError(
            f"hs: the sea breaks at its peak: Hs / L_p = {float(hs) / L:.4f} exceeds Miche's limit "
            f"0.142 tanh(k_p d) = {steep_max:.4f} (Hs_max = {steep_max * L:.4f} m at Tp = {float(tp)} s, "
            f"d = {float(depth)} m)")
    return ratio


def component_frequencies(tp, n=N_DEFAULT, f_min=None, f_max=None):
    """(f, edges): n equal frequency bins over [f_min, f_max] (Hz, frequency_band's defaults), f their
    centres and edges their n + 1 edges. Equal bins make the sea repeat (up to sign) after
    1/df = n / (f_max - f_min): keep records shorter than that."""
    n = check_component_count(n)
    lo, hi = frequency_band(tp, f_min, f_max)
    edges = np.linspace(lo, hi, n + 1)
    return 0.5 * (edges[1:] + edges[:-1]), edges


def _bin_energies(spectrum, tp, gamma, edges):
    """The integral of the spectrum's shape over each bin, by the composite Gauss-Legendre rule: the
    bins' shares of m0 (the normalisation of :func:`jonswap` cancels from them)."""
    name = spectrum_name(spectrum)
    gamma = _check_gamma(gamma) if name == "jonswap" else 1.0
    fp = 1.0 / float(tp)
    panels = max(1, -(-_PANELS // (edges.size - 1)))

    def shape(x):
        return _shape(x, fp, gamma, SIGMA_A, SIGMA_B)

    return np.array([_integral(shape, edges[i], edges[i + 1], panels) for i in range(edges.size - 1)])


def _wavenumbers(freq, depth, g):
    return np.array([wavenumber(1.0 / f, depth, g) for f in freq])


def _make(freq, amp, phase, depth, g):
    freq = np.asarray(freq, dtype=np.float64)
    return Components(freq=_frozen(freq), omega=_frozen(2.0 * math.pi * freq),
                      k=_frozen(_wavenumbers(freq, depth, g)), amp=_frozen(amp), phase=_frozen(phase),
                      depth=float(depth))


def random_components(hs, tp, depth, n=N_DEFAULT, seed=0, spectrum="jonswap", gamma=3.3, f_min=None,
                      f_max=None, g=G):
    """A random-phase sea of the named spectrum: n equal bins over [f_min, f_max]
    (:func:`component_frequencies`), a_i = sqrt(2 S_i df) with S_i the spectrum's mean over bin i, so
    that sum a_i^2 / 2 = Hs^2 / 16 exactly (the point value S(f_i) would miss m0 by O(df^2) at the
    peak), phases uniform in [0, 2 pi) from numpy.random.default_rng(seed): the same seed gives the same
    sea. hs (m), tp (s), depth (m); k_i from linear dispersion at the depth."""
    _require_positive(hs=hs, tp=tp, depth=depth)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: the seed must be a non-negative integer, got {seed!r}")
    freq, edges = component_frequencies(tp, n, f_min, f_max)
    e = _bin_energies(spectrum, tp, gamma, edges)
    amp = np.sqrt(2.0 * float(hs) ** 2 / 16.0 * e / e.sum())
    phase = np.random.default_rng(int(seed)).uniform(0.0, 2.0 * math.pi, freq.size)
    return _make(freq, amp, phase, depth, g)


def focused_components(crest, tp, depth, x_focus, t_focus, n=N_DEFAULT, spectrum="jonswap", gamma=3.3,
                       f_min=None, f_max=None, g=G):
    """A focused wave group whose crests all coincide at x_focus (m), t_focus (s): the NewWave shape
    (Tromans, Anaturk & Hagemeijer 1991) a_i = A S_i df / sum_j S_j df, so that sum a_i = A, the linear
    crest amplitude crest (m) at the focus, and phi_i = k_i x_f - omega_i t_f, so that theta_i = 0 there.
    Bins and S_i as :func:`random_components` (the spectrum's Hs cancels from the shape)."""
    _require_positive(crest=crest, tp=tp, depth=depth)
    xf, tf = float(x_focus), float(t_focus)
    if not (math.isfinite(xf) and math.isfinite(tf)):
        raise ValueError(f"x_focus, t_focus: the focus must be finite, got ({x_focus!r}, {t_focus!r})")
    freq, edges = component_frequencies(tp, n, f_min, f_max)
    e = _bin_energies(spectrum, tp, gamma, edges)
    amp = float(crest) * e / e.sum()
    omega = 2.0 * math.pi * freq
    k = _wavenumbers(freq, depth, g)
    return Components(freq=_frozen(freq), omega=_frozen(omega), k=_frozen(k), amp=_frozen(amp),
                      phase=_frozen(k * xf - omega * tf), depth=float(depth))


def table_components(freq, amp, phase, depth, g=G):
    """A sea from a user table: frequencies (Hz, > 0), amplitudes (m, >= 0) and phases (rad), equal
    lengths within [COMPONENTS_MIN, COMPONENTS_MAX]; k_i from linear dispersion at depth (m)."""
    _require_positive(depth=depth)
    f = np.asarray(freq, dtype=np.float64).ravel()
    a = np.asarray(amp, dtype=np.float64).ravel()
    p = np.asarray(phase, dtype=np.float64).ravel()
    if not (f.size == a.size == p.size):
        raise ValueError(f"components: frequency, amplitude and phase need equal lengths, got "
                         f"{f.size}, {a.size}, {p.size}")
    check_component_count(f.size)
    if not np.all(np.isfinite(f) & (f > 0.0)):
        raise ValueError("frequency: every component's frequency must be a positive finite number (Hz)")
    if not np.all(np.isfinite(a) & (a >= 0.0)):
        raise ValueError("amplitude: every component's amplitude must be a finite number >= 0 (m)")
    if not np.all(np.isfinite(p)):
        raise ValueError("phase: every component's phase must be finite (rad)")
    return _make(f, a, p, depth, g)


def sea_volume_flux(omega, k, amp, g=G):
    """A sea's mean (Stokes) volume flux M in m^2/s per metre of crest, the sum of its components':

        M = sum_i g a_i^2 / (2 c_i),   c_i = omega_i / k_i,

    each component's E_i / (rho c_i) with E_i = rho g a_i^2 / 2 (Longuet-Higgins & Stewart 1964; a regular
    wave's g H^2 / (8 c) for a_i = H / 2). At second order the cross terms of distinct components average to
    zero over a record much longer than 1 / (f_i - f_j), so the sum holds for the mean transport."""
    omega = np.asarray(omega, dtype=np.float64)
    k = np.asarray(k, dtype=np.float64)
    amp = np.asarray(amp, dtype=np.float64)
    return float(np.sum(g * amp ** 2 * k / (2.0 * omega)))


# ---------------------------------------------------------------------------
# Compiled kernels
# ---------------------------------------------------------------------------

@njit(cache=True)
def sea_eta_r(x, t, omega, k, amp, phase, r):
    """Free-surface elevation (m above still water) r sum_i a_i cos(k_i x - omega_i t - phi_i) at x (m),
    time t (s), ramp factor r."""
    s = 0.0
    for i in range(omega.shape[0]):
        s += amp[i] * math.cos(k[i] * x - omega[i] * t - phase[i])
    return s * r


@njit(cache=True)
def sea_eta_series(x, t_arr, omega, k, amp, phase, t_ramp):
    """Gauge time series: eta at fixed x (m) for each time of t_arr (s), ramped by ramp(t, t_ramp)."""
    out = np.empty(t_arr.shape[0], dtype=np.float64)
    for j in range(t_arr.shape[0]):
        out[j] = sea_eta_r(x, t_arr[j], omega, k, amp, phase, ramp(t_arr[j], t_ramp))
    return out


@njit(cache=True)
def sea_eta_array(x_arr, t, omega, k, amp, phase, r):
    """eta at each x of x_arr (m) at one time t (s), ramp factor r; a new float64 array."""
    out = np.empty(x_arr.shape[0], dtype=np.float64)
    for j in range(x_arr.shape[0]):
        out[j] = sea_eta_r(x_arr[j], t, omega, k, amp, phase, r)
    return out


@njit(cache=True, inline="always")
def wheeler_level(z, eta, depth):
    """Wheeler's stretched level zs = (z - eta) d / (d + eta) (m): -d at the bed, 0 at the surface;
    0 above the surface (the surface value is taken there)."""
    if z >= eta:
        return 0.0
    return (z - eta) * depth / (depth + eta)


@njit(cache=True)
def sea_depth_factors(k, depth):
    """(den1, q) = (1 - exp(-2 k_i d), exp(-2 k_i d)) per component: the factors of the profiles that
    depend on the depth alone, to compute once per sea for loops over many points."""
    n = k.shape[0]
    den1 = np.empty(n, dtype=np.float64)
    q = np.empty(n, dtype=np.float64)
    for i in range(n):
        den1[i] = -math.expm1(-2.0 * k[i] * depth)
        q[i] = math.exp(-2.0 * k[i] * depth)
    return den1, q


@njit(cache=True, inline="always")
def _exp_pair(kz, q):
    """(exp(k z), exp(-k (z + 2d))) = (a, q / a) with q = exp(-2kd); 0 for the second when a underflows
    (then q, smaller still, has too)."""
    a = math.exp(kz)
    return a, (q / a if a > 0.0 else 0.0)


@njit(cache=True)
def sea_velocity_at(x, z, t, omega, k, amp, phase, depth, r, den1, q):
    """Orbital velocity (u, w) in m/s at x, z (m, up from still water), time t (s), Wheeler-stretched:
    u = r sum_i a_i omega_i cosh k_i(zs + d) / sinh k_i d cos theta_i, w likewise with sinh and
    sin theta_i, zs = wheeler_level(z, eta, d); (den1, q) = sea_depth_factors(k, depth). The hyperbolic
    ratios are (a +- q/a) / den1 with a = exp(k zs) <= 1: no overflow at any kd."""
    if r == 0.0:
        return 0.0, 0.0
    zs = wheeler_level(z, sea_eta_r(x, t, omega, k, amp, phase, r), depth)
    u = 0.0
    w = 0.0
    for i in range(omega.shape[0]):
        th = k[i] * x - omega[i] * t - phase[i]
        a, b = _exp_pair(k[i] * zs, q[i])
        c = amp[i] * omega[i] / den1[i]
        u += c * (a + b) * math.cos(th)
        w += c * (a - b) * math.sin(th)
    return u * r, w * r


@njit(cache=True)
def sea_u_at(x, z, t, omega, k, amp, phase, depth, r, den1, q):
    """The horizontal velocity u of :func:`sea_velocity_at` alone (m/s): what the relaxation zones and
    open particles need, without the sines. Each cosine serves the surface (for the stretched level) and
    the velocity: every zone particle sums all the components every step (200 components: 14.6 us a point
    with the cosines taken twice, 5.4 us once, measured on one core)."""
    if r == 0.0:
        return 0.0
    n = omega.shape[0]
    cos_th = np.empty(n)
    s = 0.0
    for i in range(n):
        cos_th[i] = math.cos(k[i] * x - omega[i] * t - phase[i])
        s += amp[i] * cos_th[i]
    zs = wheeler_level(z, s * r, depth)
    u = 0.0
    for i in range(n):
        a, b = _exp_pair(k[i] * zs, q[i])
        u += amp[i] * omega[i] * (a + b) / den1[i] * cos_th[i]
    return u * r


@njit(cache=True)
def sea_velocity_r(x, z, t, omega, k, amp, phase, depth, r):
    """:func:`sea_velocity_at` with the depth factors computed here (one exp per component more)."""
    den1, q = sea_depth_factors(k, depth)
    return sea_velocity_at(x, z, t, omega, k, amp, phase, depth, r, den1, q)


@njit(cache=True)
def sea_velocity_linear_r(x, z, t, omega, k, amp, phase, depth, r):
    """The unstretched linear (u, w) (m/s): the same profiles evaluated at z itself, as written also
    above z = 0 (an extrapolation that grows as exp(k z) there; the reference the stretched field
    departs from at second order, not the boundary's)."""
    u = 0.0
    w = 0.0
    for i in range(omega.shape[0]):
        th = k[i] * x - omega[i] * t - phase[i]
        den = -math.expm1(-2.0 * k[i] * depth)
        a = math.exp(k[i] * z)
        b = math.exp(-k[i] * (z + 2.0 * depth))
        c = amp[i] * omega[i] / den
        u += c * (a + b) * math.cos(th)
        w += c * (a - b) * math.sin(th)
    return u * r, w * r


@njit(cache=True)
def sea_dynamic_pressure_r(x, z, t, omega, k, amp, phase, depth, r, rho, g):
    """Linear dynamic pressure (Pa) rho g r sum_i a_i cosh k_i(zs + d) / cosh k_i d cos theta_i at the
    Wheeler level zs of z (m); 0 above the surface. cosh k(zs+d)/cosh kd = (a + q/a) / (1 + q)."""
    eta = sea_eta_r(x, t, omega, k, amp, phase, r)
    if z > eta:
        return 0.0
    zs = wheeler_level(z, eta, depth)
    p = 0.0
    for i in range(omega.shape[0]):
        q = math.exp(-2.0 * k[i] * depth)
        a, b = _exp_pair(k[i] * zs, q)
        p += amp[i] * (a + b) / (1.0 + q) * math.cos(k[i] * x - omega[i] * t - phase[i])
    return rho * g * p * r


@njit(cache=True)
def sea_pressure_at(x, z, t, omega, k, amp, phase, depth, r, q, rho, g):
    """:func:`sea_pressure_r` with q = exp(-2 k_i d) given (sea_depth_factors) and each cosine taken once
    for the surface and the pressure: the open particles' pressure at the inflow, every step."""
    n = omega.shape[0]
    cos_th = np.empty(n)
    s = 0.0
    for i in range(n):
        cos_th[i] = math.cos(k[i] * x - omega[i] * t - phase[i])
        s += amp[i] * cos_th[i]
    eta = s * r
    if z > eta:
        return 0.0
    zs = wheeler_level(z, eta, depth)
    p = 0.0
    for i in range(n):
        a, b = _exp_pair(k[i] * zs, q[i])
        p += amp[i] * (a + b) / (1.0 + q[i]) * cos_th[i]
    return max(-rho * g * z + rho * g * p * r, 0.0)


@njit(cache=True)
def sea_pressure_r(x, z, t, omega, k, amp, phase, depth, r, rho, g):
    """Gauge pressure (Pa) at x, z (m), t: hydrostatic -rho g z plus :func:`sea_dynamic_pressure_r`;
    0 above the surface eta(x, t). With Wheeler stretching it is 0 at z = eta itself."""
    if z > sea_eta_r(x, t, omega, k, amp, phase, r):
        return 0.0
    return max(-rho * g * z + sea_dynamic_pressure_r(x, z, t, omega, k, amp, phase, depth, r, rho, g), 0.0)
