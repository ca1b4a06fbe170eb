"""The stability suite's cases as data: a built-in case, overrides, and the outcome the run must have.

test_must_fail.py and test_must_survive.py assert them; `python -m tests.stability.table [names]` runs
them and prints the table of docs/reliability.md (status, reason code, time of failure, wall time).
Each `t_fail` is the simulated time at which the run was stopped when the case was measured (one Numba
thread); tests only check it loosely (the code must be caught before `duration`).
The drift case pins the paper's particle creation (CLONE_CREATION) and the open particles' pressure
extrapolated at the inflow (EXTRAPOLATED_PRESSURE), which the defaults replace (docs/method.md): it measures
the drain they cause. The other rows run with the current defaults (docs/reliability.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

# paper-stokes in a short tank: fluid zone of one wavelength between relaxation zones of L/10 (L = 2.048 m)
TENTH = 0.2048
SHORT_TANK = {"tank.length": 2.46, "gauges": [{"name": "c", "x": 1.23}], "probes": []}
ONE_WAVELENGTH_TANK = {"tank.length": 2.05, "gauges": [{"name": "c", "x": 1.0}], "probes": []}
# the relaxation blend of method.md applied once per step (the default blends per unit time); two
# must-fail cases fail only with it, their per-time counterparts survive (MUST_SURVIVE)
LITERAL_BLEND = {"numerics.relaxation_steps_per_period": None}
# the mean-level controller (engine/boundary/level_control.py) off, as by default: the drift cases
# measure what the open boundary does without it
NO_LEVEL_CONTROL = {"numerics.experimental.level_control_periods": None}
# the paper's particle creation (a clone a zone width out per particle entering the tank; the default
# refills the zone's outer column): the drift case measures the drain it causes
CLONE_CREATION = {"numerics.experimental.open_creation": "clone"}
# the open particles' pressure extrapolated from the nodes at the inflow too (the default takes the
# theory's there): the drift case was measured with it
EXTRAPOLATED_PRESSURE = {"numerics.experimental.open_pressure": "extrapolate"}


@dataclass(frozen=True)
class StabilityCase:
    name: str
    case: str
    overrides: dict = field(default_factory=dict)
    status: str = "diverged"
    code: str | None = None
    t_fail: float | None = None  # measured (s of simulated time)
    slow: bool = False
    why: str = ""


MUST_FAIL = [
    StabilityCase("cfl_2_still_water", "still-water", {"resolution.dx": 0.05, "duration": 3.0, "numerics.cfl": 2.0},
                  code="density_out_of_band", t_fail=0.1045, why="CFL 2, ten times the default 0.2"),
    StabilityCase("cfl_1.5_still_water", "still-water", {"resolution.dx": 0.05, "duration": 3.0, "numerics.cfl": 1.5},
                  code="density_out_of_band", t_fail=0.1707, why="CFL 1.5"),
    StabilityCase("cfl_1_still_water", "still-water", {"resolution.dx": 0.05, "duration": 3.0, "numerics.cfl": 1.0},
                  code="wall_penetration", t_fail=0.792,
                  why="CFL 1: the lattice shakes apart more slowly and throws a particle through a wall"),
    StabilityCase("cfl_1.5_stokes", "paper-stokes", {"resolution.dx": 0.04, "duration": 3.0, "numerics.cfl": 1.5},
                  code="energy_growth", t_fail=0.14, why="CFL 1.5 in the open wave tank"),
    StabilityCase("fixed_dt_fast_flow", "paper-stokes", {"resolution.dx": 0.04, "duration": 4.0, "numerics.dt": 6.45e-4},
                  code="dt_bound", t_fail=1.3129,
                  why="fixed dt = 0.298 h/c0 (accepted) breaks 0.3 h/(c0 + |u|max) once the wave flows at 0.18 m/s"),
    StabilityCase("delta0_steep_wave", "paper-stokes",
                  {"resolution.dx": 0.04, "duration": 20.0, "numerics.delta": 0.0, "wave.height": 0.2},
                  code="density_out_of_band", t_fail=14.496, slow=True,
                  why="delta = 0 with H = 0.2 m (H/L = 0.098, 75 % of Miche's limit) over 20 s: density out of "
                      "band at the outflow surface (x = 6.02 m) at 14.50 s; with delta = 0.1 the same wave runs "
                      "20 s (steep_wave_delta0.1). H = 0.18 m runs 30 s with the theory's inflow pressure "
                      "(delta0_steep_wave_h0.18_30s)"),
    StabilityCase("open_only_steep_wave", "paper-stokes",
                  {"resolution.dx": 0.04, "duration": 8.0, "boundary": "open_only", "wave.height": 0.24,
                   **ONE_WAVELENGTH_TANK},
                  code="wall_penetration", t_fail=3.756, slow=True,
                  why="open_only (no relaxation zone, so tank.relaxation_length does not apply) with "
                      "H = 0.24 m in a one-wavelength tank: fluid crosses the floor"),
    StabilityCase("open_relaxation_tenth_wavelength", "paper-stokes",
                  {"resolution.dx": 0.04, "duration": 40.0, "tank.relaxation_length": TENTH, **SHORT_TANK,
                   **LITERAL_BLEND, **NO_LEVEL_CONTROL, **CLONE_CREATION, **EXTRAPOLATED_PRESSURE},
                  code="water_level_drift", t_fail=35.6, slow=True,
                  why="open_relaxation with zones L/10 long and the literal per-step blend: the tank drains, "
                      "the period-mean level falls by 0.5 H (5 cm) at 35.6 s"),
]

MUST_SURVIVE = [
    StabilityCase("open_relaxation_tenth_wavelength_per_time_blend", "paper-stokes",
                  {"resolution.dx": 0.04, "duration": 40.0, "tank.relaxation_length": TENTH, **SHORT_TANK},
                  status="completed", slow=True,
                  why="zones L/10 long with the default per-time blend: completed 40 s, level -16.1 mm (bound "
                      "50 mm; -47.6 mm with the clone rule), where the literal blend drains"),
    StabilityCase("cfl_0.6_still_water", "still-water", {"resolution.dx": 0.05, "duration": 3.0, "numerics.cfl": 0.6},
                  status="completed", why="control of the CFL cases: 3 x the default CFL still runs"),
    StabilityCase("fixed_dt_within_bound", "paper-stokes", {"resolution.dx": 0.04, "duration": 1.8, "numerics.dt": 5.5e-4},
                  status="completed", why="control of fixed_dt_fast_flow: dt = 0.254 h/c0 stays within the bound "
                                          "past the time (1.31 s) the other breaks it"),
    StabilityCase("steep_wave_delta0.1", "paper-stokes", {"resolution.dx": 0.04, "duration": 20.0, "wave.height": 0.2},
                  status="completed", slow=True, why="control of delta0_steep_wave: completes 20 s, drift -11.6 mm"),
    StabilityCase("paper_stokes_20s_dx0.04", "paper-stokes", {"resolution.dx": 0.04, "duration": 20.0},
                  status="completed", slow=True, why="control of open_relaxation_tenth_wavelength"),
    StabilityCase("paper_stokes_60s_dx0.02", "paper-stokes", {"resolution.dx": 0.02, "duration": 60.0},
                  status="completed", slow=True, why="the paper's Stokes case, 60 s at dx0 = 0.02 m"),
    StabilityCase("still_water_60s_dx0.02", "still-water", {"resolution.dx": 0.02, "duration": 60.0},
                  status="completed", slow=True, why="water at rest for 60 s at dx0 = 0.02 m"),
]


# Settings tried that are not in the suite's lists: the relaxation_only ones failed at any zone length until
# ad3d0bf and now run 30 s; open_only fails with a gentle wave too (so it tests the variant, not the
# guard); delta = 0 with the paper's wave no longer fails in 20 s. Run with
# `python -m tests.stability.table --found`.
FOUND = [
    StabilityCase("delta0_steep_wave_h0.18_30s", "paper-stokes",
                  {"resolution.dx": 0.04, "duration": 30.0, "numerics.delta": 0.0, "wave.height": 0.18},
                  status="completed", slow=True,
                  why="wall_penetration at 10.95 s with the extrapolated inflow pressure; with the theory's "
                      "pressure at the inflow (the default) it completes 30 s, drift -7.5 mm"),
    StabilityCase("delta0_steep_wave_10s", "paper-stokes",
                  {"resolution.dx": 0.04, "duration": 10.0, "numerics.delta": 0.0, "wave.height": 0.18},
                  status="completed", slow=True,
                  why="the session-1 must-fail case (10 s): diverged at 7.13 s then; completes 10 s since the "
                      "speed changes (round-off) with either relaxation blend (drift -12.8 / -18.9 mm), so it "
                      "became the 15 s case"),
    StabilityCase("steep_wave_delta0.1_20s", "paper-stokes",
                  {"resolution.dx": 0.04, "duration": 20.0, "wave.height": 0.18},
                  code="density_out_of_band", t_fail=19.213, slow=True,
                  why="delta = 0.1 with H = 0.18 m fails too, but at 19.21 s (delta = 0: 10.95 s)"),
    StabilityCase("delta0_steeper_wave_20s", "paper-stokes",
                  {"resolution.dx": 0.04, "duration": 20.0, "numerics.delta": 0.0, "wave.height": 0.2},
                  code="density_out_of_band", t_fail=9.588, slow=True,
                  why="H = 0.2 m is past what dx0 = 0.04 m holds: delta = 0 fails at 9.59 s, delta = 0.1 at 10.78 s"),
    StabilityCase("steeper_wave_delta0.1_20s", "paper-stokes",
                  {"resolution.dx": 0.04, "duration": 20.0, "wave.height": 0.2},
                  code="density_out_of_band", t_fail=10.781, slow=True, why="the control: fails too (10.78 s)"),
    StabilityCase("relaxation_only_tenth_wavelength", "paper-stokes",
                  {"resolution.dx": 0.04, "duration": 30.0, "boundary": "relaxation_only",
                   "tank.relaxation_length": TENTH, **SHORT_TANK},
                  status="completed",
                  why="wall_penetration at 2.04 s (a splash at the wavemaker wall, x = -0.02 m, z = +0.10 m, "
                      "u = -2.5, w = +3.5 m/s) before ad3d0bf tapered the target velocity at the wall; "
                      "completes 30 s after it (KE 5.7 / 75 J/m)"),
    StabilityCase("relaxation_only_default", "paper-stokes",
                  {"resolution.dx": 0.04, "duration": 30.0, "boundary": "relaxation_only"},
                  status="completed",
                  why="the same with zones one wavelength long: wall_penetration at 2.049 s before ad3d0bf, "
                      "completes 30 s after it (KE 28 / 71 J/m)"),
    StabilityCase("open_only_gentle_wave", "paper-stokes",
                  {"resolution.dx": 0.04, "duration": 8.0, "boundary": "open_only", **ONE_WAVELENGTH_TANK},
                  code="wall_penetration", t_fail=4.975,
                  why="open_only with H = 0.1 m also fails: a particle 2.2 cm under the floor at the inflow "
                      "boundary (x = 0.004 m, w = -0.46 m/s; located before 639ab23, at 5.046 s)"),
    StabilityCase("delta0_paper_wave_20s", "paper-stokes",
                  {"resolution.dx": 0.04, "duration": 20.0, "numerics.delta": 0.0},
                  status="completed",
                  why="delta = 0 with the paper's wave (H = 0.1 m) over 20 s: diverged (density, 11.9 s) before "
                      "the open-pressure change of 639ab23, completes after it: not a must-fail case"),
]

ALL = {c.name: c for c in MUST_FAIL + MUST_SURVIVE + FOUND}
