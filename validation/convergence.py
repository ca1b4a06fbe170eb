"""Campaign analysis: grid convergence per gauge, error fits against dx, and run outcomes.

Input is plain data: a *row* is a dict with at least ``dx`` (m), ``status`` and
``summary`` (the run's summary.json as a dict, or None when the run failed),
optionally ``method`` and ``label``. A metric that is None or missing is
carried as NaN; nothing here assumes the case has waves.

The GCI itself is validation.metrics.gci (Roache, Celik et al. 2008).
"""

from __future__ import annotations

import math
import statistics
from typing import Iterable

import numpy as np

from validation import metrics

GOOD_STATUSES = ("completed",)

# Outcome classes of the stability map, best first.
OUTCOMES = ("accurate", "inaccurate", "stable", "drifting", "diverged", "cancelled", "failed")
OUTCOME_HELP = {
    "accurate": "stable, MAE within the threshold",
    "inaccurate": "stable, MAE above the threshold",
    "stable": "stable, no MAE to judge (e.g. still water)",
    "drifting": "completed, but the water level drifted or mass changed beyond the threshold",
    "diverged": "stopped by the divergence guard",
    "cancelled": "cancelled before the end",
    "failed": "the task raised an error",
}
DEFAULT_MAE_THRESHOLD = 0.05  # fraction: 5 % amplitude or phase error
DEFAULT_DRIFT_THRESHOLD_M = 0.01  # m of mean water level
DEFAULT_MASS_THRESHOLD = 0.02  # relative fluid-mass change


def number(value) -> float:
    """A metric as a float: None, missing, non-numeric or non-finite gives NaN."""
    if isinstance(value, bool) or value is None:
        return math.nan
    try:
        v = float(value)
    except (TypeError, ValueError):
        return math.nan
    return v if math.isfinite(v) else math.nan


def worst_mae(summary: dict | None) -> float:
    """max(mae_a, mae_p) as a fraction; NaN when neither is known."""
    if not summary:
        return math.nan
    vals = [number(summary.get("mae_a")), number(summary.get("mae_p"))]
    vals = [v for v in vals if not math.isnan(v)]
    return max(vals) if vals else math.nan


def gauge_value(summary: dict | None, gauge: str, quantity: str) -> float:
    if not summary:
        return math.nan
    per_gauge = summary.get("gauges") or {}
    entry = per_gauge.get(gauge)
    return number(entry.get(quantity)) if isinstance(entry, dict) else math.nan


def gauge_names(rows: Iterable[dict]) -> list[str]:
    names: list[str] = []
    for row in rows:
        for name in ((row.get("summary") or {}).get("gauges") or {}):
            if name not in names:
                names.append(name)
    return names


def _three_finest(dx: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    ok = ~np.isnan(f)
    dx, f = dx[ok], f[ok]
    order = np.argsort(dx)
    dx, f = dx[order], f[order]
    note = ""
    if dx.size > 3:
        note = f"{dx.size} resolutions with a value: GCI from the three finest"
        dx, f = dx[:3], f[:3]
    return dx, f, note


def gci_series(dx: Iterable[float], values: Iterable[float], fs: float = 1.25) -> dict:
    """metrics.gci over the three finest resolutions with a finite value, plus the inputs used."""
    dx_arr = np.array([number(v) for v in dx], dtype=float)
    f_arr = np.array([number(v) for v in values], dtype=float)
    h, f, note = _three_finest(dx_arr, f_arr)
    out = {"dx": h.tolist(), "values": f.tolist()}
    if h.size < 3 or len(set(h.tolist())) < 3:
        base = {"order": None, "f_extrapolated": None, "gci_fine": None, "ratio": None, "gci_coarse": None,
                "asymptotic_ratio": None}
        return {**base, **out, "note": f"needs three resolutions with a value, have {h.size}"}
    res = metrics.gci(h, f, fs=fs)
    res["note"] = "; ".join(n for n in (note, res.get("note", "")) if n)
    return {**res, **out}


def gci_per_gauge(rows: list[dict], quantity: str = "wave_height_m", fs: float = 1.25) -> dict:
    """Observed order, Richardson extrapolation and GCI of `quantity` at each gauge over a resolution study.

    Only completed runs count. Returns {"quantity", "gauges": {name: gci_series result}, "note"}.
    """
    good = [r for r in rows if r.get("status") in GOOD_STATUSES and r.get("summary")]
    names = gauge_names(good)
    out = {"quantity": quantity, "gauges": {}, "note": ""}
    if not names:
        out["note"] = f"no per-gauge {quantity} on record (no wave, or no completed run)"
        return out
    dx = [number(r.get("dx")) for r in good]
    for name in names:
        out["gauges"][name] = gci_series(dx, [gauge_value(r["summary"], name, quantity) for r in good], fs)
    return out


def gci_scalar(rows: list[dict], quantity: str, fs: float = 1.25) -> dict:
    """The same for a top-level summary metric (e.g. mae_a, water_level_drift_m)."""
    good = [r for r in rows if r.get("status") in GOOD_STATUSES and r.get("summary")]
    return {"quantity": quantity,
            **gci_series([number(r.get("dx")) for r in good], [number(r["summary"].get(quantity)) for r in good], fs)}


def fit_power_law(dx: Iterable[float], error: Iterable[float]) -> dict | None:
    """Least-squares fit error = C dx^p in log-log; None with fewer than two positive finite points.

    Returns {"C", "p", "n", "r2"}.
    """
    pts = [(number(h), number(e)) for h, e in zip(dx, error)]
    pts = [(h, e) for h, e in pts if h > 0 and e > 0]
    if len({h for h, _ in pts}) < 2:
        return None
    x = np.log([h for h, _ in pts])
    y = np.log([e for _, e in pts])
    p, lnc = np.polyfit(x, y, 1)
    resid = y - (p * x + lnc)
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum(resid ** 2)) / ss_tot if ss_tot > 0 else 1.0
    return {"C": float(math.exp(lnc)), "p": float(p), "n": len(pts), "r2": r2}


def mae_table(rows: list[dict]) -> list[dict]:
    """One line per run: dx, method, status, MAE_a, MAE_p (fractions), cost."""
    table = []
    for r in rows:
        s = r.get("summary") or {}
        particles, steps = number(s.get("particles")), number(s.get("steps"))
        table.append({
            "label": r.get("label", {}), "dx": number(r.get("dx")), "method": r.get("method"),
            "status": r.get("status"), "mae_a": number(s.get("mae_a")), "mae_p": number(s.get("mae_p")),
            "wall_time_s": number(s.get("wall_time_s")), "particles": particles, "steps": steps,
            "particle_steps": particles * steps,
        })
    return table


def wave_table(rows: list[dict]) -> list[dict]:
    """One line per wave of a wave matrix: the worst MAE_a and MAE_p over its gauges, the incident height's
    decay per wavelength, K_r, the drift in wave heights and the mass change (None where not measured)."""
    table = []
    for r in rows:
        s = r.get("summary") or {}
        gauges = [g for g in (s.get("gauges") or {}).values() if isinstance(g, dict)]
        worst = {}
        for key in ("mae_a", "mae_p"):
            vals = [number(g.get(key)) for g in gauges]
            vals = [v for v in vals if math.isfinite(v)]
            worst[key] = max(vals) if vals else None
        spec = r.get("spec")
        height = spec.wave.height if spec is not None else None
        drift = s.get("water_level_drift_m")
        table.append({
            "label": r.get("label", {}), "status": r.get("status"), "dx": number(r.get("dx")),
            "gauges": len(gauges), "worst_mae_a": worst["mae_a"], "worst_mae_p": worst["mae_p"],
            "height_decay_per_wavelength": s.get("height_decay_per_wavelength"),
            "reflection_coefficient": s.get("reflection_coefficient"),
            "drift_over_height": drift / height if drift is not None and height else None,
            "mass_change_rel": s.get("mass_change_rel"),
            "theory": (s.get("wave_theory") or {}).get("used"),
        })
    return table


SEED_FIGURES = ("hs_error", "tp_error", "hs_error_vs_linear", "spectral_error", "spectral_error_linear", "nrmse", "correlation",
                "reflection_coefficient_spectral", "reflection_coefficient_spectral_linear", "mass_change_rel")
"""The figures of a sea (validation.sea, summary.json's top level) a seeds campaign gives over its seeds."""


def seed_table(rows: list[dict]) -> list[dict]:
    """One line per figure of SEED_FIGURES over the completed runs of a seeds campaign: n, the mean, the
    spread (sample standard deviation, ddof 1), the least and the largest (None where no run gave it)."""
    table = []
    for key in SEED_FIGURES:
        vals = [number((r.get("summary") or {}).get(key)) for r in rows if r.get("status") == "completed"]
        vals = [v for v in vals if math.isfinite(v)]
        n = len(vals)
        table.append({"figure": key, "n": n, "mean": sum(vals) / n if n else None,
                      "spread": statistics.stdev(vals) if n > 1 else None,
                      "min": min(vals) if n else None, "max": max(vals) if n else None})
    return table


def outcome(row: dict, mae_threshold: float = DEFAULT_MAE_THRESHOLD,
            drift_threshold_m: float = DEFAULT_DRIFT_THRESHOLD_M,
            mass_threshold: float = DEFAULT_MASS_THRESHOLD) -> str:
    """The stability-map class of one run (see OUTCOMES)."""
    status = row.get("status")
    if status in ("diverged", "cancelled", "failed"):
        return status
    s = row.get("summary")
    if status != "completed" or not s:
        return "failed"
    drift = abs(number(s.get("water_level_drift_m")))
    mass = abs(number(s.get("mass_change_rel")))
    if drift > drift_threshold_m or mass > mass_threshold:
        return "drifting"
    err = worst_mae(s)
    if math.isnan(err):
        return "stable"
    return "accurate" if err <= mae_threshold else "inaccurate"


def divergence_time(row: dict) -> float:
    """Simulated time (s) at which a diverged run stopped; NaN otherwise."""
    if row.get("status") != "diverged":
        return math.nan
    return number((row.get("summary") or {}).get("t_end"))


def pareto_front(cost: Iterable[float], error: Iterable[float]) -> list[int]:
    """Indices of the non-dominated points (lower cost and lower error are better), by increasing cost."""
    pts = [(number(c), number(e), i) for i, (c, e) in enumerate(zip(cost, error))]
    pts = sorted((c, e, i) for c, e, i in pts if c > 0 and e > 0)
    front, best = [], math.inf
    for c, e, i in pts:
        if e < best:
            front.append(i)
            best = e
    return front
