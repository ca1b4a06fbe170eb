"""Validation metrics: extrema matching errors, wave heights, reflection analysis,
grid convergence and shoaling / run-up reference values.

References: method.md section 6 (the paper's eqs. 23-24) and references.md
(Goda & Suzuki 1976, Mansard & Funke 1980, Roache's GCI with Celik et al.
2008 for unequal refinement ratios, Hunt 1959 run-up, linear shoaling).

Units: SI (s, m, 1/m).  Time series are 1-D float arrays sampled at times
``t`` (s, increasing, not necessarily uniform).  ``window`` is an optional
(t_start, t_end) pair in s; extrema, crossings and fits are restricted to it.
"""

import math

import numpy as np

from engine import waves

# ---------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------


def _require_positive(**values):
    for name, value in values.items():
        v = float(value)
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")


def _as_series(t, eta):
    t = np.asarray(t, dtype=np.float64)
    eta = np.asarray(eta, dtype=np.float64)
    if t.ndim != 1 or eta.shape != t.shape:
        raise ValueError(f"t and eta must be 1-D arrays of equal length, got {t.shape} and {eta.shape}")
    return t, eta


def _window_mask(t, window):
    if window is None:
        return np.ones(t.shape, dtype=bool)
    t0, t1 = float(window[0]), float(window[1])
    if not t1 > t0:
        raise ValueError(f"window must be (t_start, t_end) with t_end > t_start, got {window!r}")
    return (t >= t0) & (t <= t1)


def _parabolic_vertex(t0, t1, t2, y0, y1, y2):
    """Vertex (t, y) of the parabola through three points (any spacing).

    Falls back to the middle sample when the points are collinear or the
    vertex would lie outside [t0, t2].
    """
    h1 = t1 - t0
    h2 = t2 - t1
    if h1 <= 0.0 or h2 <= 0.0:
        return t1, y1
    c = ((y2 - y1) / h2 + (y0 - y1) / h1) / (h1 + h2)
    if c == 0.0:
        return t1, y1
    b = (y2 - y1) / h2 - c * h2
    tau = -b / (2.0 * c)
    if tau < -h1 or tau > h2:
        return t1, y1
    return t1 + tau, y1 - b * b / (4.0 * c)


# ---------------------------------------------------------------------------
# Extrema and wave heights
# ---------------------------------------------------------------------------


def find_extrema(t, eta, level=None, threshold=None):
    """Crests and troughs of a sampled surface-elevation series.

    The series is split into crest phases (above the mean ``level``) and
    trough phases (below it) at its zero crossings of the mean; each complete
    phase contributes exactly one extremum: its largest (crest) or smallest
    (trough) sample, refined by a 3-point parabola through that sample and its
    neighbours (time and value).  Noise near a crossing is ignored with a
    hysteresis band: the phase changes only once the signal has gone past
    ``level +- threshold``.  The phases before the first and after the last
    crossing are incomplete and dropped.

    Parameters: t (s), eta (m); level defaults to the series mean; threshold
    (m) defaults to 0.1 x the standard deviation about ``level``.
    Returns (t_ext, eta_ext, kind) arrays; kind is +1 for a crest, -1 for a
    trough, alternating.
    """
    t, eta = _as_series(t, eta)
    empty = (np.empty(0), np.empty(0), np.empty(0, dtype=np.int64))
    if t.size < 3:
        return empty
    lev = float(np.mean(eta)) if level is None else float(level)
    y = eta - lev
    thr = 0.1 * float(np.std(y)) if threshold is None else float(threshold)
    if thr <= 0.0:
        thr = np.finfo(float).tiny
    # Hysteresis state: +1 once above +thr, -1 once below -thr.
    state = np.zeros(y.size, dtype=np.int64)
    state[y > thr] = 1
    state[y < -thr] = -1
    idx = np.flatnonzero(state)
    if idx.size == 0:
        return empty
    held = state[idx]  # state at the samples that set it
    switches = idx[1:][held[1:] != held[:-1]]  # first sample of each new phase
    if switches.size < 2:
        return empty
    # A phase that starts at switch s_i runs until switch s_{i+1}; extend its
    # search back to the zero crossing preceding s_i (samples between the
    # crossing and the threshold belong to the phase too).
    t_ext, e_ext, kinds = [], [], []
    n = y.size
    for a, b in zip(switches[:-1], switches[1:]):
        sign = state[a]
        lo = a
        while lo > 0 and y[lo - 1] * sign > 0.0:
            lo -= 1
        seg = y[lo:b] * sign
        j = lo + int(np.argmax(seg))
        if 0 < j < n - 1:
            tv, ev = _parabolic_vertex(t[j - 1], t[j], t[j + 1], eta[j - 1], eta[j], eta[j + 1])
        else:
            tv, ev = t[j], eta[j]
        t_ext.append(tv)
        e_ext.append(ev)
        kinds.append(sign)
    return np.array(t_ext), np.array(e_ext), np.array(kinds, dtype=np.int64)


def _extrema_in_window(t, eta, window):
    t, eta = _as_series(t, eta)
    mask = _window_mask(t, window)
    if not np.any(mask):
        raise ValueError("analysis window contains no samples")
    level = float(np.mean(eta[mask]))
    te, ee, kk = find_extrema(t, eta, level=level,
                              threshold=0.1 * float(np.std(eta[mask] - level)))
    if window is not None:
        keep = (te >= float(window[0])) & (te <= float(window[1]))
        te, ee, kk = te[keep], ee[keep], kk[keep]
    return te, ee, kk


def wave_height(t, eta, window=None):
    """Mean individual wave height (m) by zero-up-crossing analysis.

    Each wave is a crest followed by the next trough (one zero-up-crossing
    period); its height is crest minus trough elevation, using the refined
    extrema of :func:`find_extrema` about the window's mean level.  Returns
    the mean over the complete waves inside the window, or nan if there is
    none.
    """
    te, ee, kk = _extrema_in_window(t, eta, window)
    heights = [ee[i] - ee[i + 1] for i in range(len(kk) - 1) if kk[i] == 1 and kk[i + 1] == -1]
    if not heights:
        return float("nan")
    return float(np.mean(heights))


def match_extrema(t, eta_sph, eta_ref, period, window=None):
    """The crests and troughs of both series (same times t, s) inside the window, matched one to one.

    Each reference extremum is paired with the nearest SPH extremum of the same kind closer than T/2
    (pairs are taken greedily by increasing time distance, so no SPH extremum is used twice); unmatched
    extrema are dropped. Returns dict(t_ref, eta_ref, t_sph, eta_sph, kind) of the pairs in the order
    they were matched (kind +1 for a crest, -1 for a trough) and n_ref, n_sph, the extrema of each
    series in the window.
    A phase lag beyond T/2 cannot be detected (it aliases onto the neighbouring crest).
    """
    t = np.asarray(t, dtype=np.float64)
    _require_positive(period=period)
    ts, es, ks = _extrema_in_window(t, eta_sph, window)
    tr, er, kr = _extrema_in_window(t, eta_ref, window)
    T = float(period)
    candidates = []
    for i in range(tr.size):
        for j in range(ts.size):
            if kr[i] == ks[j]:
                dist = abs(tr[i] - ts[j])
                if dist < 0.5 * T:
                    candidates.append((dist, i, j))
    candidates.sort()
    used_ref, used_sph, pairs = set(), set(), []
    for dist, i, j in candidates:
        if i in used_ref or j in used_sph:
            continue
        used_ref.add(i)
        used_sph.add(j)
        pairs.append((i, j))
    i_idx = np.array([p[0] for p in pairs], dtype=np.int64)
    j_idx = np.array([p[1] for p in pairs], dtype=np.int64)
    return {"t_ref": tr[i_idx], "eta_ref": er[i_idx], "t_sph": ts[j_idx], "eta_sph": es[j_idx],
            "kind": kr[i_idx], "n_ref": int(tr.size), "n_sph": int(ts.size)}


def mae(t, eta_sph, eta_ref, height, period, window=None):
    """Amplitude and phase errors of the paper's eqs. 23-24 (method.md section 6).

    Crests and troughs of both series inside the window are matched one to one (`match_extrema`).
    Then

        mae_a = mean |eta_ref - eta_sph| / (H/2),   mae_p = mean |t_ref - t_sph| / T

    returned as fractions (not percent) with n_extrema = number of pairs
    (values None when there is none).  n_ref and n_sph count the extrema of
    each series in the window.
    """
    _require_positive(height=height, period=period)
    m = match_extrema(t, eta_sph, eta_ref, period, window)
    result = {"mae_a": None, "mae_p": None, "n_extrema": int(m["kind"].size),
              "n_ref": m["n_ref"], "n_sph": m["n_sph"]}
    if m["kind"].size:
        amp = 0.5 * float(height)
        result["mae_a"] = float(np.mean(np.abs(m["eta_ref"] - m["eta_sph"])) / amp)
        result["mae_p"] = float(np.mean(np.abs(m["t_ref"] - m["t_sph"])) / float(period))
    return result


def extrema_errors(t, eta_sph, eta_ref, height, period, window=None):
    """MAE_a and MAE_p split into crests and troughs, with their signs (method.md section 6's pairs).

    For "crests" and "troughs": n, the mean signed amplitude error (eta_sph - eta_ref) / (H/2)
    (+ = above the reference: a crest too high, a trough too shallow), the mean |error| / (H/2), the
    mean signed time error (t_sph - t_ref) / T (+ = late) and the mean |time error| / T; fractions, None
    for a kind without pairs. "all" has the same keys over every pair (its abs keys are mae_a and mae_p).
    """
    _require_positive(height=height, period=period)
    m = match_extrema(t, eta_sph, eta_ref, period, window)
    amp, T = 0.5 * float(height), float(period)
    da = (m["eta_sph"] - m["eta_ref"]) / amp
    dt = (m["t_sph"] - m["t_ref"]) / T
    out = {}
    for name, sel in (("crests", m["kind"] == 1), ("troughs", m["kind"] == -1),
                      ("all", np.ones(m["kind"].size, dtype=bool))):
        n = int(sel.sum())
        out[name] = {"n": n,
                     "amplitude": float(da[sel].mean()) if n else None,
                     "amplitude_abs": float(np.abs(da[sel]).mean()) if n else None,
                     "time": float(dt[sel].mean()) if n else None,
                     "time_abs": float(np.abs(dt[sel]).mean()) if n else None}
    return out


# ---------------------------------------------------------------------------
# Harmonic analysis and reflection
# ---------------------------------------------------------------------------


def harmonic_amplitudes(t, eta, period, window=None):
    """Least-squares (A, B) of eta ~ c0 + A cos wt + B sin wt + A2 cos 2wt + B2 sin 2wt.

    w = 2 pi / period; t in s, eta in m, A and B in m.  The mean and the
    second harmonic are fitted alongside so they do not leak into (A, B);
    use a window spanning whole periods of the steady wave.
    """
    t, eta = _as_series(t, eta)
    _require_positive(period=period)
    mask = _window_mask(t, window)
    tt, yy = t[mask], eta[mask]
    if tt.size < 5:
        raise ValueError("harmonic fit needs at least 5 samples in the window")
    w = 2.0 * math.pi / float(period)
    M = np.column_stack([np.ones_like(tt), np.cos(w * tt), np.sin(w * tt),
                         np.cos(2 * w * tt), np.sin(2 * w * tt)])
    coef, *_ = np.linalg.lstsq(M, yy, rcond=None)
    return float(coef[1]), float(coef[2])


def goda_suzuki(t, eta1, eta2, dl, k, period, window=None):
    """Incident and reflected amplitudes from two gauges (Goda & Suzuki 1976).

    Gauge 2 lies dl (m) beyond gauge 1 in the incident wave direction; k is
    the wavenumber (1/m) at the wave period (s).  Uses the first-harmonic
    (A, B) of each record (:func:`harmonic_amplitudes`) and the formulas of
    references.md.  Valid for 0.05 <= dl/L <= 0.45 (ValueError otherwise).
    Returns dict(a_incident, a_reflected (m), kr = a_reflected / a_incident).
    """
    _require_positive(dl=dl, k=k)
    L = 2.0 * math.pi / float(k)
    ratio = float(dl) / L
    if not 0.05 <= ratio <= 0.45:
        raise ValueError(f"Goda-Suzuki gauge spacing dl/L = {ratio:.3f} outside 0.05..0.45")
    A1, B1 = harmonic_amplitudes(t, eta1, period, window)
    A2, B2 = harmonic_amplitudes(t, eta2, period, window)
    kd = float(k) * float(dl)
    s, c = math.sin(kd), math.cos(kd)
    den = 2.0 * abs(s)
    a_i = math.hypot(A2 - A1 * c - B1 * s, B2 + A1 * s - B1 * c) / den
    a_r = math.hypot(A2 - A1 * c + B1 * s, B2 - A1 * s - B1 * c) / den
    return {"a_incident": a_i, "a_reflected": a_r, "kr": a_r / a_i if a_i > 0 else float("nan")}


def mansard_funke(t, etas, xs, k, period, window=None):
    """Incident and reflected amplitudes from three (or more) gauges by least squares
    (Mansard & Funke 1980).

    etas: records (m) at positions xs (m, increasing in the incident
    direction); k wavenumber (1/m); period (s).  Each record's first harmonic
    gives a complex amplitude Z_n = A_n - i B_n; the model
    Z_n = Z_I exp(-i k x_n) + Z_R exp(+i k x_n) is solved in the least-squares
    sense, a_incident = |Z_I|, a_reflected = |Z_R|.  Raises ValueError when a
    spacing to the first gauge is within 0.05 L of a multiple of L/2 (the
    system degenerates there).  Returns dict(a_incident, a_reflected, kr).
    """
    _require_positive(k=k)
    xs = np.asarray(xs, dtype=np.float64)
    if len(etas) != xs.size or xs.size < 3:
        raise ValueError("mansard_funke needs at least three records and as many positions")
    L = 2.0 * math.pi / float(k)
    for n in range(1, xs.size):
        x1n = abs(xs[n] - xs[0]) / (0.5 * L)
        if abs(x1n - round(x1n)) < 0.1:
            raise ValueError(
                f"Mansard-Funke: spacing X1{n + 1} = {abs(xs[n] - xs[0]):.4f} m is within 0.05 L "
                f"of a multiple of L/2 (L = {L:.4f} m)")
    z_i, z_r = wave_components(t, etas, xs, k, period, window)
    a_i, a_r = float(abs(z_i)), float(abs(z_r))
    return {"a_incident": a_i, "a_reflected": a_r, "kr": a_r / a_i if a_i > 0 else float("nan")}


def wave_components(t, etas, xs, k, period, window=None):
    """Complex first-harmonic amplitudes (Z_I, Z_R) of the incident and the reflected wave at x = xs[0].

    The model of :func:`mansard_funke`: each record's first harmonic Z_n = A_n - i B_n
    (:func:`harmonic_amplitudes`), Z_n = Z_I exp(-i k (x_n - x_0)) + Z_R exp(+i k (x_n - x_0)), so that
    eta = Re[Z e^{i w t}]; solved by least squares, exactly for two gauges (then |Z_I|, |Z_R| are
    Goda-Suzuki's a_incident, a_reflected). No spacing check: the callers make theirs.
    """
    _require_positive(k=k)
    xs = np.asarray(xs, dtype=np.float64)
    if len(etas) != xs.size or xs.size < 2:
        raise ValueError("wave_components needs at least two records and as many positions")
    Z = np.empty(xs.size, dtype=np.complex128)
    for n, e in enumerate(etas):
        A, B = harmonic_amplitudes(t, e, period, window)
        Z[n] = A - 1j * B
    x = xs - xs[0]
    M = np.column_stack([np.exp(-1j * float(k) * x), np.exp(1j * float(k) * x)])
    sol, *_ = np.linalg.lstsq(M, Z, rcond=None)
    return complex(sol[0]), complex(sol[1])


def standing_wave_factor(z_incident, z_reflected, phase):
    """|Z_I e^{-i phase} + Z_R e^{+i phase}| / |Z_I|: the first-harmonic height of an incident and a
    reflected wave together, over the incident wave's, a travel phase (rad; k x on a flat bottom, the
    integral of k dx over varying depth) away from where Z_I and Z_R are given. Linear shoaling scales
    both waves alike, so it cancels from the ratio."""
    zi = complex(z_incident)
    if zi == 0:
        raise ValueError("standing_wave_factor needs a nonzero incident amplitude")
    return float(abs(zi * np.exp(-1j * phase) + complex(z_reflected) * np.exp(1j * phase)) / abs(zi))


# ---------------------------------------------------------------------------
# Grid convergence
# ---------------------------------------------------------------------------


def _celik_order(lnq, r21, r32, p0, tol, max_iter):
    """Solve p ln r21 = ln(eps32/eps21) + ln((r21^p - 1)/(r32^p - 1)) for p > 0.

    First Celik's plain fixed-point iteration from p0; it only converges
    where the map contracts, and with strongly unequal ratios its slope is
    near or below -1 (it oscillates and diverges), so then the same equation
    is solved by bisection on a bracket found by scanning 0 < p <= 50.
    Returns (p, method) or (None, reason).
    """
    ln21 = math.log(r21)

    def g(p):
        return (lnq + math.log((r21 ** p - 1.0) / (r32 ** p - 1.0))) / ln21

    p = p0
    if p > 0.0:
        for _ in range(max_iter):
            try:
                p_new = g(p)
            except (ValueError, ZeroDivisionError, OverflowError):
                break
            if abs(p_new - p) <= tol * max(1.0, abs(p)):
                if p_new > 0.0:
                    return p_new, "fixed-point iteration"
                break
            p = p_new
            if not 0.0 < p < 1e3:
                break

    def residual(p):
        return p - g(p)

    grid = np.concatenate([np.linspace(1e-3, 1.0, 200), np.linspace(1.0, 50.0, 981)[1:]])
    vals = [residual(float(x)) for x in grid]
    for i in range(len(grid) - 1):
        if vals[i] == 0.0:
            return float(grid[i]), "bisection"
        if vals[i] * vals[i + 1] < 0.0:
            lo, hi, flo = float(grid[i]), float(grid[i + 1]), vals[i]
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                fm = residual(mid)
                if fm == 0.0 or hi - lo <= tol * max(1.0, mid):
                    break
                if fm * flo < 0.0:
                    hi = mid
                else:
                    lo, flo = mid, fm
            return 0.5 * (lo + hi), "bisection (fixed-point iteration did not converge)"
    return None, "no root"


def gci(h, f, fs=1.25, tol=1e-12, max_iter=500):
    """Observed order, Richardson extrapolation and grid convergence index.

    h: three grid sizes (any order, sorted here so h1 < h2 < h3), f: the
    results on them.  With eps21 = f2 - f1, eps32 = f3 - f2, r21 = h2/h1,
    r32 = h3/h2: for constant ratio p = ln(eps32/eps21) / ln r; otherwise
    Celik et al. (2008) fixed-point iteration
    p = [ln(eps32/eps21) + q(p)] / ln r21, q(p) = ln((r21^p - s)/(r32^p - s)),
    s = sign(eps32/eps21) (= +1 in the monotone case handled here); where
    that iteration does not contract (strongly unequal ratios) the same
    equation is solved by bisection, and the note says which was used.

    Returns dict(order, f_extrapolated, gci_fine, ratio, gci_coarse,
    asymptotic_ratio, note): ratio is r21; gci_fine = fs |(f2 - f1)/f1| /
    (r21^p - 1) (a fraction); asymptotic_ratio = gci_coarse / (r21^p gci_fine)
    should be near 1 in the asymptotic range.  Oscillatory convergence, a zero
    difference or a non-positive order give order None and a note.
    """
    h = np.asarray(h, dtype=np.float64)
    f = np.asarray(f, dtype=np.float64)
    if h.shape != (3,) or f.shape != (3,):
        raise ValueError("gci needs exactly three grid sizes and three results")
    if np.any(h <= 0.0) or len(set(h.tolist())) != 3:
        raise ValueError(f"grid sizes must be positive and distinct, got {h.tolist()}")
    order_idx = np.argsort(h)
    h1, h2, h3 = h[order_idx]
    f1, f2, f3 = f[order_idx]
    r21, r32 = h2 / h1, h3 / h2
    eps21, eps32 = f2 - f1, f3 - f2
    out = {"order": None, "f_extrapolated": None, "gci_fine": None, "ratio": float(r21),
           "gci_coarse": None, "asymptotic_ratio": None, "note": ""}
    if eps21 == 0.0 or eps32 == 0.0:
        out["note"] = "zero difference between grids: order undefined (converged or insensitive)"
        return out
    if eps32 / eps21 < 0.0:
        out["note"] = "oscillatory convergence (differences change sign): order undefined"
        return out
    lnq = math.log(eps32 / eps21)
    p = lnq / math.log(r21)
    if abs(r32 - r21) > 1e-12 * r21:
        p, how = _celik_order(lnq, r21, r32, p, tol, max_iter)
        if p is None:
            out["note"] = "unequal refinement ratios: no positive order solves Celik's equation"
            return out
        out["note"] = f"unequal refinement ratios: order from Celik et al. (2008) equation ({how})"
    if not p > 0.0:
        out["note"] = f"observed order {p:.3g} <= 0: results do not converge with refinement"
        return out
    rp21 = r21 ** p
    rp32 = r32 ** p
    out["order"] = float(p)
    out["f_extrapolated"] = float(f1 + (f1 - f2) / (rp21 - 1.0))
    if f1 != 0.0:
        out["gci_fine"] = float(fs * abs(eps21 / f1) / (rp21 - 1.0))
    if f2 != 0.0:
        out["gci_coarse"] = float(fs * abs(eps32 / f2) / (rp32 - 1.0))
    if out["gci_fine"] and out["gci_coarse"] is not None:
        out["asymptotic_ratio"] = float(out["gci_coarse"] / (rp21 * out["gci_fine"]))
    return out


def observed_order(h, f):
    """Observed order of convergence p from three grids (see :func:`gci`); None if undefined."""
    return gci(h, f)["order"]


# ---------------------------------------------------------------------------
# Shoaling and run-up
# ---------------------------------------------------------------------------


def linear_shoaling_height(height, period, depth_from, depth_to):
    """Height (m) after linear shoaling from depth_from to depth_to (m):
    H2 = H1 sqrt(c_g1 / c_g2) (energy-flux conservation, no refraction)."""
    _require_positive(height=height)
    cg1 = waves.group_velocity(period, depth_from)
    cg2 = waves.group_velocity(period, depth_to)
    return float(height) * math.sqrt(cg1 / cg2)


def wave_setdown(height, period, depth):
    """Mean water level (m, negative: below still water) under a progressive wave of this height at this
    depth, from radiation stress on a gently sloping bottom seaward of breaking (Longuet-Higgins &
    Stewart 1964): eta_bar = -H^2 k / (8 sinh 2kh), with k from linear dispersion at the depth.
    In shallow water it tends to -H^2 / (16 h)."""
    _require_positive(height=height, period=period, depth=depth)
    k = waves.wavenumber(period, depth)
    return -float(height) ** 2 * k / (8.0 * math.sinh(2.0 * k * float(depth)))


def hunt_runup(height, period, slope, depth=None):
    """Hunt (1959) run-up on a smooth impermeable plane slope: R = H0 xi0.

    xi0 = tan(beta) / sqrt(H0 / L0), L0 = g T^2 / (2 pi); slope = tan(beta)
    (e.g. 1/6).  If depth (m) is given, ``height`` is the height at that
    depth (e.g. at the toe) and H0 = height / K_s is its linear deep-water
    equivalent; otherwise height is taken as H0 itself.  Intended for
    breaking waves (xi0 below about 2.3-3).  Returns dict(xi, runup_m, h0, l0)
    in m (xi dimensionless).
    """
    _require_positive(height=height, period=period, slope=slope)
    h0 = float(height) if depth is None else waves.deep_water_height(height, period, depth)
    l0 = waves.G * float(period) ** 2 / (2.0 * math.pi)
    xi = float(slope) / math.sqrt(h0 / l0)
    return {"xi": xi, "runup_m": h0 * xi, "h0": h0, "l0": l0}
