"""The SPH kernels, the renormalised density gradient, MLS and the neighbour search.

Accuracy properties (issue 2, "What it must show") on regular and jittered
lattices, then every njit kernel against its slow NumPy twin in tests/naive.py
on a few dozen random particles.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.kernels import smoothing
from engine.kernels.density_gradient import DET_MIN, density_gradient
from engine.kernels.forces import FLUID, OPEN, WALL, fluid_rates
from engine.kernels.ghosts import update_ghosts
from engine.kernels.mls import linear_mls_weights, quadratic_mls
from engine.neighbors import CellGrid, NeighborList, bin_particles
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

def _water_block(kernel, jitter, seed=3):
    """A jittered block of water 30 dx wide, 12 dx deep, free surface on top, nothing above."""
    dx = 0.02
    h = 1.2 * dx
    x, z = lattice(30, 12, dx, z0=-12 * dx, jitter=jitter, seed=seed)
    rng = np.random.default_rng(seed + 1)
    a, b = 7.3, -19.1  # kg/m^4: a linear density field
    rho = RHO0 + a * x + b * z
    m = rho * dx * dx * (1 + 0.05 * rng.uniform(-1, 1, x.size))  # unequal volumes too
    return dx, h, x, z, rho, m, (a, b)


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_renormalised_gradient_of_a_linear_field_is_exact(kernel, jitter):
    k = KERNELS[kernel]
    dx, h, x, z, rho, m, (a, b) = _water_block(k, jitter)
    if k == smoothing.WENDLAND:
        h = 2.0 * dx
    rc = smoothing.support_radius(k, h)
    nbr, nnb = table(naive.neighbours(x, z, x, z, rc, exclude_self=True))
    gx, gz = np.zeros(x.size), np.zeros(x.size)
    density_gradient(0, x.size, x, z, rho, m, nbr, nnb, h, k, gx, gz)
    _, _, det = naive.density_gradient(0, x.size, x, z, rho, m, h, k)
    corrected = det > DET_MIN
    err = np.hypot(gx - a, gz - b)
    assert err[corrected].max() < 1e-8 * math.hypot(a, b)
    # the correction is applied at and just below the free surface, not only deep inside
    near_surface = corrected & (z > -3 * dx) & (det < 0.95)
    assert near_surface.sum() >= 20
    top_row = z > -dx
    interior_x = (x > rc) & (x < x.max() - rc)
    assert corrected[top_row & interior_x].all()  # a flat surface keeps det ~ 0.5 > DET_MIN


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

def _random_scene(kernel, seed=11):
    """~50 jittered fluid particles (a few open) above a flat wall at z = 0, ghosts below it."""
    dx = 0.02
    h = 1.2 * dx if kernel == smoothing.GAUSSIAN else 2.0 * dx
    rng = np.random.default_rng(seed)
    fx, fz = lattice(10, 5, dx, jitter=0.3, seed=seed)
    nlay = int(math.ceil(smoothing.support_radius(kernel, h) / dx))
    gx, gz = lattice(10, nlay, dx, z0=-nlay * dx)
    ng = gx.size
    x = np.concatenate([gx, fx])
    z = np.concatenate([gz, fz])
    n = x.size
    kind = np.full(n, FLUID, dtype=np.int8)
    kind[:ng] = WALL
    kind[ng + rng.choice(fx.size, 4, replace=False)] = OPEN
    rho = RHO0 * (1 + 0.01 * rng.uniform(-1, 1, n))
    c0 = 22.0
    p = c0**2 * (rho - RHO0)
    m = RHO0 * dx * dx * (1 + 0.05 * rng.uniform(-1, 1, n))
    u = 0.1 * rng.standard_normal(n)
    w = 0.1 * rng.standard_normal(n)
    gradx = 50 * rng.standard_normal(n)
    gradz = 50 * rng.standard_normal(n)
    mirror = dict(xm=gx.copy(), zm=-gz, nx=np.zeros(ng), nz=np.ones(ng))
    return dict(dx=dx, h=h, x=x, z=z, u=u, w=w, rho=rho, p=p, m=m, kind=kind, ng=ng, n=n, c0=c0,
                gradx=gradx, gradz=gradz, **mirror)


@pytest.mark.parametrize("kernel", KERNELS)
def test_density_gradient_equals_its_twin(kernel):
    k = KERNELS[kernel]
    s = _random_scene(k)
    rc = smoothing.support_radius(k, s["h"])
    nbr, nnb = table(naive.neighbours(s["x"], s["z"], s["x"], s["z"], rc, exclude_self=True))
    gx, gz = np.full(s["n"], np.nan), np.full(s["n"], np.nan)
    density_gradient(s["ng"], s["n"], s["x"], s["z"], s["rho"], s["m"], nbr, nnb, s["h"], k, gx, gz)
    tx, tz, det = naive.density_gradient(s["ng"], s["n"], s["x"], s["z"], s["rho"], s["m"], s["h"], k)
    sl = slice(s["ng"], s["n"])
    assert (det[sl] > DET_MIN).any() and (det[sl] <= DET_MIN).any()  # both branches exercised
    np.testing.assert_allclose(gx[sl], tx[sl], rtol=1e-9, atol=1e-9 * np.abs(tx[sl]).max())
    np.testing.assert_allclose(gz[sl], tz[sl], rtol=1e-9, atol=1e-9 * np.abs(tz[sl]).max())


@pytest.mark.parametrize("kernel", KERNELS)
def test_fluid_rates_equal_their_twin(kernel):
    k = KERNELS[kernel]
    s = _random_scene(k)
    rc = smoothing.support_radius(k, s["h"])
    nbr, nnb = table(naive.neighbours(s["x"], s["z"], s["x"], s["z"], rc, exclude_self=True))
    n = s["n"]
    ax, az, dr = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    args = (s["x"], s["z"], s["u"], s["w"], s["rho"], s["p"], s["m"], s["kind"], s["gradx"], s["gradz"])
    consts = (s["h"], k, s["c0"], RHO0, 0.001, 0.1, G)
    fluid_rates(s["ng"], n, *args, nbr, nnb, *consts, ax, az, dr)
    tax, taz, tdr = naive.fluid_rates(s["ng"], n, *args, *consts)
    sl = slice(s["ng"], n)
    for got, want in ((ax, tax), (az, taz), (dr, tdr)):
        np.testing.assert_allclose(got[sl], want[sl], rtol=1e-9, atol=1e-9 * np.abs(want[sl]).max())
    assert (ax[sl][s["kind"][sl] == OPEN] == 0).all()


@pytest.mark.parametrize("kernel", KERNELS)
def test_ghost_update_equals_its_twin(kernel):
    k = KERNELS[kernel]
    s = _random_scene(k)
    ng = s["ng"]
    rc = smoothing.support_radius(k, s["h"])
    mnbr, mnnb = table(naive.neighbours(s["xm"], s["zm"], s["x"], s["z"], rc, kind=s["kind"], skip_kind=WALL))
    u, w, rho, p = s["u"].copy(), s["w"].copy(), s["rho"].copy(), s["p"].copy()
    update_ghosts(ng, s["x"][:ng], s["z"][:ng], s["xm"], s["zm"], s["nx"], s["nz"], mnbr, mnnb, s["x"], s["z"],
                  u, w, rho, p, s["m"], s["h"], k, RHO0, s["c0"], G, False)
    pg, rg, ug, wg = naive.update_ghosts(ng, s["xm"], s["zm"], s["nx"], s["nz"], s["x"], s["z"], s["u"], s["w"],
                                         s["rho"], s["p"], s["m"], s["h"], k, RHO0, s["c0"], G)
    np.testing.assert_allclose(p[:ng], pg, rtol=1e-9, atol=1e-9 * np.abs(pg).max())
    np.testing.assert_allclose(rho[:ng], rg, rtol=1e-12)
    np.testing.assert_allclose(u[:ng], ug, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(w[:ng], wg, rtol=1e-9, atol=1e-12)
    # the mobile particles are untouched
    np.testing.assert_array_equal(p[ng:], s["p"][ng:])


@pytest.mark.parametrize("kernel", KERNELS)
def test_mls_equals_its_twin(kernel):
    k = KERNELS[kernel]
    s = _random_scene(k)
    rng = np.random.default_rng(13)
    mob = np.arange(s["ng"], s["n"])
    f = rng.standard_normal(s["n"])
    rc = smoothing.support_radius(k, s["h"])
    for x0, z0 in zip(rng.uniform(0.03, 0.17, 8), rng.uniform(0.0, 0.08, 8)):
        nb = mob[np.hypot(s["x"][mob] - x0, s["z"][mob] - z0) < rc].astype(np.int32)
        got = linear_mls_weights(x0, z0, nb, nb.size, s["x"], s["z"], s["rho"], s["m"], s["h"], k)
        want = naive.linear_mls_weights(x0, z0, nb, s["x"], s["z"], s["rho"], s["m"], s["h"], k)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
        val, fx, fz, order = quadratic_mls(x0, z0, nb, nb.size, s["x"], s["z"], s["rho"], s["m"], f, s["h"], k)
        if order in (1, 2):
            want = naive.mls(x0, z0, nb, s["x"], s["z"], s["rho"], s["m"], f, s["h"], k, order)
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
