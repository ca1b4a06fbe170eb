"""Water at rest stays at rest (d = 0.5 m, 1 m closed tank, dx0 = 0.02 m, 3 s).

One run (module fixture, ~40 s alone on 2 cores) serves every assertion:
- pressure: each probe within 2 % of rho0 g |z| (time mean over the last second);
  the bottom pressure, at the wall, within 2 % of rho0 g d;
- max fluid speed below 1 % of sqrt(g d) after the first second;
- the free surface within dx0/2 of the still level at every gauge, every sample;
- fluid mass conserved exactly; the run completes and no particle crosses a wall.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.cases import builtin_spec
from engine.kernels.forces import FLUID
from engine.kernels.smoothing import kernel_w
from engine.scene.walls import count_behind_walls
from engine.simulation import Simulation

D, DX, RHO0, G = 0.5, 0.02, 1000.0, 9.81
GAUGE_X = (0.05, 0.25, 0.5, 0.75, 0.95)
COLUMN_Z = (-0.45, -0.4, -0.3, -0.2, -0.1)
FLOOR_Z = -D + DX / 2  # the lowest particle row


def wall_pressure(sim: Simulation, xq: float, zq: float) -> float:
    """Shepard pressure at (xq, zq) over fluid AND ghost particles (the engine's probes skip ghosts)."""
    P = sim.P
    n = P.n
    r2 = (P.x[:n] - xq) ** 2 + (P.z[:n] - zq) ** 2
    sel = np.flatnonzero(r2 < sim.rc**2)
    wv = np.array([kernel_w(r2[j], sim.h, sim.kernel) for j in sel]) * P.m[sel] / P.rho[sel]
    return float(wv @ P.p[sel] / wv.sum())


@pytest.fixture(scope="module")
def run():
    spec = builtin_spec("still-water", {
        "gauges": [{"name": f"g{i}", "x": x} for i, x in enumerate(GAUGE_X)],
        "probes": [{"name": "bottom", "x": 0.5, "z": -0.48}, {"name": "floor", "x": 0.5, "z": FLOOR_Z}]
        + [{"name": f"c{i}", "x": 0.5, "z": z} for i, z in enumerate(COLUMN_Z)],
    })
    assert spec.water_depth == D and spec.resolution.dx == DX and spec.tank.length == 1.0 and spec.duration == 3.0
    sim = Simulation(spec)
    mass0 = np.sort(sim.P.m[sim.P.ng:sim.P.n][sim.P.kind[sim.P.ng:sim.P.n] == FLUID])
    walls: list[tuple[float, float]] = []
    sim.add_observer("wall_pressure", 1.0 / spec.output.gauge_rate_hz,
                     lambda s: walls.append((s.t, wall_pressure(s, 0.5, -D))))
    res = sim.run()
    walls_a = np.array(walls)
    last = res.times >= res.times[-1] - 1.0
    pmean = np.nanmean(res.pressure[last], axis=0)
    ratios = {p.name: round(float(pmean[k] / (RHO0 * G * abs(p.z))), 4) for k, p in enumerate(spec.probes)}
    wall = walls_a[walls_a[:, 0] >= res.times[-1] - 1.0, 1].mean() / (RHO0 * G * D)
    print(f"\nstill water: {res.status}, {res.steps} steps, {res.wall_time_s:.0f} s wall; p / rho0 g |z| (last 1 s) "
          f"{ratios}; floor probe / rho0 g d {pmean[1] / (RHO0 * G * D):.4f}; wall (ghosts included) / rho0 g d "
          f"{wall:.4f}; max speed after 1 s {100 * res.max_speed[res.times > 1].max() / math.sqrt(G * D):.3f} % "
          f"sqrt(g d); max |eta| {np.nanmax(np.abs(res.eta)) / DX:.4f} dx0")
    return spec, sim, res, mass0, walls_a


def _last_second(res):
    return res.times >= res.times[-1] - 1.0


def test_the_run_completes(run):
    spec, sim, res, _, _ = run
    assert res.status == "completed", res.reason
    assert res.t_end == pytest.approx(spec.duration)
    P, sc = sim.P, sim.scene
    assert count_behind_walls(P.ng, P.n, P.x, P.z, P.kind, FLUID, sc.walls, sc.wall_normals, 0.0) == 0


def test_probe_pressures_are_hydrostatic(run):
    spec, _, res, _, _ = run
    mean = np.nanmean(res.pressure[_last_second(res)], axis=0)
    for k, probe in enumerate(spec.probes):
        ratio = mean[k] / (RHO0 * G * abs(probe.z))
        assert abs(ratio - 1) < 0.02, (probe.name, probe.z, ratio)


def test_bottom_pressure_at_the_wall_is_rho0_g_d(run):
    _, _, res, _, walls = run
    sel = walls[:, 0] >= res.times[-1] - 1.0
    ratio = walls[sel, 1].mean() / (RHO0 * G * D)
    assert abs(ratio - 1) < 0.02, ratio


def test_the_hydrostatic_profile_extrapolates_to_rho0_g_d(run):
    """A straight line through the column probes (above the wall's kernel reach) gives rho0 g at z = -d."""
    spec, _, res, _, _ = run
    mean = np.nanmean(res.pressure[_last_second(res)], axis=0)
    z = np.array([p.z for p in spec.probes])
    col = np.isin(z, COLUMN_Z)
    slope, intercept = np.polyfit(z[col], mean[col], 1)
    assert abs(-slope / (RHO0 * G) - 1) < 0.02
    assert abs((intercept - slope * D) / (RHO0 * G * D) - 1) < 0.02


def test_floor_probe_reads_rho0_g_d(run):
    """Probes include the wall ghosts in their Shepard sum (without them this probe read 0.974)."""
    spec, _, res, _, _ = run
    k = [p.name for p in spec.probes].index("floor")
    ratio = np.nanmean(res.pressure[_last_second(res), k]) / (RHO0 * G * D)
    assert abs(ratio - 1) < 0.02, ratio


def test_the_water_stays_at_rest(run):
    _, _, res, _, _ = run
    after = res.times > 1.0
    assert after.sum() > 50
    assert res.max_speed[after].max() < 0.01 * math.sqrt(G * D)


def test_the_surface_stays_level_at_every_gauge(run):
    _, _, res, _, _ = run
    assert res.eta.shape == (res.times.size, len(GAUGE_X))
    assert not np.isnan(res.eta).any()
    assert np.abs(res.eta).max() < DX / 2


def test_mass_is_conserved_exactly(run):
    """The same particles with the same masses at the end (bit for bit); the tank's mass series moves
    by summation order only (particles are reordered by cell)."""
    _, sim, res, mass0, _ = run
    P = sim.P
    fluid = P.kind[P.ng:P.n] == FLUID
    np.testing.assert_array_equal(np.sort(P.m[P.ng:P.n][fluid]), mass0)
    assert np.abs(res.mass / res.mass[0] - 1).max() < 1e-12
    assert res.mass[0] == pytest.approx(RHO0 * D * 1.0 * (1 + 0.5 * G * D / sim.c0**2), rel=1e-9)
