"""The planner: the coarsest dx0 that meets a target MAE, and what it will cost, before anything runs.

`plan(spec, target_mae, store)` looks in the store for runs of the same case at
other resolutions (every field equal except resolution.dx and duration). With
at least three completed runs with an MAE it fits error = C dx^p and solves for
dx; otherwise it takes the coarsest recorded dx that met the target. Costs:
particles from engine.case.estimate_particles, steps = duration / dt with
dt = cfl h / c0 (or the case's fixed dt), wall time = particle-steps / the
measured particle-steps per second on record (default DEFAULT_RATE). A wave with
no run of its own on record takes its dx from a dimensionless fit of every wave
run on record (a wave matrix): error against H/dx0, kd and H/L.
The error is max(mae_a, mae_p), a fraction.
"""

from __future__ import annotations

import json
import math
import statistics

import numpy as np

from engine.case import CaseSpec, estimate_particles, resolve_case, sound_speed
from engine.waves.stokes import wavenumber
from validation.convergence import fit_power_law, number, worst_mae
from validation.report import jsonable
from workflows.store import Store

DEFAULT_RATE = 1.5e6  # particle-steps per second when nothing is on record
STANDARD_DX = (0.04, 0.02, 0.01)


def _match_form(spec: CaseSpec) -> str:
    data = spec.model_dump(mode="json")
    data.pop("duration", None)
    data.get("resolution", {}).pop("dx", None)
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


def matching_records(spec: CaseSpec, store: Store) -> list[dict]:
    """Stored runs of the same case at any dx and duration: {key, dx, duration, status, mae_a, mae_p, error, summary}."""
    want = _match_form(spec)
    out = []
    for key, other, summary in store.records():
        if _match_form(other) != want:
            continue
        out.append({"key": key, "dx": other.resolution.dx, "duration": other.duration,
                    "status": summary.get("status"), "mae_a": number(summary.get("mae_a")),
                    "mae_p": number(summary.get("mae_p")), "error": worst_mae(summary), "summary": summary})
    return sorted(out, key=lambda r: -r["dx"])


def step_estimate(spec: CaseSpec) -> tuple[float, int]:
    """(dt, steps): the case's fixed dt, or cfl h / c0; steps to reach the duration."""
    h = spec.resolution.h_over_dx * spec.resolution.dx
    dt = spec.numerics.dt if spec.numerics.dt is not None else spec.numerics.cfl * h / sound_speed(spec)
    return dt, int(math.ceil(spec.duration / dt))


def cost_estimate(spec: CaseSpec, dx: float, rate: float, particle_factor: float = 1.0) -> dict:
    """Particles, steps, particle-steps and wall time (s) of the case at dx; valid False with the reason if refused.

    particles is engine.case.estimate_particles (fluid + 10 %); the wall time counts particles x
    particle_factor (all particles the engine steps, ghosts and open-boundary layers included, as
    measured on record) x steps / rate.
    """
    try:
        at_dx = resolve_case(spec, {"resolution.dx": dx})
    except ValueError as e:
        return {"dx": dx, "valid": False, "reason": str(e)}
    dt, steps = step_estimate(at_dx)
    particles = estimate_particles(at_dx)
    stepped = float(particles) * particle_factor
    return {"dx": dx, "valid": True, "particles": particles, "particles_stepped": int(round(stepped)), "dt": dt,
            "steps": steps, "particle_steps": stepped * steps, "wall_time_s": stepped * steps / rate}


def measured_rate(records: list[dict], store: Store) -> tuple[float, str]:
    """Median measured particle-steps/s: of the matching runs, else of any run on record, else the default."""
    rates = [number(r["summary"].get("particle_steps_per_s")) for r in records if r["status"] == "completed"]
    rates = [v for v in rates if v > 0]
    if rates:
        return statistics.median(rates), f"median of {len(rates)} run(s) of this case on record"
    rates = [number(s.get("particle_steps_per_s")) for _, _, s in store.records() if s.get("status") == "completed"]
    rates = [v for v in rates if v > 0]
    if rates:
        return statistics.median(rates), f"median of {len(rates)} run(s) of other cases on record"
    return DEFAULT_RATE, "default (nothing on record)"


def nice_floor(dx: float) -> float:
    """dx rounded down to two significant figures (a conservative, readable dx)."""
    if not dx > 0:
        return dx
    scale = 10 ** (math.floor(math.log10(dx)) - 1)
    return math.floor(dx / scale + 1e-9) * scale


def particle_factor(spec: CaseSpec, records: list[dict]) -> float:
    """Median ratio of the particles a run stepped (summary 'particles') to estimate_particles; 1 without records."""
    ratios = []
    for r in records:
        try:
            est = estimate_particles(resolve_case(spec, {"resolution.dx": r["dx"]}))
        except ValueError:
            continue
        actual = number(r["summary"].get("particles"))
        if est > 0 and actual > 0:
            ratios.append(actual / est)
    return statistics.median(ratios) if ratios else 1.0


def _estimates_vs_record(spec: CaseSpec, records: list[dict], rate: float, factor: float) -> list[dict]:
    """How the cost estimates compare with each matching run on record (same duration as that run)."""
    out = []
    for r in records:
        s = r["summary"]
        try:
            at = resolve_case(spec, {"resolution.dx": r["dx"], "duration": r["duration"]})
        except ValueError:
            continue
        dt, steps = step_estimate(at)
        particles = estimate_particles(at)
        out.append({"dx": r["dx"], "key": r["key"], "particles_estimated": particles,
                    "particles": number(s.get("particles")), "steps_estimated": steps, "steps": number(s.get("steps")),
                    "wall_time_estimated_s": particles * factor * steps / rate,
                    "wall_time_s": number(s.get("wall_time_s"))})
    return out


MIN_DIMENSIONLESS_RUNS = 6  # runs a dimensionless fit needs (4 coefficients, 2 to spare)


def wave_numbers(spec: CaseSpec) -> tuple[float, float, float]:
    """(H/dx0, kd, H/L) of a wave case, kd and L from linear dispersion."""
    k = wavenumber(spec.wave.period, spec.water_depth)
    return spec.wave.height / spec.resolution.dx, k * spec.water_depth, spec.wave.height * k / (2 * math.pi)


def dimensionless_fit(store: Store) -> dict | None:
    """ln(error) = c0 + c1 ln(H/dx0) + c2 kd + c3 ln(H/L) by least squares over every completed wave-tank run
    on record with an MAE (a wave matrix and the studies), or None with fewer than MIN_DIMENSIONLESS_RUNS
    runs or a degenerate design (fewer than three distinct H/dx0 or two distinct kd)."""
    rows = []
    for _, other, summary in store.records():
        err = worst_mae(summary)
        if other.scene != "wave_tank" or summary.get("status") != "completed" or not (err > 0 and math.isfinite(err)):
            continue
        rows.append((*wave_numbers(other), err))
    if len(rows) < MIN_DIMENSIONLESS_RUNS:
        return None
    a = np.array(rows)
    if len(np.unique(np.round(a[:, 0], 6))) < 3 or len(np.unique(np.round(a[:, 1], 6))) < 2:
        return None
    design = np.column_stack([np.ones(len(a)), np.log(a[:, 0]), a[:, 1], np.log(a[:, 2])])
    coef, *_ = np.linalg.lstsq(design, np.log(a[:, 3]), rcond=None)
    resid = np.log(a[:, 3]) - design @ coef
    return {"coefficients": [float(c) for c in coef], "n": len(a),
            "rms_log_error": float(np.sqrt(np.mean(resid ** 2))),
            "form": "ln(error) = c0 + c1 ln(H/dx0) + c2 kd + c3 ln(H/L)"}


def dimensionless_dx(spec: CaseSpec, fit: dict, target_mae: float) -> tuple[float, float] | None:
    """(dx0, predicted error at it) for the target from the dimensionless fit; None when the fitted error does
    not fall with H/dx0 (c1 >= 0)."""
    c0, c1, c2, c3 = fit["coefficients"]
    if c1 >= 0:
        return None
    _, kd, steep = wave_numbers(spec)
    ratio = math.exp((math.log(target_mae) - c0 - c2 * kd - c3 * math.log(steep)) / c1)
    dx = nice_floor(spec.wave.height / ratio)
    return dx, math.exp(c0 + c1 * math.log(spec.wave.height / dx) + c2 * kd + c3 * math.log(steep))


def plan(spec: CaseSpec, target_mae: float, store: Store, candidates: tuple[float, ...] = STANDARD_DX) -> dict:
    """The recommendation: {recommended_dx, basis, predicted_error, estimate, fit, records, estimates, rate, note}."""
    if not (isinstance(target_mae, (int, float)) and target_mae > 0 and math.isfinite(target_mae)):
        raise ValueError(f"target MAE must be a positive fraction (e.g. 0.02 for 2 %), got {target_mae!r}")
    records = matching_records(spec, store)
    rate, rate_basis = measured_rate(records, store)
    factor = particle_factor(spec, records)
    usable = [r for r in records if r["status"] == "completed" and r["error"] > 0]
    passes = [r for r in usable if r["error"] <= target_mae]
    misses = [r for r in usable if r["error"] > target_mae]
    fit = fit_power_law([r["dx"] for r in usable], [r["error"] for r in usable]) \
        if len({r["dx"] for r in usable}) >= 3 else None
    out = {"case": spec.name, "target_mae": target_mae, "recommended_dx": None, "basis": "none",
           "predicted_error": None, "estimate": None, "fit": fit,
           "records": [{k: r[k] for k in ("key", "dx", "duration", "status", "mae_a", "mae_p", "error")} for r in records],
           "rate": {"particle_steps_per_s": rate, "basis": rate_basis, "particle_factor": factor}, "note": ""}
    choice = []  # (dx, basis, predicted error)
    if passes:
        best = max(passes, key=lambda r: r["dx"])
        choice.append((best["dx"], "record", best["error"]))
    if fit is not None and fit["p"] > 0:
        dx_fit = nice_floor((target_mae / fit["C"]) ** (1.0 / fit["p"]))
        if not any(r["dx"] <= dx_fit for r in misses):  # a run at least as fine missed: do not trust the fit there
            choice.append((dx_fit, "fit", fit["C"] * dx_fit ** fit["p"]))
    elif fit is not None:
        out["note"] = f"fitted order p = {fit['p']:.2f} <= 0: the error does not fall with dx on record; "
    if not choice and not usable and spec.scene == "wave_tank":
        dfit = dimensionless_fit(store)
        out["dimensionless_fit"] = dfit
        pick = dimensionless_dx(spec, dfit, target_mae) if dfit is not None else None
        if pick is not None:
            choice.append((pick[0], "dimensionless", pick[1]))
    if choice:
        dx, basis, err = max(choice, key=lambda c: c[0])
        est = cost_estimate(spec, dx, rate, factor)
        out.update(recommended_dx=dx, basis=basis, predicted_error=err, estimate=est)
        if not est["valid"]:
            out["note"] += f"dx = {dx:g} m is refused by the case checks ({est['reason']}); "
        if basis == "dimensionless":
            d = out["dimensionless_fit"]
            out["note"] += (f"no run of this case on record: from {d['form']} fitted to {d['n']} wave runs "
                            f"(rms error of the fit {d['rms_log_error']:.2f} in ln)")
        else:
            out["note"] += ("coarsest dx on record that met the target" if basis == "record"
                            else f"from error = {fit['C']:.3g} dx^{fit['p']:.2f} fitted to {fit['n']} runs")
    elif usable:
        finest = min(usable, key=lambda r: r["dx"])
        out["basis"] = "record"
        out["note"] += (f"no run on record meets the target: the finest, dx = {finest['dx']:g} m, gave "
                        f"{100 * finest['error']:.3g} %; run finer resolutions (e.g. a study down to "
                        f"{finest['dx'] / 2:g} m)")
    else:
        out["note"] = ("nothing on record for this case with an MAE: run a resolution study first "
                       "(wavetank study); costs below for the standard dx list")
    dxs = sorted(set(candidates) | ({out["recommended_dx"]} if out["recommended_dx"] else set()), reverse=True)
    out["estimates"] = [cost_estimate(spec, dx, rate, factor) for dx in dxs]
    out["estimates_vs_record"] = _estimates_vs_record(spec, records, rate, factor)
    return jsonable(out)
