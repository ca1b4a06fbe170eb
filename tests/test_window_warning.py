"""A wave case too short for its analysis window is warned at submission, naming the duration that works."""

import re

import pytest

from engine.case import WARN_ANALYSED_PERIODS, analysis_start, case_warnings, window_warning
from engine.cases import builtin_spec
from service.cli import main as cli_main
from validation.analysis import analysis_window


def test_the_warning_names_the_shortest_duration_that_gives_a_result():
    spec = builtin_spec("paper-stokes", {"duration": 6.0})
    t0 = analysis_start(spec, 3.015)
    assert analysis_window(builtin_spec("paper-stokes"), 3.015)[0] == pytest.approx(t0)  # one rule for both
    w = window_warning(spec)
    assert w is not None and w in case_warnings(spec)
    shortest = float(re.search(r"; ([0-9.]+) s is the shortest duration", w).group(1))
    assert shortest == pytest.approx(t0 + 2 * spec.wave.period, abs=0.01)
    assert "gauge 'centre'" in w
    ok = builtin_spec("paper-stokes", {"duration": round(t0 + WARN_ANALYSED_PERIODS * 1.2 + 0.01, 2)})
    assert window_warning(ok) is None
    assert window_warning(builtin_spec("still-water")) is None


def test_the_cli_prints_it_before_running(tmp_path, capsys):
    assert cli_main(["run", "paper-stokes", "--set", "resolution.dx=0.05", "--set", "duration=0.2",
                     "--out", str(tmp_path / "r")]) == 0
    err = capsys.readouterr().err
    assert "wavetank: warning: duration: 0.2 s leaves 0.0 wave periods" in err
