"""Turn a simulation result into the metrics of summary.json (method.md section 6).

`analyse(spec, result)` returns a flat dict: every metric is a key here, None (with a
`<key>_reason`) when it does not apply or cannot be computed; an irregular wave's are validation.sea's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from engine.case import CaseSpec, analysis_start, layout
from engine.waves.theory import choose_theory, wave_eta_series, wave_tuple
from validation import metrics
from validation.beach import reflected_arrival
from validation.sea import sea_metrics

METRIC_KEYS = ("mae_a", "mae_p", "n_extrema", "reflection_coefficient", "wave_height_m",
               "wave_height_ref_m", "water_level_drift_m", "mass_change_rel")


def reference_series(spec: CaseSpec, times: np.ndarray) -> np.ndarray:
    """eta_ref(time, gauge): the incident theoretical wave at each gauge (zeros for still water)."""
    ref = np.zeros((times.size, len(spec.gauges)))
    if spec.scene == "still_water":
        return ref
    wave = wave_tuple(spec.wave, spec.water_depth)
    for g, gauge in enumerate(spec.gauges):
        ref[:, g] = wave_eta_series(gauge.x, times.astype(np.float64), *wave)
    return ref


def analysis_window(spec: CaseSpec, x_gauge: float | None = None) -> tuple[float, float]:
    """[t0, t1]: after the ramp, the travel time at the group velocity from the open boundary
    (x = 0, where R1 imposes the theory fully), plus one period.

    Counted from R1's fluid-side edge instead, the window takes in the wave's front: on paper-stokes
    (gauge 3.015 m, 10 s) the extrema at 4.8-6.0 s were 6-10 % of H/2 off against 1-3 % after 6.5 s, at
    dx0 = 0.04, 0.02 and 0.01 m alike (docs/method.md): the relaxation zone is weakest at its fluid-side
    edge, so the developed wave starts out at x = 0."""
    if spec.analysis.window is not None:
        return spec.analysis.window
    if spec.scene == "still_water":
        return (min(1.0, 0.5 * spec.duration), spec.duration)
    xg = x_gauge if x_gauge is not None else layout(spec).fluid_x1
    return (min(analysis_start(spec, xg), spec.duration), spec.duration)


def _tail_window(spec: CaseSpec, t_end: float) -> tuple[float, float]:
    """The last whole periods (at least 2 T, or the last second for still water)."""
    span = 1.0 if spec.scene == "still_water" else 2 * spec.wave.period
    return (max(t_end - span, 0.0), t_end + 1e-9)


def gauge_window(spec: CaseSpec, x_gauge: float, t_end: float) -> tuple[float, float] | None:
    """The analysis window of a gauge cut at t_end (a run that stopped early, or one still running is
    analysed up to its end); None when less than two periods of it are left."""
    win = analysis_window(spec, x_gauge)
    win = (win[0], min(win[1], t_end))
    return None if win[1] - win[0] < 2 * spec.wave.period else win


def theory_record(spec: CaseSpec) -> dict | None:
    """summary.json's wave_theory: the theory asked for, the one that ran (target and reference alike) and
    why; for `auto`, choose_theory's errors of the chosen theory against the stream function."""
    if spec.scene == "still_water":
        return None
    w = spec.wave
    if w.irregular:
        return {"requested": "irregular", "used": "irregular", "spectrum": w.spectrum,
                "reason": "linear components, Wheeler-stretched (engine.waves.irregular)"}
    if w.theory != "auto":
        return {"requested": w.theory, "used": w.theory, "reason": "as the case gives it"}
    pick = choose_theory(w.height, w.period, spec.water_depth)
    return {"requested": "auto", "used": pick["theory"], "reason": pick["reason"],
            "surface_error": pick["surface_error"], "celerity_error": pick["celerity_error"]}


def analyse(spec: CaseSpec, times: np.ndarray, eta: np.ndarray, mass: np.ndarray) -> dict:
    out: dict = {k: None for k in METRIC_KEYS}
    out["wave_theory"] = theory_record(spec)
    eta_ref = reference_series(spec, times)
    t_end = float(times[-1]) if times.size else 0.0
    tail = _tail_window(spec, t_end)
    sel = (times >= tail[0]) & (times <= tail[1])
    if eta.size and sel.any():
        dev = np.nanmean(eta[sel] - eta_ref[sel], axis=0)
        out["water_level_drift_m"] = float(np.nanmean(dev - (eta[0] - eta_ref[0])))
    if mass.size and mass[0] > 0 and sel.any():
        out["mass_change_rel"] = float((mass[sel].mean() - mass[0]) / mass[0])
    if spec.scene == "still_water" or not spec.gauges:
        out["mae_a_reason"] = "no wave" if spec.scene == "still_water" else "no gauge"
        return out
    if spec.wave.irregular:
        out.update(sea_metrics(spec, times, eta, eta_ref))
        return out
    w = spec.wave
    per_gauge = []
    for g, gauge in enumerate(spec.gauges):
        win = gauge_window(spec, gauge.x, t_end)
        if win is None:
            per_gauge.append(None)
            continue
        r = metrics.mae(times, eta[:, g], eta_ref[:, g], w.height, w.period, window=win)
        r["wave_height_m"] = metrics.wave_height(times, eta[:, g], window=win)
        r["wave_height_ref_m"] = metrics.wave_height(times, eta_ref[:, g], window=win)
        per_gauge.append(r)
    first = per_gauge[0]
    if first is None or first.get("mae_a") is None:
        out["mae_a_reason"] = "analysis window shorter than two periods after ramp-up and travel"
    else:
        for key in ("mae_a", "mae_p", "n_extrema", "wave_height_m", "wave_height_ref_m"):
            v = first[key]
            out[key] = None if v is None or (isinstance(v, float) and math.isnan(v)) else v
    out["gauges"] = {gauge.name: r for gauge, r in zip(spec.gauges, per_gauge)}
    out.update(reflection(spec, times, eta))
    out.update(height_decay(spec, times, eta, eta_ref))
    return out


MIN_DECAY_SPAN = 1.0
"""The shortest stretch (in wavelengths) of incident heights that height_decay fits a rate to."""


def height_decay(spec: CaseSpec, times: np.ndarray, eta: np.ndarray, eta_ref: np.ndarray) -> dict:
    """How the incident wave keeps its height along the fluid zone: from each pair of neighbouring gauges
    0.05-0.45 L apart (Goda-Suzuki), the incident first harmonic over the theory's at the pair, as a height
    (`incident_heights`: x of the pair's centre, the ratio, the height H_ref a_inc / a_ref); and
    `height_decay_per_wavelength`, 1 - exp(b L) of a least-squares fit ln(ratio) = a + b x, positive when
    the wave loses height. Separating the reflected wave removes the partial standing wave's modulation of
    the measured height (period L/2). Needs pairs spanning at least MIN_DECAY_SPAN wavelengths."""
    none = {"height_decay_per_wavelength": None}
    if spec.scene == "still_water":
        return none
    lay = layout(spec)
    x_end = lay.fluid_x1 if lay.toe_x is None else lay.toe_x
    L = lay.wavelength
    k = wave_tuple(spec.wave, spec.water_depth)[3]
    t_end = float(times[-1]) if times.size else 0.0
    order = sorted((g.x, i) for i, g in enumerate(spec.gauges) if lay.fluid_x0 <= g.x <= x_end)
    rows = []
    for (xa, ia), (xb, ib) in zip(order, order[1:]):
        if not 0.05 <= (xb - xa) / L <= 0.45:
            continue
        win = gauge_window(spec, xb, t_end)
        if win is None:
            continue
        try:
            sph = metrics.goda_suzuki(times, eta[:, ia], eta[:, ib], xb - xa, k, spec.wave.period, window=win)
            ref = metrics.goda_suzuki(times, eta_ref[:, ia], eta_ref[:, ib], xb - xa, k, spec.wave.period,
                                      window=win)
        except ValueError:
            continue
        ratio = sph["a_incident"] / ref["a_incident"]
        h_ref = metrics.wave_height(times, eta_ref[:, ib], window=win)
        rows.append({"x": 0.5 * (xa + xb), "ratio": float(ratio), "height_m": float(ratio * h_ref)})
    out = {"incident_heights": rows, **none}
    if len(rows) < 2 or rows[-1]["x"] - rows[0]["x"] < MIN_DECAY_SPAN * L:
        out["height_decay_per_wavelength_reason"] = (
            f"needs gauge pairs 0.05-0.45 L apart spanning at least {MIN_DECAY_SPAN:g} wavelength(s)")
        return out
    xs = np.array([r["x"] for r in rows])
    b = np.polyfit(xs, np.log([r["ratio"] for r in rows]), 1)[0]
    out["height_decay_per_wavelength"] = float(1.0 - math.exp(b * L))
    out["incident_height_ratio_first"] = rows[0]["ratio"]
    out["incident_height_ratio_last"] = rows[-1]["ratio"]
    return out


def reflection_gauges(spec: CaseSpec) -> list[tuple[float, float]] | None:
    """A gauge pair in the fluid zone (up to a beach's toe) for Goda-Suzuki: dl = L/4 around the zone's
    centre, or, where L/4 does not fit, the longest spacing that does (one dx0 inside each end), down to
    MIN_PAIR_SPACING L; below that, none. paper-beach's 1 m flat takes dl = 0.98 m = 0.21 L at 0.01 m."""
    if spec.scene == "still_water":
        return None
    lay = layout(spec)
    L = lay.wavelength
    dx = spec.resolution.dx
    x_end = lay.fluid_x1 if lay.toe_x is None else lay.toe_x
    dl = min(0.25 * L, x_end - lay.fluid_x0 - 2 * dx)
    if dl < MIN_PAIR_SPACING * L:
        return None
    xc = 0.5 * (lay.fluid_x0 + x_end)
    return [(xc - dl / 2, xc + dl / 2)]


MIN_PAIR_SPACING = 0.1
"""The shortest gauge spacing (in wavelengths) reflection_gauges places; references.md allows 0.05 L, but
the Goda-Suzuki denominator sin(k dl) halves from 0.2 L to 0.05 L and with it the noise it tolerates."""


def reflection_window(spec: CaseSpec, xa: float, xb: float) -> tuple[float, float]:
    """The reflection pair's window: analysis_window at the far gauge; on a beach, not before the wave the
    slope reflects is back at the near gauge (ramp + travel to the still-water shoreline and back + one
    period, validation.beach.reflected_arrival), since until then the pair sees the incident wave alone."""
    win = analysis_window(spec, xb)
    if spec.analysis.window is None and spec.scene != "still_water" and layout(spec).toe_x is not None:
        win = (min(max(win[0], reflected_arrival(spec, xa)), spec.duration), win[1])
    return win


@dataclass(frozen=True)
class ReflectionPair:
    """The reflection gauges kr_a, kr_b of a case, read over one record: their columns in eta, positions (m),
    the wave's k (1/m, the theory's own: the stream function's is not linear) and the window (s)."""
    ia: int
    ib: int
    xa: float
    xb: float
    k: float
    window: tuple[float, float]


def reflection_pair(spec: CaseSpec, times: np.ndarray) -> ReflectionPair | str:
    """The case's reflection pair over a record ending at times[-1] (reflection_window cut at the record's
    end), or why there is none: "no_pair" (no kr_a, kr_b) or "short" (the window holds under two periods).
    The one rule for `reflection_coefficient` and a beach's incident wave (validation.beach.incident_keys)."""
    names = [g.name for g in spec.gauges]
    if "kr_a" not in names or "kr_b" not in names:
        return "no_pair"
    ia, ib = names.index("kr_a"), names.index("kr_b")
    xa, xb = spec.gauges[ia].x, spec.gauges[ib].x
    win = reflection_window(spec, xa, xb)
    win = (win[0], min(win[1], float(times[-1]) if times.size else 0.0))
    if win[1] - win[0] < 2 * spec.wave.period:
        return "short"
    return ReflectionPair(ia, ib, xa, xb, wave_tuple(spec.wave, spec.water_depth)[3], win)


def reflection(spec: CaseSpec, times: np.ndarray, eta: np.ndarray) -> dict:
    pair = reflection_pair(spec, times)
    if pair == "no_pair":
        return {"reflection_coefficient": None, "reflection_coefficient_reason": "no reflection gauge pair (kr_a, kr_b)"}
    if pair == "short":
        return {"reflection_coefficient": None, "reflection_coefficient_reason": "analysis window too short"}
    try:
        r = metrics.goda_suzuki(times, eta[:, pair.ia], eta[:, pair.ib], pair.xb - pair.xa, pair.k, spec.wave.period,
                                window=pair.window)
    except ValueError as e:
        return {"reflection_coefficient": None, "reflection_coefficient_reason": str(e)}
    return {"reflection_coefficient": float(r["kr"]), "incident_amplitude_m": float(r["a_incident"]),
            "reflected_amplitude_m": float(r["a_reflected"])}
