"""Irregular seas as a case: the spec's irregular wave, the sea in the wave interface and at the boundary.

Given a case whose wave is `theory: irregular`, when it is read, then its height and period are set from the
sea (Hs and Tp, or the table's, or 2 crest), bad values are refused with the field named, and a regular
wave's case dumps as it did before seas existed; the wave tuple of a sea dispatches to the sea's kernels.
"""

from __future__ import annotations

import math

import pytest

from engine.case import focus_earliest, layout, resolve_case
from engine.cases import builtin_case, builtin_spec
from engine.waves.stokes import wavelength
from service.cli import main as cli_main

SEA = {"name": "sea", "scene": "wave_tank", "water_depth": 0.5,
       "wave": {"theory": "irregular", "spectrum": "jonswap", "hs": 0.1, "tp": 1.4},
       "tank": {"length": None}, "resolution": {"dx": 0.04}, "duration": 5.0}
FOCUSED = {"wave.spectrum": "focused", "wave.hs": None, "wave.crest": 0.05}


def test_an_irregular_wave_is_sized_by_its_peak():
    spec = resolve_case(SEA)
    assert (spec.wave.height, spec.wave.period) == (0.1, 1.4)
    lay = layout(spec)
    L_p = wavelength(1.4, 0.5)
    assert lay.wavelength == pytest.approx(L_p) and lay.relaxation_length == pytest.approx(L_p)
    assert lay.length == pytest.approx(3 * L_p)
    # the dump leaves out what is set from the sea, so an override of hs carries through
    dumped = spec.model_dump(mode="json")["wave"]
    assert "height" not in dumped and "period" not in dumped and dumped["hs"] == 0.1
    assert resolve_case(spec, {"wave.hs": 0.12}).wave.height == 0.12


def test_a_regular_wave_dumps_as_before_seas():
    wave = builtin_spec("paper-stokes").model_dump(mode="json")["wave"]
    assert wave == {"theory": "stokes2", "height": 0.1, "period": 1.2, "ramp_periods": 2.0}


def test_a_table_and_a_focused_group_set_their_height_and_period():
    table = [{"frequency": 0.7, "amplitude": 0.03}, {"frequency": 0.9, "amplitude": 0.02, "phase": 1.0}]
    spec = resolve_case(SEA, {"wave.spectrum": "table", "wave.hs": None, "wave.tp": None, "wave.table": table})
    assert spec.wave.height == pytest.approx(4 * math.sqrt(0.5 * (0.03 ** 2 + 0.02 ** 2)))
    assert spec.wave.period == pytest.approx(1 / 0.7)
    lay = layout(resolve_case(SEA))
    xf = 0.5 * (lay.fluid_x0 + lay.fluid_x1)
    probe = resolve_case(SEA, {**FOCUSED, "wave.focus_x": xf, "wave.focus_t": 100.0})
    spec = resolve_case(probe, {"wave.focus_t": focus_earliest(probe)})
    assert (spec.wave.height, spec.wave.period) == (0.1, 1.4)


@pytest.mark.parametrize("over,field", [
    ({"wave.hs": 0.35}, "wave.hs"),  # Miche at Tp = 1.4 s, d = 0.5 m: Hs_max = 0.307 m
    ({"wave.components": 1}, "wave.components"),
    ({"wave.components": 2001}, "wave.components"),
    ({"wave.height": 0.1}, "wave.height"),
    ({"wave.tp": None}, "wave.tp"),
    ({"wave.f_max": 0.6}, "wave.f_max"),  # below the peak 1/1.4 Hz
    ({**FOCUSED, "wave.focus_x": 1.0, "wave.focus_t": 30.0}, "wave.focus_x"),  # in R1
    ({**FOCUSED, "wave.focus_x": 4.0, "wave.focus_t": 3.0}, "wave.focus_t"),
    ({**FOCUSED, "wave.crest": 0.2, "wave.focus_x": 4.0, "wave.focus_t": 30.0}, "wave.crest"),  # 2 A > Miche
    ({"wave.spectrum": "focused", "wave.crest": 0.05, "wave.focus_x": 4.0, "wave.focus_t": 30.0}, "wave.hs"),
])
def test_a_bad_sea_is_refused_naming_the_field(over, field):
    with pytest.raises(ValueError) as e:
        resolve_case(SEA, over)
    assert str(e.value).startswith(field + ":"), str(e.value)


def test_a_regular_wave_refuses_the_sea_fields():
    with pytest.raises(ValueError, match=r"^wave\.hs: only for theory irregular"):
        resolve_case(builtin_case("paper-stokes"), {"wave.hs": 0.1})


def test_the_cli_refuses_a_breaking_sea_with_exit_2(tmp_path, capsys):
    case = tmp_path / "sea.yaml"
    import yaml

    case.write_text(yaml.safe_dump(SEA))
    assert cli_main(["run", str(case), "--set", "wave.hs=0.35", "--out", str(tmp_path / "bad")]) == 2
    assert "wave.hs" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
