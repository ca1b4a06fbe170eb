"""Irregular seas as a case: the spec's irregular wave, the sea in the wave interface and at the boundary.

Given a case whose wave is `theory: irregular`, when it is read, then its height and period are set from the
sea (Hs and Tp, or the table's, or 2 crest), bad values are refused with the field named, and a regular
wave's case dumps as it did before seas existed; the wave tuple of a sea dispatches to the sea's kernels.
"""

from __future__ import annotations

import math

import numpy as np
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
    ({"scene": "beach", "beach": {"slope": 0.1667, "toe_distance": 1.0}, "tank.relaxation_length": 2.5},
     "wave.theory"),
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


# ------------------------------------------------------------------ the sea in the wave interface

def test_the_sea_tuple_dispatches_to_the_sea_kernels():
    """wave_eta_r, wave_u, wave_velocity, wave_pressure_r and wave_eta_series of a sea's tuple give what
    engine.waves.irregular's kernels give for its components, and k is the peak's."""
    from engine.waves import irregular as ir
    from engine.waves.stokes import wavenumber
    from engine.waves.theory import (IRREGULAR, sea_components, wave_eta_r, wave_eta_series, wave_pressure_r,
                                     wave_tuple, wave_u, wave_velocity)

    spec = resolve_case(SEA)
    wave = wave_tuple(spec.wave, 0.5)
    H, T, d, k, order, t_ramp, coeffs = wave
    assert (H, T, order, t_ramp) == (0.1, 1.4, IRREGULAR, 2.8) and k == pytest.approx(wavenumber(1.4, 0.5))
    comp = sea_components(spec.wave, 0.5)
    assert 4 * math.sqrt(comp.m0) == pytest.approx(0.1, rel=1e-12) and comp.omega.size == 200
    args = comp.kernel_args()
    den1, q = ir.sea_depth_factors(comp.k, 0.5)
    t = 7.3  # past the ramp: r = 1
    for x, z in [(0.3, -0.1), (2.0, -0.45), (3.1, 0.02)]:
        eta = ir.sea_eta_r(x, t, *args, 1.0)
        assert wave_eta_r(x, t, *wave[:5], 1.0, coeffs) == pytest.approx(eta, abs=1e-15)
        u, w = ir.sea_velocity_at(x, z, t, *args, 0.5, 1.0, den1, q)
        assert wave_velocity(x, z, t, *wave) == pytest.approx((u, w), abs=1e-14)
        assert wave_u(x, z, t, *wave) == pytest.approx(u, abs=1e-14)
        p = ir.sea_pressure_r(x, z, t, *args, 0.5, 1.0, 1000.0, 9.81)
        assert wave_pressure_r(x, z, t, *wave[:5], 1.0, coeffs, 1000.0, 9.81) == pytest.approx(p, abs=1e-9)
    times = np.linspace(0.0, 20.0, 501)
    series = wave_eta_series(2.0, times, *wave)
    assert np.allclose(series, ir.sea_eta_series(2.0, times, *args, 2.8), atol=1e-15)
    assert series.std() > 0.01  # a sea, not still water
    # another seed is another sea
    other = wave_tuple(resolve_case(SEA, {"wave.seed": 1}).wave, 0.5)
    assert np.abs(wave_eta_series(2.0, times, *other) - series).max() > 0.02


def test_a_sea_carries_the_sum_of_its_components_stokes_transports():
    """M = sum g a_i^2 / (2 c_i): a table with one component of amplitude H/2 (and one of 0) carries a
    regular wave's g H^2 / (8 c); two components carry the sum of theirs."""
    from engine.waves.stokes import stokes_volume_flux
    from engine.waves.theory import volume_flux, wave_tuple

    def table(rows):
        return resolve_case(SEA, {"wave.spectrum": "table", "wave.hs": None, "wave.tp": None,
                                  "wave.table": [{"frequency": f, "amplitude": a} for f, a in rows]}).wave

    one = volume_flux(wave_tuple(table([(1 / 1.4, 0.05), (1.0, 0.0)]), 0.5))
    assert one == pytest.approx(stokes_volume_flux(0.1, 1.4, 0.5), rel=1e-12)
    two = volume_flux(wave_tuple(table([(1 / 1.4, 0.05), (1.0, 0.03)]), 0.5))
    assert two == pytest.approx(one + stokes_volume_flux(0.06, 1.0, 0.5), rel=1e-12)


@pytest.mark.parametrize("t", [1.0, 4.0])
def test_relaxation_blends_towards_the_sea_velocity(t):
    """R1's blend towards a sea, during the ramp and after it, against the formula evaluated particle by
    particle with the sea's (u, w) pair (wave_velocity: its own code path, sines included)."""
    from engine.boundary.relaxation import relax_zone
    from engine.boundary.tank import BETA
    from engine.simulation import Simulation
    from engine.waves.theory import wave_velocity

    sim = Simulation(resolve_case(SEA))
    P, b = sim.P, sim.boundary
    s = slice(P.ng, P.n)
    u0 = np.linspace(-0.3, 0.3, P.n - P.ng)
    P.u[s] = u0
    L, dt = b.lay.relaxation_length, 1e-3
    power = b._blend_power(b.relax_n, dt)
    relax_zone(P.ng, P.n, P.kind, P.x, P.z, P.u, t, L, L, 1.0, 1, *b.wave, BETA, 0.0, power)
    x, z, kind = P.x[s], P.z[s], P.kind[s]
    chi = (L - x) / L
    inside = (kind == 0) & (chi > 0.0) & (chi <= 1.0)
    assert inside.sum() > 100
    expect = u0.copy()
    for q in np.flatnonzero(inside):
        a = (1.0 - (math.exp(chi[q] ** 3.5) - 1.0) / (math.e - 1.0)) ** power if chi[q] < 1.0 else 0.0
        uw, _ = wave_velocity(x[q], z[q], t, *b.wave)
        expect[q] = a * u0[q] + (1.0 - a) * uw
    assert np.allclose(P.u[s], expect, rtol=1e-12, atol=1e-14)
    assert np.array_equal(P.u[s][~inside], u0[~inside])
    assert np.abs(P.u[s][inside] - u0[inside]).max() > 1e-3


def test_the_boundary_takes_the_seas_transport():
    """The refill's balance and the long-wave current ahead of the front carry the sea's transport."""
    from engine.simulation import Simulation
    from engine.waves.theory import volume_flux

    b = Simulation(resolve_case(SEA)).boundary
    M = volume_flux(b.wave)
    assert b.transport == M and b.balance is not None
    assert b.balance.scale == pytest.approx(max(M * 1.4 / (b.sx * b.sz), 1.0))
    c_g = 1.0 / b.front_inv_c
    assert b.u_front == pytest.approx(M / 0.5 * b.c_w / (b.c_w - c_g))


@pytest.fixture(scope="module")
def coarse_sea():
    """A JONSWAP sea in a tank of three peak wavelengths at dx0 = 0.04 m for 5 s, 50 components (each zone
    particle sums them all every step: the boundary's cost goes with their number)."""
    from engine.simulation import Simulation

    spec = resolve_case(SEA, {"wave.components": 50, "gauges": [{"name": "g", "x": 2.7}]})
    sim = Simulation(spec)
    return spec, sim, sim.run()


def test_a_coarse_sea_runs_without_divergence(coarse_sea):
    from engine.waves.theory import wave_eta_series

    spec, sim, res = coarse_sea
    assert res.status == "completed", res.reason
    assert abs(res.mass[-1] / res.mass[0] - 1) < 0.01
    # the sea has reached the fluid zone's first gauge by the end, at about its target's height
    ref = wave_eta_series(2.7, res.times, *sim.boundary.wave)
    late = res.times > 4.0
    assert ref[late].std() > 0.01
    assert 0.5 < res.eta[late, 0].std() / ref[late].std() < 1.5
    assert np.corrcoef(res.eta[late, 0], ref[late])[0, 1] > 0.7


def test_the_api_takes_a_sea_and_names_the_field_of_a_bad_one(tmp_path):
    from fastapi.testclient import TestClient

    from service.core.config import Settings
    from service.main import create_app

    s = Settings(data_dir=tmp_path, max_queued_per_client=1000)
    with TestClient(create_app(s, start_runner=False), raise_server_exceptions=False,
                    base_url="http://127.0.0.1") as c:
        # the case runs 160 s, past the service's default limit of 120 s of simulated time
        r = c.post("/api/runs", json={"case": "jonswap", "set": {"resolution.dx": 0.04, "wave.seed": 3,
                                                                "duration": 10.0}})
        assert r.status_code == 202, r.text
        wave = c.get(r.json()["url"]).json()["spec"]["wave"]
        assert (wave["theory"], wave["seed"], wave["components"]) == ("irregular", 3, 300)
        r = c.post("/api/runs", json={"case": "jonswap", "set": {"wave.hs": 0.35}})
        assert r.status_code == 422, r.text
        assert "wave.hs" in r.json()["detail"][0]["msg"]
        r = c.post("/api/runs", json={"case": "jonswap", "set": {"wave.components": "many"}})
        assert r.status_code == 422 and r.json()["detail"][0]["loc"][-2:] == ["wave", "components"], r.text
