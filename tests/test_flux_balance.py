"""The refill's flux balance (engine/boundary/flux_balance.py) against a model inflow, and in the engine.

The model: per wave period the inflow passes S (1 - K (r_b - r_eq)) particles into the tank and the
outflow takes out S, so the block radius r_eq balances them. K = 2.8 per unit of r_b is the slope of
the measured sweep at dx0 = 0.01 m (0.9: 100 in, 0.95: 86, 1.0: 74 per period, S = 86); r_eq = 0.95
(dx0 = 0.01 m) and 0.9 (0.02 m) are the two measured balances. Starting from REFILL_BLOCK the
controller must bring the imbalance under 2 % of S within six periods, with whole-particle counts.
"""

import math

import numpy as np
import pytest

from engine.boundary.flux_balance import GAIN, NOISE_S, R_MAX, R_MIN, FluxBalance, gain_for
from engine.boundary.tank import REFILL_BLOCK
from engine.cases import builtin_spec
from engine.checkpoint import load_state, state_dict
from engine.simulation import Simulation

T = 1.2


def _model(r_eq, S, periods=12, r0=REFILL_BLOCK, K=2.8):
    fb = FluxBalance(T, 2 * T, S, r0)
    fb.update(2 * T)  # the start: marks the counts, no correction
    assert fb.history == []
    imbalance = []
    for k in range(1, periods + 1):
        passed = int(round(S * (1.0 - K * (fb.r_block - r_eq))))
        fb.flows[1] += passed + 40  # 40 particles in and back out again within the period
        fb.flows[0] += 40
        fb.flows[2] += int(round(S))
        fb.update(2 * T + k * T)
        imbalance.append(passed - int(round(S)))
    return fb, imbalance


@pytest.mark.parametrize("r_eq, S", [(0.95, 86.2), (0.9, 21.6), (1.05, 5.4)])
def test_balance_brings_in_to_out(r_eq, S):
    # six periods at the full gain; a gain scaled down to the count noise takes longer in proportion
    settle = math.ceil(6 * GAIN / gain_for(S))
    fb, imb = _model(r_eq, S, periods=2 * settle)
    assert abs(imb[0]) > 0.05 * S or r_eq == REFILL_BLOCK  # it starts out of balance
    assert max(abs(i) for i in imb[settle:]) <= max(0.02 * S, 1)  # then in and out agree to 2 % (or 1 particle)
    assert fb.r_block == pytest.approx(r_eq, abs=0.02)
    assert [h[1] - h[2] for h in fb.history] == imb  # the record is the counts


def test_balance_stays_within_its_bounds():
    fb = FluxBalance(T, 0.0, 10.0, REFILL_BLOCK)
    fb.update(0.0)
    fb.flows[1] += 10_000  # a huge over-delivery
    fb.update(T)
    assert fb.r_block == R_MAX
    fb.flows[2] += 100_000
    fb.update(2 * T)
    assert fb.r_block == R_MIN


def test_balance_skips_a_partial_first_period_and_round_trips():
    fb = FluxBalance(T, 2 * T, 20.0, REFILL_BLOCK)
    fb.flows[1] += 50  # before t_start: not a period of the balance
    fb.update(1.0)
    assert fb.history == [] and fb.r_block == REFILL_BLOCK
    fb.update(2 * T)
    fb.flows[1] += 25
    fb.flows[2] += 20
    fb.update(3 * T)
    assert fb.history[-1][1:3] == (25, 20)
    assert fb.r_block == pytest.approx(REFILL_BLOCK + gain_for(20.0) * 5 / 20)
    other = FluxBalance(T, 2 * T, 20.0, REFILL_BLOCK)
    other.load_state(fb.state_dict())
    assert other.state_dict()["r_block"] == fb.r_block and other.next_time == fb.next_time
    assert np.array_equal(other.flows, fb.flows) and np.array_equal(other.mark, fb.mark)


def test_engine_counts_the_flows_and_resumes_bit_for_bit(tmp_path):
    """paper-stokes at dx0 = 0.04 m with a half-period ramp: the balance runs from the wave front's arrival
    at the outflow (the ramp plus the group-velocity travel from R1), over two periods; its counts are the
    species changes at each boundary, and a checkpoint between the period ends resumes to the same gauges
    and the same block radius."""
    over = {"resolution.dx": 0.04, "wave.ramp_periods": 0.5, "numerics.refill_balance": True}
    probe = Simulation(builtin_spec("paper-stokes", {**over, "duration": 1.0}))
    t0 = probe.boundary.balance.t_start
    lay = probe.boundary.lay
    assert t0 == pytest.approx(0.5 * T + (lay.length - lay.relaxation_length) * probe.boundary.front_inv_c)
    spec = builtin_spec("paper-stokes", {**over, "duration": round(t0 + 2.2 * T, 3)})
    saved = {}
    sim = Simulation(spec)
    sim.add_checkpointer(t0 + 1.4 * T, lambda s: saved.setdefault("state", state_dict(s)))
    full = sim.run()
    assert full.status == "completed", full.reason
    hist = full.extra["refill_balance"]
    assert [round((h["t"] - t0) / T, 2) for h in hist] == [1.0, 2.0]  # at the first step end past each
    assert all(R_MIN <= h["block"] <= R_MAX for h in hist)
    # the counts are whole particles of the right size: a period passes a few wave transports
    # (5.4 particles per period at this dx0) plus the oscillation's back and forth, not thousands
    assert all(abs(h["in"]) < 200 and abs(h["out"]) < 200 for h in hist)
    flows = sim.boundary.balance.flows
    assert flows[1] > 0 and flows[0] > 0 and flows[2] > 0  # particles crossed both ways at the inflow
    resumed_sim = Simulation(spec)
    load_state(resumed_sim, saved["state"])
    resumed = resumed_sim.run()
    assert np.array_equal(full.eta, resumed.eta, equal_nan=True)
    assert resumed.extra["refill_balance"] == hist


def test_balance_history_survives_a_checkpoint():
    """A run resumed after some periods reports all of them, not only those after the resume."""
    fb, _ = _model(0.95, 86.2, periods=3)
    other = FluxBalance(T, 2 * T, 86.2, REFILL_BLOCK)
    other.load_state(fb.state_dict())
    assert other.history == fb.history and len(other.history) == 3


def test_gain_falls_to_the_count_noise():
    """Full gain from NOISE_S up; below, the per-period noise of r_b, gain sqrt(2 / S), stays at its
    S = NOISE_S size."""
    assert gain_for(NOISE_S) == GAIN and gain_for(4 * NOISE_S) == GAIN
    for S in (5.4, 21.6):
        assert gain_for(S) < GAIN
        assert gain_for(S) * math.sqrt(2 / S) == pytest.approx(GAIN * math.sqrt(2 / NOISE_S))


def test_balance_is_on_by_default_where_the_tank_has_both_open_zones():
    def balance(case, **over):
        return Simulation(builtin_spec(case, {"resolution.dx": 0.04, **over})).boundary.balance

    assert balance("paper-stokes") is not None
    assert balance("paper-stokes", **{"numerics.refill_balance": False}) is None
    assert balance("paper-stokes", boundary="open_only") is not None
    assert balance("paper-stokes", boundary="relaxation_only") is None  # no open zones
    assert balance("paper-beach") is None  # an inflow only: not measured there
    assert balance("paper-beach", **{"numerics.refill_balance": True}) is not None
