"""Built-in named cases (plain dicts; `wavetank cases` lists them)."""

from __future__ import annotations

import copy

from engine.case import CaseSpec, resolve_case

BUILTIN: dict[str, dict] = {
    "still-water": {
        "name": "still-water",
        "scene": "still_water",
        "water_depth": 0.5,
        "tank": {"length": 1.0},
        "resolution": {"dx": 0.02},
        "duration": 3.0,
        "gauges": [{"name": "centre", "x": 0.5}],
        "probes": [{"name": "bottom", "x": 0.5, "z": -0.48}],
    },
    "paper-stokes": {
        "name": "paper-stokes",
        "scene": "wave_tank",
        "water_depth": 0.5,
        "wave": {"theory": "stokes2", "height": 0.1, "period": 1.2, "ramp_periods": 2},
        "tank": {"length": 6.03, "relaxation_length": None},
        "resolution": {"dx": 0.01},
        "boundary": "open_relaxation",
        "duration": 20.0,
        "gauges": [{"name": "centre", "x": 3.015}],
        "probes": [{"name": "centre_bottom", "x": 3.015, "z": -0.45}],
    },
    "paper-beach": {
        "name": "paper-beach",
        "scene": "beach",
        "water_depth": 0.7,
        "wave": {"theory": "stokes2", "height": 0.16, "period": 2.0, "ramp_periods": 2},
        "tank": {"length": None, "relaxation_length": 5.0},
        "beach": {"slope": 0.16667, "toe_distance": 1.0},
        "resolution": {"dx": 0.01},
        "boundary": "open_relaxation",
        "duration": 40.0,
        "gauges": [{"name": "G1", "x": 7.02}, {"name": "G2", "x": 8.81}],
        "probes": [{"name": "toe_bottom", "x": 6.0, "z": -0.65}],
    },
}

DESCRIPTIONS = {
    "still-water": "water at rest, d = 0.5 m, closed 1 m tank, dx0 = 0.02 m, 3 s",
    "paper-stokes": "second-order Stokes wave T = 1.2 s, H = 0.1 m, d = 0.5 m, 6.03 m open tank (Zhu et al. 2021, case A)",
    "paper-beach": "regular wave run-up on a 1:6 beach, T = 2 s, H = 0.16 m, toe depth 0.7 m (Zhu et al. 2021, case B)",
}


def builtin_case(name: str) -> dict:
    if name not in BUILTIN:
        raise KeyError(f"no built-in case '{name}'; built-in: {', '.join(sorted(BUILTIN))}")
    return copy.deepcopy(BUILTIN[name])


def builtin_spec(name: str, overrides: dict | None = None) -> CaseSpec:
    return resolve_case(builtin_case(name), overrides)
