"""The SPH kernels, the renormalised density gradient, MLS and the neighbour search.

Accuracy properties on regular and jittered
lattices, then every njit kernel against its slow NumPy twin in tests/naive.py
on a few dozen random particles.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.kernels import smoothing
from engine.cases import builtin_spec
from engine.kernels.density_gradient import DET_MIN
from engine.kernels.forces import FLUID, OPEN, WALL
from engine.kernels.mls import linear_mls_weights, quadratic_mls, quadratic_mls2
from engine.neighbors import CellGrid, NeighborList, bin_particles
from engine.simulation import Simulation
from tests import naive

KERNELS = {"gaussian": smoothing.GAUSSIAN, "wendland": smoothing.WENDLAND}
RHO0 = 1000.0
G = 9.81


# ----------------------------------------------------------------- helpers

def lattice(nx, nz, dx, x0=0.0, z0=0.0, jitter=0.0, seed=0):
    """Particles at (x0 + (i + 1/2) dx, z0 + (k + 1/2) dx), optionally jittered by jitter * dx."""
    X, Z = np.meshgrid(x0 + (np.arange(nx) + 0.5) * dx, z0 + (np.arange(nz) + 0.5) * dx, indexing="ij")
    X, Z = X.ravel(), Z.ravel()
    if jitter:
        rng = np.random.default_rng(seed)
        X = X + jitter * dx * rng.uniform(-1, 1, X.size)
        Z = Z + jitter * dx * rng.uniform(-1, 1, Z.size)
    return X, Z


def table(lists, width=None):
    """Brute-force neighbour lists as the engine's fixed-width (nbr, nnb) arrays."""
    width = width or max(1, max(len(v) for v in lists))
    nbr = np.zeros((len(lists), width), dtype=np.int32)
    nnb = np.zeros(len(lists), dtype=np.int32)
    for q, v in enumerate(lists):
        nbr[q, : len(v)] = v
        nnb[q] = len(v)
    return nbr, nnb


def w_sum(px, pz, x, z, vol, h, kernel):
    """Sum_j V_j W with the engine's scalar njit kernel."""
    out = np.zeros(len(px))
    for q in range(len(px)):
        out[q] = sum(smoothing.kernel_w((px[q] - x[j]) ** 2 + (pz[q] - z[j]) ** 2, h, kernel) * vol[j]
                     for j in range(len(x)))
    return out


# ----------------------------------------------------------- the kernels

@pytest.mark.parametrize("kernel,h_over_dx", [
    ("gaussian", 1.2),   # the default (method.md section 2)
    ("gaussian", 1.5),
    ("gaussian", 2.0),
    # Wendland C2 (support 2h) reaches 1e-3 only from h ~ 2.2 dx: at the default
    # h = 1.2 dx its lattice sum is off by ~2 % (see test_wendland_needs_a_wider_h).
    ("wendland", 2.2),
])
def test_kernel_sum_is_one_inside_a_lattice(kernel, h_over_dx):
    dx = 0.02
    h = h_over_dx * dx
    x, z = lattice(24, 24, dx, x0=-12 * dx, z0=-12 * dx)
    vol = np.full(x.size, dx * dx)
    rng = np.random.default_rng(1)
    # lattice nodes and arbitrary points in the central cells
    px = np.concatenate([[0.5 * dx, 1.5 * dx], rng.uniform(-dx, dx, 30)])
    pz = np.concatenate([[0.5 * dx, -0.5 * dx], rng.uniform(-dx, dx, 30)])
    s = w_sum(px, pz, x, z, vol, h, KERNELS[kernel])
    assert np.abs(s - 1.0).max() < 1e-3
    np.testing.assert_allclose(s, naive.kernel_sum(px, pz, x, z, vol, h, KERNELS[kernel]), rtol=1e-12)


def test_wendland_needs_a_wider_h():
    """Documents a property of the Wendland option: at h = 1.2 dx (support 2.4 dx) it is not a partition of unity."""
    dx = 1.0
    x, z = lattice(24, 24, dx, x0=-12, z0=-12)
    vol = np.ones(x.size)
    err = {hdx: abs(w_sum([0.5], [0.5], x, z, vol, hdx, smoothing.WENDLAND)[0] - 1.0) for hdx in (1.2, 2.0, 2.2)}
    assert err[1.2] > 1e-2
    assert err[2.0] < 1.5e-3
    assert err[2.2] < 1e-3


@pytest.mark.parametrize("kernel", KERNELS)
def test_kernel_f_is_the_derivative_of_kernel_w(kernel):
    k = KERNELS[kernel]
    h = 0.024
    rc = smoothing.support_radius(k, h)
    eps = 1e-7 * h
    peak = max(abs(naive.kernel_dwdr(np.linspace(0, rc, 2001), h, k)))
    for r in np.linspace(0.01 * h, rc - 0.01 * h, 97):
        fd = (smoothing.kernel_w((r + eps) ** 2, h, k) - smoothing.kernel_w((r - eps) ** 2, h, k)) / (2 * eps)
        f_r = smoothing.kernel_f(r * r, h, k) * r  # grad W = F r_ij, so dW/dr = F r
        assert abs(f_r - fd) < 1e-6 * peak, (kernel, r / h)
    assert smoothing.kernel_w(rc * rc, h, k) == 0.0 and smoothing.kernel_f(rc * rc, h, k) == 0.0


def test_exp_neg_is_exp_to_one_ulp():
    """The vectorisable exponential of the pair passes against NumPy's, over the Gaussian's range."""
    y = np.concatenate([np.random.default_rng(5).uniform(0.0, 9.0, 20000), [0.0, 0.5 * math.log(2), 9.0, 30.0]])
    from numba import njit

    @njit
    def run(y, out):
        for i in range(y.size):
            out[i] = smoothing.exp_neg(y[i])

    out = np.empty_like(y)
    run(y, out)
    ref = np.exp(-y)
    assert np.all(np.abs(out - ref) <= np.spacing(ref)), np.max(np.abs(out - ref) / np.spacing(ref))


@pytest.mark.parametrize("kernel", KERNELS)
def test_kernel_rows_equal_the_scalar_kernels(kernel):
    """kernel_f_row / kernel_w_row (in place over a row of r^2) give kernel_f / kernel_w to round-off,
    and exactly 0 at and beyond the support."""
    from numba import njit

    @njit
    def rows(r2f, r2w, h, k):
        smoothing.kernel_f_row(r2f, r2f.size, h, k)
        smoothing.kernel_w_row(r2w, r2w.size, h, k)

    k = KERNELS[kernel]
    h = 0.024
    rc = smoothing.support_radius(k, h)
    r = np.concatenate([np.random.default_rng(6).uniform(0, 1.1 * rc, 500), [0.0, rc, 1.05 * rc]])
    f, w = r * r, r * r
    rows(f, w, h, k)
    f_ref = np.array([smoothing.kernel_f(v * v, h, k) for v in r])
    w_ref = np.array([smoothing.kernel_w(v * v, h, k) for v in r])
    np.testing.assert_allclose(f, f_ref, rtol=1e-15, atol=0)
    np.testing.assert_allclose(w, w_ref, rtol=1e-15, atol=0)
    assert np.array_equal(f == 0.0, f_ref == 0.0) and np.array_equal(w == 0.0, w_ref == 0.0)


@pytest.mark.parametrize("kernel", KERNELS)
def test_kernel_functions_equal_their_naive_twins(kernel):
    k = KERNELS[kernel]
    h = 0.024
    r = np.random.default_rng(2).uniform(0, 1.05 * smoothing.support_radius(k, h), 200)
    w = np.array([smoothing.kernel_w(v * v, h, k) for v in r])
    f = np.array([smoothing.kernel_f(v * v, h, k) for v in r])
    wf = np.array([smoothing.kernel_wf(v * v, h, k) for v in r])
    np.testing.assert_allclose(w, naive.kernel_w(r, h, k), rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(f, naive.kernel_f(r, h, k), rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(wf[:, 0], w, rtol=1e-14)
    np.testing.assert_allclose(wf[:, 1], f, rtol=1e-14)
    # W integrates to one over the plane (numerically, polar)
    rr = np.linspace(0, smoothing.support_radius(k, h), 20001)
    integral = np.trapezoid(2 * np.pi * rr * naive.kernel_w(rr, h, k), rr)
    assert abs(integral - 1.0) < (2e-4 if kernel == "gaussian" else 1e-6)  # Gaussian: exp(-9) cut


# --------------------------------------------------- renormalised gradient
#
# The density-gradient, force and ghost passes are driven through a real (tiny)
# Simulation: neighbor_search() then evaluate(), the way every step calls them,
# so these tests hold whatever neighbour-list layout (full, half, Verlet skin)
# and pass fusion the engine uses; the twins restate the formulas pair by pair.

def tiny_simulation(kernel="gaussian", depth=0.2, length=0.12, jitter=0.2, seed=0, h_over_dx=1.2):
    """A still-water tank at dx = 0.02 m with jittered fluid positions, lists built, nothing evaluated."""
    xc = round(length / 2, 6)
    spec = builtin_spec("still-water", {
        "water_depth": depth, "tank.length": length, "resolution.dx": 0.02, "resolution.h_over_dx": h_over_dx,
        "numerics.kernel": kernel, "duration": 0.01,
        "gauges": [{"name": "g", "x": xc}], "probes": [{"name": "p", "x": xc, "z": -depth / 2}],
    })
    sim = Simulation(spec)
    P = sim.P
    rng = np.random.default_rng(seed)
    mob = slice(P.ng, P.n)
    k = P.n - P.ng
    dx = spec.resolution.dx
    P.x[mob] += jitter * dx * rng.uniform(-1, 1, k)
    P.z[mob] += jitter * dx * rng.uniform(-1, 1, k)
    return sim, rng


def mobile(sim):
    return slice(sim.P.ng, sim.P.n)


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_renormalised_gradient_of_a_linear_field_is_exact(kernel, jitter):
    """Interior and near-surface particles (the top rows, where L is still applied) away from the walls."""
    sim, rng = tiny_simulation(kernel, depth=0.3, length=0.5, jitter=jitter, seed=3)
    P = sim.P
    n = P.n
    sim.neighbor_search()
    a, b = 7.3, -19.1  # kg/m^4: a linear density field
    m = slice(P.ng, n)
    P.rho[m] = RHO0 + a * P.x[m] + b * P.z[m]
    P.m[m] *= 1 + 0.05 * rng.uniform(-1, 1, n - P.ng)  # unequal volumes too
    P.p[m] = sim.c0**2 * (P.rho[m] - RHO0)
    sim.evaluate()
    x, z = P.x[:n], P.z[:n]
    _, _, det = naive.density_gradient(P.ng, n, x, z, P.rho[:n], P.m[:n], sim.h, sim.kernel)
    dx = sim.scene.dx
    far = np.zeros(n, dtype=bool)  # no ghost within the support: every neighbour carries the linear field
    far[m] = (x[m] > sim.rc + dx) & (x[m] < 0.5 - sim.rc - dx) & (z[m] > -0.3 + sim.rc + dx)
    corrected = far & (det > DET_MIN)
    err = np.hypot(P.gradx[:n] - a, P.gradz[:n] - b)
    assert corrected.sum() > 100
    assert err[corrected].max() < 1e-8 * math.hypot(a, b)
    # the correction is applied at and just below the free surface, not only deep inside
    near_surface = corrected & (z > -3 * dx) & (det < 0.95)
    assert near_surface.sum() >= 10
    if jitter == 0.0:
        assert corrected[far & (z > -dx)].all()  # a flat surface keeps det ~ 0.5 > DET_MIN


# ------------------------------------------------------------------- MLS

def _quadratic(x, z):
    return 1.3 + 40.0 * x - 25.0 * z + 900.0 * x * x - 700.0 * x * z + 1200.0 * z * z


def _quadratic_grad(x, z):
    return 40.0 + 1800.0 * x - 700.0 * z, -25.0 - 700.0 * x + 2400.0 * z


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("jitter", [0.0, 0.25])
def test_quadratic_mls_reproduces_a_quadratic_field(kernel, jitter):
    k = KERNELS[kernel]
    dx = 0.02
    h = 1.2 * dx
    x, z = lattice(20, 20, dx, x0=-10 * dx, z0=-10 * dx, jitter=jitter, seed=5)
    rho = RHO0 + 3.0 * z
    m = rho * dx * dx
    f = _quadratic(x, z)
    rc = smoothing.support_radius(k, h)
    for x0, z0 in [(0.0, 0.0), (0.3 * dx, -0.7 * dx), (0.013, 0.004)]:
        nb = naive.neighbours([x0], [z0], x, z, rc)[0].astype(np.int32)
        val, fx, fz, order = quadratic_mls(x0, z0, nb, nb.size, x, z, rho, m, f, h, k)
        gx, gz = _quadratic_grad(x0, z0)
        assert order == 2
        assert abs(val - _quadratic(x0, z0)) < 1e-8
        assert abs(fx - gx) < 1e-8 * abs(gx) + 1e-8 and abs(fz - gz) < 1e-8 * abs(gz) + 1e-8


@pytest.mark.parametrize("count", [40, 6, 4, 2, 0])
def test_quadratic_mls2_equals_quadratic_mls_of_each_field(count):
    """Two fields in one pass give bit for bit what two quadratic_mls calls give, fallbacks included."""
    rng = np.random.default_rng(11)
    h, k = 0.024, smoothing.GAUSSIAN
    x, z = rng.uniform(-2 * h, 2 * h, 40), rng.uniform(-2 * h, 2 * h, 40)
    rho, m = 1000.0 + rng.uniform(-5, 5, 40), np.full(40, 0.4)
    f, g = rng.normal(size=40), rng.normal(size=40)
    nb = np.arange(count)
    both = quadratic_mls2(0.001, -0.002, nb, count, x, z, rho, m, f, g, h, k)
    one_f = quadratic_mls(0.001, -0.002, nb, count, x, z, rho, m, f, h, k)
    one_g = quadratic_mls(0.001, -0.002, nb, count, x, z, rho, m, g, h, k)
    assert both[:3] == one_f[:3] and both[3:6] == one_g[:3]
    assert both[6] == one_f[3] == one_g[3]


def test_quadratic_mls_falls_back_with_few_neighbours():
    k = smoothing.GAUSSIAN
    dx = 0.02
    h = 1.2 * dx
    # one row of particles: the z-moments vanish, so neither the quadratic nor the linear fit exists
    x = (np.arange(-5, 6) + 0.5) * dx
    z = np.zeros_like(x)
    rho = np.full(x.size, RHO0)
    m = rho * dx * dx
    nb = np.arange(x.size, dtype=np.int32)
    val, fx, fz, order = quadratic_mls(0.0, 0.0, nb, nb.size, x, z, rho, m, 2.0 + 0 * x, h, k)
    assert order == 0 and abs(val - 2.0) < 1e-12  # Shepard keeps constants
    val, fx, fz, order = quadratic_mls(1.0, 1.0, nb, 0, x, z, rho, m, 2.0 + 0 * x, h, k)
    assert order == -1  # nothing around


@pytest.mark.parametrize("kernel", KERNELS)
def test_linear_mls_ghost_weights_reproduce_a_linear_field(kernel):
    """At mirror points inside the water and next to its edge (one-sided support, as at a wall)."""
    k = KERNELS[kernel]
    dx = 0.02
    h = 1.2 * dx
    x, z = lattice(20, 14, dx, z0=-14 * dx, jitter=0.15, seed=7)
    rho = RHO0 + 5.0 * (-z)
    m = rho * dx * dx
    f = 3.0 - 11.0 * x + 17.0 * z
    rc = smoothing.support_radius(k, h)
    for x0, z0 in [(0.2, -0.14), (0.2, -14 * dx + 0.3 * dx), (0.5 * dx, -0.1), (0.3, -0.5 * dx)]:
        nb = naive.neighbours([x0], [z0], x, z, rc)[0].astype(np.int32)
        b0, b1, b2 = linear_mls_weights(x0, z0, nb, nb.size, x, z, rho, m, h, k)
        wv = naive.kernel_w(np.hypot(x[nb] - x0, z[nb] - z0), h, k) * m[nb] / rho[nb]
        c = (b0 + b1 * (x[nb] - x0) / h + b2 * (z[nb] - z0) / h) * wv
        assert abs(c.sum() - 1.0) < 1e-10
        assert abs(c @ f[nb] - (3.0 - 11.0 * x0 + 17.0 * z0)) < 1e-8


# ------------------------------------------------- njit kernels vs twins

def _randomise(sim, rng):
    """Random velocities and densities (+-1 %) on the mobile particles, pressure from the EOS."""
    P = sim.P
    m = mobile(sim)
    k = P.n - P.ng
    P.u[m] = 0.05 * rng.standard_normal(k)
    P.w[m] = 0.05 * rng.standard_normal(k)
    P.rho[m] = RHO0 * (1 + 0.01 * rng.uniform(-1, 1, k))
    P.p[m] = sim.c0**2 * (P.rho[m] - RHO0)


def _evaluated(kernel, seed=11):
    sim, rng = tiny_simulation(kernel, seed=seed)
    P = sim.P
    P.x[P.n - 1], P.z[P.n - 1] = 0.05, 0.035  # a droplet above the surface: few neighbours, det M small
    sim.neighbor_search()
    _randomise(sim, rng)
    sim.evaluate()
    P = sim.P
    assert 40 <= P.n - P.ng <= 100  # ~50 fluid particles, plus their ghosts
    return sim


def _close(got, want, rtol=1e-9):
    np.testing.assert_allclose(got, want, rtol=rtol, atol=rtol * max(np.abs(want).max(), 1e-300))


@pytest.mark.parametrize("kernel", KERNELS)
def test_ghost_update_equals_its_twin(kernel):
    sim = _evaluated(kernel)
    P, sc = sim.P, sim.scene
    n, ng = P.n, P.ng
    pg, rg, ug, wg = naive.update_ghosts(ng, sc.xm, sc.zm, sc.nx, sc.nz, P.x[:n], P.z[:n], P.u[:n], P.w[:n],
                                         P.rho[:n], P.p[:n], P.m[:n], sim.h, sim.kernel, sim.rho0, sim.c0,
                                         sim.gravity)
    _close(P.p[:ng], pg)
    _close(P.rho[:ng], rg, rtol=1e-12)
    _close(P.u[:ng], ug)
    _close(P.w[:ng], wg)


@pytest.mark.parametrize("kernel", KERNELS)
def test_density_gradient_equals_its_twin(kernel):
    sim = _evaluated(kernel)
    P = sim.P
    n = P.n
    tx, tz, det = naive.density_gradient(P.ng, n, P.x[:n], P.z[:n], P.rho[:n], P.m[:n], sim.h, sim.kernel)
    m = mobile(sim)
    assert (det[m] > DET_MIN).any() and (det[m] <= DET_MIN).any()  # both branches exercised (the droplet)
    _close(P.gradx[m], tx[m])
    _close(P.gradz[m], tz[m])


@pytest.mark.parametrize("kernel", KERNELS)
def test_fluid_rates_equal_their_twin(kernel):
    sim = _evaluated(kernel)
    P = sim.P
    n = P.n
    s = slice(0, n)
    ax, az, dr = naive.fluid_rates(P.ng, n, P.x[s], P.z[s], P.u[s], P.w[s], P.rho[s], P.p[s], P.m[s], P.kind[s],
                                   P.gradx[s], P.gradz[s], sim.h, sim.kernel, sim.c0, sim.rho0, sim.alpha,
                                   sim.delta, sim.gravity)
    m = mobile(sim)
    _close(P.ax[m], ax[m])
    _close(P.az[m], az[m])
    _close(P.drho[m], dr[m])


def test_naive_fluid_rates_skip_non_fluid_particles():
    """The twin's own contract on open particles: no rates (they move with a prescribed velocity)."""
    x = np.array([0.0, 0.02, 0.0])
    z = np.array([0.0, 0.0, 0.02])
    one = np.ones(3)
    kind = np.array([FLUID, OPEN, WALL], dtype=np.int8)
    ax, az, dr = naive.fluid_rates(0, 3, x, z, 0 * one, 0 * one, RHO0 * one, 0 * one, 0.4 * one, kind,
                                   0 * one, 0 * one, 0.024, 0, 22.0, RHO0, 0.001, 0.1, G)
    assert ax[1] == az[1] == dr[1] == 0.0 and az[0] == -G


@pytest.mark.parametrize("kernel", KERNELS)
def test_mls_equals_its_twin(kernel):
    k = KERNELS[kernel]
    dx = 0.02
    h = 1.2 * dx
    rng = np.random.default_rng(13)
    x, z = lattice(10, 5, dx, jitter=0.3, seed=13)
    rho = RHO0 * (1 + 0.01 * rng.uniform(-1, 1, x.size))
    m = RHO0 * dx * dx * (1 + 0.05 * rng.uniform(-1, 1, x.size))
    f = rng.standard_normal(x.size)
    rc = smoothing.support_radius(k, h)
    idx = np.arange(x.size)
    # inside, at the edges and the corners of the patch (one-sided support)
    for x0, z0 in zip(rng.uniform(-0.01, 0.21, 12), rng.uniform(-0.01, 0.11, 12)):
        nb = idx[np.hypot(x - x0, z - z0) < rc].astype(np.int32)
        got = linear_mls_weights(x0, z0, nb, nb.size, x, z, rho, m, h, k)
        want = naive.linear_mls_weights(x0, z0, nb, x, z, rho, m, h, k)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
        val, fx, fz, order = quadratic_mls(x0, z0, nb, nb.size, x, z, rho, m, f, h, k)
        if order in (1, 2):
            want = naive.mls(x0, z0, nb, x, z, rho, m, f, h, k, order)
            scale = max(1.0, np.abs(want).max())
            np.testing.assert_allclose((val, fx, fz), want, rtol=1e-7, atol=1e-9 * scale)


# ----------------------------------------------------------- neighbours

def test_neighbour_lists_equal_brute_force_and_regrow():
    rng = np.random.default_rng(17)
    n = 400
    x = rng.uniform(0.0, 0.5, n)
    z = rng.uniform(-0.3, 0.0, n)
    kind = rng.choice(np.array([FLUID, WALL, OPEN], dtype=np.int8), n, p=[0.7, 0.2, 0.1])
    x[5] = 10.0  # one particle outside the grid: reported, and never a neighbour
    rc = 0.072
    grid = CellGrid(-0.1, 0.6, -0.4, 0.1, rc)
    cell_id = np.zeros(n, dtype=np.int64)
    sorted_idx = np.zeros(n, dtype=np.int64)
    out = bin_particles(x, z, n, grid.x_lo, grid.z_lo, 1.0 / grid.cell, grid.ncx, grid.ncz, cell_id,
                        grid.cell_start, grid.cursor, sorted_idx)
    assert out == 1 and cell_id[5] == -1
    assert sorted(sorted_idx[: n - 1]) == sorted(set(range(n)) - {5})

    inside = np.ones(n, dtype=bool)
    inside[5] = False
    nl = NeighborList(n, width=4)  # far too narrow: the build must grow the table and redo it
    most = nl.build(x, z, 0, n, x, z, kind, -99, grid, sorted_idx, rc, True)
    assert nl.nbr.shape[1] >= most > 4
    want = naive.neighbours(x, z, x, z, rc, exclude_self=True)
    for q in range(n):
        if q == 5:
            continue
        got = np.sort(nl.nbr[q, : nl.nnb[q]])
        np.testing.assert_array_equal(got, want[q][inside[want[q]]])

    # query points that are not particles (mirror points), skipping a kind, a sub-range of queries
    qx = rng.uniform(0.0, 0.5, 60)
    qz = rng.uniform(-0.3, 0.0, 60)
    ml = NeighborList(60, width=2)
    ml.build(qx, qz, 10, 60, x, z, kind, WALL, grid, sorted_idx, rc, False)
    want = naive.neighbours(qx, qz, x, z, rc, kind=kind, skip_kind=WALL)
    for q in range(10, 60):
        got = np.sort(ml.nbr[q, : ml.nnb[q]])
        np.testing.assert_array_equal(got, want[q][inside[want[q]]])
        assert not (kind[got] == WALL).any()


def test_half_neighbour_lists_hold_each_pair_once():
    """The symmetric pair evaluation's list: pair (i, j) once, in row min(i, j); wall-wall pairs left out."""
    rng = np.random.default_rng(19)
    n = 300
    x = rng.uniform(0.0, 0.4, n)
    z = rng.uniform(-0.3, 0.0, n)
    kind = rng.choice(np.array([FLUID, WALL], dtype=np.int8), n, p=[0.7, 0.3])
    rc = 0.072
    grid = CellGrid(-0.1, 0.5, -0.4, 0.1, rc)
    cell_id = np.zeros(n, dtype=np.int64)
    sorted_idx = np.zeros(n, dtype=np.int64)
    bin_particles(x, z, n, grid.x_lo, grid.z_lo, 1.0 / grid.cell, grid.ncx, grid.ncz, cell_id,
                  grid.cell_start, grid.cursor, sorted_idx)
    nl = NeighborList(n, width=3)
    nl.build(x, z, 0, n, x, z, kind, -99, grid, sorted_idx, rc, True, half=True, wall_kind=WALL)
    full = naive.neighbours(x, z, x, z, rc, exclude_self=True)
    for q in range(n):
        want = [j for j in full[q] if j > q and not (kind[q] == WALL and kind[j] == WALL)]
        np.testing.assert_array_equal(np.sort(nl.nbr[q, : nl.nnb[q]]), want)


def test_ordered_half_list_skips_lower_cells_and_lists_the_same_rows():
    """The build that skips the cells below a mobile query's (walls first, the others in cell order, as
    Simulation stores them after its reordering) lists the same pairs in the same order as the full scan;
    on particles not stored in cell order it would miss pairs, which the test checks it can tell."""
    rng = np.random.default_rng(23)
    n = 400
    x = rng.uniform(0.0, 0.4, n)
    z = rng.uniform(-0.3, 0.0, n)
    kind = np.where(np.arange(n) < 80, WALL, FLUID).astype(np.int8)
    rc = 0.05
    grid = CellGrid(-0.1, 0.5, -0.4, 0.1, rc)

    def binned(x, z):
        cell_id = np.zeros(n, dtype=np.int64)
        sorted_idx = np.zeros(n, dtype=np.int64)
        bin_particles(x, z, n, grid.x_lo, grid.z_lo, 1.0 / grid.cell, grid.ncx, grid.ncz, cell_id,
                      grid.cell_start, grid.cursor, sorted_idx)
        return cell_id, sorted_idx

    cell_id, _ = binned(x, z)
    order = np.concatenate([np.arange(80), 80 + np.argsort(cell_id[80:], kind="stable")])
    x, z = x[order], z[order]
    _, sorted_idx = binned(x, z)
    full, fast = NeighborList(n, width=40), NeighborList(n, width=40)
    full.build(x, z, 0, n, x, z, kind, -99, grid, sorted_idx, rc, True, half=True, wall_kind=WALL)
    fast.build(x, z, 0, n, x, z, kind, -99, grid, sorted_idx, rc, True, half=True, wall_kind=WALL, ordered=True)
    np.testing.assert_array_equal(fast.nnb, full.nnb)
    for q in range(n):
        np.testing.assert_array_equal(fast.nbr[q, : fast.nnb[q]], full.nbr[q, : full.nnb[q]])
    assert full.nnb.sum() > 5 * n
    # the same particles out of cell order: the skip loses pairs, so the flag is what makes it right
    shuffled = np.concatenate([np.arange(80), 80 + rng.permutation(n - 80)])
    xs, zs = x[shuffled], z[shuffled]
    _, sidx = binned(xs, zs)
    full.build(xs, zs, 0, n, xs, zs, kind, -99, grid, sidx, rc, True, half=True, wall_kind=WALL)
    fast.build(xs, zs, 0, n, xs, zs, kind, -99, grid, sidx, rc, True, half=True, wall_kind=WALL, ordered=True)
    assert fast.nnb.sum() < full.nnb.sum()


@pytest.mark.parametrize("kernel", KERNELS)
def test_ghost_fit_stays_within_the_range_of_its_particles(kernel):
    """A mirror point above a thin film (two rows of particles under it, a steep pressure gradient
    across them): the linear fit alone extrapolates below the film's lowest pressure; the ghost takes
    no value outside the range of the particles it is fitted to (paper-beach's shoreline film)."""
    from engine.kernels.ghosts import update_ghosts
    kernel = KERNELS[kernel]
    h = 0.013
    xs = np.arange(-0.05, 0.0501, 0.007)
    fx = np.concatenate([xs, xs])
    fz = np.concatenate([np.full(xs.size, 0.004), np.full(xs.size, 0.011)])
    ng = 1
    x = np.concatenate([[0.0], fx])
    z = np.concatenate([[-0.02], fz])
    p = np.concatenate([[0.0], 5_000.0 - 4e5 * (fz - 0.004)])  # 5 kPa at the wall row, 2.2 kPa above
    u = np.concatenate([[0.0], 0.3 + 50.0 * (fz - 0.004)])
    w = np.concatenate([[0.0], -0.5 - 100.0 * (fz - 0.004)])
    rho = np.full(x.size, RHO0)
    m = np.full(x.size, RHO0 * 0.007**2)
    xm, zm, nxg, nzg = np.array([0.0]), np.array([0.02]), np.array([0.0]), np.array([1.0])
    mnbr = np.arange(1, x.size, dtype=np.int64)[None, :].copy()
    mnnb = np.array([mnbr.shape[1]], dtype=np.int64)
    nb = mnbr[0][np.hypot(fx - xm[0], fz - zm[0]) < smoothing.support_radius(kernel, h)]
    b0, b1, b2 = naive.linear_mls_weights(xm[0], zm[0], nb, x, z, rho, m, h, kernel)
    assert b0 != 0.0 and (b1, b2) != (0.0, 0.0)  # the linear fit, not a fallback
    wv = naive.kernel_w(np.hypot(x[nb] - xm[0], z[nb] - zm[0]), h, kernel) * m[nb] / rho[nb]
    c = (b0 + b1 * (x[nb] - xm[0]) / h + b2 * (z[nb] - zm[0]) / h) * wv
    assert c @ p[nb] < p[1:].min() - 1000.0  # unbounded, the fit would go far below the film's pressure
    assert c @ w[nb] < w[1:].min() - 0.1
    update_ghosts(ng, x, z, xm, zm, nxg, nzg, mnbr, mnnb, x, z, u, w, rho, p, m, h, kernel, RHO0, 20.0, 0.0, False,
                  np.empty(ng), np.empty(ng))
    assert p[0] == pytest.approx(p[1:].min(), rel=1e-12)  # held at the film's lowest pressure
    assert u[0] == pytest.approx(u[1:].max(), rel=1e-12)
    assert -w[0] == pytest.approx(w[1:].min(), rel=1e-12)  # normal velocity mirrored


@pytest.mark.parametrize("slip", ["free_slip", "no_slip"])
def test_wall_slip_sets_the_ghosts_tangential_velocity(slip):
    """A uniform flow along the floor: free-slip ghosts carry it (u_g = u_m - 2 (u_m.n) n), no-slip ghosts
    its reverse (u_g = -u_m) in the viscous term; the side walls reverse the normal component either way.
    Continuity always sees the free-slip velocity."""
    spec = builtin_spec("still-water", {"water_depth": 0.2, "tank.length": 0.4, "resolution.dx": 0.02,
                                        "duration": 0.01, "numerics.wall_slip": slip,
                                        "gauges": [{"name": "g", "x": 0.2}], "probes": []})
    sim = Simulation(spec)
    P, sc = sim.P, sim.scene
    U, W = 0.3, 0.1
    P.u[P.ng:P.n] = U
    P.w[P.ng:P.n] = W
    sim.neighbor_search()
    sim.evaluate()
    ng = sc.ng
    floor = (np.abs(sc.nz[:ng] - 1.0) < 1e-12) & (P.x[:ng] > 0.1) & (P.x[:ng] < 0.3)  # away from the corners
    side = (np.abs(np.abs(sc.nx[:ng]) - 1.0) < 1e-12) & (P.z[:ng] > -0.15) & (P.z[:ng] < -0.05)
    assert floor.sum() >= 10 and side.sum() >= 4
    np.testing.assert_allclose(P.u[:ng][floor], U, atol=1e-9)  # free slip, for continuity
    np.testing.assert_allclose(P.w[:ng][floor], -W, atol=1e-9)
    np.testing.assert_allclose(P.u[:ng][side], -U, atol=1e-9)
    np.testing.assert_allclose(P.w[:ng][side], W, atol=1e-9)
    uv, wv = sim.visc_ug[:ng], sim.visc_wg[:ng]  # for the viscous term
    np.testing.assert_allclose(uv[floor], U if slip == "free_slip" else -U, atol=1e-9)
    np.testing.assert_allclose(wv[floor], -W, atol=1e-9)
    np.testing.assert_allclose(uv[side], -U, atol=1e-9)
    np.testing.assert_allclose(wv[side], W if slip == "free_slip" else -W, atol=1e-9)


def test_a_no_slip_floor_drags_a_flow_along_it_without_compressing_it():
    """The same uniform flow: a no-slip floor decelerates the fluid next to it (viscous term), a free-slip
    floor does not; the density rate is the same for both (continuity sees the free-slip velocity)."""
    rates = {}
    for slip in ("free_slip", "no_slip"):
        spec = builtin_spec("still-water", {"water_depth": 0.2, "tank.length": 0.4, "resolution.dx": 0.02,
                                            "duration": 0.01, "numerics.wall_slip": slip, "numerics.alpha": 0.1,
                                            "gauges": [{"name": "g", "x": 0.2}], "probes": []})
        sim = Simulation(spec)
        P = sim.P
        P.u[P.ng:P.n] = 0.3
        sim.neighbor_search()
        sim.evaluate()
        near = np.arange(P.ng, P.n)[(P.z[P.ng:P.n] < -0.17) & (P.x[P.ng:P.n] > 0.1) & (P.x[P.ng:P.n] < 0.3)]
        assert near.size >= 5
        rates[slip] = (P.ax[near].copy(), P.drho[near].copy())
    assert np.all(rates["no_slip"][0] < rates["free_slip"][0] - 1e-3)
    np.testing.assert_allclose(rates["no_slip"][1], rates["free_slip"][1], rtol=0, atol=1e-12)


def test_ghost_continuity_wall_takes_the_ghosts_at_rest():
    """numerics.ghost_continuity: a uniform flow W into the floor compresses the fluid next to it through the
    ghosts alone (the fluid pairs see no relative velocity). `mirror` gives the ghosts +W, a relative 2 W;
    `wall` gives them 0, a relative W: half the mirror's compression, the rest of the rate unchanged."""
    extra = {}
    for cont in ("mirror", "wall"):
        spec = builtin_spec("still-water", {"water_depth": 0.2, "tank.length": 0.4, "resolution.dx": 0.02,
                                            "duration": 0.01, "numerics.ghost_continuity": cont,
                                            "gauges": [{"name": "g", "x": 0.2}], "probes": []})
        sim = Simulation(spec)
        P = sim.P
        sim.neighbor_search()  # (it may reorder the particles)
        near = np.arange(P.ng, P.n)[(P.z[P.ng:P.n] < -0.15) & (P.x[P.ng:P.n] > 0.1) & (P.x[P.ng:P.n] < 0.3)]
        assert near.size >= 10
        rates = []
        for w in (0.0, -0.1):
            P.u[P.ng:P.n] = 0.2  # along the floor: no compression either way
            P.w[P.ng:P.n] = w
            sim.evaluate()
            rates.append(P.drho[near].copy())
        extra[cont] = rates[1] - rates[0]
    assert np.all(extra["mirror"] > 1e-3)  # into the floor compresses
    np.testing.assert_allclose(extra["wall"], 0.5 * extra["mirror"], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("kernel", KERNELS)
def test_ghost_dry_taper_scales_the_pressure_of_a_sparse_mirror_only(kernel):
    """numerics.ghost_dry_taper: a ghost whose mirror point holds a few particles (a droplet: Shepard sum s
    well below a flat free surface's 0.5) takes the droplet's pressure times s / taper; a ghost under a
    full support (s ~ 1) is not touched; taper 0 (the default) is the method."""
    from engine.kernels.ghosts import update_ghosts
    kernel = KERNELS[kernel]
    h, dx = 0.012, 0.01
    # two ghosts: one whose mirror point lies one dx0 above a droplet of three particles, one under a
    # 13 x 13 block of fluid (full support)
    drop_x, drop_z = np.arange(3) * dx, np.full(3, 0.005)
    blk_x, blk_z = np.meshgrid(1.0 + (np.arange(13) - 6) * dx, 0.005 + np.arange(13) * dx, indexing="ij")
    fx = np.concatenate([drop_x, blk_x.ravel()])
    fz = np.concatenate([drop_z, blk_z.ravel()])
    ng = 2
    x = np.concatenate([[dx, 1.0], fx])
    z = np.concatenate([[-0.015, -0.005], fz])
    p = np.concatenate([[0.0, 0.0], np.full(fx.size, 40_000.0)])  # a droplet ringing at 40 kPa
    u = np.zeros(x.size)
    w = np.zeros(x.size)
    rho = np.full(x.size, RHO0)
    m = np.full(x.size, RHO0 * dx * dx)
    xm, zm = np.array([dx, 1.0]), np.array([0.015, 0.065])  # the block's mirror point at its centre
    nxg, nzg = np.zeros(2), np.ones(2)
    kind = np.concatenate([np.full(ng, WALL), np.full(fx.size, FLUID)])
    mnbr, mnnb = table(naive.neighbours(xm, zm, x, z, smoothing.support_radius(kernel, h), kind, WALL))
    shep = naive.kernel_sum(xm, zm, fx, fz, m[ng:] / rho[ng:], h, kernel)
    assert shep[0] < 0.25 and shep[1] > 0.9
    out = {}
    for taper in (0.0, 0.5):
        pp = p.copy()
        update_ghosts(ng, x, z, xm, zm, nxg, nzg, mnbr, mnnb, x, z, u, w, rho, pp, m, h, kernel, RHO0, 20.0, 0.0,
                      False, np.empty(ng), np.empty(ng), taper)
        out[taper] = pp[:ng].copy()
    np.testing.assert_allclose(out[0.0], 40_000.0, rtol=1e-9)  # uniform field: the fit gives it back
    assert out[0.5][0] == pytest.approx(40_000.0 * shep[0] / 0.5, rel=1e-9)
    assert out[0.5][1] == out[0.0][1]
