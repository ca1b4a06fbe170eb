"""Cases that must diverge AND be caught with the right reason code (the stability suite).

Given a setting known to break the method (cases.MUST_FAIL: CFL far too large, a fixed dt that fast flow
breaks, relaxation zones a tenth of a wavelength long, delta = 0 or no relaxation with a steep wave), when
it runs, then it stops as `diverged` with the listed reason code before its duration, and summary-level
fields (reason text, t_end) say where. The quick ones run in CI; the ones over a minute are marked slow.
"""

from __future__ import annotations

import pytest

from engine.cases import builtin_spec
from engine.diagnostics.guard import REASONS
from engine.simulation import Simulation
from tests.stability.cases import MUST_FAIL


def _param(case):
    return pytest.param(case, id=case.name, marks=[pytest.mark.slow] if case.slow else [])


@pytest.mark.parametrize("case", [_param(c) for c in MUST_FAIL])
def test_must_fail_and_be_caught(case):
    spec = builtin_spec(case.case, case.overrides)
    res = Simulation(spec).run()
    assert res.status == "diverged", f"{case.name}: {res.status} to t = {res.t_end:.3f} s"
    assert res.reason_code == case.code, f"{case.name}: {res.reason}"
    assert res.reason.startswith(REASONS[case.code])
    assert res.t_end < spec.duration
    if case.t_fail is not None:  # where it was measured (one thread); a loose check of the mechanism
        assert res.t_end == pytest.approx(case.t_fail, rel=0.5, abs=0.2), res.reason
