"""The figures of an irregular wave's run (wave.theory irregular) for summary.json and gauges.nc.

A random-phase or tabled sea is judged at each gauge by its spectrum over the gauge's analysis window
(validation.analysis.gauge_window: after the ramp and the peak's travel to the gauge): Hs, Tp, Tm01, Tm02
over the sea's frequency band, their errors against the target's and against the linear target series'
own over the same window (hs_error_vs_linear: a short record's realisation departs from the target's Hs),
the spectral error over
[0.7 fp, 2 fp] (validation.spectra.spectral_error) against the target density, and the phase-resolved
NRMSE and correlation against the linear target series at the gauge (the superposition the boundary
imposes, validation.analysis.reference_series). `spectral_error_linear` is that linear series' own
spectral error under the same estimate: the floor that the record's length and the sea's realisation
set, which the tank's figure should be read against. The incident and reflected spectra are separated
from the three gauges mf_a, mf_b, mf_c (Mansard & Funke 1980), K_r = sqrt(m0_R / m0_I) over
[0.7 fp, 2 fp]. A focused group is judged by its crest, its time and its place against the focus
(validation.spectra.focus_errors) and by NRMSE and correlation around the focus; a transient group has
no stationary spectrum, so none of the spectral figures.

The regular-wave figures (MAE_a, MAE_p, wave heights, Goda-Suzuki K_r, height decay) count crests and
troughs of one period against one period's theory: they are None for a sea, with a reason.
"""

from __future__ import annotations

import math

import numpy as np

from engine.case import CaseSpec, analysis_start, layout
from engine.waves.irregular import frequency_band, spectral_density
from engine.waves.stokes import wavelength
from validation import spectra

MF_GAUGES = ("mf_a", "mf_b", "mf_c")
"""The gauge names Mansard-Funke's separation reads; workflows.runner adds them to a sea's case."""

MF_SPACINGS = (0.1, 0.25)
"""mf_b and mf_c from mf_a, in peak wavelengths: Mansard & Funke's (1980) x12 = L_p / 10 and
L_p / 6 < x13 < L_p / 3 away from L_p / 5 and 3 L_p / 10, where their system is singular at the peak."""

SEGMENTS = spectra.SEGMENTS_DEFAULT
MIN_SEGMENT_PERIODS = 8.0
"""Welch segments are the shortest gauge window over SEGMENTS, but at least MIN_SEGMENT_PERIODS Tp (a
resolution of fp / 8) or the whole window where it is shorter: one segment length for every gauge, so the
spectra share one frequency axis. A long record (the jonswap case's 150 s) takes the first: 15 segments."""

FOCUS_SPAN_PERIODS = 3.0
"""A focused group is read from focus_t - 3 Tp to focus_t + 3 Tp: its envelope at the focus has fallen to
a few per cent of the crest by then for the default band (the NewWave autocorrelation's width ~ Tp)."""

REGULAR_ONLY = ("mae_a", "reflection_coefficient", "height_decay_per_wavelength")
REGULAR_REASON = ("a regular-wave figure (extrema or the first harmonic of one period against the theory's); "
                  "an irregular wave is judged by its spectral and phase-resolved figures")


def is_sea(spec: CaseSpec) -> bool:
    return spec.scene != "still_water" and spec.wave.irregular


def is_group(spec: CaseSpec) -> bool:
    return is_sea(spec) and spec.wave.spectrum == "focused"


def mf_gauges(spec: CaseSpec) -> list[tuple[str, float]]:
    """Where mf_a, mf_b, mf_c go: MF_SPACINGS apart around the fluid zone's centre, or [] when they do not
    fit inside it."""
    lay = layout(spec)
    L = wavelength(spec.wave.period, spec.water_depth)
    span = MF_SPACINGS[1] * L
    x0 = 0.5 * (lay.fluid_x0 + lay.fluid_x1) - 0.5 * span
    if x0 < lay.fluid_x0 or x0 + span > lay.fluid_x1:
        return []
    return [(name, x0 + s * L) for name, s in zip(MF_GAUGES, (0.0, *MF_SPACINGS))]


def band(spec: CaseSpec) -> tuple[float, float]:
    """The sea's frequency band (Hz): [f_min, f_max] or its defaults; a table's lowest to highest frequency."""
    w = spec.wave
    if w.spectrum == "table":
        f = [c.frequency for c in w.table]
        return min(f), max(f)
    return frequency_band(w.tp, w.f_min, w.f_max)


def target_density(spec: CaseSpec, f: np.ndarray) -> np.ndarray:
    """The target spectral density (m^2/Hz) at the equally spaced frequencies f (Hz): the named spectrum
    within the band (0 outside it, where nothing is generated); for a table, each component's energy
    a_i^2 / 2 in the bin of width df around the nearest f, over df."""
    w = spec.wave
    f = np.asarray(f, dtype=np.float64)
    if w.spectrum == "table":
        df = f[1] - f[0]
        out = np.zeros(f.size)
        for c in w.table:
            j = int(round((c.frequency - f[0]) / df))
            if 0 <= j < f.size:
                out[j] += 0.5 * c.amplitude ** 2 / df
        return out
    lo, hi = band(spec)
    s = spectral_density(w.spectrum, f, w.hs, w.tp, w.gamma, w.f_min, w.f_max)
    return np.where((f >= lo) & (f <= hi), s, 0.0)


def _windows(spec: CaseSpec, times: np.ndarray) -> list[tuple[float, float] | None]:
    from validation.analysis import gauge_window

    t_end = float(times[-1]) if times.size else 0.0
    return [gauge_window(spec, g.x, t_end) for g in spec.gauges]


def _sel(times, win):
    return (times >= win[0]) & (times <= win[1])


def gauge_spectra(spec: CaseSpec, times: np.ndarray, eta: np.ndarray) -> dict | None:
    """dict(f (Hz), S (frequency, gauge; NaN where a gauge has no window), S_target (frequency), df,
    windows) of a random or tabled sea's gauges over their analysis windows, with one segment length
    (the shortest window over SEGMENTS); None for a focused group, a regular wave or no window."""
    if not is_sea(spec) or is_group(spec) or not spec.gauges or times.size < 2:
        return None
    wins = _windows(spec, times)
    spans = [w[1] - w[0] for w in wins if w is not None]
    if not spans:
        return None
    dt = float(times[1] - times[0])
    t_min = min(spans)
    nper = max(int(max(t_min / SEGMENTS, min(t_min, MIN_SEGMENT_PERIODS * spec.wave.period)) / dt), 8)
    f = None
    S = []
    for g, win in enumerate(wins):
        if win is None:
            S.append(None)
            continue
        est = spectra.spectral_estimate(dt, eta[_sel(times, win), g], resolution=1.0 / (nper * dt))
        f = est["f"]
        S.append(est["S"])
    S = np.column_stack([np.full(f.size, np.nan) if s is None else s[:f.size] for s in S])
    return {"f": f, "S": S, "S_target": target_density(spec, f), "df": float(f[1] - f[0]), "windows": wins,
            "nper": nper}


def _target_figures(spec: CaseSpec, f: np.ndarray, s_target: np.ndarray) -> dict:
    w = spec.wave
    if w.spectrum == "table":
        return {"hs": w.height, "tp": w.period}
    return {"hs": float(w.hs), "tp": float(w.tp)}


def sea_metrics(spec: CaseSpec, times: np.ndarray, eta: np.ndarray, eta_ref: np.ndarray) -> dict:
    """summary.json's figures of an irregular wave (the module docstring): per gauge under "gauges", the
    means over the gauges at the top level, Mansard-Funke's K_r and, for a focused group, "focus"."""
    out: dict = {k: None for k in REGULAR_ONLY}
    out.update({f"{k}_reason": REGULAR_REASON for k in REGULAR_ONLY})
    if is_group(spec):
        out.update(_group(spec, times, eta, eta_ref))
        return out
    sp = gauge_spectra(spec, times, eta)
    if sp is None:
        out["gauges"] = {g.name: None for g in spec.gauges}
        out["spectral_error"] = None
        out["spectral_error_reason"] = "no gauge has an analysis window of two peak periods"
        return out
    f, S, st = sp["f"], sp["S"], sp["S_target"]
    tgt = _target_figures(spec, f, st)
    tp = tgt["tp"]
    lo, hi = band(spec)
    fband = (lo - 0.5 * sp["df"], hi + 0.5 * sp["df"])
    dt = float(times[1] - times[0])
    per_gauge = {}
    for g, (gauge, win) in enumerate(zip(spec.gauges, sp["windows"])):
        if win is None:
            per_gauge[gauge.name] = None
            continue
        sel = _sel(times, win)
        r: dict = {"window_s": [float(win[0]), float(win[1])]}
        try:
            par = spectra.spectral_parameters(f, S[:, g], fband)
            r.update({"hs_m": par["hs"], "tp_s": par["tp"], "tm01_s": par["tm01"], "tm02_s": par["tm02"],
                      "hs_error": par["hs"] / tgt["hs"] - 1.0, "tp_error": par["tp"] / tp - 1.0})
            r["spectral_error"] = spectra.spectral_error(f, S[:, g], st, tp)
            lin = spectra.spectral_estimate(dt, eta_ref[sel, g], resolution=1.0 / (sp["nper"] * dt))
            r["spectral_error_linear"] = spectra.spectral_error(lin["f"][:f.size], lin["S"][:f.size], st, tp)
            # the linear target's own Hs and Tp over the window: a short record's realisation departs from the
            # target's, and the tank's record is that realisation's
            par_lin = spectra.spectral_parameters(lin["f"][:f.size], lin["S"][:f.size], fband)
            r.update({"hs_linear_m": par_lin["hs"], "tp_linear_s": par_lin["tp"],
                      "hs_error_vs_linear": par["hs"] / par_lin["hs"] - 1.0,
                      "tp_error_vs_linear": par["tp"] / par_lin["tp"] - 1.0})
        except ValueError as e:
            r["spectral_error_reason"] = str(e)
        try:
            r.update({k: v for k, v in spectra.phase_agreement(times, eta[:, g], eta_ref[:, g], win).items()
                      if k != "samples"})
        except ValueError as e:
            r["nrmse_reason"] = str(e)
        per_gauge[gauge.name] = r
    out["gauges"] = per_gauge
    out["spectrum_resolution_hz"] = sp["df"]
    out["target"] = {"hs_m": tgt["hs"], "tp_s": tp, "band_hz": [lo, hi]}
    for key in ("hs_error", "tp_error", "hs_error_vs_linear", "tp_error_vs_linear", "spectral_error",
                "spectral_error_linear", "nrmse", "correlation"):
        vals = [r[key] for r in per_gauge.values() if r is not None and r.get(key) is not None
                and math.isfinite(r[key])]
        out[key] = float(np.mean(vals)) if vals else None
        if not vals:
            out[f"{key}_reason"] = "no gauge gave it"
    out.update(mansard_funke(spec, times, eta, eta_ref))
    return out


def mansard_funke(spec: CaseSpec, times: np.ndarray, eta: np.ndarray, eta_ref: np.ndarray) -> dict:
    """reflection_coefficient_spectral: K_r = sqrt(m0_R / m0_I) over [0.7 fp, 2 fp] from mf_a, mf_b, mf_c,
    over the window of the farthest of them; with the incident and reflected m0 and the bins left out.
    reflection_coefficient_spectral_linear is the same of the linear target series, which reflects nothing:
    the estimate's floor, the energy a bin's components off its centre frequency leak into the reflected
    fit (their k differs from the bin's: 4 % at df = 0.07 fp for the jonswap case's gauges)."""
    names = [g.name for g in spec.gauges]
    if not all(n in names for n in MF_GAUGES):
        return {"reflection_coefficient_spectral": None,
                "reflection_coefficient_spectral_reason": "needs the three gauges " + ", ".join(MF_GAUGES)}
    idx = [names.index(n) for n in MF_GAUGES]
    xs = [spec.gauges[i].x for i in idx]
    t_end = float(times[-1]) if times.size else 0.0
    t0 = analysis_start(spec, max(xs)) if spec.analysis.window is None else spec.analysis.window[0]
    t1 = t_end if spec.analysis.window is None else min(spec.analysis.window[1], t_end)
    if t1 - t0 < 2 * spec.wave.period:
        return {"reflection_coefficient_spectral": None,
                "reflection_coefficient_spectral_reason": "analysis window shorter than two peak periods"}
    sel = _sel(times, (t0, t1))
    fp = 1.0 / spec.wave.period
    dt = float(times[1] - times[0])
    fband = (spectra.ERROR_BAND[0] * fp, spectra.ERROR_BAND[1] * fp)
    try:
        r = spectra.mansard_funke_spectra(dt, [eta[sel, i] for i in idx], xs, spec.water_depth, fband)
        lin = spectra.mansard_funke_spectra(dt, [eta_ref[sel, i] for i in idx], xs, spec.water_depth, fband)
    except ValueError as e:
        return {"reflection_coefficient_spectral": None, "reflection_coefficient_spectral_reason": str(e)}
    return {"reflection_coefficient_spectral": r["kr"], "reflection_coefficient_spectral_linear": lin["kr"],
            "m0_incident_m2": r["m0_incident"], "m0_reflected_m2": r["m0_reflected"],
            "mansard_funke_left_out_hz": r["left_out"]}


def _group(spec: CaseSpec, times: np.ndarray, eta: np.ndarray, eta_ref: np.ndarray) -> dict:
    w = spec.wave
    span = FOCUS_SPAN_PERIODS * w.period
    win = (w.focus_t - span, w.focus_t + span)
    reason = {"spectral_error": None, "spectral_error_reason": "a focused group is one transient: no "
              "stationary spectrum to compare"}
    t_end = float(times[-1]) if times.size else 0.0
    if t_end < w.focus_t + w.period or not spec.gauges:
        return {**reason, "focus": None, "focus_reason": (
            f"the record ends at {t_end:g} s, before focus_t + Tp = {w.focus_t + w.period:g} s"
            if spec.gauges else "no gauge")}
    win = (win[0], min(win[1], t_end))
    xs = [g.x for g in spec.gauges]
    try:
        f = spectra.focus_errors(times, [eta[:, g] for g in range(len(xs))], xs, w.focus_x, w.focus_t, w.crest,
                                 window=win)
        lin = spectra.focus_errors(times, [eta_ref[:, g] for g in range(len(xs))], xs, w.focus_x, w.focus_t,
                                   w.crest, window=win)
    except ValueError as e:
        return {**reason, "focus": None, "focus_reason": str(e)}
    f["crest_ratio_linear"] = lin["crest_ratio"]  # the gauges' own sampling of the linear focus
    per_gauge = {}
    for g, gauge in enumerate(spec.gauges):
        try:
            pa = spectra.phase_agreement(times, eta[:, g], eta_ref[:, g], win)
            per_gauge[gauge.name] = {"nrmse": pa["nrmse"], "correlation": pa["correlation"]}
        except ValueError as e:
            per_gauge[gauge.name] = {"nrmse_reason": str(e)}
    out = {**reason, "focus": f, "gauges": per_gauge, "focus_window_s": [float(win[0]), float(win[1])]}
    for key in ("crest_ratio", "time_error", "place_error"):
        out[f"focus_{key}"] = f[key]
    for key in ("nrmse", "correlation"):
        vals = [r[key] for r in per_gauge.values() if r.get(key) is not None and math.isfinite(r[key])]
        out[key] = float(np.mean(vals)) if vals else None
    return out
