"""The wave matrix: the built-in campaign's design, the incident-height decay analysis, a coarse waves
campaign through the store on the embedded cluster."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.case import estimate_particles, layout, sound_speed
from engine.waves.stokes import wavenumber
from validation.analysis import height_decay
from workflows.campaigns import builtin_campaigns, expand, load_campaign, run_campaign
from workflows.specs import SpecError, resolve

MICHE = 0.142
RUN_BUDGET = 1.4e10  # particle-steps: about 90 minutes at the engine's 2.4 M particle-steps/s on 2 cores


@pytest.mark.parametrize("name, theory", [("wave-matrix", "stream_function"), ("wave-matrix-stokes2", "stokes2")])
def test_the_builtin_wave_matrix_spans_the_asked_range(name, theory):
    assert name in builtin_campaigns()
    runs = expand(load_campaign(name))
    assert len(runs) >= 6
    kds, steep, past_half_miche = [], [], 0
    for _, spec in runs:
        d, dx, H, T = spec.water_depth, spec.resolution.dx, spec.wave.height, spec.wave.period
        assert spec.wave.theory == theory
        k = wavenumber(T, d)
        kds.append(k * d)
        steep.append(H * k / (2 * math.pi))
        past_half_miche += H * k / (2 * math.pi) > 0.5 * MICHE * math.tanh(k * d)
        assert abs(d / dx - round(d / dx)) > 0.1  # depth not a whole number of dx0
        lay = layout(spec)
        assert lay.fluid_x1 - lay.fluid_x0 >= 4 * lay.wavelength - 1e-9
        xs = np.array(sorted(g.x for g in spec.gauges))
        assert xs[0] <= lay.fluid_x0 + 1e-9 and xs[-1] >= lay.fluid_x1 - 0.25 * lay.wavelength
        assert np.all(np.diff(xs) <= 0.25 * lay.wavelength + 1e-9)
        steps = spec.duration / (spec.numerics.cfl * spec.resolution.h_over_dx * dx / sound_speed(spec))
        assert estimate_particles(spec) * steps <= RUN_BUDGET
    assert min(kds) <= 0.7 and max(kds) >= 2.9
    assert min(steep) <= 0.016 and max(steep) >= 0.065
    assert past_half_miche >= 2


def test_a_waves_campaign_refuses_what_it_cannot_take():
    with pytest.raises(SpecError, match="waves"):
        load_campaign({"kind": "waves", "case": "paper-stokes"})
    with pytest.raises(SpecError, match="gauges_per_wavelength"):
        load_campaign({"kind": "resolution", "case": "paper-stokes", "gauges_per_wavelength": 4})
    with pytest.raises(SpecError, match="not a name"):
        load_campaign({"kind": "waves", "case": "paper-stokes", "waves": {"a b": {}}})


def _synthetic(decay_per_wavelength: float, kr: float):
    """A wave (stream-function target) whose incident first harmonic loses decay_per_wavelength of its
    amplitude per wavelength, with a reflected wave kr of it, at gauges L/4 apart over the fluid zone."""
    lay = layout(resolve("paper-stokes", {"gauges": [], "probes": []}))
    spec = resolve("paper-stokes", {"tank.length": 6 * lay.wavelength + 1e-6, "gauges": [], "probes": [],
                                     "duration": 16.0})
    lay = layout(spec)
    L, T = lay.wavelength, spec.wave.period
    k, w = 2 * math.pi / L, 2 * math.pi / T
    xs = lay.fluid_x0 + np.arange(17) * L / 4
    spec = resolve("paper-stokes", {"tank.length": spec.tank.length, "probes": [], "duration": 16.0,
                                     "gauges": [{"name": f"g{j:02d}", "x": float(x)} for j, x in enumerate(xs)]})
    t = np.arange(0, 16.0, 0.02)
    a0 = 0.5 * spec.wave.height
    b = math.log(1 - decay_per_wavelength) / L
    eta = np.stack([a0 * math.exp(b * (x - xs[0])) * np.cos(k * x - w * t)
                    + kr * a0 * np.cos(-k * x - w * t + 0.7) for x in xs], axis=1)
    eta_ref = np.stack([a0 * np.cos(k * x - w * t) for x in xs], axis=1)
    return spec, t, eta, eta_ref


@pytest.mark.parametrize("decay, kr", [(0.0, 0.07), (0.016, 0.07), (0.01, 0.0)])
def test_height_decay_separates_the_reflected_wave(decay, kr):
    spec, t, eta, eta_ref = _synthetic(decay, kr)
    out = height_decay(spec, t, eta, eta_ref)
    assert out["height_decay_per_wavelength"] == pytest.approx(decay, abs=1e-3)
    ratios = np.array([r["ratio"] for r in out["incident_heights"]])
    assert len(ratios) == 16
    assert np.all(np.abs(np.diff(ratios)) < 0.01)  # no L/2 modulation left from the 7 % reflection


def test_too_few_gauges_give_a_reason_not_a_rate():
    spec, t, eta, eta_ref = _synthetic(0.0, 0.0)
    short = resolve("paper-stokes", {"tank.length": spec.tank.length, "probes": [], "duration": 16.0,
                                      "gauges": [g.model_dump() for g in spec.gauges[:3]]})
    out = height_decay(short, t, eta[:, :3], eta_ref[:, :3])
    assert out["height_decay_per_wavelength"] is None
    assert "spanning" in out["height_decay_per_wavelength_reason"]


def test_a_coarse_waves_campaign_reports_each_wave(tmp_path):
    """Two waves at dx0 = 0.04 m in tanks two wavelengths long, gauges L/4 apart: every gauge has an MAE,
    each wave a height decay, K_r and drift, and campaign.nc carries them by wave and gauge."""
    campaign = load_campaign({
        "name": "coarse-matrix", "kind": "waves", "case": "paper-stokes",
        "set": {"probes": [], "resolution.dx": 0.04, "wave.theory": "stream_function"},
        "fluid_wavelengths": 2, "gauges_per_wavelength": 4,
        "waves": {"A": {"duration": 12.0},
                  "B": {"wave.height": 0.09, "wave.period": 1.1, "water_depth": 0.46, "duration": 12.0}}})
    res = run_campaign(campaign, tmp_path / "store", out_dir=tmp_path / "out")
    assert [r["status"] for r in res.rows] == ["completed", "completed"]
    for row in res.rows:
        s = row["summary"]
        assert s["height_decay_per_wavelength"] is not None and abs(s["height_decay_per_wavelength"]) < 0.2
        assert all(g["mae_a"] is not None for g in s["gauges"].values())
    table = res.report["analysis"]["waves"]
    assert [w["label"]["wave"] for w in table] == ["A", "B"]
    assert all(w["gauges"] >= 9 and w["reflection_coefficient"] is not None for w in table)
    ds = res.dataset
    assert ds["height_decay_per_wavelength"].dims == ("wave",)
    assert ds["gauge_mae_a"].sel(wave="A", gauge="g08").notnull()
    assert (tmp_path / "out" / "report.html").read_text().count("height decay per L") == 1
