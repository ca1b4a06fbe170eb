"""Tests for validation.spectra on synthetic records built with engine.waves.irregular."""

import functools
import math

import numpy as np
import pytest

from engine.waves import irregular as ir
from engine.waves import wavenumber
from validation import spectra as sp

HS, TP, D = 0.1, 1.5, 0.5
FP = 1.0 / TP
DT = 0.05


@pytest.fixture(scope="module")
def long_record():
    """A 1200 s JONSWAP record of 2000 components (it repeats only after 1/df = 1200 s)."""
    sea = ir.random_components(HS, TP, D, n=2000, seed=5)
    t = np.arange(0.0, 1200.0, DT)
    return t, ir.sea_eta_series(2.0, t, *sea.kernel_args(), 0.0)


def _target(tp=TP):
    return lambda f: ir.jonswap(f, HS, tp)


def test_jonswap_record_gives_hs_and_tp(long_record):
    _, eta = long_record
    est = sp.spectral_estimate(DT, eta, resolution=FP / 20)
    assert est["df"] == pytest.approx(FP / 20, rel=1e-3)
    assert est["segments"] == 79
    p = sp.spectral_parameters(est["f"], est["S"], (0.5 * FP, 3.0 * FP))
    assert p["hs"] == pytest.approx(HS, rel=0.02)
    assert p["tp"] == pytest.approx(TP, rel=0.03)
    # the mean periods against the target's own moments over the band
    f = np.linspace(0.5 * FP, 3.0 * FP, 200001)
    s = ir.jonswap(f, HS, TP)
    m0, m1, m2 = (np.trapezoid(f ** n * s, f) for n in (0, 1, 2))
    assert p["tm01"] == pytest.approx(m0 / m1, rel=0.02)
    assert p["tm02"] == pytest.approx(math.sqrt(m0 / m2), rel=0.02)


def test_spectral_error_small_for_the_matching_target_large_for_a_wrong_tp(long_record):
    _, eta = long_record
    est = sp.spectral_estimate(DT, eta, resolution=FP / 20)
    assert sp.spectral_error(est["f"], est["S"], _target(), TP) < 0.10
    assert sp.spectral_error(est["f"], est["S"], _target(1.2 * TP), 1.2 * TP) > 0.5
    # an array target at the bins is the same as the callable
    assert sp.spectral_error(est["f"], est["S"], _target()(est["f"]), TP) == \
        sp.spectral_error(est["f"], est["S"], _target(), TP)


def test_moments_of_a_sine_and_the_default_segment():
    # a sine of amplitude a has m0 = a^2 / 2 and its peak at its frequency
    t = np.arange(0.0, 400.0, DT)
    a, f0 = 0.03, 0.73
    est = sp.spectral_estimate(DT, a * np.sin(2 * math.pi * f0 * t))
    assert est["segments"] == 2 * sp.SEGMENTS_DEFAULT - 1
    assert sp.spectral_moment(est["f"], est["S"], 0) == pytest.approx(a * a / 2, rel=0.01)
    assert sp.peak_frequency(est["f"], est["S"]) == pytest.approx(f0, abs=0.1 * est["df"])
    with pytest.raises(ValueError, match="segment"):
        sp.spectral_estimate(DT, np.zeros(100), resolution=0.01)


def test_phase_agreement():
    t = np.arange(0.0, 60.0, DT)
    eta = ir.sea_eta_series(2.0, t, *ir.random_components(HS, TP, D, seed=1).kernel_args(), 0.0)
    same = sp.phase_agreement(t, eta, eta.copy())
    assert same["nrmse"] == 0.0 and same["correlation"] == pytest.approx(1.0, abs=1e-12)
    flipped = sp.phase_agreement(t, -eta, eta, window=(10.0, 50.0))
    assert flipped["nrmse"] == pytest.approx(2.0, rel=1e-12)
    assert flipped["correlation"] == pytest.approx(-1.0, abs=1e-12)
    assert flipped["samples"] == np.count_nonzero((t >= 10.0) & (t <= 50.0))
    half = sp.phase_agreement(t, 0.5 * eta, eta)
    assert half["nrmse"] == pytest.approx(0.5, rel=1e-12) and half["correlation"] == pytest.approx(1.0)


@functools.lru_cache(maxsize=None)
def _gauge_records(xs, seed=2):
    """(incident, reflected) records over 600 s at gauges xs of a JONSWAP sea and an equal one travelling
    in -x (wavenumbers -k, phases of another seed)."""
    t = np.arange(0.0, 600.0, DT)
    o, k, a, p = ir.random_components(HS, TP, D, n=1000, seed=seed).kernel_args()
    ro, rk, ra, rp = ir.random_components(HS, TP, D, n=1000, seed=seed + 100).kernel_args()
    return ([ir.sea_eta_series(x, t, o, k, a, p, 0.0) for x in xs],
            [ir.sea_eta_series(x, t, ro, -rk, ra, rp, 0.0) for x in xs])


def _incident_and_reflected(xs, kr):
    inc, ref = _gauge_records(tuple(xs))
    return [i + kr * r for i, r in zip(inc, ref)]


def test_mansard_funke_spectral_reflection_coefficient():
    xs = [2.0, 2.25, 2.6]
    r = sp.mansard_funke_spectra(DT, _incident_and_reflected(xs, 0.3), xs, D, (0.7 * FP, 2.0 * FP),
                                 resolution=FP / 20)
    assert r["kr"] == pytest.approx(0.30, abs=0.02)
    assert r["left_out"] == [] and np.all(r["kept"])
    # the incident spectrum carries the band's share of Hs^2 / 16
    f = np.linspace(0.7 * FP, 2.0 * FP, 20001)
    assert r["m0_incident"] == pytest.approx(np.trapezoid(ir.jonswap(f, HS, TP), f), rel=0.1)
    r0 = sp.mansard_funke_spectra(DT, _incident_and_reflected(xs, 0.0), xs, D, (0.7 * FP, 2.0 * FP),
                                  resolution=FP / 20)
    assert r0["kr"] < 0.03


def test_mansard_funke_leaves_out_ill_conditioned_bins():
    # gauges 0.5 m apart: at L = 1 m every spacing is a multiple of L/2
    xs = [2.0, 2.5, 3.0]
    r = sp.mansard_funke_spectra(DT, _incident_and_reflected(xs, 0.3), xs, D, (0.7 * FP, 2.0 * FP),
                                 resolution=FP / 20)
    assert r["left_out"]
    wavelengths = [2 * math.pi / wavenumber(1.0 / f, D) for f in r["left_out"]]
    assert all(abs(L - 1.0) < 0.1 for L in wavelengths)
    assert r["kr"] == pytest.approx(0.30, abs=0.02)
    with pytest.raises(ValueError, match="three records"):
        sp.mansard_funke_spectra(DT, [np.zeros(1000)] * 2, xs[:2], D, (0.5, 1.0))


@pytest.mark.parametrize("dx, dt_f", [(0.0, 0.0), (0.3, 0.0), (0.0, 0.2), (-0.45, 0.0)])
def test_focus_errors_recover_a_shifted_focus(dx, dt_f):
    A, xf, tf = 0.05, 4.0, 20.0
    t = np.arange(0.0, 40.0, 0.02) + 0.02 / 3  # no sample at the focus time
    xs = xf + np.arange(-1.5, 1.51, 0.25)
    sea = ir.focused_components(A, TP, D, xf + dx, tf + dt_f)
    etas = [ir.sea_eta_series(x, t, *sea.kernel_args(), 0.0) for x in xs]
    r = sp.focus_errors(t, etas, xs, xf, tf, A)
    assert r["interpolated"]
    assert r["place_error"] == pytest.approx(dx, abs=0.02)
    if dx == 0.0:
        assert r["crest_ratio"] == pytest.approx(1.0, abs=1e-3)
        assert r["time_error"] == pytest.approx(dt_f, abs=1e-3)
    else:
        assert r["crest_ratio"] < 0.99  # the focus gauge misses the focus


def test_crest_refines_between_samples():
    t = np.arange(0.0, 10.0, 0.1)
    tc, ec = sp.crest(t, np.cos(2 * math.pi * 0.2 * (t - 3.03)))
    assert tc == pytest.approx(3.03, abs=1e-3) and ec == pytest.approx(1.0, abs=1e-4)
