"""The figures of an irregular wave's run (validation.sea), on synthetic records of the linear target.

Given the built-in jonswap and focused-group cases and gauge records made of their linear target sea (with a
reflected sea added, or delayed), when they are analysed, then the spectral, phase-resolved, Mansard-Funke
and focus figures find what the records hold, and the regular-wave figures are None with a reason.
"""

from __future__ import annotations

import numpy as np
import pytest

from engine.cases import builtin_spec


def _synthetic(spec, reflected=0.0, x_wall=None):
    """Gauge records of the linear target sea (validation.analysis.reference_series), plus a reflected sea of
    `reflected` times its amplitude: the incident one mirrored about x_wall, so travelling in -x."""
    from engine.waves.theory import wave_eta_series, wave_tuple
    from validation.analysis import reference_series

    times = np.arange(0.0, spec.duration + 1e-9, 1.0 / spec.output.gauge_rate_hz)
    eta = reference_series(spec, times)
    if reflected:
        wave = wave_tuple(spec.wave, spec.water_depth)
        for g, gauge in enumerate(spec.gauges):
            eta[:, g] += reflected * wave_eta_series(2 * x_wall - gauge.x, times, *wave)
    return times, eta


def test_the_linear_target_itself_scores_as_the_target():
    """Records that are the target sea have Hs and Tp within the estimate's resolution of the target's, a
    spectral error at its own floor, NRMSE 0, correlation 1 and no reflection; the regular-wave figures are
    None with a reason."""
    from validation.analysis import analyse

    spec = builtin_spec("jonswap")
    times, eta = _synthetic(spec)
    a = analyse(spec, times, eta, np.ones(times.size))
    assert a["wave_theory"]["used"] == "irregular"
    for key in ("mae_a", "reflection_coefficient", "height_decay_per_wavelength"):
        assert a[key] is None and "regular-wave figure" in a[f"{key}_reason"]
    assert set(a["gauges"]) == {g.name for g in spec.gauges}
    for name, r in a["gauges"].items():
        assert abs(r["hs_error"]) < 0.05, name
        assert abs(r["tp_error"]) < 0.1, name
        assert r["spectral_error"] == pytest.approx(r["spectral_error_linear"], abs=1e-12)
        assert r["spectral_error"] < 0.3, name
        assert r["nrmse"] == pytest.approx(0.0, abs=1e-12) and r["correlation"] == pytest.approx(1.0)
        assert r["hs_error_vs_linear"] == pytest.approx(0.0, abs=1e-12) and r["hs_linear_m"] == r["hs_m"]
        assert r["tm02_s"] < r["tm01_s"] < r["tp_s"]
    assert a["spectrum_resolution_hz"] < 0.1 / 1.4  # a tenth of fp at the most over 160 s
    # a bin's components off its centre frequency leak into the reflected fit: the estimate's floor
    assert a["reflection_coefficient_spectral"] == pytest.approx(a["reflection_coefficient_spectral_linear"])
    assert a["reflection_coefficient_spectral"] < 0.06


def test_a_reflected_sea_is_measured_by_mansard_funke():
    from validation.analysis import analyse

    spec = builtin_spec("jonswap")
    times, eta = _synthetic(spec, reflected=0.3, x_wall=12.0)
    a = analyse(spec, times, eta, np.ones(times.size))
    assert a["reflection_coefficient_spectral"] == pytest.approx(0.3, abs=0.03)
    assert a["m0_incident_m2"] == pytest.approx(0.1 ** 2 / 16, rel=0.1)


def test_a_focused_group_of_the_target_focuses_where_and_when_asked():
    from validation.analysis import analyse

    spec = builtin_spec("focused-group")
    times, eta = _synthetic(spec)
    a = analyse(spec, times, eta, np.ones(times.size))
    assert a["spectral_error"] is None and "transient" in a["spectral_error_reason"]
    assert a["focus_crest_ratio"] == pytest.approx(1.0, abs=0.01)
    assert abs(a["focus_time_error"]) < 0.02  # one sample at 50 Hz
    assert abs(a["focus_place_error"]) < 0.05
    assert a["nrmse"] == pytest.approx(0.0, abs=1e-12)
    # a record that is late by 0.2 s is seen so
    late = np.vstack([np.zeros((10, eta.shape[1])), eta[:-10]])
    b = analyse(spec, times, late, np.ones(times.size))
    assert b["focus_time_error"] == pytest.approx(0.2, abs=0.02) and b["nrmse"] > 0.3


def test_the_gauges_file_holds_the_spectra_and_passes_cf(tmp_path):
    """gauges.nc of a sea gets spectrum(frequency, gauge) and spectrum_target(frequency) in m2 s, and
    still passes the CF-1.8 checker; a regular wave's file has neither."""
    import xarray as xr

    from tests.test_cf_compliance import cf_errors
    from validation.sea import gauge_spectra
    from workflows.netcdf import gauges_dataset, write_netcdf_atomic

    spec = builtin_spec("jonswap")
    times, eta = _synthetic(spec)
    sp = gauge_spectra(spec, times, eta)
    ds = gauges_dataset(spec, times, eta, eta, np.zeros((times.size, 1)), "2026-01-01T00:00:00+00:00", {},
                        mass=np.ones(times.size), spectra=sp)
    write_netcdf_atomic(ds, tmp_path / "gauges.nc")
    with xr.open_dataset(tmp_path / "gauges.nc") as back:
        assert back["spectrum"].dims == ("frequency", "gauge") and back["spectrum"].attrs["units"] == "m2 s"
        assert back["spectrum_target"].dims == ("frequency",) and back["frequency"].attrs["units"] == "Hz"
        # the estimate's m0 over the sea's band is the target's Hs^2 / 16 at every gauge, within 10 %
        df = float(back["frequency"][1] - back["frequency"][0])
        m0 = back["spectrum"].sum("frequency").values * df
        assert np.allclose(m0, 0.1 ** 2 / 16, rtol=0.1)
        assert float(back["spectrum_target"].sum()) * df == pytest.approx(0.1 ** 2 / 16, rel=0.05)
    assert cf_errors(tmp_path / "gauges.nc", tmp_path) == []
    regular = builtin_spec("paper-stokes")
    assert gauge_spectra(regular, times, eta[:, :1]) is None


def test_a_seeds_campaign_gives_each_figures_mean_and_spread(tmp_path):
    """kind seeds runs the sea at each wave.seed; the report gives each spectral figure's mean and spread
    over the seeds (here over synthetic records of the linear target, one sea per seed), campaign.nc has a
    seed dimension, and a regular wave or a single seed is refused."""
    import json

    from validation.analysis import analyse
    from workflows.campaigns import expand, load_campaign, write_outputs
    from workflows.specs import SpecError

    campaign = load_campaign({"name": "seeds", "kind": "seeds", "case": "jonswap", "seeds": [0, 1, 2],
                              "dx": [0.04]})
    runs = expand(campaign)
    assert [label for label, _ in runs] == [{"seed": 0}, {"seed": 1}, {"seed": 2}]
    assert [spec.wave.seed for _, spec in runs] == [0, 1, 2] and runs[0][1].resolution.dx == 0.04
    rows = []
    for label, spec in runs:
        times, eta = _synthetic(spec)
        summary = {"status": "completed", **analyse(spec, times, eta, np.ones(times.size))}
        rows.append({"label": label, "key": str(label["seed"]), "spec": spec, "dx": 0.04, "method": spec.boundary,
                     "status": "completed", "reason": None, "summary": summary, "computed": True})
    res = write_outputs(campaign, rows, tmp_path / "out")
    table = {line["figure"]: line for line in json.loads((tmp_path / "out" / "report.json").read_text())
             ["analysis"]["seeds"]}
    hs = [r["summary"]["hs_error"] for r in rows]
    assert table["hs_error"]["n"] == 3 and table["hs_error"]["mean"] == pytest.approx(np.mean(hs))
    assert table["hs_error"]["spread"] == pytest.approx(np.std(hs, ddof=1)) and table["hs_error"]["spread"] > 0
    assert table["nrmse"]["mean"] == pytest.approx(0.0, abs=1e-12)
    assert "Seeds: each figure" in (tmp_path / "out" / "report.html").read_text()
    assert res.dataset["hs_error"].dims == ("seed",) and list(res.dataset["seed"].values) == [0, 1, 2]
    with pytest.raises(SpecError, match="wave.seed"):
        expand(load_campaign({"kind": "seeds", "case": "paper-stokes", "seeds": [0, 1]}))
    with pytest.raises(SpecError, match="at least two seeds"):
        load_campaign({"kind": "seeds", "case": "jonswap", "seeds": [0]})
