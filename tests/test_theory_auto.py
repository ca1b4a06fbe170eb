"""`wave.theory: auto`: the lowest-order theory within the stated tolerance of the stream function."""

import math

import numpy as np
import pytest

from engine.case import CaseSpec
from engine.cases import builtin_spec
from engine.waves import stream
from engine.waves.theory import (AUTO_CELERITY_TOL, AUTO_SURFACE_TOL, _truncated_eta, choose_theory,
                                 wave_model)
from engine.waves.stokes import wavenumber
from validation.analysis import theory_record


@pytest.mark.parametrize("height, period, depth, expected", [
    (0.002, 1.2, 0.5, "airy"),            # H/L = 0.001: linear is enough
    (0.03, 2.0, 0.5, "stokes2"),          # the second harmonic matters, the celerity not yet
    (0.1, 1.2, 0.5, "stream_function"),   # paper-stokes: third-order celerity 2.2 % above linear
])
def test_auto_picks_the_lowest_order_within_tolerance(height, period, depth, expected):
    pick = choose_theory(height, period, depth)
    assert pick["theory"] == expected
    assert pick["surface_error"] <= AUTO_SURFACE_TOL and pick["celerity_error"] <= AUTO_CELERITY_TOL
    assert expected in pick["reason"]


def test_the_errors_are_measured_against_the_stream_function():
    """The surface error of Stokes 2 at H = 0.1 m, T = 1.2 s, d = 0.5 m, from the two surfaces themselves."""
    H, T, d = 0.1, 1.2, 0.5
    k_sf, coeffs = stream.solve(H, T, d)
    n = (coeffs.shape[0] - 2) // 2
    theta = np.linspace(0, 2 * math.pi, 721)
    eta_sf = sum(coeffs[1 + p] * np.cos(p * theta) for p in range(1, n + 1))
    err = np.max(np.abs(_truncated_eta(theta, H, d, wavenumber(T, d), 2) - eta_sf)) / H
    assert err > AUTO_SURFACE_TOL  # so stokes2 is refused for it
    assert f"stokes2: surface {err:.2%}" in choose_theory(H, T, d)["reason"]


def test_auto_is_the_default_for_user_cases_and_the_builtins_keep_the_papers_theory():
    spec = CaseSpec.model_validate({"scene": "wave_tank", "water_depth": 0.5, "tank": {"length": None},
                                    "wave": {"height": 0.1, "period": 1.2}, "resolution": {"dx": 0.02}})
    assert spec.wave.theory == "auto"
    rec = theory_record(spec)
    assert rec["requested"] == "auto" and rec["used"] == "stream_function"
    k, order, _ = wave_model(0.1, 1.2, 0.5, "auto")
    assert (k, order) == wave_model(0.1, 1.2, 0.5, "stream_function")[:2]
    assert builtin_spec("paper-stokes").wave.theory == "stokes2"
    assert theory_record(builtin_spec("paper-stokes"))["used"] == "stokes2"
