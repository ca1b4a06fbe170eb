"""workflows.beach_run's checks and report on a summary (no run)."""

from engine.cases import builtin_spec
from validation.beach import still_water_companion
from workflows.beach_run import beach_spec, checks, main, report


def test_checks_judge_the_drift_with_and_without_the_setdown():
    spec = builtin_spec("paper-beach", {"resolution.dx": 0.04})
    H = spec.wave.height
    summary = {"status": "completed", "dx": 0.04, "runup_ratio": 0.9, "wave_height_G1_ratio": 1.05,
               "water_level_drift_m": -0.06 * H, "water_level_drift_net_m": -0.01 * H,
               "slope_particles_behind": 0}
    r = checks(spec, summary, {"boundary_pressure_noise": 0.01, "status": "completed"})
    assert r["pass"]["drift_below_0.05H"] is False and r["pass"]["net_drift_below_0.05H"] is True
    assert r["pass"]["runup_within_25pct_of_hunt"] is True and r["pass"]["no_divergence"] is True
    text = report(r)
    assert "less the set-down" in text and "n/a" in text  # keys the summary lacks print as n/a
    r2 = checks(spec, {"status": "diverged"}, None)
    assert r2["pass"]["net_drift_below_0.05H"] is None and r2["pass"]["no_divergence"] is False


def test_set_overrides_reach_the_beach_and_its_still_water_floor(tmp_path, capsys):
    spec = beach_spec(0.04, 2, False, {"numerics.dt": 1e-4, "numerics.cfl": 0.15})
    assert spec.numerics.dt == 1e-4 and spec.numerics.cfl == 0.15 and spec.duration == 2 * spec.wave.period
    assert beach_spec(0.04, 2, False).numerics.dt is None  # the CFL step otherwise
    floor = still_water_companion(spec)
    assert floor.numerics.dt == 1e-4 and floor.numerics.cfl == 0.15
    # bad input: exit 2 with one line naming the key, nothing run, nothing written
    out = tmp_path / "b"
    assert main(["--dx", "0.04", "--set", "numerics.cfl=-1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "numerics.cfl" in err[0] and not out.exists()
    assert main(["--set", "duration=3", "--out", str(out)]) == 2
    assert "--periods" in capsys.readouterr().err and not out.exists()
