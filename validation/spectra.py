"""The spectral judgement of gauge records of an irregular sea or a focused group.

Spectral estimates are Welch's (1967) averaged periodograms (scipy.signal.welch, cross-spectra by
scipy.signal.csd): Hann-windowed segments overlapping by half, each segment's mean removed, one-sided
densities in m^2/Hz with the frequency resolution df = 1 / T_seg of the segment duration T_seg.
Library: scipy.signal estimates spectra and cross-spectra from time series; wavespectra was decided
against, as it works on spectra already estimated (xarray readers, integrated parameters, partitioning)
and has no estimator from a time series, which is what a gauge record needs.

Moments are sums over the estimate's bins, m_n = sum_j f_j^n S_j df (the rule under which sum S df is
the record's variance, Parseval), over a band [f_lo, f_hi] (Hz) when one is given, else over f > 0.
Spectral parameters follow the usual definitions (IAHR/PIANC 1986 list of sea-state parameters):
Hm0 = 4 sqrt(m0), Tp = 1 / f_peak, Tm01 = m0 / m1, Tm02 = sqrt(m0 / m2).

Units: SI (s, m, Hz, m^2/Hz). Records are 1-D arrays sampled at a uniform step dt (s).
"""

import math

import numpy as np
from scipy import signal

from engine.waves import G, wavenumber
from validation.metrics import _parabolic_vertex

SEGMENTS_DEFAULT = 8
"""Without a resolution the segment is a eighth of the record: 15 half-overlapping segments, about 28
degrees of freedom (Welch 1967: 2K / (1 + 2 0.167^2) for Hann at 50 % overlap)."""

ERROR_BAND = (0.7, 2.0)
"""The band of :func:`spectral_error`, in units of the target's fp: the energetic part of a JONSWAP
or PM spectrum (96 % of m0 over 0.5 .. 3 fp for gamma = 3.3), clear of the low tail, where a short
record's estimate leaks, and of the high tail, where the tank's resolution cuts."""

MF_MIN_CONDITION = 1.0 - math.cos(0.1 * math.pi)
"""A bin's separation is kept when the smallest eigenvalue of the least-squares system's normal matrix,
over the gauge count, is at least this: a gauge pair at Goda & Suzuki's (1976) validity edge
dl = 0.05 L (or 0.45 L) has 1 - |cos k dl| = 1 - cos(0.1 pi) = 0.049."""


# ---------------------------------------------------------------------------
# Spectral estimate and parameters
# ---------------------------------------------------------------------------

def _record(eta):
    eta = np.asarray(eta, dtype=np.float64)
    if eta.ndim != 1 or eta.size < 8:
        raise ValueError(f"a record must be a 1-D array of at least 8 samples, got shape {eta.shape}")
    if not np.all(np.isfinite(eta)):
        raise ValueError("the record has non-finite samples")
    return eta


def _segment_length(dt, n, resolution):
    """Samples per segment for a frequency resolution (Hz), or a SEGMENTS_DEFAULT-th of the record."""
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a positive finite time step (s), got {dt!r}")
    if resolution is None:
        nper = n // SEGMENTS_DEFAULT
    else:
        res = float(resolution)
        if not (math.isfinite(res) and res > 0.0):
            raise ValueError(f"resolution must be a positive frequency step (Hz), got {resolution!r}")
        nper = int(round(1.0 / (res * dt)))
    if nper < 8 or nper > n:
        raise ValueError(f"segment of {nper} samples does not fit a record of {n} samples at dt = {dt} s "
                         f"(a resolution of {1.0 / (n * dt):.4g} Hz at the finest)")
    return nper


def spectral_estimate(dt, eta, resolution=None):
    """Welch spectral density of a record: dict(f (Hz), S (m^2/Hz), df (Hz), segments).

    dt: sample step (s); eta: record (m); resolution: the frequency resolution df (Hz), the segment
    duration being 1 / df (rounded to whole samples; df returned is the one used); default a segment of
    an eighth of the record. Hann window, half overlap, each segment's mean removed (Welch 1967)."""
    eta = _record(eta)
    nper = _segment_length(dt, eta.size, resolution)
    f, s = signal.welch(eta, fs=1.0 / float(dt), window="hann", nperseg=nper, noverlap=nper // 2,
                        detrend="constant", scaling="density")
    segments = 1 + (eta.size - nper) // (nper - nper // 2)
    return {"f": f, "S": s, "df": 1.0 / (nper * float(dt)), "segments": segments}


def _band_mask(f, band):
    f = np.asarray(f, dtype=np.float64)
    if band is None:
        return f > 0.0
    lo, hi = float(band[0]), float(band[1])
    if not hi > lo:
        raise ValueError(f"band must be (f_lo, f_hi) with f_hi > f_lo, got {band!r}")
    mask = (f >= lo) & (f <= hi)
    if not np.any(mask):
        raise ValueError(f"no frequency bin lies in the band {band!r}")
    return mask


def _df(f):
    f = np.asarray(f, dtype=np.float64)
    if f.size < 2:
        raise ValueError("a spectrum needs at least two frequency bins")
    steps = np.diff(f)
    if not np.allclose(steps, steps[0], rtol=1e-9):
        raise ValueError("the spectrum's bins must be equally spaced")
    return float(steps[0])


def spectral_moment(f, S, n, band=None):
    """Spectral moment m_n = sum_j f_j^n S_j df (m^2 Hz^n) over the bins in band (Hz; default f > 0)."""
    f = np.asarray(f, dtype=np.float64)
    S = np.asarray(S, dtype=np.float64)
    m = _band_mask(f, band)
    return float(np.sum(f[m] ** n * S[m]) * _df(f))


def significant_wave_height(f, S, band=None):
    """Spectral significant wave height Hm0 = 4 sqrt(m0) (m) over band (Hz)."""
    return 4.0 * math.sqrt(spectral_moment(f, S, 0, band))


def peak_frequency(f, S, band=None):
    """Peak frequency (Hz): the largest bin in band, refined by the parabola through it and its two
    neighbours (the vertex, kept within half a bin of the largest bin's centre)."""
    f = np.asarray(f, dtype=np.float64)
    S = np.asarray(S, dtype=np.float64)
    df = _df(f)
    idx = np.flatnonzero(_band_mask(f, band))
    j = int(idx[np.argmax(S[idx])])
    if j == 0 or j == f.size - 1:
        return float(f[j])
    fv, _ = _parabolic_vertex(f[j - 1], f[j], f[j + 1], S[j - 1], S[j], S[j + 1])
    return float(min(max(fv, f[j] - 0.5 * df), f[j] + 0.5 * df))


def spectral_parameters(f, S, band=None):
    """dict(hs (m), tp, tm01, tm02 (s), m0, m1, m2) of a spectrum over band (Hz): Hm0 = 4 sqrt(m0),
    Tp = 1 / f_peak (:func:`peak_frequency`), Tm01 = m0 / m1, Tm02 = sqrt(m0 / m2)."""
    m0, m1, m2 = (spectral_moment(f, S, n, band) for n in (0, 1, 2))
    if not m0 > 0.0:
        raise ValueError("the spectrum has no energy in the band")
    return {"hs": 4.0 * math.sqrt(m0), "tp": 1.0 / peak_frequency(f, S, band), "tm01": m0 / m1,
            "tm02": math.sqrt(m0 / m2), "m0": m0, "m1": m1, "m2": m2}


def spectral_error(f, S, S_target, tp, band=ERROR_BAND):
    """Relative spectral error over [band[0] fp, band[1] fp], fp = 1 / tp (s) the target's peak:

        eps = integral |S - S_t| df / integral S_t df  (bin sums over the band's bins),

    S the estimate (m^2/Hz) at the bins f (Hz); S_target the target density at the same bins, or a
    callable f -> S_t (e.g. a closure over engine.waves.irregular.jonswap)."""
    f = np.asarray(f, dtype=np.float64)
    S = np.asarray(S, dtype=np.float64)
    st = np.asarray(S_target(f) if callable(S_target) else S_target, dtype=np.float64)
    if st.shape != f.shape or S.shape != f.shape:
        raise ValueError(f"f, S and S_target must have equal shapes, got {f.shape}, {S.shape}, {st.shape}")
    fp = 1.0 / float(tp)
    m = _band_mask(f, (band[0] * fp, band[1] * fp))
    ref = float(np.sum(st[m]))
    if not ref > 0.0:
        raise ValueError("the target spectrum has no energy in the band")
    return float(np.sum(np.abs(S[m] - st[m])) / ref)


# ---------------------------------------------------------------------------
# Phase-resolved agreement
# ---------------------------------------------------------------------------

def phase_agreement(t, eta, eta_target, window=None):
    """dict(nrmse, correlation, samples) of a record against the linear target series at the gauge,
    over the samples with window[0] <= t <= window[1] (s; default all):
    nrmse = RMS(eta - eta_t) / RMS(eta_t), correlation = Pearson's coefficient of eta and eta_t."""
    t = np.asarray(t, dtype=np.float64)
    eta = np.asarray(eta, dtype=np.float64)
    tgt = np.asarray(eta_target, dtype=np.float64)
    if not (t.ndim == 1 and eta.shape == t.shape and tgt.shape == t.shape):
        raise ValueError(f"t, eta and eta_target must be 1-D of equal length, got {t.shape}, {eta.shape}, "
                         f"{tgt.shape}")
    m = np.ones(t.shape, dtype=bool) if window is None else (t >= float(window[0])) & (t <= float(window[1]))
    if np.count_nonzero(m) < 2:
        raise ValueError("the analysis window holds fewer than two samples")
    e, g = eta[m], tgt[m]
    rms_t = math.sqrt(float(np.mean(g * g)))
    if rms_t == 0.0:
        raise ValueError("the target series is zero over the window")
    nrmse = math.sqrt(float(np.mean((e - g) ** 2))) / rms_t
    if np.std(e) == 0.0 or np.std(g) == 0.0:
        corr = float("nan")
    else:
        corr = float(np.corrcoef(e, g)[0, 1])
    return {"nrmse": nrmse, "correlation": corr, "samples": int(np.count_nonzero(m))}


# ---------------------------------------------------------------------------
# Incident and reflected spectra (Mansard & Funke 1980)
# ---------------------------------------------------------------------------

def _separation(k, x):
    """(rows, condition) of the per-bin least-squares system Z_n = Z_I exp(-i k x_n) + Z_R exp(i k x_n):
    rows the 2 x N pseudo-inverse giving (Z_I, Z_R) from the gauges' Fourier amplitudes, condition the
    smallest eigenvalue of M^H M over N, 1 - |sum_n exp(2 i k x_n)| / N."""
    M = np.column_stack([np.exp(-1j * k * x), np.exp(1j * k * x)])
    cond = 1.0 - abs(np.sum(np.exp(2j * k * x))) / x.size
    return np.linalg.pinv(M), cond


def mansard_funke_spectra(dt, etas, xs, depth, band, resolution=None, g=G):
    """Incident and reflected spectra from three or more gauges by least squares per frequency bin
    (Mansard & Funke 1980), and the spectral reflection coefficient K_r = sqrt(m0_R / m0_I).

    dt (s); etas: records (m) of equal length at positions xs (m, x along the incident direction);
    depth (m) for each bin's wavenumber (linear dispersion); band (f_lo, f_hi) in Hz; resolution as
    :func:`spectral_estimate`. Each bin's Fourier amplitudes Z_n are modelled as
    Z_I exp(-i k x_n) + Z_R exp(+i k x_n) (x from the first gauge); with the pseudo-inverse rows c_I, c_R,
    S_I = c_I^* P c_I from the gauges' Welch cross-spectral matrix P (scipy.signal.csd), S_R likewise.
    Bins whose system is ill-conditioned (condition below MF_MIN_CONDITION: every spacing near a
    multiple of L/2) are left out of the moments and listed.
    Returns dict(f, S_incident, S_reflected, kept (bool per bin), left_out (Hz), m0_incident,
    m0_reflected, kr, df)."""
    recs = [_record(e) for e in etas]
    xs = np.asarray(xs, dtype=np.float64)
    if len(recs) < 3 or xs.shape != (len(recs),):
        raise ValueError("mansard_funke_spectra needs at least three records and as many positions")
    if len({r.size for r in recs}) != 1:
        raise ValueError("the records must have equal lengths")
    if np.unique(xs).size != xs.size:
        raise ValueError("the gauge positions must be distinct")
    X = np.vstack(recs)
    nper = _segment_length(dt, X.shape[1], resolution)
    f, P = signal.csd(X[:, None, :], X[None, :, :], fs=1.0 / float(dt), window="hann", nperseg=nper,
                      noverlap=nper // 2, detrend="constant", scaling="density")
    m = _band_mask(f, band)
    f = f[m]
    P = P[:, :, m]
    x = xs - xs[0]
    s_i = np.empty(f.size)
    s_r = np.empty(f.size)
    kept = np.empty(f.size, dtype=bool)
    for j, fj in enumerate(f):
        rows, cond = _separation(wavenumber(1.0 / fj, depth, g), x)
        kept[j] = cond >= MF_MIN_CONDITION
        Pj = P[:, :, j]
        s_i[j] = float(np.real(np.conj(rows[0]) @ Pj @ rows[0]))
        s_r[j] = float(np.real(np.conj(rows[1]) @ Pj @ rows[1]))
    if not np.any(kept):
        raise ValueError("Mansard-Funke: every bin in the band is ill-conditioned for these gauge spacings")
    df = 1.0 / (nper * float(dt))
    m0_i = float(np.sum(s_i[kept]) * df)
    m0_r = float(np.sum(s_r[kept]) * df)
    return {"f": f, "S_incident": s_i, "S_reflected": s_r, "kept": kept, "left_out": f[~kept].tolist(),
            "m0_incident": m0_i, "m0_reflected": m0_r,
            "kr": math.sqrt(m0_r / m0_i) if m0_i > 0.0 else float("nan"), "df": df}


# ---------------------------------------------------------------------------
# Focused groups
# ---------------------------------------------------------------------------

def crest(t, eta, window=None):
    """(t_max (s), eta_max (m)) of a record's largest sample in window, refined by the parabola through
    it and its neighbours (validation.metrics' 3-point vertex)."""
    t = np.asarray(t, dtype=np.float64)
    eta = np.asarray(eta, dtype=np.float64)
    if t.ndim != 1 or eta.shape != t.shape:
        raise ValueError(f"t and eta must be 1-D arrays of equal length, got {t.shape} and {eta.shape}")
    idx = np.arange(t.size) if window is None else np.flatnonzero((t >= window[0]) & (t <= window[1]))
    if idx.size == 0:
        raise ValueError("the window holds no samples")
    j = int(idx[np.argmax(eta[idx])])
    if j == 0 or j == t.size - 1:
        return float(t[j]), float(eta[j])
    tv, ev = _parabolic_vertex(t[j - 1], t[j], t[j + 1], eta[j - 1], eta[j], eta[j + 1])
    return float(tv), float(ev)


def focus_errors(t, etas, xs, x_focus, t_focus, crest_target, window=None):
    """Focused-group figures from gauges at xs (m) with records etas (m) at times t (s):

    crest: the largest crest at the gauge nearest x_focus, crest_ratio = crest / crest_target (the
    linear crest amplitude A, m); time_error = its time minus t_focus (s); x_max: where the gauges'
    largest crests peak, the parabola's vertex through the largest gauge crest and its neighbours in x
    (the gauge itself at an end of the array, interpolated False); place_error = x_max - x_focus (m).
    Returns dict(crest, crest_ratio, t_max, time_error, x_max, place_error, interpolated, focus_gauge,
    gauge_crests)."""
    xs = np.asarray(xs, dtype=np.float64)
    if len(etas) != xs.size or xs.size < 1:
        raise ValueError("focus_errors needs as many records as gauge positions")
    order = np.argsort(xs)
    xs = xs[order]
    crests = [crest(t, etas[i], window) for i in order]
    heights = np.array([c[1] for c in crests])
    i_f = int(np.argmin(np.abs(xs - float(x_focus))))
    t_max, c_f = crests[i_f]
    j = int(np.argmax(heights))
    interpolated = 0 < j < xs.size - 1
    x_max = float(xs[j])
    if interpolated:
        x_max, _ = _parabolic_vertex(xs[j - 1], xs[j], xs[j + 1], heights[j - 1], heights[j], heights[j + 1])
    return {"crest": c_f, "crest_ratio": c_f / float(crest_target), "t_max": t_max,
            "time_error": t_max - float(t_focus), "x_max": float(x_max), "place_error": float(x_max) - float(x_focus),
            "interpolated": bool(interpolated), "focus_gauge": float(xs[i_f]),
            "gauge_crests": [(float(x), float(c[0]), float(c[1])) for x, c in zip(xs, crests)]}
