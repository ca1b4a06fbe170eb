"""wavetank info (validation.runinfo): the figures of a run so far, from its gauges.nc or its checkpoint."""

import json

import numpy as np
import pytest
import xarray as xr
import yaml

from engine.cases import builtin_spec
from validation.analysis import reference_series
from service.cli import main as cli_main


def _spec():
    return builtin_spec("paper-stokes", {"resolution.dx": 0.04, "duration": 20.0})


def _shifted(spec, t_end, shift):
    t = np.arange(int(round(t_end / 0.02)) + 1) * 0.02
    return t, reference_series(spec, t) + shift


def test_a_finished_run_is_read_from_gauges_nc(tmp_path, capsys):
    spec = _spec()
    t, eta = _shifted(spec, 20.0, 0.001)  # 1 mm up: crests and troughs both +2 % of H/2
    d = tmp_path / "run"
    d.mkdir()
    (d / "case.yaml").write_text(yaml.safe_dump(spec.model_dump(mode="json")))
    xr.Dataset({"eta": (("time", "gauge"), eta)}, coords={"time": t, "gauge": ["centre"]}).to_netcdf(d / "gauges.nc")
    assert cli_main(["info", str(d)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["source"] == "gauges.nc"
    assert info["mae_a_pct"] == pytest.approx(2.0, rel=1e-3)
    split = info["extrema"]["centre"]
    assert split["crests"]["amplitude_pct"] == pytest.approx(2.0, rel=1e-3)
    assert split["troughs"]["amplitude_pct"] == pytest.approx(2.0, rel=1e-3)
    assert split["window_s"][1] == pytest.approx(20.0)


def test_a_running_run_is_read_from_its_checkpoint_up_to_its_time(tmp_path, capsys):
    spec = _spec()
    t, eta = _shifted(spec, 12.0, -0.0005)  # the run has reached 12 s of 20
    d = tmp_path / "run"
    d.mkdir()
    np.savez(d / "checkpoint.npz", case=np.array(spec.model_dump_json()), t=12.0, steps=1000, n=3000,
             n_sum=3.0e6, wall_time_s=10.0, numba_threads=1, **{"samples.t": t, "samples.eta": eta,
                                                                "samples.mass": np.full(t.size, 5.0)})
    assert cli_main(["info", str(d)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["t"] == 12.0 and info["particle_steps_per_s"] == pytest.approx(3.0e5)
    assert info["mae_a_pct"] == pytest.approx(1.0, rel=1e-3)
    assert info["extrema"]["centre"]["troughs"]["amplitude_pct"] == pytest.approx(-1.0, rel=1e-3)
    assert info["extrema"]["centre"]["window_s"][1] == pytest.approx(12.0)
    assert info["mass_change_rel"] == 0.0
    assert "restarts" not in info
    # a restarted run's checkpoint (engine.checkpoint) says from when, and what changed
    restarts = [{"t": 8.0, "steps": 700, "changes": {"numerics.dt": [1e-4, None]}, "from": "src.npz"}]
    np.savez(d / "checkpoint.npz", case=np.array(spec.model_dump_json()), t=12.0, steps=1000, n=3000,
             n_sum=3.0e6, wall_time_s=10.0, numba_threads=1, restarts=np.array(json.dumps(restarts)),
             particles_lost=2, **{"samples.t": t, "samples.eta": eta, "samples.mass": np.full(t.size, 5.0)})
    assert cli_main(["info", str(d)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["restarts"] == restarts and info["particles_lost"] == 2


def test_a_directory_without_run_files_is_exit_2(tmp_path, capsys):
    assert cli_main(["info", str(tmp_path)]) == 2
    assert "neither case.yaml" in capsys.readouterr().err


def test_a_beach_checkpoint_says_where_the_mass_moved(tmp_path, capsys):
    """A beach checkpoint whose particles are the scene as built, but for 10 particles moved from the flat
    bottom onto the dry slope: mass_regions shows that mass leaving the flat bottom and arriving there."""
    from engine.kernels.forces import FLUID
    from engine.scene.build import build_scene
    from validation.beach import region_edges

    spec = builtin_spec("paper-beach", {"resolution.dx": 0.04})
    sc = build_scene(spec)
    x = sc.x.copy()
    a, b = region_edges(spec)["flat"]
    idx = np.flatnonzero((sc.kind == FLUID) & (x >= a) & (x < b))[:10]
    x[idx] = region_edges(spec)["slope_dry"][0] + 0.1
    t = np.arange(51) * 0.02
    d = tmp_path / "run"
    d.mkdir()
    np.savez(d / "checkpoint.npz", case=np.array(spec.model_dump_json()), t=1.0, steps=100, n=x.size,
             n_sum=1.0e5, wall_time_s=1.0, numba_threads=1, **{"samples.t": t, "samples.eta": np.zeros((t.size, 2)),
                                                               "samples.mass": np.full(t.size, 5.0), "p.x": x,
                                                               "p.m": sc.m, "p.kind": sc.kind})
    assert cli_main(["info", str(d)]) == 0
    ch = json.loads(capsys.readouterr().out)["mass_regions"]["change"]
    moved = float(sc.m[idx].sum())
    assert ch["flat"]["mass_change_kg_per_m"] == pytest.approx(-moved)
    assert ch["slope_dry"]["mass_change_kg_per_m"] == pytest.approx(moved)
    assert ch["slope_dry"]["area_change_m2"] == pytest.approx(moved / sc.rho0)
    assert ch["relaxation"]["mass_change_kg_per_m"] == 0.0
