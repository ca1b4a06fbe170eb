"""The open zone's particle rules in pure kinematics (validation/open_zone_kinematics.py): particles
moved by the Stokes wave's own (u, w), paper-stokes at dx0 = 0.04 m, 10 periods.

The reference is the net flux through x = 0 with a zone 50 dx0 wide, whose outer edge the run never
feels: the lattice's true Lagrangian mass transport (within 12 % of g H^2 T / (8 c) per period)."""

import pytest

from validation.open_zone_kinematics import run


@pytest.fixture(scope="module")
def reference():
    return run(0.04, "clone", periods=10, width_cols=50)


def test_reference_transport_is_the_stokes_transport(reference):
    assert reference["transport_per_period"] == pytest.approx(reference["stokes_per_period"], rel=0.12)


def test_paper_clone_rule_empties_the_zone_and_starves_the_tank(reference):
    r = run(0.04, "clone", periods=10)
    assert r["zone_fill"] < 0.75
    assert r["transport_per_period"] < 0.6 * reference["transport_per_period"]


def test_refill_keeps_the_zone_full_and_passes_the_transport(reference):
    r = run(0.04, "refill", periods=10)
    assert 0.9 <= r["zone_fill"] <= 1.15
    assert r["transport_per_period"] == pytest.approx(reference["transport_per_period"], rel=0.15)
