"""What a run has shown so far: its metrics from its files, finished or not, with crests and troughs apart.

    wavetank info p01 [beach02 ...] [--checkpoint]

For a finished run (case.yaml and gauges.nc in the directory) the gauges are read from gauges.nc; for
one still running or stopped (only OUT/checkpoint.npz of `wavetank run --checkpoint-every`), from the samples the checkpoint holds, so the figures are those of the run up to
its checkpoint's time (the analysis window is cut there, as for a run that stopped early). `--checkpoint`
reads the checkpoint even where gauges.nc exists.

Printed as one JSON object per run: the time reached, steps, wall time and particle-steps/s (checkpoint
only), the summary's wave metrics (validation.analysis.analyse), MAE_a and MAE_p split into crests and
troughs with their signs (validation.metrics.extrema_errors, in % of H/2 and of T; for an irregular wave
its spectral and focus figures, validation.sea, instead), and for a beach the
run-up, the slope gauges' heights and mean levels with the set-down beside them (validation.beach.
beach_metrics) from runup.csv or the checkpoint's run-up record; from a beach checkpoint also where the
fluid mass sits against t = 0 (`mass_regions`: R1, the flat bottom, the wet and the dry slope, as kg/m and as
the change of the mean level over each; validation.beach.mass_by_region). Nothing is written.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from engine.case import CaseSpec
from validation import metrics
from validation.analysis import analyse, gauge_window, reference_series
from validation.reanalyse import read_run

CHECKPOINT = "checkpoint.npz"
RECORD_PREFIX = "record.beach."


def load_run(run_dir: Path, prefer_checkpoint: bool = False) -> dict:
    """{"spec", "source", "times", "eta", "mass", "beach" (a BeachRecord or None), "progress" (dict)}."""
    ck = run_dir / CHECKPOINT
    finished = (run_dir / "case.yaml").exists() and (run_dir / "gauges.nc").exists()
    if ck.exists() and (prefer_checkpoint or not finished):
        return _from_checkpoint(ck)
    if not finished:
        raise FileNotFoundError(f"{run_dir}: neither case.yaml with gauges.nc nor {CHECKPOINT}")
    spec, times, eta, mass = read_run(run_dir)
    beach = None
    if spec.beach is not None and (run_dir / "runup.csv").exists():
        from validation.beach import BeachRecord, read_runup_csv

        beach = BeachRecord()
        beach.set_series(read_runup_csv(run_dir / "runup.csv"))
    progress = {}
    if (run_dir / "summary.json").exists():
        s = json.loads((run_dir / "summary.json").read_text())
        progress = {k: s.get(k) for k in ("status", "t_end", "steps", "wall_time_s", "particle_steps_per_s")}
        if s.get("density_excursions"):
            progress["density_excursions"] = excursion_headline(s["density_excursions"])
    return {"spec": spec, "source": "gauges.nc", "times": times, "eta": eta, "mass": mass,
            "beach": beach, "progress": progress}


def excursion_headline(ex: dict) -> dict:
    """count, longest (ms), rho/rho0 extremes of a run's density excursions, and the one open, if any."""
    return {"count": ex["count"], "longest_ms": round(1e3 * ex["longest_s"], 3),
            "rho_min": round(ex["rho_min"], 4), "rho_max": round(ex["rho_max"], 4), "open": ex.get("open")}


def _from_checkpoint(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        st = {k: z[k] for k in z.files}
    spec = CaseSpec.model_validate_json(str(st["case"]))
    times = np.asarray(st["samples.t"], dtype=np.float64)
    eta = np.asarray(st["samples.eta"], dtype=np.float64).reshape(times.size, -1)
    mass = np.asarray(st["samples.mass"], dtype=np.float64)
    beach = None
    if RECORD_PREFIX + "runup_t" in st:  # the beach observers' record (BeachRecord.state)
        from validation.beach import BeachRecord

        beach = BeachRecord()
        beach.load_state({k[len(RECORD_PREFIX):]: v for k, v in st.items() if k.startswith(RECORD_PREFIX)})
    wall = float(st["wall_time_s"])
    steps = int(st["steps"])
    n_sum = float(st["n_sum"])
    progress = {"status": "running or stopped", "t": float(st["t"]), "duration": spec.duration, "steps": steps,
                "wall_time_s": wall, "particles": int(st["n"]), "numba_threads": int(st["numba_threads"]),
                "particle_steps_per_s": n_sum / wall if wall > 0 else None,
                "wall_s_per_simulated_s": wall / float(st["t"]) if float(st["t"]) > 0 else None,
                **{k: int(st[k]) for k in ("particles_lost", "wall_corrections") if k in st}}
    if "density_excursions" in st:  # engine.simulation: spells of density outside [0.8, 1.2] rho0 that relaxed
        ex = json.loads(str(st["density_excursions"]))
        progress["density_excursions"] = excursion_headline({**ex["record"], "open": ex["open"]})
    restarts = json.loads(str(st["restarts"])) if "restarts" in st else []  # engine.checkpoint: another dt
    if restarts:
        progress["restarts"] = restarts
    n = int(st["n"])
    particles = ({f: np.asarray(st[f"p.{f}"])[:n] for f in ("x", "m", "kind")}
                 if all(f"p.{f}" in st for f in ("x", "m", "kind")) else None)
    return {"spec": spec, "source": str(path), "times": times, "eta": eta, "mass": mass, "beach": beach,
            "progress": progress, "particles": particles}


def _pct(v):
    return None if v is None else round(100.0 * v, 3)


def summarise(run: dict) -> dict:
    """The figures of one loaded run (see the module docstring)."""
    spec, times, eta = run["spec"], run["times"], run["eta"]
    out = {"case": spec.name, "dx": spec.resolution.dx, "source": run["source"], **run["progress"]}
    if times.size == 0:
        out["reason"] = "no gauge samples yet"
        return out
    a = analyse(spec, times, eta, run["mass"])
    for k in ("mae_a", "mae_p"):
        out[k + "_pct"] = _pct(a.get(k))
    for k in ("n_extrema", "wave_height_m", "wave_height_ref_m", "reflection_coefficient",
              "water_level_drift_m", "mass_change_rel", "mae_a_reason"):
        if a.get(k) is not None:
            out[k] = a[k]
    if spec.scene != "still_water" and spec.wave.irregular:
        for k in ("hs_error", "tp_error", "spectral_error", "nrmse", "correlation", "reflection_coefficient_spectral",
                  "focus_crest_ratio", "focus_time_error", "focus_place_error"):
            if a.get(k) is not None:
                out[k] = a[k]
    elif spec.scene != "still_water" and spec.gauges:  # a regular wave's crests and troughs
        ref = reference_series(spec, times)
        split = {}
        for g, gauge in enumerate(spec.gauges):
            win = gauge_window(spec, gauge.x, float(times[-1]))
            if win is None:
                continue
            e = metrics.extrema_errors(times, eta[:, g], ref[:, g], spec.wave.height, spec.wave.period, window=win)
            split[gauge.name] = {kind: {"n": v["n"], "amplitude_pct": _pct(v["amplitude"]),
                                        "amplitude_abs_pct": _pct(v["amplitude_abs"]),
                                        "time_pct_T": _pct(v["time"]), "time_abs_pct_T": _pct(v["time_abs"])}
                                 for kind, v in e.items()}
            split[gauge.name]["window_s"] = [round(win[0], 3), round(win[1], 3)]
        out["extrema"] = split
    if run["beach"] is not None and spec.beach is not None:
        from validation.beach import beach_metrics

        r = beach_metrics(spec, run["beach"], times, eta)
        for k in BEACH_KEYS:
            if r.get(k) is not None:
                out[k] = r[k]
    if run.get("particles") is not None and spec.beach is not None:
        out["mass_regions"] = mass_regions(spec, run["particles"])
    return out


def mass_regions(spec: CaseSpec, particles: dict) -> dict:
    """Where a beach tank's fluid mass sits now against t = 0 (validation.beach.mass_by_region; the
    t = 0 particles are the scene's as built)."""
    from engine.scene.build import build_scene
    from validation.beach import mass_by_region, mass_change_by_region

    sc = build_scene(spec)
    start = mass_by_region(spec, sc.x, sc.m, sc.kind, rho0=sc.rho0)
    now = mass_by_region(spec, particles["x"], particles["m"], particles["kind"], rho0=sc.rho0)
    return {"now": now, "change": mass_change_by_region(now, start)}


BEACH_KEYS = ("runup_m", "runup_ratio", "runup_raw_m", "runup_periods", "runup_window_s", "runup_maxima_m",
              "runup_connected_m", "runup_connected_ratio", "runup_connected_maxima_m", "runup_particle_m",
              "runup_hunt_m", "runup_m_reason", "wave_height_G1_m", "shoaling_G1_m", "wave_height_G1_ratio",
              "mean_level_G1_m", "setdown_G1_m", "wave_height_G2_m", "mean_level_G2_m", "setdown_G2_m",
              "water_level_drift_net_m", "reflection_coefficient", "incident_height_m", "incident_height_ratio",
              "reflection_factor_G1", "wave_height_G1_incident_m", "wave_height_G1_incident_ratio")
