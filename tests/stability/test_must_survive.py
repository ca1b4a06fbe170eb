"""Cases that must stay stable (the stability suite): status `completed`, no reason code, bounds kept.

The 60 s runs at dx0 = 0.02 m are marked slow (hours on a shared core); `python -m tests.stability.table
paper_stokes_60s_dx0.02` runs one and prints its row for docs/reliability.md.
"""

from __future__ import annotations

import pytest

from engine.cases import builtin_spec
from engine.simulation import Simulation
from tests.stability.cases import MUST_SURVIVE


def _param(case):
    return pytest.param(case, id=case.name, marks=[pytest.mark.slow] if case.slow else [])


@pytest.mark.parametrize("case", [_param(c) for c in MUST_SURVIVE])
def test_must_survive(case):
    spec = builtin_spec(case.case, case.overrides)
    sim = Simulation(spec)
    res = sim.run()
    assert res.status == "completed", f"{case.name}: {res.reason}"
    assert res.reason_code is None
    assert res.t_end == pytest.approx(spec.duration)
    guard = sim.physics_guard
    assert abs(guard.level_drift) <= guard.level_bound
    assert guard.kinetic_energy <= guard.energy_bound
