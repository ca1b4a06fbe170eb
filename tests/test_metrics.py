"""Tests for validation.metrics on synthetic series with known answers."""

import math

import numpy as np
import pytest

from engine import waves
from validation import metrics

T = 1.2
H = 0.1
A = H / 2
OMEGA = 2 * math.pi / T


def _time(n_periods=20, per_period=50):
    return np.arange(n_periods * per_period + 1) * (T / per_period)


# --- extrema ---------------------------------------------------------------

def test_find_extrema_clean_cosine():
    t = _time(per_period=40)
    phase = 0.37
    eta = A * np.cos(OMEGA * t - phase)
    te, ee, kind = metrics.find_extrema(t, eta)
    assert np.all(kind[1:] != kind[:-1])  # alternating
    crest_t = te[kind == 1]
    # crests at omega t - phase = 2 pi n
    n = np.round((OMEGA * crest_t - phase) / (2 * math.pi))
    assert np.allclose(crest_t, (2 * math.pi * n + phase) / OMEGA, atol=1e-4 * T)
    assert np.allclose(ee[kind == 1], A, rtol=2e-3)
    assert np.allclose(ee[kind == -1], -A, rtol=2e-3)
    # one extremum per half period, the incomplete first/last phases dropped
    assert 38 <= te.size <= 40


def test_find_extrema_ignores_noise_wiggles():
    rng = np.random.default_rng(3)
    t = _time(per_period=200)
    eta = A * np.cos(OMEGA * t) + rng.normal(0, 0.02 * A, t.size)
    te, ee, kind = metrics.find_extrema(t, eta)
    # noise crosses the mean level many times, but one extremum per half wave survives
    assert 38 <= te.size <= 40
    assert np.all(kind[1:] != kind[:-1])
    assert np.all(np.abs(np.diff(te) - T / 2) < 0.1 * T)


def test_find_extrema_flat_series():
    t = _time()
    te, ee, kind = metrics.find_extrema(t, np.zeros_like(t))
    assert te.size == 0 and ee.size == 0 and kind.size == 0


# --- MAE -------------------------------------------------------------------

def test_mae_known_amplitude_and_phase_error_with_noise():
    rng = np.random.default_rng(7)
    t = _time(n_periods=30, per_period=100)
    ref = A * np.cos(OMEGA * t) + rng.normal(0, 2e-4 * A, t.size)
    sph = 1.03 * A * np.cos(OMEGA * (t - 0.02 * T)) + rng.normal(0, 2e-4 * A, t.size)
    res = metrics.mae(t, sph, ref, H, T, window=(3 * T, 28 * T))
    assert res["mae_a"] == pytest.approx(0.03, abs=1e-3)
    assert res["mae_p"] == pytest.approx(0.02, abs=1e-3)
    assert 48 <= res["n_extrema"] <= 51
    assert isinstance(res["mae_a"], float) and isinstance(res["mae_p"], float)


def test_mae_stokes_reference_and_lead():
    # A Stokes-2 reference and an SPH series leading by 0.05 T, 2 % smaller.
    k = waves.wavenumber(T, 0.5)
    t = _time(n_periods=20, per_period=60)
    ref = waves.eta_series(3.0, t, H, T, 0.5, k, 2, 0.0)
    sph = 0.98 * waves.eta_series(3.0, t + 0.05 * T, H, T, 0.5, k, 2, 0.0)
    crest = waves.eta(0.0, 0.0, H, T, 0.5, k, 2, 0.0)
    trough = waves.eta(math.pi / k, 0.0, H, T, 0.5, k, 2, 0.0)
    expected_a = 0.02 * (crest + abs(trough)) / 2 / A
    res = metrics.mae(t, sph, ref, H, T, window=(2 * T, 18 * T))
    assert res["mae_a"] == pytest.approx(expected_a, abs=1e-4)
    assert res["mae_p"] == pytest.approx(0.05, abs=1e-4)


def test_mae_identical_series_zero():
    t = _time()
    ref = A * np.cos(OMEGA * t)
    res = metrics.mae(t, ref, ref, H, T)
    assert res["mae_a"] == 0.0 and res["mae_p"] == 0.0 and res["n_extrema"] > 0


def test_mae_drops_unmatched_extrema():
    # SPH series is flat for the second half: only first-half extrema match.
    t = _time(n_periods=20)
    ref = A * np.cos(OMEGA * t)
    sph = ref.copy()
    sph[t > 10 * T] = 0.0
    res = metrics.mae(t, sph, ref, H, T)
    assert 15 <= res["n_extrema"] <= 21
    assert res["mae_a"] == pytest.approx(0.0, abs=1e-12)


def test_mae_no_extrema_gives_none():
    t = _time()
    res = metrics.mae(t, np.zeros_like(t), A * np.cos(OMEGA * t), H, T)
    assert res["n_extrema"] == 0 and res["mae_a"] is None and res["mae_p"] is None


def test_extrema_errors_split_crests_from_troughs_with_signs():
    # crests 3 % of A too high, troughs 2 % of A too shallow, everything 0.01 T late
    t = _time(n_periods=30, per_period=100)
    ref = A * np.cos(OMEGA * t)
    c = np.cos(OMEGA * (t - 0.01 * T))
    sph = A * np.where(c > 0, 1.03 * c, 0.98 * c)
    res = metrics.extrema_errors(t, sph, ref, H, T, window=(3 * T, 28 * T))
    assert res["crests"]["amplitude"] == pytest.approx(0.03, abs=2e-4)
    assert res["troughs"]["amplitude"] == pytest.approx(0.02, abs=2e-4)  # + = a trough too shallow
    assert res["crests"]["time"] == pytest.approx(0.01, abs=2e-4)
    assert res["troughs"]["time_abs"] == pytest.approx(0.01, abs=2e-4)
    assert res["crests"]["n"] + res["troughs"]["n"] == res["all"]["n"]
    whole = metrics.mae(t, sph, ref, H, T, window=(3 * T, 28 * T))
    assert res["all"]["amplitude_abs"] == pytest.approx(whole["mae_a"], rel=1e-12)
    assert res["all"]["time_abs"] == pytest.approx(whole["mae_p"], rel=1e-12)


# --- wave height and harmonics ---------------------------------------------

def test_wave_height_sine_and_stokes():
    t = _time(per_period=40)
    assert metrics.wave_height(t, A * np.sin(OMEGA * t)) == pytest.approx(H, rel=2e-3)
    k = waves.wavenumber(T, 0.5)
    stokes = waves.eta_series(1.0, t, H, T, 0.5, k, 2, 2 * T)
    assert metrics.wave_height(t, stokes, window=(4 * T, 19 * T)) == pytest.approx(H, rel=2e-3)


def test_harmonic_amplitudes():
    t = _time()
    eta = 0.01 + 0.03 * np.cos(OMEGA * t) - 0.02 * np.sin(OMEGA * t) + 0.005 * np.cos(2 * OMEGA * t + 1)
    a, b = metrics.harmonic_amplitudes(t, eta, T, window=(T, 19 * T))
    assert a == pytest.approx(0.03, abs=1e-12)
    assert b == pytest.approx(-0.02, abs=1e-12)


# --- reflection ------------------------------------------------------------

def _incident_reflected(t, x, a_i, a_r, k, eps_i=0.4, eps_r=-1.1, second=0.0):
    eta = a_i * np.cos(k * x - OMEGA * t + eps_i) + a_r * np.cos(k * x + OMEGA * t + eps_r)
    return eta + second * np.cos(2 * (k * x - OMEGA * t))


@pytest.mark.parametrize("kr", [0.2, 0.05])
def test_goda_suzuki_recovers_reflection(kr):
    k = waves.wavenumber(T, 0.5)
    L = 2 * math.pi / k
    t = _time(n_periods=20)
    x1, dl = 2.3, 0.3 * L
    a_i = 0.05
    e1 = _incident_reflected(t, x1, a_i, kr * a_i, k, second=0.004)
    e2 = _incident_reflected(t, x1 + dl, a_i, kr * a_i, k, second=0.004)
    res = metrics.goda_suzuki(t, e1, e2, dl, k, T, window=(2 * T, 18 * T))
    assert res["kr"] == pytest.approx(kr, abs=1e-3)
    assert res["a_incident"] == pytest.approx(a_i, rel=1e-3)
    assert res["a_reflected"] == pytest.approx(kr * a_i, abs=1e-4 * a_i)


def test_wave_components_are_the_complex_amplitudes_goda_suzuki_measures():
    k = waves.wavenumber(T, 0.5)
    L = 2 * math.pi / k
    t = _time(n_periods=20)
    x1, dl, a_i, a_r, eps_i, eps_r = 2.3, 0.21 * L, 0.05, 0.012, 0.4, -1.1
    e1 = _incident_reflected(t, x1, a_i, a_r, k, eps_i, eps_r, second=0.004)
    e2 = _incident_reflected(t, x1 + dl, a_i, a_r, k, eps_i, eps_r, second=0.004)
    win = (2 * T, 18 * T)
    z_i, z_r = metrics.wave_components(t, [e1, e2], [x1, x1 + dl], k, T, window=win)
    # a cos(k x - w t + e) = Re[a e^{-i (k x + e)} e^{i w t}], a cos(k x + w t + e) = Re[a e^{+i (k x + e)} e^{i w t}]
    assert z_i == pytest.approx(a_i * np.exp(-1j * (k * x1 + eps_i)), abs=1e-6)
    assert z_r == pytest.approx(a_r * np.exp(1j * (k * x1 + eps_r)), abs=1e-6)
    gs = metrics.goda_suzuki(t, e1, e2, dl, k, T, window=win)
    assert abs(z_i) == pytest.approx(gs["a_incident"], rel=1e-9)
    assert abs(z_r) == pytest.approx(gs["a_reflected"], rel=1e-9)


@pytest.mark.parametrize("x", [0.0, 0.37, 1.9])
def test_standing_wave_factor_is_the_first_harmonic_there_over_the_incident(x):
    k = waves.wavenumber(T, 0.5)
    t = _time(n_periods=20)
    x1, a_i, a_r = 2.3, 0.05, 0.015
    e1 = _incident_reflected(t, x1, a_i, a_r, k)
    e2 = _incident_reflected(t, x1 + 0.8, a_i, a_r, k)
    z_i, z_r = metrics.wave_components(t, [e1, e2], [x1, x1 + 0.8], k, T)
    A, B = metrics.harmonic_amplitudes(t, _incident_reflected(t, x1 + x, a_i, a_r, k), T)
    fac = metrics.standing_wave_factor(z_i, z_r, k * x)
    assert fac == pytest.approx(math.hypot(A, B) / a_i, rel=1e-6)
    assert 1 - a_r / a_i - 1e-9 <= fac <= 1 + a_r / a_i + 1e-9
    with pytest.raises(ValueError):
        metrics.standing_wave_factor(0.0, z_r, 0.0)


def test_goda_suzuki_spacing_checked():
    k = waves.wavenumber(T, 0.5)
    L = 2 * math.pi / k
    t = _time()
    e = A * np.cos(OMEGA * t)
    with pytest.raises(ValueError, match="0.05"):
        metrics.goda_suzuki(t, e, e, 0.5 * L, k, T)
    with pytest.raises(ValueError):
        metrics.goda_suzuki(t, e, e, 0.01 * L, k, T)


@pytest.mark.parametrize("kr", [0.2, 0.05])
def test_mansard_funke_recovers_reflection(kr):
    k = waves.wavenumber(T, 0.5)
    L = 2 * math.pi / k
    t = _time(n_periods=20)
    xs = [1.7, 1.7 + 0.1 * L, 1.7 + 0.27 * L]
    a_i = 0.05
    rng = np.random.default_rng(11)
    etas = [_incident_reflected(t, x, a_i, kr * a_i, k, eps_i=1.3, eps_r=2.2)
            + rng.normal(0, 1e-4 * a_i, t.size) for x in xs]
    res = metrics.mansard_funke(t, etas, xs, k, T, window=(1 * T, 19 * T))
    assert res["kr"] == pytest.approx(kr, abs=1e-3)
    assert res["a_incident"] == pytest.approx(a_i, rel=1e-3)


def test_mansard_funke_degenerate_spacing():
    k = waves.wavenumber(T, 0.5)
    L = 2 * math.pi / k
    t = _time()
    e = A * np.cos(OMEGA * t)
    with pytest.raises(ValueError):
        metrics.mansard_funke(t, [e, e, e], [0.0, 0.5 * L, 0.8 * L], k, T)


def test_goda_and_mansard_agree():
    k = waves.wavenumber(2.0, 0.7)
    L = 2 * math.pi / k
    per = 2.0
    t = np.arange(2001) * per / 100
    om = 2 * math.pi / per

    def rec(x):
        return 0.08 * np.cos(k * x - om * t) + 0.012 * np.cos(k * x + om * t + 0.5)

    gs = metrics.goda_suzuki(t, rec(0.0), rec(0.2 * L), 0.2 * L, k, per)
    mf = metrics.mansard_funke(t, [rec(0.0), rec(0.2 * L), rec(0.35 * L)], [0.0, 0.2 * L, 0.35 * L], k, per)
    assert gs["kr"] == pytest.approx(0.15, abs=1e-6)
    assert mf["kr"] == pytest.approx(0.15, abs=1e-6)


# --- grid convergence ------------------------------------------------------

def test_gci_constant_ratio_second_order():
    h = [0.01, 0.02, 0.04]
    f = [1 + 0.5 * x ** 2 for x in h]
    res = metrics.gci(h, f)
    assert res["order"] == pytest.approx(2.0, abs=1e-9)
    assert res["f_extrapolated"] == pytest.approx(1.0, abs=1e-12)
    assert res["ratio"] == pytest.approx(2.0)
    expected = 1.25 * abs((f[1] - f[0]) / f[0]) / 3.0
    assert res["gci_fine"] == pytest.approx(expected, rel=1e-9)
    assert res["asymptotic_ratio"] == pytest.approx(1.0, abs=1e-3)
    assert metrics.observed_order(h, f) == pytest.approx(2.0, abs=1e-9)


def test_gci_input_order_irrelevant():
    h = [0.04, 0.01, 0.02]
    f = [1 + 0.5 * x ** 2 for x in h]
    assert metrics.gci(h, f)["order"] == pytest.approx(2.0, abs=1e-9)


@pytest.mark.parametrize("p_true", [1.0, 2.0, 1.5])
def test_gci_unequal_ratio(p_true):
    h = [0.005, 0.0075, 0.02]
    f = [0.3 - 2.0 * x ** p_true for x in h]
    res = metrics.gci(h, f)
    assert res["order"] == pytest.approx(p_true, abs=1e-8)
    assert res["f_extrapolated"] == pytest.approx(0.3, abs=1e-10)
    assert "Celik" in res["note"]


def test_gci_oscillatory_and_zero():
    res = metrics.gci([0.01, 0.02, 0.04], [1.0, 1.1, 1.05])
    assert res["order"] is None and "oscillatory" in res["note"]
    res = metrics.gci([0.01, 0.02, 0.04], [1.0, 1.0, 1.05])
    assert res["order"] is None and res["note"]


# --- shoaling and run-up ---------------------------------------------------

def test_hunt_runup_paper_beach():
    res = metrics.hunt_runup(0.16, 2.0, 1 / 6, depth=0.7)
    assert res["h0"] == pytest.approx(0.173, rel=0.02)
    assert res["l0"] == pytest.approx(6.245, rel=0.02)
    assert res["xi"] == pytest.approx(1.0, rel=0.02)
    assert res["runup_m"] == pytest.approx(0.17, rel=0.02)
    plain = metrics.hunt_runup(0.16, 2.0, 1 / 6)
    assert plain["h0"] == 0.16
    assert plain["runup_m"] == pytest.approx(plain["xi"] * 0.16)


def test_linear_shoaling_height():
    T2 = 2.0
    assert metrics.linear_shoaling_height(0.16, T2, 0.7, 0.7) == pytest.approx(0.16)
    h0 = waves.deep_water_height(0.16, T2, 0.7)
    assert metrics.linear_shoaling_height(h0, T2, 1000.0, 0.7) == pytest.approx(0.16, rel=1e-9)
    # shoaling into shallower water on a beach first lowers then raises the height
    assert metrics.linear_shoaling_height(0.16, T2, 0.7, 0.1) > 0.16


def test_wave_setdown_tends_to_the_shallow_water_limit_and_vanishes_in_deep_water():
    # kh -> 0: -H^2 / (16 h); kh large: exponentially small
    h, H = 0.05, 0.01
    assert metrics.wave_setdown(H, 20.0, h) == pytest.approx(-H ** 2 / (16 * h), rel=2e-3)
    assert abs(metrics.wave_setdown(0.1, 1.0, 50.0)) < 1e-12
    # paper-beach's G1 (h = 0.53 m, T = 2 s) for a 0.17 m wave: about -2.3 mm
    k = waves.wavenumber(2.0, 0.53)
    assert metrics.wave_setdown(0.17, 2.0, 0.53) == pytest.approx(-0.17 ** 2 * k / (8 * math.sinh(2 * k * 0.53)))
    assert -2.6e-3 < metrics.wave_setdown(0.17, 2.0, 0.53) < -2.0e-3
