"""The open relaxation boundary on a coarse, short paper-stokes run (CI-sized).

Tolerances are for dx0 = 0.04 m (H/dx0 = 2.5, the coarsest level of a study): the
full-resolution figures are in docs/results.md.
"""

import math

import numpy as np
import pytest

from engine.boundary.relaxation import blend_factor
from engine.case import layout
from engine.cases import builtin_spec
from engine.simulation import Simulation
from engine.waves.stokes import wavelength
from validation.analysis import analyse


@pytest.fixture(scope="module")
def coarse_run():
    # 9.5 s: the analysis window opens at 6.35 s (ramp, travel from x = 0, one period)
    spec = builtin_spec("paper-stokes", {"resolution.dx": 0.04, "duration": 9.5})
    sim = Simulation(spec)
    res = sim.run()
    return spec, sim, res, analyse(spec, res.times, res.eta, res.mass)


def test_blend_factor_is_one_at_fluid_edge_and_zero_at_open_zone():
    assert blend_factor(0.0, 3.5) == 1.0
    assert blend_factor(1.0, 3.5) == 0.0
    chis = np.linspace(0, 1, 51)
    vals = np.array([blend_factor(c, 3.5) for c in chis])
    assert np.all(np.diff(vals) <= 0)
    # the paper's function at chi = 0.5: 1 - (exp(0.5^3.5) - 1)/(e - 1)
    assert blend_factor(0.5, 3.5) == pytest.approx(1 - (math.exp(0.5**3.5) - 1) / (math.e - 1), rel=1e-12)


def _blend_once(overrides):
    """u of every mobile particle after one boundary pass at t = 3 s, dt = 1 ms, from u = 0.2 m/s."""
    spec = builtin_spec("paper-stokes", {"resolution.dx": 0.04, **overrides})
    sim = Simulation(spec)
    P = sim.P
    P.u[P.ng:P.n] = 0.2
    sim.boundary.after_step(3.0, 1e-3)
    return sim, P.x[:P.n].copy(), P.u[:P.n].copy(), P.kind[:P.n].copy()


def test_outflow_zone_takes_its_own_relaxation_strength():
    """experimental.relaxation_outflow_steps_per_period sets R2's blend alone: R1's particles get the same u, R2's
    are pulled further from 0.2 m/s towards the wave when R2 is made stronger."""
    sim, x, u_same, kind = _blend_once({})
    _, x2, u_strong, kind2 = _blend_once({"numerics.experimental.relaxation_outflow_steps_per_period": 3000.0})
    assert np.array_equal(x, x2) and np.array_equal(kind, kind2)
    L, length = sim.boundary.lay.relaxation_length, sim.boundary.lay.length
    ng = sim.P.ng
    fluid = np.zeros(x.size, dtype=bool)
    fluid[ng:] = (x[ng:] > 0.0) & (x[ng:] < length)
    r1 = fluid & (x < 0.5 * L)
    r2 = fluid & (x > length - 0.5 * L)
    assert r1.sum() > 50 and r2.sum() > 50
    assert np.array_equal(u_same[r1], u_strong[r1])
    assert np.all(np.abs(u_strong[r2] - 0.2) >= np.abs(u_same[r2] - 0.2) - 1e-15)
    assert np.abs(u_strong[r2] - 0.2).mean() > 2 * np.abs(u_same[r2] - 0.2).mean()


def test_auto_tank_length_is_two_relaxation_zones_and_one_wavelength():
    spec = builtin_spec("paper-stokes", {"tank.length": None, "gauges": [{"name": "c", "x": 3.0}]})
    lay = layout(spec)
    L = wavelength(1.2, 0.5)
    assert lay.length == pytest.approx(3 * L, rel=1e-9)
    assert (lay.fluid_x0, lay.fluid_x1) == pytest.approx((L, 2 * L))


def test_wave_height_at_gauge_matches_theory(coarse_run):
    spec, sim, res, m = coarse_run
    assert res.status == "completed", res.reason
    assert m["wave_height_m"] == pytest.approx(spec.wave.height, rel=0.10)
    assert m["mae_a"] < 0.08
    assert m["mae_p"] < 0.05
    assert m["n_extrema"] >= 4


def test_particle_count_stays_bounded_with_creation_and_deletion(coarse_run):
    spec, sim, res, m = coarse_run
    n0 = res.n_particles[0]
    assert np.all(np.abs(res.n_particles - n0) < 0.03 * n0)
    rep = res.extra
    assert rep["created"] > 0 and rep["deleted"] > 0
    assert abs(rep["created"] - rep["deleted"]) < 0.5 * max(rep["created"], rep["deleted"]) + 50


def test_water_level_and_mass_drift_bounded(coarse_run):
    spec, sim, res, m = coarse_run
    assert abs(m["water_level_drift_m"]) < 0.05 * spec.wave.height
    assert abs(m["mass_change_rel"]) < 0.02


def test_open_zones_stay_full_with_refill(coarse_run):
    # the paper's clone rule emptied the inflow zone in an oscillating flow (15-20 % fewer particles
    # per row after 4 s at dx0 = 0.01 m, 29 of 48 after 8 s at 0.04 m); refilling its outer column
    # keeps it within 10 %. The flux balance (on by default) widens the block radius where the inflow
    # over-delivers, which thins the refilled column: 47 of 55 (85 %) here at 9.5 s (r_b 0.93-0.965)
    spec, sim, res, m = coarse_run
    P = sim.P
    from engine.kernels.forces import OPEN
    s = slice(P.ng, P.n)
    is_open = P.kind[s] == OPEN
    x = P.x[s]
    from engine.waves.theory import wave_eta as eta_th

    b = sim.boundary
    dx, L = sim.scene.dx, sim.scene.layout.length
    for x_b, sel in ((-2 * dx, x < 0), (L + 2 * dx, x > L)):
        # 4 columns of rows up to the theoretical surface at the zone's middle, now
        nominal = 4 * (spec.water_depth + eta_th(x_b, sim.t, *b.wave)) / dx
        n = int((is_open & sel).sum())
        low = 0.8 if b.balance is not None else 0.9
        assert low * nominal - 2 <= n <= 1.2 * nominal + 2, (x_b, n, nominal)


def test_inflow_open_particles_carry_the_theory_pressure_and_the_outflow_extrapolates(coarse_run):
    # the default open_pressure `theory_inflow` (docs/method.md, "Open-particle pressure at the inflow")
    from engine.kernels.forces import OPEN
    from engine.waves.theory import wave_pressure as pressure

    spec, sim, res, m = coarse_run
    assert spec.numerics.open_pressure == "theory_inflow"
    P, b = sim.P, sim.boundary
    s = slice(P.ng, P.n)
    x, z, p, kind = P.x[s], P.z[s], P.p[s], P.kind[s]
    th = np.array([pressure(xi, zi, sim.t, *b.wave, sim.rho0, sim.gravity) for xi, zi in zip(x, z)])
    # below the surface (an open particle above the water, with no fluid around its node, keeps its P)
    from engine.waves.theory import wave_eta as eta

    wet = z < np.array([eta(xi, sim.t, *b.wave) for xi in x]) - sim.scene.dx
    inflow = (kind == OPEN) & (x < 0) & wet
    outflow = (kind == OPEN) & (x > b.lay.length) & wet
    assert inflow.sum() > 20 and outflow.sum() > 20
    np.testing.assert_allclose(p[inflow], th[inflow], rtol=0, atol=1e-9)
    # the outflow's pressure comes from the fluid: not equal to the theory's, but within a fraction of
    # the wave's pressure amplitude rho g H/2 of it (measured at 9.5 s: median 174 Pa, max 615 Pa)
    dev = np.abs(p[outflow] - th[outflow])
    assert dev.max() > 1.0 and np.median(dev) < 0.3 * sim.rho0 * sim.gravity * spec.wave.height


def test_free_sites_marks_sites_near_particles():
    from engine.boundary.open_zone import free_sites

    dx = 0.02
    z_sites = -0.5 + (np.arange(10) + 0.5) * dx
    x = np.array([0.0, 0.001, 0.05, 0.0])
    z = np.array([z_sites[2] + 0.001, z_sites[5] - 0.015, z_sites[7], z_sites[9]])
    kind = np.array([1, 1, 1, 3], dtype=np.int8)  # the last is DEAD: it blocks nothing
    from engine.kernels.forces import DEAD, OPEN
    kind[:3] = OPEN
    kind[3] = DEAD
    free = np.zeros(10, dtype=np.bool_)
    free_sites(0, 4, x, z, kind, 0.0, z_sites, 0.9 * dx, free)
    # particle 0 is 0.05 dx from site 2 (blocks it) and 0.95 dx from site 3; particle 1 is 0.75 dx
    # below site 5 (blocks it) and 0.25 dx above site 4 (blocks it); particle 2 is 2.5 dx away
    assert list(np.flatnonzero(~free)) == [2, 4, 5]


def test_return_current_of_a_closed_tank_enters_the_inflow_and_r1():
    """numerics.return_current on a beach (closed at the far end): the inflow's open particles carry
    the theory's u plus U_r = -g H^2 / (8 c d), and R1 blends towards the wave plus U_r."""
    from engine.kernels.forces import OPEN
    from engine.waves.stokes import mass_transport_velocity

    def once(flag):
        spec = builtin_spec("paper-beach", {"resolution.dx": 0.04, "numerics.return_current": flag})
        sim = Simulation(spec)
        P = sim.P
        P.u[P.ng:P.n] = 0.2
        sim.boundary.after_step(5.0, 1e-3)  # after the 4 s ramp
        return sim, P.x[:P.n].copy(), P.u[:P.n].copy(), P.kind[:P.n].copy()

    sim, x, u_off, kind = once(False)
    _, x2, u_on, kind2 = once(True)
    assert np.array_equal(x, x2) and np.array_equal(kind, kind2)
    w = sim.spec.wave
    u_r = mass_transport_velocity(w.height, w.period, sim.spec.water_depth)
    assert sim.boundary.u_return == 0.0 and u_r < -0.01
    ng = sim.P.ng
    inflow_open = np.zeros(x.size, dtype=bool)
    inflow_open[ng:] = (kind[ng:] == OPEN) & (x[ng:] < 0.0)
    assert inflow_open.sum() > 20
    np.testing.assert_allclose(u_on[inflow_open] - u_off[inflow_open], u_r, rtol=1e-9)
    L = sim.boundary.lay.relaxation_length
    r1 = np.zeros(x.size, dtype=bool)
    r1[ng:] = (kind[ng:] == 0) & (x[ng:] > 0.0) & (x[ng:] < 0.5 * L)
    d = u_on[r1] - u_off[r1]
    assert r1.sum() > 50 and np.all(d < 0.0) and np.all(d >= u_r - 1e-12)  # (1 - a) U_r, 0 < 1 - a <= 1


@pytest.mark.parametrize("case,over,slip,current", [
    ("paper-beach", {}, True, True),  # the beach's defaults: a no-slip slope and the return current
    ("paper-beach", {"numerics.wall_slip": "free_slip", "numerics.return_current": False}, False, False),
    ("paper-stokes", {}, False, False),  # a tank open at both ends: neither
    ("paper-stokes", {"numerics.wall_slip": "no_slip", "numerics.return_current": True}, True, False),
])
def test_the_beach_defaults_resolve_per_scene(case, over, slip, current):
    sim = Simulation(builtin_spec(case, {"resolution.dx": 0.04, **over}))
    assert sim.no_slip is slip
    assert (sim.boundary.u_return < 0.0) is current and (sim.boundary.u_return == 0.0) is (not current)
    # the case holds the values that ran: what was given, else the scene's, resolved when it was built
    num = sim.spec.numerics
    assert num.wall_slip == over.get("numerics.wall_slip", "no_slip" if case == "paper-beach" else "free_slip")
    assert num.return_current is over.get("numerics.return_current", case == "paper-beach")


@pytest.mark.parametrize("theory,t", [("stokes2", 1.7), ("stokes2", 3.0), ("airy", 3.0), ("stream_function", 1.7)])
def test_relaxation_blends_towards_the_theory_velocity(theory, t):
    """R1's blend, u = a^(N dt/T) u + (1 - a^(N dt/T)) u_wave with a(chi) the paper's weight, against the
    formula evaluated particle by particle with the theory's (u, w) pair (its own code path), during the
    ramp and after it: the zone's hoisted ramp and depth factors change nothing beyond rounding."""
    from engine.boundary.relaxation import relax_zone
    from engine.boundary.tank import BETA
    from engine.waves.theory import wave_velocity

    spec = builtin_spec("paper-stokes", {"resolution.dx": 0.04, "wave.theory": theory})
    sim = Simulation(spec)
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
    # the blend moved the zone's particles (a test of something)
    assert np.abs(P.u[s][inside] - u0[inside]).max() > 1e-3


@pytest.mark.parametrize("dx", [0.04, 0.03])
def test_refill_sites_and_masses_follow_the_lattice_when_depth_is_not_a_whole_number_of_dx(dx):
    """d / dx0 = 12.5 and 16.7: the lattice's rows are sz = d / round(d / dx0) apart; every site the
    refill fills lies on a lattice row and weighs what a lattice particle at that pressure weighs."""
    spec = builtin_spec("paper-stokes", {"resolution.dx": dx, "duration": 0.5})
    sim = Simulation(spec)
    sc, b, P = sim.scene, sim.boundary, sim.P
    d = spec.water_depth
    assert sc.sz == pytest.approx(d / round(d / dx)) and sc.sz != pytest.approx(dx)
    rows = -d + (np.arange(b.z_sites.size) + 0.5) * sc.sz
    assert np.allclose(b.z_sites, rows)
    mobile = slice(P.ng, P.n)
    lattice_vol = (P.m[mobile] / P.rho[mobile])[0]
    assert lattice_vol == pytest.approx(sc.sx * sc.sz, rel=1e-12)
    n0 = P.n
    outer = b.outer_x[0]
    gone = (P.kind[:P.n] == 2) & (np.abs(P.x[:P.n] - outer) < 1e-9)
    P.kind[np.flatnonzero(gone)] = -1  # empty the inflow's outer column, then refill it
    b._refill(0.0)
    new = slice(n0, P.n)
    assert P.n - n0 == int(gone.sum())
    assert np.allclose(P.z[new], P.z[np.flatnonzero(gone)][np.argsort(P.z[np.flatnonzero(gone)])])
    assert np.allclose(P.m[new] / P.rho[new], sc.sx * sc.sz, rtol=1e-12)


@pytest.mark.parametrize("h_over_dx, layers", [(1.2, 4), (1.5, 5), (2.0, 6)])
def test_open_zone_is_as_wide_as_the_kernel_support(h_over_dx, layers):
    spec = builtin_spec("paper-stokes", {"resolution.dx": 0.04, "resolution.h_over_dx": h_over_dx})
    lay = layout(spec)
    assert lay.open_width == pytest.approx(layers * 0.04)
    assert lay.open_width >= 3 * h_over_dx * 0.04 - 1e-12  # the Gaussian's support, 3h
    assert lay.x_min == pytest.approx(-lay.open_width) and lay.x_max == pytest.approx(lay.length + lay.open_width)


def test_orlanski_closure_runs_the_coarse_wave_without_divergence():
    """numerics.open_pressure: orlanski (method.md's radiation condition on the deviation from the incident
    wave) over 9.5 s at dx0 = 0.04 m: it completes, keeps the bottom pressure of the outflow open zone
    within 10 % of hydrostatic plus the wave, and the gauge height within 10 % of the theory's. Fitted to the
    fluid alone, its node gradient ran away at the outflow before the wave arrived (diverged at 0.92 s)."""
    spec = builtin_spec("paper-stokes", {"resolution.dx": 0.04, "duration": 9.5,
                                         "numerics.open_pressure": "orlanski"})
    sim = Simulation(spec)
    res = sim.run()
    assert res.status == "completed", res.reason
    m = analyse(spec, res.times, res.eta, res.mass)
    assert m["wave_height_m"] == pytest.approx(m["wave_height_ref_m"], rel=0.10)
    P = sim.P
    s = slice(P.ng, P.n)
    out = (P.kind[s] == 2) & (P.x[s] > sim.boundary.lay.length) & (P.z[s] < -0.4)
    hydro = 1000 * 9.81 * -P.z[s][out]
    assert out.sum() > 0
    assert np.all(np.abs(P.p[s][out] - hydro) < 0.1 * hydro)


def test_r2_and_the_outflow_take_the_wave_only_once_its_front_arrives():
    """In a tank four wavelengths long the front leaves R1 at t = 0 and reaches R2 at (length - 2 L_r) / c_g:
    before that R2 and the outflow's open particles are held to still water while R1 already carries the
    full wave; once the front has passed the outflow they carry the theory's velocity, as R1 does."""
    from engine.waves.stokes import group_velocity
    from engine.waves.theory import wave_u

    spec = builtin_spec("paper-stokes", {"resolution.dx": 0.04, "tank.length": 12.29})
    T, d = spec.wave.period, spec.water_depth
    cg = group_velocity(T, d)
    sim = Simulation(spec)
    b = sim.boundary
    L_r, length = b.lay.relaxation_length, b.lay.length
    t_r2 = (length - 2.0 * L_r) / cg
    t_ramp = spec.wave.ramp_periods * T
    assert t_r2 > t_ramp + 1.0  # R1's target is fully ramped while R2's front is still on its way

    def after(t):
        s = Simulation(spec)
        P = s.P
        P.u[P.ng:P.n] = 0.0
        s.boundary.after_step(t, 1e-3)
        m = np.arange(P.n) >= P.ng
        x, z, kind = P.x[:P.n], P.z[:P.n], P.kind[:P.n]
        r1 = m & (kind == 0) & (x > 0.0) & (x < 0.5 * L_r)
        far = m & (x > length - 0.5 * L_r) & ((kind == 0) | (kind == 2))
        return P, x, z, r1, far

    P, x, z, r1, far = after(t_ramp + 0.5)
    assert far.sum() > 50 and r1.sum() > 50
    assert np.abs(P.u[:P.n][r1]).max() > 0.05
    assert np.abs(P.u[:P.n][far]).max() == 0.0
    t_late = t_ramp + (length + b.width - L_r) / cg + 0.5
    P, x, z, r1, far = after(t_late)
    u_th = np.array([wave_u(xi, zi, t_late, *b.wave) for xi, zi in zip(x[far], z[far])])
    open_far = (P.kind[:P.n][far] == 2)
    # the open particles carry the theory's u itself; R2's, blended from rest, a fraction of it
    u_far = P.u[:P.n][far]
    assert np.allclose(u_far[open_far], u_th[open_far], atol=1e-12)
    assert np.abs(u_th).max() > 0.05 and np.abs(u_far[~open_far]).max() > 0.01
    assert np.all(u_far[~open_far] * u_th[~open_far] >= 0.0)
    assert np.all(np.abs(u_far[~open_far]) <= np.abs(u_th[~open_far]) + 1e-12)
