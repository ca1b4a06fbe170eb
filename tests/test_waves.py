"""Tests for engine.waves: dispersion, Stokes kernels, ramp and validity limits."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine import waves
from engine.waves import G


def _residual(period, depth):
    k = waves.wavenumber(period, depth)
    omega = 2 * math.pi / period
    return abs(omega ** 2 - G * k * math.tanh(k * depth)) / omega ** 2


# --- dispersion ------------------------------------------------------------

def test_dispersion_test_vectors():
    assert waves.wavenumber(1.2, 0.5) == pytest.approx(3.0675, abs=1e-4)
    assert waves.wavelength(1.2, 0.5) == pytest.approx(2.0483, abs=1e-4)
    assert waves.wavelength(2.0, 0.7) == pytest.approx(4.6237, abs=1e-4)


@pytest.mark.parametrize("period, depth", [(10.0, 0.05), (1.2, 0.5), (1.0, 50.0)])
def test_dispersion_residual_shallow_intermediate_deep(period, depth):
    assert _residual(period, depth) < 1e-12


@settings(max_examples=200, deadline=None)
@given(period=st.floats(0.2, 30.0), depth=st.floats(0.005, 500.0))
def test_dispersion_residual_property(period, depth):
    assert _residual(period, depth) < 1e-12


def test_deep_water_limit():
    T = 1.0
    k = waves.wavenumber(T, 100.0)
    assert k * 100.0 > 100 * math.pi
    l0 = G * T ** 2 / (2 * math.pi)
    assert waves.wavelength(T, 100.0) == pytest.approx(l0, rel=1e-6)


def test_shallow_water_limit():
    T, d = 10.0, 0.01
    k = waves.wavenumber(T, d)
    assert k * d < 0.1
    assert waves.wavelength(T, d) == pytest.approx(T * math.sqrt(G * d), rel=0.01)


def test_invalid_inputs_refused():
    with pytest.raises(ValueError):
        waves.wavenumber(-1.0, 0.5)
    with pytest.raises(ValueError):
        waves.wavenumber(1.0, 0.0)
    with pytest.raises(ValueError):
        waves.check_wave(0.1, 1.2, -0.5, "stokes2")
    with pytest.raises(ValueError):
        waves.check_wave(0.0, 1.2, 0.5, "stokes2")
    with pytest.raises(ValueError):
        waves.check_wave(0.1, 1.2, 0.5, "cnoidal")


# --- ramp ------------------------------------------------------------------

def test_ramp():
    assert waves.ramp(-0.1, 2.4) == 0.0
    assert waves.ramp(0.0, 2.4) == 0.0
    assert waves.ramp(1.2, 2.4) == pytest.approx(0.5)
    assert waves.ramp(0.6, 2.4) == pytest.approx(0.5 * (1 - math.cos(math.pi / 4)))
    assert waves.ramp(2.4, 2.4) == 1.0
    assert waves.ramp(10.0, 2.4) == 1.0
    assert waves.ramp(-5.0, 0.0) == 1.0
    assert waves.ramp(0.3, -1.0) == 1.0


def test_fields_are_ramped():
    H, T, d = 0.1, 1.2, 0.5
    k = waves.wavenumber(T, d)
    t = 0.7
    r = waves.ramp(t, 2 * T)
    assert waves.eta(0.3, t, H, T, d, k, 2, 2 * T) == pytest.approx(r * waves.eta(0.3, t, H, T, d, k, 2, 0.0))
    u0, w0 = waves.velocity(0.3, -0.2, t, H, T, d, k, 2, 0.0)
    u1, w1 = waves.velocity(0.3, -0.2, t, H, T, d, k, 2, 2 * T)
    assert (u1, w1) == pytest.approx((r * u0, r * w0))
    assert waves.eta(0.3, -1.0, H, T, d, k, 2, 2 * T) == 0.0


# --- Stokes kernels --------------------------------------------------------

PAPER = dict(height=0.1, period=1.2, depth=0.5)


def _direct(x, z, t, H, T, d, order):
    """method.md section 5 formulas written literally with cosh/sinh."""
    k = waves.wavenumber(T, d)
    L = 2 * math.pi / k
    om = 2 * math.pi / T
    c = L / T
    th = k * x - om * t
    e = H / 2 * math.cos(th)
    u = H / 2 * om * math.cosh(k * (z + d)) / math.sinh(k * d) * math.cos(th)
    w = H / 2 * om * math.sinh(k * (z + d)) / math.sinh(k * d) * math.sin(th)
    if order == 2:
        e += (math.pi * H ** 2 / (8 * L) * math.cosh(k * d) * (2 + math.cosh(2 * k * d))
              / math.sinh(k * d) ** 3 * math.cos(2 * th))
        f = 0.75 * (math.pi * H / L) ** 2 * c / math.sinh(k * d) ** 4
        u += f * math.cosh(2 * k * (z + d)) * math.cos(2 * th)
        w += f * math.sinh(2 * k * (z + d)) * math.sin(2 * th)
    return e, u, w


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("x, z, t", [(0.0, 0.0, 0.0), (0.37, -0.21, 0.5), (1.9, -0.49, 3.3), (4.0, 0.04, 7.1)])
def test_kernels_match_literal_formulas(order, x, z, t):
    H, T, d = PAPER["height"], PAPER["period"], PAPER["depth"]
    k = waves.wavenumber(T, d)
    e, u, w = _direct(x, z, t, H, T, d, order)
    assert waves.eta(x, t, H, T, d, k, order, 0.0) == pytest.approx(e, rel=1e-12, abs=1e-15)
    uu, ww = waves.velocity(x, z, t, H, T, d, k, order, 0.0)
    assert uu == pytest.approx(u, rel=1e-12, abs=1e-15)
    assert ww == pytest.approx(w, rel=1e-12, abs=1e-15)


def test_stokes2_mean_level_zero():
    H, T, d = PAPER["height"], PAPER["period"], PAPER["depth"]
    k = waves.wavenumber(T, d)
    t = np.arange(400) * T / 400
    series = waves.eta_series(0.8, t, H, T, d, k, 2, 0.0)
    assert abs(series.mean()) < 1e-12
    # and the second-order term really is present (crest higher than trough deep)
    assert series.max() > -series.min() + 1e-3


def test_stokes2_crest_trough_asymmetry():
    H, T, d = PAPER["height"], PAPER["period"], PAPER["depth"]
    k = waves.wavenumber(T, d)
    L = 2 * math.pi / k
    a2 = math.pi * H ** 2 / (8 * L) * math.cosh(k * d) * (2 + math.cosh(2 * k * d)) / math.sinh(k * d) ** 3
    crest = waves.eta(0.0, 0.0, H, T, d, k, 2, 0.0)
    trough = waves.eta(L / 2, 0.0, H, T, d, k, 2, 0.0)
    assert crest - (-trough) == pytest.approx(2 * a2, rel=1e-12)
    assert crest - trough == pytest.approx(H, rel=1e-12)  # Stokes-2 height stays H
    assert waves.eta(0.0, 0.0, H, T, d, k, 1, 0.0) == pytest.approx(H / 2)


def test_deep_water_kernels_finite():
    H, T, d = 0.05, 0.8, 200.0  # kd ~ 1250: naive sinh/cosh would overflow
    k = waves.wavenumber(T, d)
    assert k * d > 700
    e = waves.eta(0.0, 0.0, H, T, d, k, 2, 0.0)
    assert e == pytest.approx(H / 2 + k * (H / 2) ** 2 / 2, rel=1e-10)  # deep-water Stokes-2
    u, w = waves.velocity(0.0, 0.0, 0.0, H, T, d, k, 2, 0.0)
    assert u == pytest.approx(H / 2 * 2 * math.pi / T, rel=1e-10)  # 2nd-order u vanishes in deep water
    assert math.isfinite(w)


@pytest.mark.parametrize("order", [1, 2])
def test_continuity(order):
    H, T, d = PAPER["height"], PAPER["period"], PAPER["depth"]
    k = waves.wavenumber(T, d)
    h = 1e-5
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = rng.uniform(0, 6)
        z = rng.uniform(-d, 0)
        t = rng.uniform(0, 10)
        dudx = (waves.velocity(x + h, z, t, H, T, d, k, order, 0.0)[0]
                - waves.velocity(x - h, z, t, H, T, d, k, order, 0.0)[0]) / (2 * h)
        dwdz = (waves.velocity(x, z + h, t, H, T, d, k, order, 0.0)[1]
                - waves.velocity(x, z - h, t, H, T, d, k, order, 0.0)[1]) / (2 * h)
        scale = H / 2 * 2 * math.pi / T * k
        assert abs(dudx + dwdz) < 1e-7 * scale


def test_kinematic_surface_condition_linear():
    # Linear theory: d eta / dt = w at z = 0.
    H, T, d = PAPER["height"], PAPER["period"], PAPER["depth"]
    k = waves.wavenumber(T, d)
    x, t, h = 0.7, 1.3, 1e-6
    deta = (waves.eta(x, t + h, H, T, d, k, 1, 0.0) - waves.eta(x, t - h, H, T, d, k, 1, 0.0)) / (2 * h)
    assert deta == pytest.approx(waves.velocity(x, 0.0, t, H, T, d, k, 1, 0.0)[1], rel=1e-6)


def test_array_versions_match_scalar():
    H, T, d = PAPER["height"], PAPER["period"], PAPER["depth"]
    k = waves.wavenumber(T, d)
    x = np.linspace(0, 6, 13)
    z = np.linspace(-0.5, 0.0, 13)
    t = 2.0
    e = waves.eta_array(x, t, H, T, d, k, 2, 2.4)
    u, w = waves.velocity_arrays(x, z, t, H, T, d, k, 2, 2.4)
    for i in range(x.size):
        assert e[i] == waves.eta(x[i], t, H, T, d, k, 2, 2.4)
        assert (u[i], w[i]) == waves.velocity(x[i], z[i], t, H, T, d, k, 2, 2.4)
    ts = np.linspace(0, 5, 11)
    s = waves.eta_series(1.5, ts, H, T, d, k, 2, 2.4)
    assert s.dtype == np.float64
    for i in range(ts.size):
        assert s[i] == waves.eta(1.5, ts[i], H, T, d, k, 2, 2.4)


# --- derived quantities and limits -----------------------------------------

def test_group_velocity_and_shoaling():
    T, d = 2.0, 0.7
    assert waves.shoaling_coefficient(T, d) == pytest.approx(0.924, abs=1e-3)
    assert waves.deep_water_height(0.16, T, d) == pytest.approx(0.173, abs=1e-3)
    # deep water: c_g -> c/2 = g T / (4 pi), K_s -> 1
    assert waves.group_velocity(T, 1000.0) == pytest.approx(G * T / (4 * math.pi), rel=1e-9)
    assert waves.shoaling_coefficient(T, 1000.0) == pytest.approx(1.0, rel=1e-9)
    # shallow water: c_g -> sqrt(g d)
    assert waves.group_velocity(20.0, 0.05) == pytest.approx(math.sqrt(G * 0.05), rel=1e-3)


def test_mass_transport_velocity():
    # references.md: about 14 mm/s against the wave for paper-stokes
    assert waves.mass_transport_velocity(0.1, 1.2, 0.5) == pytest.approx(-0.0144, abs=2e-4)


def test_ursell_and_miche_values():
    L = waves.wavelength(1.2, 0.5)
    assert waves.ursell(0.1, 1.2, 0.5) == pytest.approx(0.1 * L ** 2 / 0.125)
    k = waves.wavenumber(1.2, 0.5)
    assert waves.miche_limit_height(1.2, 0.5) == pytest.approx(0.142 * math.tanh(k * 0.5) * L)


def test_paper_waves_accepted():
    assert waves.check_wave(0.1, 1.2, 0.5, "stokes2") == []
    assert waves.check_wave(0.16, 2.0, 0.7, "stokes2") == []
    assert waves.check_wave(0.16, 2.0, 0.7, 1) == []


def test_ursell_refusal_and_warning():
    H, T, d = 0.05, 4.0, 0.3
    assert waves.ursell(H, T, d) > 26.3
    with pytest.raises(ValueError, match="Ursell"):
        waves.check_wave(H, T, d, "stokes2")
    warns = waves.check_wave(H, T, d, "stokes2", allow_outside_validity=True)
    assert len(warns) == 1 and "Ursell" in warns[0]


def test_miche_refusal_even_when_allowed():
    H = 1.05 * waves.miche_limit_height(1.2, 0.5)
    assert H / 0.5 < 0.78
    with pytest.raises(ValueError, match="Miche"):
        waves.check_wave(H, 1.2, 0.5, "stokes2", allow_outside_validity=True)
    # just below the limit: accepted
    assert waves.check_wave(0.95 * waves.miche_limit_height(1.2, 0.5), 1.2, 0.5, "stokes2") == []


def test_mccowan_refusal():
    with pytest.raises(ValueError, match="McCowan"):
        waves.check_wave(0.085, 10.0, 0.1, "airy", allow_outside_validity=True)


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("depth,period", [(0.5, 1.2), (0.7, 2.0), (3.0, 1.0)])
def test_u_velocity_equals_the_u_of_velocity(order, depth, period):
    """The zones' u-only evaluation is the u of the (u, w) pair to round-off, ramp included."""
    k = waves.wavenumber(period, depth)
    rng = np.random.default_rng(7)
    for _ in range(200):
        x = rng.uniform(-0.1, 8.0)
        z = rng.uniform(-depth, 0.08)
        t = rng.uniform(-0.5, 10.0)
        u_ref, _ = waves.velocity(x, z, t, 0.1, period, depth, k, order, 2 * period)
        u = waves.u_velocity(x, z, t, 0.1, period, depth, k, order, 2 * period)
        assert u == pytest.approx(u_ref, rel=1e-12, abs=1e-15)


# --- pressure ----------------------------------------------------------------

RHO = 1000.0


def _euler_residuals(order, x, z, t, H, T, d, k, p_order=None):
    """Residuals of the Euler equations Du/Dt + grad(P)/rho + g e_z (m/s^2) by central differences,
    velocities of `order`, pressure of `p_order` (default the same)."""
    p_order = order if p_order is None else p_order
    h = 1e-6
    vel = lambda xx, zz, tt: waves.velocity(xx, zz, tt, H, T, d, k, order, 0.0)  # noqa: E731
    pr = lambda xx, zz: waves.pressure(xx, zz, t, H, T, d, k, p_order, 0.0, RHO, G)  # noqa: E731
    u, w = vel(x, z, t)
    dt_ = [(a - b) / (2 * h) for a, b in zip(vel(x, z, t + h), vel(x, z, t - h))]
    dx_ = [(a - b) / (2 * h) for a, b in zip(vel(x + h, z, t), vel(x - h, z, t))]
    dz_ = [(a - b) / (2 * h) for a, b in zip(vel(x, z + h, t), vel(x, z - h, t))]
    dpdx = (pr(x + h, z) - pr(x - h, z)) / (2 * h)
    dpdz = (pr(x, z + h) - pr(x, z - h)) / (2 * h)
    conv = order >= 2  # the linear equations drop the convective terms
    rx = dt_[0] + conv * (u * dx_[0] + w * dz_[0]) + dpdx / RHO
    rz = dt_[1] + conv * (u * dx_[1] + w * dz_[1]) + dpdz / RHO + G
    return rx, rz


def test_pressure_still_water_is_hydrostatic():
    H, T, d = PAPER["height"], PAPER["period"], PAPER["depth"]
    k = waves.wavenumber(T, d)
    for z in (-0.5, -0.2, -0.01):
        # before the ramp starts (t < 0) there is no wave
        assert waves.pressure(1.0, z, -1.0, H, T, d, k, 2, 2.4, RHO, G) == pytest.approx(-RHO * G * z, rel=1e-12)
    assert waves.pressure(1.0, 0.01, -1.0, H, T, d, k, 2, 2.4, RHO, G) == 0.0  # above the surface


def test_pressure_satisfies_linear_momentum_exactly():
    # Airy: du/dt = -(1/rho) dP/dx and dw/dt = -(1/rho) dP/dz - g hold exactly below z = 0
    H, T, d = PAPER["height"], PAPER["period"], PAPER["depth"]
    k = waves.wavenumber(T, d)
    scale = G * k * H / 2  # the size of the terms
    rng = np.random.default_rng(2)
    for _ in range(20):
        x, z, t = rng.uniform(0, 6), rng.uniform(-d, -0.06), rng.uniform(0, 10)
        rx, rz = _euler_residuals(1, x, z, t, H, T, d, k)
        assert abs(rx) < 1e-5 * scale and abs(rz) < 1e-5 * scale


def test_second_order_pressure_balances_the_nonlinear_terms():
    # Stokes 2 velocities with the Stokes 2 pressure leave an O(H^3) residual of the full Euler
    # equations; with the linear pressure it is O(H^2): at the paper's wave (kH/2 = 0.15) the
    # second-order residual must be well under a third of the first-order one
    H, T, d = PAPER["height"], PAPER["period"], PAPER["depth"]
    k = waves.wavenumber(T, d)
    rng = np.random.default_rng(3)
    r2 = r1 = 0.0
    for _ in range(40):
        x, z, t = rng.uniform(0, 6), rng.uniform(-d, -0.06), rng.uniform(0, 10)
        r2 = max(r2, *map(abs, _euler_residuals(2, x, z, t, H, T, d, k)))
        r1 = max(r1, *map(abs, _euler_residuals(2, x, z, t, H, T, d, k, p_order=1)))
    assert r1 > 0.02 * G * k * H / 2  # the second-order terms matter at this steepness
    assert r2 < r1 / 3


def test_pressure_nearly_vanishes_at_the_theoretical_surface():
    # the dynamic free-surface condition, to the theory's order: |P(eta)| << rho g H / 2
    H, T, d = PAPER["height"], PAPER["period"], PAPER["depth"]
    k = waves.wavenumber(T, d)
    for t in np.linspace(0, T, 13):
        e = waves.eta(1.0, t, H, T, d, k, 2, 0.0)
        p = waves.pressure(1.0, e - 1e-9, t, H, T, d, k, 2, 0.0, RHO, G)
        assert abs(p) < 0.05 * RHO * G * H / 2  # 9 Pa of 490 at the paper's wave
