"""validation.reanalyse: metrics recomputed from a run's files with the current rules."""

import json

import numpy as np
import pytest
import xarray as xr
import yaml

from engine.cases import builtin_spec
from service.cli import main as cli_main
from validation.analysis import analysis_window, reference_series
from validation.reanalyse import reanalyse


def _write_run(d, spec, eta, summary=None):
    d.mkdir()
    (d / "case.yaml").write_text(yaml.safe_dump(spec.model_dump(mode="json")))
    t = np.arange(eta.shape[0]) * 0.02
    xr.Dataset({"eta": (("time", "gauge"), eta)},
               coords={"time": t, "gauge": [g.name for g in spec.gauges]}).to_netcdf(d / "gauges.nc")
    if summary is not None:
        (d / "summary.json").write_text(json.dumps(summary))


def test_a_shifted_wave_gives_the_shift_as_mae_a(tmp_path):
    spec = builtin_spec("paper-stokes", {"resolution.dx": 0.04, "duration": 12.0})
    t = np.arange(601) * 0.02
    ref = reference_series(spec, t)
    shift = 0.002  # 2 mm up at every gauge: every extremum off by 2 mm = 4 % of H/2
    _write_run(tmp_path / "run", spec, ref + shift, {"mae_a": 0.5, "n_extrema": 3})
    r = reanalyse(tmp_path / "run")
    assert r["now"]["mae_a"] == pytest.approx(shift / (spec.wave.height / 2), rel=1e-3)
    assert r["now"]["mae_p"] == pytest.approx(0.0, abs=1e-3)
    assert r["stored"]["mae_a"] == 0.5  # the stored figure is reported, not replaced
    assert r["window"][0] == pytest.approx(analysis_window(spec, spec.gauges[0].x)[0])
    assert r["now"]["n_extrema"] >= 8


def test_the_window_counts_the_travel_from_the_open_boundary():
    spec = builtin_spec("paper-stokes", {"resolution.dx": 0.04, "duration": 20.0})
    from engine.waves import group_velocity

    t0, _ = analysis_window(spec, 3.015)
    assert t0 == pytest.approx(2 * 1.2 + 3.015 / group_velocity(1.2, 0.5) + 1.2, rel=1e-12)


def test_a_directory_without_the_files_is_exit_2(tmp_path, capsys):
    assert cli_main(["reanalyse", str(tmp_path)]) == 2
    assert "lacks case.yaml or gauges.nc" in capsys.readouterr().err


def test_update_writes_the_new_metrics_and_keeps_the_old(tmp_path):
    spec = builtin_spec("paper-stokes", {"resolution.dx": 0.04, "duration": 12.0})
    ref = reference_series(spec, np.arange(601) * 0.02)
    _write_run(tmp_path / "run", spec, ref + 0.001, {"mae_a": 0.5, "status": "completed"})
    assert cli_main(["reanalyse", str(tmp_path / "run"), "--update"]) == 0
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["mae_a"] == pytest.approx(0.02, rel=1e-3) and s["reanalysed"]["previous"]["mae_a"] == 0.5
    assert s["status"] == "completed"
    assert s["gauges"]["centre"]["mae_a"] == pytest.approx(0.02, rel=1e-3)  # per gauge too (the GCI reads them)
    assert "mass_change_rel" not in s or s["mass_change_rel"] is None  # no mass in this gauges.nc, none stored


def test_the_mass_change_is_recomputed_when_the_file_holds_the_mass_series(tmp_path):
    spec = builtin_spec("paper-stokes", {"resolution.dx": 0.04, "duration": 12.0})
    t = np.arange(601) * 0.02
    ref = reference_series(spec, t)
    d = tmp_path / "run"
    _write_run(d, spec, ref, {"mae_a": 0.5, "mass_change_rel": 0.9})
    mass = 1500.0 * (1.0 + 0.01 * t / t[-1])  # +1 % at the end, linear: the tail mean is below +1 %
    with xr.open_dataset(d / "gauges.nc") as ds:
        ds = ds.load()
    ds["fluid_mass"] = ("time", mass)
    ds.to_netcdf(d / "gauges.nc")
    r = reanalyse(d)
    tail = t >= t[-1] - 2 * spec.wave.period
    assert r["now"]["mass_change_rel"] == pytest.approx(mass[tail].mean() / mass[0] - 1.0, rel=1e-9)
    assert r["now"]["mass_change_rel"] == pytest.approx(0.01 * (12.0 - 1.2) / 12.0, rel=1e-6)  # tail centre 10.8 s
    assert r["stored"]["mass_change_rel"] == 0.9
