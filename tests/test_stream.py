"""The stream-function wave (engine.waves.stream) against its own boundary conditions and against
Stokes theory where that is accurate (small waves; the third-order celerity)."""

import math

import numpy as np
import pytest

from engine.cases import builtin_spec
from engine.waves import stream
from engine.waves.stokes import G, wavenumber
from engine.waves.theory import STREAM, wave_eta, wave_model, wave_pressure, wave_u, wave_velocity

T, D, H = 1.2, 0.5, 0.1  # paper-stokes
RHO = 1000.0


def _surface(height, period, depth, n=301):
    k, order, c = wave_model(height, period, depth, "stream_function")
    x = np.linspace(0.0, 2 * math.pi / k, n)
    eta = np.array([wave_eta(xi, 0.0, height, period, depth, k, order, 0.0, c) for xi in x])
    return k, order, c, x, eta


def test_small_wave_is_the_linear_wave():
    h = 1e-4
    k, order, c, x, eta = _surface(h, T, D)
    k_lin = wavenumber(T, D)
    assert order == STREAM
    assert k == pytest.approx(k_lin, rel=1e-6)
    assert np.abs(eta - 0.5 * h * np.cos(k * x)).max() < 1e-3 * h
    omega = 2 * math.pi / T
    for z in (-0.4, -0.2, -0.05):
        u = wave_u(0.0, z, 0.0, h, T, D, k, order, 0.0, c)
        u_lin = 0.5 * h * omega * math.cosh(k_lin * (z + D)) / math.sinh(k_lin * D)
        assert u == pytest.approx(u_lin, rel=1e-3)


def test_boundary_conditions_hold_between_the_collocation_points():
    k, order, c, x, eta = _surface(H, T, D)
    # dynamic: zero pressure on the surface (Bernoulli), to 1e-6 of rho g H
    p = np.array([wave_pressure(xi, e - 1e-12, 0.0, H, T, D, k, order, 0.0, c, RHO, G) for xi, e in zip(x, eta)])
    assert np.abs(p).max() < 1e-6 * RHO * G * H
    # kinematic: the surface is a streamline of the moving frame, w = (u - c) d eta/dx
    xm = 0.5 * (x[1:] + x[:-1])
    em = np.array([wave_eta(xi, 0.0, H, T, D, k, order, 0.0, c) for xi in xm])
    slope = np.diff(eta) / np.diff(x)
    uw = np.array([wave_velocity(xi, e, 0.0, H, T, D, k, order, 0.0, c) for xi, e in zip(xm, em)])
    assert np.abs((uw[:, 0] - c[0]) * slope - uw[:, 1]).max() < 1e-3 * np.abs(uw[:, 1]).max()
    # the wave's height, mean level and period
    assert eta.max() - eta.min() == pytest.approx(H, rel=1e-9)
    assert abs(np.trapezoid(eta, x) / (x[-1] - x[0])) < 1e-9
    assert k * c[0] * T == pytest.approx(2 * math.pi, rel=1e-12)


def test_celerity_has_third_order_stokes_amplitude_dispersion():
    """At the case's period, k from Stokes' third-order dispersion relation
    omega^2 = g k tanh(kd) [1 + (ka)^2 (9 - 8 C^2 + 8 C^4) / (8 S^4)], C = cosh kd, S = sinh kd, a = H/2,
    gives the celerity's rise over the linear one; the stream function has it within 5 %."""
    omega = 2 * math.pi / T
    k_lin = wavenumber(T, D)

    def f(k):
        s, ch = math.sinh(k * D), math.cosh(k * D)
        return G * k * math.tanh(k * D) * (1 + (k * H / 2) ** 2 * (9 - 8 * ch ** 2 + 8 * ch ** 4) / (8 * s ** 4)) - omega ** 2

    lo, hi = 0.9 * k_lin, k_lin
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if f(mid) > 0 else (mid, hi)
    rise3 = k_lin / lo - 1
    k, _, coeffs = wave_model(H, T, D, "stream_function")
    rise = coeffs[0] * k_lin / omega - 1
    assert rise == pytest.approx(rise3, rel=0.05)
    assert rise > 0.02  # 2.25 %: what the second-order reference leaves out


def test_converged_in_the_number_of_modes():
    k20, c20 = stream.solve(H, T, D, n=20)
    k30, c30 = stream.solve(H, T, D, n=30)
    assert k20 == pytest.approx(k30, rel=1e-9)
    x = np.linspace(0, 2 * math.pi / k20, 97)
    e20 = np.array([wave_eta(xi, 0.0, H, T, D, k20, STREAM, 0.0, c20) for xi in x])
    e30 = np.array([wave_eta(xi, 0.0, H, T, D, k30, STREAM, 0.0, c30) for xi in x])
    assert np.abs(e20 - e30).max() < 1e-7 * H


def test_second_harmonic_close_to_stokes_and_third_present():
    k, _, c = wave_model(H, T, D, "stream_function")
    n = (c.size - 2) // 2
    e = c[2:2 + n]
    k_lin = wavenumber(T, D)
    kd = k_lin * D
    e2_stokes = k_lin * H * H / 16 * math.cosh(kd) * (2 + math.cosh(2 * kd)) / math.sinh(kd) ** 3
    assert e[1] == pytest.approx(e2_stokes, rel=0.03)
    assert 0.005 * H < e[2] < 0.012 * H  # third harmonic (0.80 mm) that second order lacks


def test_ramp_and_still_water_pressure():
    k, order, c = wave_model(H, T, D, "stream_function")
    assert wave_u(1.0, -0.2, -1.0, H, T, D, k, order, 2.4, c) == 0.0
    assert wave_pressure(1.0, -0.3, -1.0, H, T, D, k, order, 2.4, c, RHO, G) == pytest.approx(RHO * G * 0.3)


def test_case_accepts_stream_function_and_the_tank_uses_it():
    from engine.simulation import Simulation
    from engine.kernels.forces import OPEN

    spec = builtin_spec("paper-stokes", {"resolution.dx": 0.04, "duration": 0.01, "wave.theory": "stream_function",
                                         "wave.ramp_periods": 0})
    sim = Simulation(spec)
    b = sim.boundary
    assert b.wave[4] == STREAM and b.k == pytest.approx(wave_model(H, T, D, "stream_function")[0])
    sim.step()
    P = sim.P
    s = np.flatnonzero((P.kind[:P.n] == OPEN) & (P.x[:P.n] < 0.0))
    assert s.size > 20
    th = np.array([wave_u(P.x[i], P.z[i], sim.t, *b.wave) for i in s])
    k_lin = wavenumber(T, D)
    stokes = np.array([wave_u(P.x[i], P.z[i], sim.t, H, T, D, k_lin, 2, 0.0, b.wave[6]) for i in s])
    # the open particles carry the stream function's u (set after the step), not the Stokes wave's
    assert np.abs(P.u[s] - th).max() < 1e-12
    assert np.abs(stokes - th).max() > 1e-3


def test_stream_function_refuses_a_breaking_wave():
    with pytest.raises(ValueError, match="Miche"):
        builtin_spec("paper-stokes", {"wave.theory": "stream_function", "wave.height": 0.3})
