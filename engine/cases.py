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
    # a fluid zone two peak wavelengths long (L_p = 2.571 m at Tp = 1.4 s, d = 0.5 m) between relaxation zones
    # of one; 300 components repeat after 120 Tp, past the 107 Tp the farthest gauge's window holds
    "jonswap": {
        "name": "jonswap",
        "scene": "wave_tank",
        "water_depth": 0.5,
        "wave": {"theory": "irregular", "spectrum": "jonswap", "hs": 0.1, "tp": 1.4, "gamma": 3.3,
                 "components": 300, "seed": 0, "ramp_periods": 2},
        "tank": {"length": 10.285, "relaxation_length": None},
        "resolution": {"dx": 0.02},
        "boundary": "open_relaxation",
        "duration": 160.0,
        "gauges": [{"name": "G1", "x": 3.214}, {"name": "G2", "x": 4.5}, {"name": "G3", "x": 5.785},
                   {"name": "G4", "x": 7.071}, {"name": "mf_a", "x": 4.821}, {"name": "mf_b", "x": 5.078},
                   {"name": "mf_c", "x": 5.464}],
        "probes": [{"name": "centre_bottom", "x": 5.142, "z": -0.45}],
    },
    # the same tank; the group's crests meet at the fluid zone's centre, 20 s in (8.1 s is the earliest the
    # ramp and the peak's travel allow)
    "focused-group": {
        "name": "focused-group",
        "scene": "wave_tank",
        "water_depth": 0.5,
        "wave": {"theory": "irregular", "spectrum": "focused", "tp": 1.4, "gamma": 3.3, "components": 200,
                 "crest": 0.06, "focus_x": 5.142, "focus_t": 20.0, "ramp_periods": 2},
        "tank": {"length": 10.285, "relaxation_length": None},
        "resolution": {"dx": 0.02},
        "boundary": "open_relaxation",
        "duration": 26.0,
        "gauges": [{"name": "before_0.5Lp", "x": 3.857}, {"name": "before_0.25Lp", "x": 4.5},
                   {"name": "before_0.1Lp", "x": 4.885}, {"name": "focus", "x": 5.142},
                   {"name": "after_0.1Lp", "x": 5.399}, {"name": "after_0.25Lp", "x": 5.785},
                   {"name": "after_0.5Lp", "x": 6.428}],
        "probes": [{"name": "focus_bottom", "x": 5.142, "z": -0.45}],
    },
}

DESCRIPTIONS = {
    "still-water": "water at rest, d = 0.5 m, closed 1 m tank, dx0 = 0.02 m, 3 s",
    "paper-stokes": "second-order Stokes wave T = 1.2 s, H = 0.1 m, d = 0.5 m, 6.03 m open tank (Zhu et al. 2021, case A)",
    "paper-beach": "regular wave run-up on a 1:6 beach, T = 2 s, H = 0.16 m, toe depth 0.7 m (Zhu et al. 2021, case B)",
    "jonswap": "JONSWAP sea Hs = 0.1 m, Tp = 1.4 s, gamma 3.3, d = 0.5 m, a fluid zone of two peak wavelengths, 160 s",
    "focused-group": "NewWave focused group, crest 0.06 m, Tp = 1.4 s, d = 0.5 m, focused at the fluid zone's centre at 20 s",
}


def builtin_case(name: str) -> dict:
    if name not in BUILTIN:
        raise KeyError(f"no built-in case '{name}'; built-in: {', '.join(sorted(BUILTIN))}")
    return copy.deepcopy(BUILTIN[name])


def builtin_spec(name: str, overrides: dict | None = None) -> CaseSpec:
    return resolve_case(builtin_case(name), overrides)
