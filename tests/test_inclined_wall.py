"""An inclined wall (a 1:6 slope under still water) stays just as quiet.

A closed tank, d = 0.5 m, flat bottom for 0.5 m, then a 1:6 slope up past the
still-water line (the right end, shoreline at x = 3.5 m), dx0 = 0.02 m, 2.5 s.
One run (module fixture) serves every assertion: no fluid particle behind a wall,
the run not diverged, the surface level at the gauges, mass conserved, and the
speeds:
- everywhere but the shoreline wedge (x < 3 m, water deeper than 4 dx0 over the
  slope): below 1 % of sqrt(g d) after the first second, as in the flat tank;
- the whole tank, shoreline included: below 1 % after the first two seconds.
  The contact line, where the water over the slope is thinner than the kernel,
  settles slowly: measured at dx0 = 0.02 m 2.2 % of sqrt(g d) in (0, 0.5] s,
  1.5 % in (0.5, 1], 1.2 % in (1, 1.5], 1.0 % in (1.5, 2], 0.79 % in (2, 3],
  always at x = 3.27-3.43 m, z > -0.03 m; the rest of the tank stays below 0.4 %
  after 0.5 s. After the first second the whole tank is held below 1.5 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.cases import builtin_spec
from engine.kernels.forces import FLUID
from engine.scene.walls import count_behind_walls
from engine.simulation import Simulation

D, DX, G = 0.5, 0.02, 9.81
SLOPE, TOE = 1.0 / 6.0, 0.5
DURATION = 2.5
SHORE_X = 3.0  # the wedge x > 3 m has less than 0.083 m (4 dx0) of water over the slope
GAUGE_X = (0.25, 1.5, 2.5, 3.2)  # over the flat bottom, and over the slope (depth 0.33, 0.17, 0.05 m)


@pytest.fixture(scope="module", params=["mirror", "wall"])
def run(request):
    """The still-water slope with each of the ghosts' velocities in continuity (numerics.ghost_continuity)."""
    spec = builtin_spec("still-water", {
        "beach": {"slope": SLOPE, "toe_distance": TOE}, "duration": DURATION,
        "numerics.ghost_continuity": request.param,
        "gauges": [{"name": f"g{i}", "x": x} for i, x in enumerate(GAUGE_X)],
        "probes": [{"name": "bottom", "x": 0.25, "z": -0.48}],
    })
    sim = Simulation(spec)
    P = sim.P
    mass0 = np.sort(P.m[P.ng:P.n][P.kind[P.ng:P.n] == FLUID])
    assert sim.scene.layout.toe_x == TOE and sim.scene.layout.slope == pytest.approx(SLOPE)
    split: list[tuple[float, float, float]] = []  # (t, max speed off the shoreline, max speed at it)

    def speeds(s):
        P = s.P
        m = slice(P.ng, P.n)
        fluid = P.kind[m] == FLUID
        sp = np.hypot(P.u[m], P.w[m])[fluid]
        shore = P.x[m][fluid] > SHORE_X
        split.append((s.t, float(sp[~shore].max()), float(sp[shore].max())))

    sim.add_observer("speeds", 1.0 / spec.output.gauge_rate_hz, speeds)
    res = sim.run()
    split_a = np.array(split)
    cs = math.sqrt(G * D)
    windows = [(0.0, 0.5), (0.5, 1.0), (1.0, 1.5), (1.5, 2.0), (2.0, DURATION)]
    text = ", ".join(f"({a:g}, {b:g}] {100 * res.max_speed[(res.times > a) & (res.times <= b)].max() / cs:.2f}"
                     f"/{100 * split_a[(split_a[:, 0] > a) & (split_a[:, 0] <= b), 1].max() / cs:.2f}"
                     for a, b in windows)
    print(f"\n1:6 slope: {res.status}, {res.steps} steps, {res.wall_time_s:.0f} s wall; max speed % sqrt(g d), "
          f"whole tank/off the shoreline: {text}; max |eta| {np.nanmax(np.abs(res.eta)) / DX:.3f} dx0")
    return spec, sim, res, split_a, mass0


def test_the_run_completes(run):
    _, _, res, _, _ = run
    assert res.status == "completed", res.reason
    assert res.t_end == pytest.approx(DURATION)


def test_no_particle_crosses_the_wall(run):
    _, sim, _, _, _ = run
    P, sc = sim.P, sim.scene
    assert count_behind_walls(P.ng, P.n, P.x, P.z, P.kind, FLUID, sc.walls, sc.wall_normals, 0.0) == 0


def _ratio(v):
    return float(np.max(v)) / math.sqrt(G * D)


def test_away_from_the_shoreline_the_water_is_at_rest_after_one_second(run):
    _, _, _, split, _ = run
    after = split[:, 0] > 1.0
    assert after.sum() > 40
    assert _ratio(split[after, 1]) < 0.01, f"{100 * _ratio(split[after, 1]):.2f} % of sqrt(g d)"


def test_the_whole_tank_is_at_rest_after_two_seconds(run):
    _, _, res, _, _ = run
    after = res.times > 2.0
    assert after.sum() > 20
    assert _ratio(res.max_speed[after]) < 0.01, f"{100 * _ratio(res.max_speed[after]):.2f} % of sqrt(g d)"


def test_the_shoreline_settles_after_one_second(run):
    """The contact line is the slowest part: below 1.5 % of sqrt(g d) after one second (measured 1.2 %)."""
    _, _, res, _, _ = run
    after = res.times > 1.0
    assert _ratio(res.max_speed[after]) < 0.015, f"{100 * _ratio(res.max_speed[after]):.2f} % of sqrt(g d)"


def test_the_surface_stays_level(run):
    _, _, res, _, _ = run
    assert not np.isnan(res.eta).any()
    assert np.abs(res.eta).max() < DX / 2


def test_mass_is_conserved(run):
    """The same particles with the same masses (bit for bit); the series moves by summation order only."""
    _, sim, res, _, mass0 = run
    P = sim.P
    np.testing.assert_array_equal(np.sort(P.m[P.ng:P.n][P.kind[P.ng:P.n] == FLUID]), mass0)
    assert np.abs(res.mass / res.mass[0] - 1).max() < 1e-12


def test_hold_off_walls_puts_a_crossing_particle_back_on_the_slope():
    """The no-penetration rule of scene: beach (engine.scene.walls.hold_off_walls): a fluid particle
    behind a 1:6 slope's line is put back on it and keeps only its velocity along and away from the
    slope; one in front of the line, or beyond the segment's ends, is not touched."""
    from engine.scene.walls import hold_off_walls, segment_normals

    poly = np.array([[0.0, -0.5], [3.0, 0.0]])  # 1:6, the fluid above it
    normals = segment_normals(poly)
    assert normals[0, 1] > 0
    x = np.array([1.2, 1.2, 4.0])
    z = np.array([-0.3 - 0.01, -0.3 + 0.02, -0.5])  # behind the line by ~1 cm; in front; beyond the end
    u = np.array([0.5, 0.5, 0.5])
    w = np.array([-1.0, -1.0, -1.0])
    kind = np.zeros(3, dtype=np.int8)
    before = (x.copy(), z.copy(), u.copy(), w.copy())
    moved = hold_off_walls(0, 3, x, z, u, w, kind, 0, poly, normals, 0.0)
    assert moved == 1
    nx, nz = normals[0]
    assert (x[0] - 0.0) * nx + (z[0] + 0.5) * nz == pytest.approx(0.0, abs=1e-12)  # on the line
    assert u[0] * nx + w[0] * nz == pytest.approx(0.0, abs=1e-12)  # no velocity into the slope
    tang = (before[2][0] * -nz + before[3][0] * nx)
    assert u[0] * -nz + w[0] * nx == pytest.approx(tang, rel=1e-12)  # the along-slope part kept
    for a, b in zip((x, z, u, w), before):
        assert np.array_equal(a[1:], b[1:])
