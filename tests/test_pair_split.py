"""validation.pair_split: a particle's rates split by the kind of its neighbours add up to the engine's."""

from __future__ import annotations

import json

import numpy as np
import pytest

from engine.cases import builtin_spec
from engine.checkpoint import state_dict
from engine.kernels.forces import FLUID
from engine.simulation import Simulation
from validation.pair_split import load_for_split, main, rate_split
from workflows import checkpoints


@pytest.fixture(scope="module")
def beach_state(tmp_path_factory):
    """The coarse beach after 300 steps (the wave entering R1, the slope's film at rest), as a checkpoint."""
    spec = builtin_spec("paper-beach", {"resolution.dx": 0.04, "numerics.dt": None, "duration": 1.0})
    sim = Simulation(spec)
    sim.add_observer("probe", 0.5, lambda s: None)  # a checkpoint saved with an observer still loads
    for _ in range(300):
        sim.step()
    path = tmp_path_factory.mktemp("split") / "checkpoint.npz"
    checkpoints.write_checkpoint(path, state_dict(sim))
    return path


@pytest.mark.parametrize("continuity", ["wall", "mirror"])
def test_the_parts_add_up_to_the_engine_rates(beach_state, continuity):
    """With each of the ghosts' velocities in continuity (numerics.ghost_continuity; the beach's own is `wall`)."""
    sim = load_for_split(beach_state)
    assert sim.ghost_continuity_wall
    if continuity == "mirror":
        sim.ghost_continuity_wall = False
        sim.evaluate()
    P = sim.P
    fluid = np.nonzero(P.kind[: P.n] == FLUID)[0]
    sample = fluid[::7]  # every 7th fluid particle: the bulk, the walls, the slope
    recs = rate_split(sim, sample)
    assert len(recs) == sample.size
    assert sum(r["neighbours"]["ghost"] > 0 for r in recs) > 10  # the sample reaches the walls
    for r in recs:
        for k in ("ax", "az", "drho"):
            assert r["total"][k] == pytest.approx(r["engine"][k], rel=1e-9, abs=1e-9), (r["i"], k)


def test_the_ghosts_push_straight_up_under_still_water_on_a_flat_bottom(beach_state):
    """Mid-way along the flat bottom, the lowest fluid row: the ghosts' pressure force points across the wall
    (into the fluid, hydrostatic pressure), not along it; the fluid above pushes down."""
    sim = load_for_split(beach_state)
    P = sim.P
    d = sim.spec.water_depth
    x_mid = 5.6  # between R1 (0..5 m) and the toe (6 m): flat bottom, still water at 300 steps
    fluid = np.nonzero((P.kind[: P.n] == FLUID) & (np.abs(P.x[: P.n] - x_mid) < 0.1)
                       & (P.z[: P.n] < -d + 0.04))[0]
    assert fluid.size >= 2
    for r in rate_split(sim, fluid):
        g = r["pressure_wall"]["ghost"]
        assert g["across"] > 5.0  # m/s^2: a fraction of g, pushing up
        assert abs(g["along"]) < 0.05 * g["across"]
        assert r["pressure"]["fluid"][1] < 0.0
        assert 0.0 < r["wall_distance_m"] < 0.04


def test_cli_prints_one_line_per_particle_and_refuses_a_missing_checkpoint(beach_state, tmp_path, capsys):
    assert main([str(beach_state.parent), "--fastest", "3"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    head = json.loads(lines[0])
    assert head["particles"] == 3 and len(lines) == 4
    speeds = [np.hypot(json.loads(ln)["u"], json.loads(ln)["w"]) for ln in lines[1:]]
    assert speeds == sorted(speeds, reverse=True)
    assert main([str(tmp_path / "none.npz"), "--fastest", "1"]) == 2
    assert "no checkpoint" in capsys.readouterr().err


def test_a_wall_without_tension_pushes_a_particle_in_tension_and_never_pulls(beach_state):
    """numerics.ghost_tension false: the fluid-ghost pair sum P_i + P_g is taken as max(., 0). A particle next to
    the slope put in tension (-20 kPa) is pulled into the slope by its ghosts with the method's pair force, and
    not with the option; a particle under pressure gets the same rates either way."""
    from engine.checkpoint import load_state, saved_case
    from engine.scene.walls import nearest_segment

    state = checkpoints.read_checkpoint(beach_state)
    spec = saved_case(state, builtin_spec("paper-beach", {"resolution.dx": 0.04}))
    sims = {}
    for tension in (True, False):
        s2 = spec.model_copy(update={"numerics": spec.numerics.model_copy(update={"ghost_tension": tension})})
        sim = Simulation(s2)
        sim.add_observer("probe", 0.5, lambda s: None)  # as the state was saved with
        load_state(sim, {**state, "case": s2.model_dump_json()})
        sims[tension] = sim
    P = sims[True].P
    sc = sims[True].scene
    fluid = np.nonzero(P.kind[: P.n] == FLUID)[0]
    d = np.array([nearest_segment(P.x[i], P.z[i], sc.walls, sc.wall_normals)[1] for i in fluid])
    on_slope = fluid[(d > 0) & (d < 0.6 * sc.dx) & (P.x[fluid] > 6.5) & (P.z[fluid] < -0.1)]
    i, k = int(on_slope[0]), int(on_slope[-1])
    assert P.p[k] > 0.0
    for sim in sims.values():
        sim.P.p[i] = -20e3
        sim.P.rho[i] = sim.rho0 - 20e3 / sim.c0 ** 2
        sim.evaluate()
    pulled, pushed = (rate_split(sims[t], [i, k]) for t in (True, False))
    assert pulled[0]["pressure_wall"]["ghost"]["across"] < -100.0  # m/s^2 into the slope
    assert pushed[0]["pressure_wall"]["ghost"]["across"] >= 0.0
    for r in pulled + pushed:  # the split mirrors the option
        for key in ("ax", "az", "drho"):
            assert r["total"][key] == pytest.approx(r["engine"][key], rel=1e-9, abs=1e-9)
    for key in ("ax", "az", "drho"):
        assert pulled[1]["engine"][key] == pushed[1]["engine"][key]
