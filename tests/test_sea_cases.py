"""The built-in irregular cases run end to end, coarse and short (dx0 = 0.04 m, 8.5 s, 50 components).

Given the jonswap and focused-group cases with a one-period ramp, when run_case runs them, then they
complete, summary.json has the sea's figures (finite where the window allows, None with a reason where
not) and gauges.nc the spectra (jonswap) or none (the focused group, a transient).
"""

from __future__ import annotations

import math

import pytest
import xarray as xr

from engine.cases import builtin_spec
from workflows.runner import run_case

COARSE = {"resolution.dx": 0.04, "wave.ramp_periods": 1, "wave.components": 50}


@pytest.fixture(scope="module")
def jonswap(tmp_path_factory):
    out = tmp_path_factory.mktemp("jonswap")
    return out, run_case(builtin_spec("jonswap", {**COARSE, "duration": 8.5}), out)


@pytest.fixture(scope="module")
def group(tmp_path_factory):
    out = tmp_path_factory.mktemp("group")
    return out, run_case(builtin_spec("focused-group", {**COARSE, "duration": 8.5, "wave.focus_t": 7.0}), out)


def test_the_jonswap_case_completes_with_the_seas_figures(jonswap):
    out, s = jonswap
    assert s["status"] == "completed", s["reason"]
    g1 = s["gauges"]["G1"]  # the only gauge whose window (after the ramp and the peak's travel) fits
    for key in ("hs_m", "tp_s", "tm01_s", "tm02_s", "hs_error", "tp_error", "spectral_error",
                "spectral_error_linear", "nrmse", "correlation"):
        assert math.isfinite(g1[key]), key
    assert 0.3 < g1["hs_m"] / 0.1 < 1.5 and g1["correlation"] > 0.5
    assert s["gauges"]["G4"] is None
    assert s["reflection_coefficient_spectral"] is None and "two peak periods" in \
        s["reflection_coefficient_spectral_reason"]
    assert s["mae_a"] is None and s["mae_a_reason"]
    with xr.open_dataset(out / "gauges.nc") as ds:
        assert ds["spectrum"].sizes["gauge"] == 7 and ds["spectrum"].sel(gauge="G1").notnull().all()
        assert ds["spectrum"].sel(gauge="G4").isnull().all()


def test_the_focused_group_completes_with_its_focus_figures(group):
    out, s = group
    assert s["status"] == "completed", s["reason"]
    for key in ("focus_crest_ratio", "focus_time_error", "focus_place_error", "nrmse", "correlation"):
        assert math.isfinite(s[key]), key
    assert 0.3 < s["focus_crest_ratio"] < 1.5 and abs(s["focus_time_error"]) < 1.4
    assert s["spectral_error"] is None and "transient" in s["spectral_error_reason"]
    with xr.open_dataset(out / "gauges.nc") as ds:
        assert "spectrum" not in ds
