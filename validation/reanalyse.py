"""Recompute the metrics of finished runs from their files, with the analysis rules of this version.

    wavetank reanalyse ps04 var/store/runs/222a065d788d1304 ... [--update]

Each directory needs case.yaml (the resolved case) and gauges.nc (time, eta); its summary.json,
when present, gives the figures the run was stored with, printed beside the new ones. Nothing is
written unless `--update` is given: then each summary.json gets the new metrics (the old ones under
`reanalysed.previous`). The mass change is recomputed when gauges.nc holds the `fluid_mass`
series; for older files it stays as the run computed it. A beach run's run-up keys are
recomputed from its runup.csv (validation.beach.runup_keys). Used when an analysis rule changes
(validation/analysis.py, CHANGELOG.md) to put old runs on the new footing.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from engine.case import CaseSpec
from validation.analysis import analyse, analysis_window

# recomputed from gauges.nc; the mass change too when the file holds the fluid_mass series
NOW_KEYS = ("mae_a", "mae_p", "n_extrema", "reflection_coefficient", "wave_height_m", "water_level_drift_m")
KEYS = NOW_KEYS + ("mass_change_rel",)
# recomputed from runup.csv for a beach run
RUNUP_KEYS = ("runup_m", "runup_max_m", "runup_raw_m", "runup_raw_max_m", "runup_particle_m", "runup_particle_max_m",
              "runup_ratio", "runup_ratio_toe", "runup_maxima_m", "runup_periods", "runup_window_s", "runup_method")


def read_run(run_dir: Path) -> tuple[CaseSpec, np.ndarray, np.ndarray, np.ndarray]:
    """(spec, times, eta (time, gauge), fluid mass (empty in files without the series)) of a finished run's
    case.yaml and gauges.nc."""
    import xarray as xr

    spec = CaseSpec.model_validate(yaml.safe_load((run_dir / "case.yaml").read_text()))
    with xr.open_dataset(run_dir / "gauges.nc", decode_times=False) as ds:
        times = np.asarray(ds["time"].values, dtype=np.float64)
        eta = np.asarray(ds["eta"].values, dtype=np.float64).reshape(times.size, -1)
        mass = np.asarray(ds["fluid_mass"].values, dtype=np.float64) if "fluid_mass" in ds else np.zeros(0)
    return spec, times, eta, mass


def reanalyse(run_dir: Path) -> dict:
    """{"case", "window", "stored": {...}, "now": {...}} for one run directory."""
    spec, times, eta, mass = read_run(run_dir)
    now = analyse(spec, times, eta, mass)
    runup: tuple = ()
    if spec.beach is not None and (run_dir / "runup.csv").exists():  # the run-up of a beach run
        from validation.beach import read_runup_csv, runup_keys

        now.update(runup_keys(spec, read_runup_csv(run_dir / "runup.csv")))
        runup = tuple(k for k in RUNUP_KEYS if k in now)
    keys = (KEYS if mass.size else NOW_KEYS) + runup
    stored = {}
    if (run_dir / "summary.json").exists():
        stored = json.loads((run_dir / "summary.json").read_text())
    win = analysis_window(spec, spec.gauges[0].x) if spec.gauges else None
    return {"case": spec.name, "dx": spec.resolution.dx, "t_end": float(times[-1]) if times.size else None,
            "window": [win[0], min(win[1], float(times[-1]))] if win and times.size else None,
            "stored": {k: stored.get(k) for k in KEYS + runup},
            "now": {k: now.get(k) for k in keys},
            "gauges": now.get("gauges")}


def updated_summary(summary: dict, result: dict) -> dict:
    """summary with result["now"]'s metrics, the stored figures kept under reanalysed.previous."""
    out = dict(summary)
    out["reanalysed"] = {"previous": {k: summary.get(k) for k in KEYS + RUNUP_KEYS if k in summary or k in KEYS},
                         "window": result["window"]}
    if result.get("gauges") is not None:
        out["gauges"] = json.loads(json.dumps(result["gauges"], default=float))
    out.update(result["now"])
    return out
