"""The `wavetank` command line as a user types it (a contract: docs/reference/cli.md).

Each test runs the installed console script in a subprocess and checks exit
codes, stderr and the three result files.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
SUMMARY_KEYS = ("status", "particles", "steps", "wall_time_s", "particle_steps_per_s", "dx", "c0", "dt_mean",
                "water_level_drift_m")


def wavetank(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    script = Path(sys.executable).with_name("wavetank")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "service.cli"]
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    return subprocess.run(cmd + list(args), cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)


def stderr_lines(proc: subprocess.CompletedProcess) -> list[str]:
    return [ln for ln in proc.stderr.splitlines() if ln.strip()]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """One short still-water run (0.2 s) with the gauges replaced through a YAML-list --set."""
    out = tmp_path_factory.mktemp("run")
    proc = wavetank("run", "still-water", "--set", "duration=0.2",
                    "--set", "gauges=[{name: g1, x: 0.2}, {name: g2, x: 0.75}]", "--out", str(out))
    return proc, out


def test_run_exits_0_and_writes_three_files(short_run):
    proc, out = short_run
    assert proc.returncode == 0, proc.stderr
    for name in ("gauges.nc", "summary.json", "case.yaml"):
        assert (out / name).is_file(), name


def test_summary_json_has_the_contract_keys(short_run):
    proc, out = short_run
    summary = json.loads((out / "summary.json").read_text())
    missing = [k for k in SUMMARY_KEYS if k not in summary]
    assert not missing
    assert summary["status"] == "completed"
    assert summary["dx"] == 0.02
    assert summary["c0"] == pytest.approx(10 * (9.81 * 0.5) ** 0.5)
    assert summary["particles"] > 1000 and summary["steps"] > 0
    assert summary["particle_steps_per_s"] > 0 and summary["dt_mean"] > 0
    assert abs(summary["water_level_drift_m"]) < 0.01


def test_gauges_nc_follows_the_contract(short_run):
    proc, out = short_run
    with xr.open_dataset(out / "gauges.nc") as ds:
        assert ds.attrs["featureType"] == "timeSeries"
        assert ds["eta"].dims == ("time", "gauge") and ds["eta"].attrs["units"] == "m"
        assert ds["pressure"].dims == ("time", "probe") and ds["pressure"].attrs["units"] == "Pa"
        assert "long_name" in ds["eta"].attrs and "long_name" in ds["pressure"].attrs
        assert ds["time"].size >= 10  # 50 Hz over 0.2 s
        # the --set list replaced the built-in gauges
        assert list(ds["gauge"].values) == ["g1", "g2"]
        assert list(ds["x"].values) == [0.2, 0.75] and ds["x"].attrs["units"] == "m"
        assert list(ds["probe"].values) == ["bottom"]
        case = json.loads(ds.attrs["case"])
        assert case["name"] == "still-water" and case["duration"] == 0.2
        assert [g["name"] for g in case["gauges"]] == ["g1", "g2"]
        assert abs(float(ds["eta"].max())) < 0.01
        # still water in a closed box: the fluid mass is a series over time and holds to round-off
        assert ds["fluid_mass"].dims == ("time",) and ds["fluid_mass"].attrs["units"] == "kg m-1"
        m = ds["fluid_mass"].values
        assert m[0] > 100 and abs(m[-1] / m[0] - 1) < 1e-9
        assert ds["particles"].dims == ("time",) and int(ds["particles"][0]) > 1000


def test_case_yaml_is_the_resolved_case(short_run):
    import yaml

    proc, out = short_run
    case = yaml.safe_load((out / "case.yaml").read_text())
    assert case["duration"] == 0.2 and case["resolution"]["dx"] == 0.02


def test_cases_lists_still_water():
    proc = wavetank("cases")
    assert proc.returncode == 0
    assert any(ln.split()[0] == "still-water" for ln in proc.stdout.splitlines() if ln.strip())


@pytest.mark.parametrize("key,suggestion", [
    ("resolution.dxx=0.01", "dx"),
    ("numerics.cfll=0.2", "cfl"),
    ("durration=1", "duration"),
])
def test_a_bad_key_exits_2_with_one_line_and_a_suggestion(tmp_path, key, suggestion):
    proc = wavetank("run", "still-water", "--set", key, "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    lines = stderr_lines(proc)
    assert len(lines) == 1, proc.stderr
    bad = key.split("=")[0].split(".")[-1]
    assert f"'{bad}'" in lines[0] and f"'{suggestion}'" in lines[0]
    assert not (tmp_path / "o").exists()  # nothing ran


def test_a_bad_value_exits_2_naming_the_field(tmp_path):
    proc = wavetank("run", "still-water", "--set", "resolution.dx=0.2", "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    lines = stderr_lines(proc)
    assert len(lines) == 1 and "resolution.dx" in lines[0], proc.stderr


def test_a_diverging_run_exits_3_saying_when_and_why(tmp_path):
    # CFL 1.9 passes validation (cfl <= 2) but the acoustic step is ~10x too long: the density
    # leaves [0.8, 1.2] rho0 within about 0.05 s of simulated time.
    out = tmp_path / "div"
    proc = wavetank("run", "still-water", "--set", "numerics.cfl=1.9", "--set", "duration=0.3", "--out", str(out))
    assert proc.returncode == 3, proc.stderr
    lines = stderr_lines(proc)
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("wavetank: diverged:") and " at t = " in lines[0]
    assert "density" in lines[0]  # why
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "diverged" and summary["t_end"] < 0.3
