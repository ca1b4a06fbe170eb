"""Every reason code of the divergence guard, each triggered on purpose.

Given water at rest (dx0 = 0.05 m, a few hundred particles), when one fault is injected into the
particle state at t = 0.2 s (an observer that writes, the way a bug or a blow-up would), then the run
stops as `diverged` with that fault's reason code, soon after the injection. The physical ways to reach
the same codes (CFL, dt, steep waves, short zones) are in test_must_fail.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.cases import builtin_spec
from engine.diagnostics.guard import REASONS
from engine.kernels.forces import DEAD, FLUID
from engine.simulation import PARTICLE_FIELDS, Simulation

T_INJECT = 0.2


def _still(**overrides):
    return builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 3.0, **overrides})


def _run_with(fault, spec=None, at=T_INJECT):
    sim = Simulation(spec or _still())
    done = []

    def inject(s):
        if not done and s.t >= at - 1e-9:
            fault(s)
            done.append(s.t)

    sim.add_observer("fault", at, inject)
    return sim, sim.run()


def _fluid(sim) -> np.ndarray:
    P = sim.P
    return P.ng + np.flatnonzero(P.kind[P.ng:P.n] == FLUID)


def _centre(sim) -> int:
    P, idx = sim.P, _fluid(sim)
    return int(idx[np.argmin((P.x[idx] - 0.5) ** 2 + (P.z[idx] + 0.25) ** 2)])


def nan_velocity(sim):
    sim.P.u[_centre(sim)] = math.nan


def overdense(sim):
    sim.P.rho[_centre(sim)] = 1.35 * sim.rho0  # past the hard band [0.7, 1.3]: caught at once


def far_away(sim):
    sim.P.x[_centre(sim)] = 1e3  # outside the cell grid
    sim.rebuild_needed = True


def behind_the_floor(sim):
    P, idx = sim.P, _fluid(sim)
    i = int(idx[np.argmin(P.z[idx])])
    P.z[i] = -sim.spec.water_depth - 2 * sim.scene.dx  # two dx0 into the ghost band, inside the grid


def fast_flow(sim):
    sim.P.u[_centre(sim)] = 1.0  # 1 m/s: far over what a fixed dt at 0.3 h/c0 allows


def runaway_count(sim):
    """Double the mobile particles (and ten more) at their own places, as a creation loop would."""
    P = sim.P
    k = P.n - P.ng
    src = np.concatenate([np.arange(P.ng, P.n), np.arange(P.ng, P.ng + 10)])
    P.reserve(P.n + src.size)
    dst = np.arange(P.n, P.n + src.size)
    for name in PARTICLE_FIELDS:
        arr = getattr(P, name)
        arr[dst] = arr[src]
    P.n += src.size
    sim.rebuild_needed = True
    assert P.n - P.ng == 2 * k + 10


def leak(sim):
    """Take out the top two rows of water (0.1 m of a 0.5 m depth): the level drops by 0.2 d."""
    P, idx = sim.P, _fluid(sim)
    top = P.z[idx].max()
    P.kind[idx[P.z[idx] > top - 1.5 * sim.scene.dx]] = DEAD
    sim.rebuild_needed = True


def kick(sim):
    """Set the whole tank sloshing at 0.1 m/s: nothing in still water supplies that energy."""
    P, idx = sim.P, _fluid(sim)
    P.u[idx] += 0.1


CASES = [
    ("nan", nan_velocity, {}),
    ("density_out_of_band", overdense, {}),
    ("escaped_domain", far_away, {}),
    ("wall_penetration", behind_the_floor, {}),
    ("dt_bound", fast_flow, {"numerics.dt": 8.0e-4}),
    ("particle_count_runaway", runaway_count, {}),
    ("water_level_drift", leak, {}),
    ("energy_growth", kick, {}),
]


def test_every_reason_code_is_covered():
    assert sorted(code for code, _, _ in CASES) == sorted(REASONS)


@pytest.mark.parametrize("code,fault,overrides", CASES, ids=[c for c, _, _ in CASES])
def test_an_injected_fault_is_caught_with_its_code(code, fault, overrides):
    sim, res = _run_with(fault, _still(**overrides), at=1.5 if code == "energy_growth" else T_INJECT)
    assert res.status == "diverged", f"{code}: run {res.status}"
    assert res.reason_code == code, res.reason
    assert res.reason.startswith(REASONS[code])
    assert res.t_end < 2.0  # caught within the averaging window of the slow checks


def test_an_escaped_particle_is_named_by_where_it_went():
    _, res = _run_with(far_away, _still(), at=T_INJECT)
    assert res.reason_code == "escaped_domain"
    assert "first at x = 1000.000 m" in res.reason and "box x " in res.reason


def test_escaped_particles_within_the_allowance_are_deleted_and_counted():
    """numerics.lost_particles_fraction: with an allowance of one particle, one out of the box is deleted
    and reported, the run goes on; one more than the allowance ends it as before."""
    base = Simulation(_still())
    mobile = base.n_initial - base.P.ng
    one = {"numerics.lost_particles_fraction": 1.5 / mobile}  # int(1.5): one particle
    sim, res = _run_with(far_away, _still(duration=0.6, **one))
    assert res.status == "completed", res.reason
    assert res.extra["particles_lost"] == 1 and res.extra["particles_lost_allowed"] == 1
    assert sim.P.n - sim.P.ng == sim.n_initial - sim.P.ng - 1

    def two_away(s):
        far_away(s)
        P, idx = s.P, _fluid(s)
        P.x[idx[0]] = -1e3

    _, res = _run_with(two_away, _still(duration=0.6, **one))
    assert res.reason_code == "escaped_domain"


def test_a_beach_allows_a_thousandth_of_its_particles_to_escape():
    sim = Simulation(builtin_spec("paper-beach", {"resolution.dx": 0.04}))
    assert sim.lost_allowed == int(0.001 * (sim.n_initial - sim.P.ng)) > 0
    assert Simulation(_still()).lost_allowed == 0


def test_the_same_case_without_a_fault_completes():
    for overrides in ({}, {"numerics.dt": 8.0e-4}):
        res = Simulation(_still(**overrides, duration=2.0)).run()
        assert res.status == "completed", res.reason


def test_an_impact_that_relaxes_is_reported_and_the_run_goes_on():
    """One particle set to 1.25 rho0 once (inside the hard band, outside [0.8, 1.2]): the field relaxes
    within numerics.density_excursion_acoustic h/c0, the run completes, and the spell is reported."""
    spec = _still(duration=0.6)
    sim, res = _run_with(lambda s: s.P.rho.__setitem__(_centre(s), 1.25 * s.rho0), spec)
    assert res.status == "completed", res.reason
    ex = res.extra["density_excursions"]
    assert ex["count"] == 1 and ex["open"] is None
    (spell,) = ex["list"]
    assert spell["t"] == pytest.approx(T_INJECT, abs=0.02) and spell["rho_max"] == pytest.approx(1.25, rel=1e-9)
    assert 0 < spell["duration_s"] <= sim.density_excursion_limit_s and spell["steps"] >= 1
    assert abs(spell["x"] - 0.5) < 0.06 and abs(spell["z"] + 0.25) < 0.06
    assert ex["limit_s"] == pytest.approx(10 * sim.h / sim.c0)


def test_density_held_out_of_the_band_stops_the_run_after_the_impact_time():
    """The same particle held at 1.25 rho0 every step: caught once the spell outlasts 10 h/c0; with
    numerics.density_excursion_acoustic = 0 at the first step."""
    def hold(s):
        s.P.rho[_centre(s)] = 1.25 * s.rho0

    for acoustic in (10.0, 0.0):
        sim = Simulation(_still(duration=0.6, **{"numerics.density_excursion_acoustic": acoustic}))
        evaluate = sim.evaluate

        def evaluate_and_hold(sim=sim, evaluate=evaluate):  # the guard reads the state after each evaluation
            evaluate()
            if sim.t >= T_INJECT - 1e-9:
                hold(sim)

        sim.evaluate = evaluate_and_hold
        res = sim.run()
        assert res.status == "diverged" and res.reason_code == "density_out_of_band", res.reason
        limit = acoustic * sim.h / sim.c0
        assert T_INJECT + limit - 0.002 <= res.t_end <= T_INJECT + limit + 0.01, (res.t_end, limit)
        assert ("out of the band since" in res.reason) == (acoustic > 0)
