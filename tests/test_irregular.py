"""Tests for engine.waves.irregular: spectra, components, focused groups and the compiled kernels."""

import math

import numpy as np
import pytest

from engine.waves import irregular as ir
from engine.waves import ramp, wavenumber
from engine.waves.stokes import G, MICHE_COEFFICIENT

RHO = 1000.0


def _band_integral(s, lo, hi, n=400001):
    """Trapezoid rule on a fine grid: an integral independent of the module's Gauss-Legendre rule."""
    f = np.linspace(lo, hi, n)
    return float(np.trapezoid(s(f), f))


# --- spectra -----------------------------------------------------------------

@pytest.mark.parametrize("gamma", [1.0, 3.3, 7.0])
@pytest.mark.parametrize("hs, tp", [(0.1, 1.5), (3.0, 10.0)])
def test_jonswap_integrates_to_hs2_over_16_over_the_band(gamma, hs, tp):
    lo, hi = ir.frequency_band(tp)
    m0 = _band_integral(lambda f: ir.jonswap(f, hs, tp, gamma), lo, hi)
    assert abs(m0 - hs ** 2 / 16) / (hs ** 2 / 16) < 5e-3
    assert abs(m0 - hs ** 2 / 16) / (hs ** 2 / 16) < 1e-6  # the numerical normalisation is far tighter


def test_jonswap_over_a_user_band_and_its_peak_at_fp():
    hs, tp = 0.12, 1.4
    lo, hi = 0.6 / tp, 2.2 / tp
    m0 = _band_integral(lambda f: ir.jonswap(f, hs, tp, 3.3, lo, hi), lo, hi)
    assert m0 == pytest.approx(hs ** 2 / 16, rel=1e-6)
    f = np.linspace(0.3 / tp, 3.0 / tp, 270001)
    assert f[np.argmax(ir.jonswap(f, hs, tp))] == pytest.approx(1.0 / tp, abs=2e-5)


def test_pierson_moskowitz_is_the_bretschneider_form():
    # over (almost) the whole axis the rescaling is 1: S = (5/16) Hs^2 fp^4 f^-5 exp(-5/4 (fp/f)^4)
    hs, tp = 0.2, 2.0
    fp = 1.0 / tp
    f = np.linspace(0.4 * fp, 5.0 * fp, 50)
    s = ir.pierson_moskowitz(f, hs, tp, 0.2 * fp, 60.0 * fp)
    ref = 5.0 / 16.0 * hs ** 2 * fp ** 4 * f ** -5 * np.exp(-1.25 * (fp / f) ** 4)
    assert np.max(np.abs(s / ref - 1.0)) < 1e-6
    assert np.array_equal(ir.spectral_density("pm", f, hs, tp), ir.jonswap(f, hs, tp, 1.0))


@pytest.mark.parametrize("gamma", [1.0, 3.3, 7.0])
def test_jonswap_shape_matches_godas_fit(gamma):
    # Goda's (1988) beta_J: C = beta_J Hs^2 fp^4 over the full axis, within the fit's accuracy
    hs, tp = 1.0, 1.0
    s = ir.jonswap(np.array([1.0]), hs, tp, gamma, 0.2, 60.0)[0]
    beta = 0.0624 / (0.230 + 0.0336 * gamma - 0.185 / (1.9 + gamma))
    assert s == pytest.approx(beta * math.exp(-1.25) * gamma, rel=5e-3)


def test_spectrum_arguments_are_checked():
    with pytest.raises(ValueError, match="gamma"):
        ir.jonswap(1.0, 0.1, 1.5, 0.5)
    with pytest.raises(ValueError, match="f_max"):
        ir.jonswap(1.0, 0.1, 1.5, 3.3, 2.0, 1.0)
    with pytest.raises(ValueError, match="spectrum"):
        ir.spectral_density("bretschneider-ish", 1.0, 0.1, 1.5)


# --- components --------------------------------------------------------------

@pytest.mark.parametrize("n", [2, 37, 200, 2000])
@pytest.mark.parametrize("spectrum", ["jonswap", "pierson_moskowitz"])
def test_components_reproduce_the_spectrums_m0(n, spectrum):
    hs, tp, d = 0.1, 1.5, 0.5
    c = ir.random_components(hs, tp, d, n=n, seed=3, spectrum=spectrum)
    lo, hi = ir.frequency_band(tp)
    m0 = _band_integral(lambda f: ir.spectral_density(spectrum, f, hs, tp), lo, hi)
    assert c.m0 == pytest.approx(m0, rel=1e-6)
    assert 4.0 * math.sqrt(c.m0) == pytest.approx(hs, rel=1e-12)
    assert c.freq.size == n and np.all(np.diff(c.freq) > 0)
    assert np.all((c.freq > lo) & (c.freq < hi))


def test_components_amplitudes_follow_the_spectrum():
    # a_i^2 / 2 / df is the spectrum's mean over bin i: close to S(f_i) where S is smooth
    hs, tp = 0.1, 1.5
    c = ir.random_components(hs, tp, 0.5, n=400)
    df = c.freq[1] - c.freq[0]
    s = ir.jonswap(c.freq, hs, tp)
    assert np.max(np.abs(c.amp ** 2 / (2 * df) - s)) < 2e-3 * s.max()


def test_components_wavenumbers_from_linear_dispersion():
    c = ir.random_components(0.1, 1.5, 0.5, n=50)
    resid = c.omega ** 2 - G * c.k * np.tanh(c.k * 0.5)
    assert np.max(np.abs(resid) / c.omega ** 2) < 1e-12
    assert c.k[7] == wavenumber(1.0 / c.freq[7], 0.5)


def test_same_seed_same_phases_different_seed_different():
    a = ir.random_components(0.1, 1.5, 0.5, seed=11)
    b = ir.random_components(0.1, 1.5, 0.5, seed=11)
    c = ir.random_components(0.1, 1.5, 0.5, seed=12)
    assert np.array_equal(a.phase, b.phase)
    assert not np.allclose(a.phase, c.phase)
    assert np.array_equal(a.amp, c.amp)  # the seed sets the phases only
    assert np.all((a.phase >= 0.0) & (a.phase < 2.0 * math.pi))


def test_components_are_read_only():
    c = ir.random_components(0.1, 1.5, 0.5, n=10)
    with pytest.raises(ValueError):
        c.amp[0] = 1.0


def test_table_components():
    c = ir.table_components([0.5, 0.8, 1.2], [0.01, 0.02, 0.0], [0.0, 1.0, -2.0], 0.5)
    assert c.amp[1] == 0.02 and c.phase[2] == -2.0
    assert c.k[0] == wavenumber(2.0, 0.5)
    with pytest.raises(ValueError, match="equal lengths"):
        ir.table_components([0.5, 0.8], [0.01], [0.0, 1.0], 0.5)
    with pytest.raises(ValueError, match="frequency"):
        ir.table_components([0.5, -0.8], [0.01, 0.01], [0.0, 1.0], 0.5)
    with pytest.raises(ValueError, match="amplitude"):
        ir.table_components([0.5, 0.8], [0.01, -0.01], [0.0, 1.0], 0.5)
    with pytest.raises(ValueError, match="components"):
        ir.table_components([0.5], [0.01], [0.0], 0.5)


# --- validity checks ---------------------------------------------------------

def test_component_count_limits():
    assert ir.check_component_count(2) == 2
    assert ir.check_component_count(2000) == 2000
    for bad in (1, 2001, 2.5, True, "10"):
        with pytest.raises(ValueError, match="components"):
            ir.check_component_count(bad)
    with pytest.raises(ValueError, match="components"):
        ir.random_components(0.1, 1.5, 0.5, n=1)


def test_check_sea_against_miche_at_the_peak():
    tp, d = 1.5, 0.5
    k = wavenumber(tp, d)
    h_max = MICHE_COEFFICIENT * math.tanh(k * d) * 2 * math.pi / k
    assert ir.check_sea(0.99 * h_max, tp, d) == pytest.approx(0.99)
    with pytest.raises(ValueError, match="Hs / L_p"):
        ir.check_sea(1.01 * h_max, tp, d)
    with pytest.raises(ValueError, match="hs"):
        ir.check_sea(-0.1, tp, d)


# --- focused group -----------------------------------------------------------

@pytest.mark.parametrize("spectrum, gamma", [("jonswap", 3.3), ("pierson_moskowitz", 1.0)])
def test_focused_group_crest_at_the_focus(spectrum, gamma):
    A, tp, d, xf, tf = 0.05, 1.5, 0.5, 3.0, 20.0
    c = ir.focused_components(A, tp, d, xf, tf, spectrum=spectrum, gamma=gamma)
    args = c.kernel_args()
    assert float(np.sum(c.amp)) == pytest.approx(A, rel=1e-14)
    assert abs(ir.sea_eta_r(xf, tf, *args, 1.0) - A) < 1e-12
    # the maximum over +-10 Tp at x_f is at t_f; a peak period away the group is well below A
    t = tf + tp * np.linspace(-10.0, 10.0, 4001)
    e = ir.sea_eta_series(xf, t, *args, 0.0)
    assert t[np.argmax(e)] == pytest.approx(tf, abs=1e-9)
    assert e[np.abs(t - tf) >= 0.75 * tp].max() < 0.6 * A
    # and in space at t_f
    x = xf + np.linspace(-8.0, 8.0, 3201)
    ex = ir.sea_eta_array(x, tf, *args, 1.0)
    assert x[np.argmax(ex)] == pytest.approx(xf, abs=1e-9)
    assert ex[np.abs(x - xf) > 1.5].max() < 0.6 * A


# --- kernels -----------------------------------------------------------------

D3 = 0.5
SEA3 = ir.table_components([0.45, 0.9, 1.7], [0.01, 0.006, 0.002], [0.3, 2.1, -1.2], D3)
POINTS = [(0.2, 3.1), (1.7, 5.4), (-0.6, 8.25), (2.9, 11.0)]


def _eta(x, t, sea=SEA3, r=1.0):
    return ir.sea_eta_r(x, t, *sea.kernel_args(), r)


def test_kinematic_surface_condition():
    # Wheeler: w at z = eta is d eta / dt exactly; the unstretched linear field: w at z = 0
    h = 1e-5
    args = SEA3.kernel_args()
    for x, t in POINTS:
        deta_dt = (_eta(x, t + h) - _eta(x, t - h)) / (2 * h)
        scale = np.sum(SEA3.amp * SEA3.omega)
        _, w_s = ir.sea_velocity_r(x, _eta(x, t), t, *args, D3, 1.0)
        _, w_l = ir.sea_velocity_linear_r(x, 0.0, t, *args, D3, 1.0)
        assert abs(w_s - deta_dt) < 1e-8 * scale
        assert abs(w_l - deta_dt) < 1e-8 * scale
        # the bed is impermeable in both
        assert abs(ir.sea_velocity_r(x, -D3, t, *args, D3, 1.0)[1]) < 1e-14 * scale
        assert abs(ir.sea_velocity_linear_r(x, -D3, t, *args, D3, 1.0)[1]) < 1e-14 * scale


def _divergence(kernel, sea, x, z, t, h=1e-5):
    args = sea.kernel_args()
    dudx = (kernel(x + h, z, t, *args, D3, 1.0)[0] - kernel(x - h, z, t, *args, D3, 1.0)[0]) / (2 * h)
    dwdz = (kernel(x, z + h, t, *args, D3, 1.0)[1] - kernel(x, z - h, t, *args, D3, 1.0)[1]) / (2 * h)
    return dudx + dwdz


def test_continuity_linear_exact_wheeler_second_order():
    scale = float(np.sum(SEA3.amp * SEA3.k * SEA3.omega))  # the size of du/dx and dw/dz
    steep = float(np.sum(SEA3.amp * SEA3.k))
    quarter = ir.table_components(SEA3.freq, 0.25 * SEA3.amp, SEA3.phase, D3)
    eighth = ir.table_components(SEA3.freq, 0.125 * SEA3.amp, SEA3.phase, D3)
    for x, t in POINTS:
        for z in (-0.45, -0.25, -0.05):
            div = _divergence(ir.sea_velocity_linear_r, SEA3, x, z, t)
            assert abs(div) < 1e-7 * scale
            # Wheeler's stretching breaks continuity only at second order in the amplitudes: the residual
            # is below steepness x scale, and quarters when the amplitudes halve
            res = _divergence(ir.sea_velocity_r, SEA3, x, z, t)
            assert abs(res) < steep * scale
            r4 = _divergence(ir.sea_velocity_r, quarter, x, z, t)
            r8 = _divergence(ir.sea_velocity_r, eighth, x, z, t)
            assert r4 / r8 == pytest.approx(4.0, rel=0.1)


def test_wheeler_matches_linear_at_small_amplitude_and_caps_above_the_surface():
    tiny = ir.table_components(SEA3.freq, 1e-6 * SEA3.amp, SEA3.phase, D3)
    args = tiny.kernel_args()
    for x, t in POINTS:
        u_s, w_s = ir.sea_velocity_r(x, -0.2, t, *args, D3, 1.0)
        u_l, w_l = ir.sea_velocity_linear_r(x, -0.2, t, *args, D3, 1.0)
        assert u_s == pytest.approx(u_l, rel=1e-5) and w_s == pytest.approx(w_l, rel=1e-5)
    args = SEA3.kernel_args()
    x, t = POINTS[0]
    top = ir.sea_velocity_r(x, _eta(x, t), t, *args, D3, 1.0)
    assert ir.sea_velocity_r(x, _eta(x, t) + 0.3, t, *args, D3, 1.0) == top


def test_u_at_with_hoisted_factors_matches_velocity():
    args = SEA3.kernel_args()
    den1, q = ir.sea_depth_factors(SEA3.k, D3)
    for x, t in POINTS:
        for z in (-0.4, -0.1, 0.0):
            u, w = ir.sea_velocity_r(x, z, t, *args, D3, 0.7)
            assert ir.sea_u_at(x, z, t, *args, D3, 0.7, den1, q) == pytest.approx(u, rel=1e-14, abs=1e-16)
            assert ir.sea_velocity_at(x, z, t, *args, D3, 0.7, den1, q) == (u, w)


def test_pressure_zero_at_the_surface_and_linear_at_the_bed():
    args = SEA3.kernel_args()
    for x, t in POINTS:
        e = _eta(x, t)
        assert abs(ir.sea_pressure_r(x, e, t, *args, D3, 1.0, RHO, G)) < 1e-9
        assert ir.sea_pressure_r(x, e + 1e-6, t, *args, D3, 1.0, RHO, G) == 0.0
        assert ir.sea_dynamic_pressure_r(x, e + 1e-6, t, *args, D3, 1.0, RHO, G) == 0.0
        theta = SEA3.k * x - SEA3.omega * t - SEA3.phase
        bed = RHO * G * D3 + RHO * G * np.sum(SEA3.amp * np.cos(theta) / np.cosh(SEA3.k * D3))
        assert ir.sea_pressure_r(x, -D3, t, *args, D3, 1.0, RHO, G) == pytest.approx(bed, rel=1e-12)
        # r = 0: hydrostatic
        assert ir.sea_pressure_r(x, -0.3, t, *args, D3, 0.0, RHO, G) == pytest.approx(RHO * G * 0.3, rel=1e-14)


def test_ramp_factor():
    args = SEA3.kernel_args()
    x, t = POINTS[1]
    assert ir.sea_eta_r(x, t, *args, 0.25) == pytest.approx(0.25 * _eta(x, t), rel=1e-14)
    assert ir.sea_velocity_r(x, -0.2, t, *args, D3, 0.0) == (0.0, 0.0)
    assert ir.sea_u_at(x, -0.2, t, *args, D3, 0.0, *ir.sea_depth_factors(SEA3.k, D3)) == 0.0
    ts = np.linspace(-1.0, 6.0, 29)
    series = ir.sea_eta_series(x, ts, *args, 4.0)
    ref = np.array([ramp(tt, 4.0) * _eta(x, tt) for tt in ts])
    assert np.max(np.abs(series - ref)) < 1e-15
    assert series[0] == 0.0 and series[-1] == _eta(x, ts[-1])


@pytest.mark.parametrize("kd", [50.0, 800.0])
def test_deep_water_components_do_not_overflow(kd):
    d = 1.0
    k = kd / d
    f = math.sqrt(G * k * math.tanh(kd)) / (2 * math.pi)
    sea = ir.table_components([0.6, f], [0.01, 1e-4], [0.4, 1.1], d)
    assert sea.k[1] * d == pytest.approx(kd, rel=1e-10)
    args = sea.kernel_args()
    den1, q = ir.sea_depth_factors(sea.k, d)
    x, t = 0.37, 2.3
    e = ir.sea_eta_r(x, t, *args, 1.0)
    theta = sea.k * x - sea.omega * t - sea.phase
    for z in np.linspace(-d, e, 23):
        u, w = ir.sea_velocity_r(x, z, t, *args, d, 1.0)
        p = ir.sea_pressure_r(x, z, t, *args, d, 1.0, RHO, G)
        pd = ir.sea_dynamic_pressure_r(x, z, t, *args, d, 1.0, RHO, G)
        uh = ir.sea_u_at(x, z, t, *args, d, 1.0, den1, q)
        assert all(math.isfinite(v) for v in (u, w, p, pd, uh))
        # the deep component's profile is exp(k zs) (its exp(-k(zs + 2d)) part is below round-off)
        zs = (z - e) * d / (d + e) if z < e else 0.0
        ch = (np.exp(sea.k[0] * zs) + np.exp(-sea.k[0] * (zs + 2 * d))) / -np.expm1(-2 * sea.k[0] * d)
        sh = (np.exp(sea.k[0] * zs) - np.exp(-sea.k[0] * (zs + 2 * d))) / -np.expm1(-2 * sea.k[0] * d)
        deep = sea.amp[1] * sea.omega[1] * math.exp(sea.k[1] * zs)
        u_ref = sea.amp[0] * sea.omega[0] * ch * math.cos(theta[0]) + deep * math.cos(theta[1])
        w_ref = sea.amp[0] * sea.omega[0] * sh * math.sin(theta[0]) + deep * math.sin(theta[1])
        assert u == pytest.approx(u_ref, rel=1e-12, abs=1e-15)
        assert w == pytest.approx(w_ref, rel=1e-12, abs=1e-15)
        assert uh == pytest.approx(u_ref, rel=1e-12, abs=1e-15)
    ul, wl = ir.sea_velocity_linear_r(x, -0.5 * d, t, *args, d, 1.0)
    assert math.isfinite(ul) and math.isfinite(wl)
