"""Beach run-up analysis: run-up detection, metrics, Hunt, snapshots, and short runs.

Given / When / Then, smallest inputs that show each behaviour; the two
simulations are coarse (a closed still-water slope tank today, and the open
paper-beach once engine.boundary lands).
"""

from __future__ import annotations

import math
import time

import meshio
import numpy as np
import pytest

from engine import waves
from engine.case import layout
from engine.cases import builtin_spec
from engine.diagnostics.runup import RunupSample, SlopeGeometry, highest_wet_point, wall_fraction
from engine.diagnostics.snapshot import Snapshot, take_snapshot
from engine.kernels.forces import FLUID, WALL
from engine.kernels.smoothing import GAUSSIAN, kernel_w
from validation import metrics
from validation.beach import (BeachRecord, beach_metrics, despike, hunt_reference, noise_band, noise_times,
                              pressure_noise, runup_statistics, still_water_companion)
from workflows.snapshots import pressure_figure, write_vtk

DX = 0.02
H_SM = 1.2 * DX
TAN = 1.0 / 6.0
COS, SIN = 1.0 / math.sqrt(1 + TAN**2), TAN / math.sqrt(1 + TAN**2)
GEOM = SlopeGeometry(toe_x=1.0, toe_z=-0.5, tan_beta=TAN, s_top=4.0)


def _slope_water(z_water: float):
    """Lattice particles above the slope (and the flat bottom) and below z_water: x, z arrays."""
    xs = (np.arange(int(4.5 / DX)) + 0.5) * DX
    zs = -0.5 + (np.arange(int(1.0 / DX)) + 0.5) * DX
    X, Z = (a.ravel() for a in np.meshgrid(xs, zs, indexing="ij"))
    nd = -(X - GEOM.toe_x) * SIN + (Z - GEOM.toe_z) * COS
    keep = (Z < z_water) & (nd > 0.25 * DX)
    return X[keep], Z[keep]


def _on_slope(s, nd):
    """(x, z) of along-slope s and normal distance nd."""
    s, nd = np.asarray(s, float), np.asarray(nd, float)
    return GEOM.toe_x + s * COS - nd * SIN, GEOM.toe_z + s * SIN + nd * COS


def _wet(x, z):
    n = x.size
    m = np.full(n, 1000.0 * DX * DX)
    rho = np.full(n, 1000.0)
    kind = np.full(n, FLUID, dtype=np.int8)
    return highest_wet_point(x, z, m, rho, kind, 0, n, GEOM, DX, H_SM, GAUSSIAN)


def _naive_front(x, z, offset, level):
    """NumPy twin of the kernel-sum scan: phi on the line nd = offset, top-down, first phi >= level."""
    s = (x - GEOM.toe_x) * COS + (z - GEOM.toe_z) * SIN
    nd = -(x - GEOM.toe_x) * SIN + (z - GEOM.toe_z) * COS
    sq = np.arange(min(s.max() + 3 * H_SM, GEOM.s_top), 0.0, -0.25 * DX)
    W = np.vectorize(lambda r2: kernel_w(r2, H_SM, GAUSSIAN))
    for a, b in zip(sq[:-1], sq[1:]):
        phi = float(np.sum(DX * DX * W((b - s) ** 2 + (offset - nd) ** 2)))
        if phi >= level:
            return GEOM.toe_z + b * SIN
    return math.nan


# ------------------------------------------------------------ run-up detection

def test_wall_fraction_is_the_half_plane_gaussian_integral():
    # Gaussian W integrates over a half-plane at distance d to Phi(sqrt(2) d / h) (cut at 3h)
    for d in (0.5 * DX, DX, 2 * DX):
        expected = 0.5 * (1 + math.erf(d / H_SM))
        assert wall_fraction(d, H_SM, GAUSSIAN) == pytest.approx(expected, abs=3e-3)


def test_still_water_on_a_slope_runs_up_to_the_waterline_within_a_particle():
    x, z = _slope_water(0.0)
    r = _wet(x, z)
    assert -1.5 * DX < r.z_kernel <= 0.0
    assert -1.5 * DX < r.z_particle <= 0.0
    assert r.n_below == 0 and r.min_normal_distance > 0
    assert abs(r.x_kernel - (GEOM.toe_x + (r.z_kernel - GEOM.toe_z) / TAN)) < 1e-9


def test_raised_water_level_moves_the_run_up_with_it():
    r0, r1 = _wet(*_slope_water(0.0)), _wet(*_slope_water(0.1))
    assert r1.z_kernel - r0.z_kernel == pytest.approx(0.1, abs=0.5 * DX)


def test_a_one_layer_swash_tongue_counts_and_a_lone_droplet_does_not():
    x, z = _slope_water(0.0)
    s_shore = 0.5 / SIN
    s_tip = s_shore + 0.6  # tongue ends 0.6 m up the slope
    st = np.arange(s_shore, s_tip, DX)
    tx, tz = _on_slope(st, np.full(st.size, 0.5 * DX))
    dx_, dz_ = _on_slope([s_tip + 0.5], [0.5 * DX])  # a droplet far up the slope
    r = _wet(np.concatenate([x, tx, dx_]), np.concatenate([z, tz, dz_]))
    z_tip = GEOM.toe_z + s_tip * SIN
    assert r.z_kernel == pytest.approx(z_tip, abs=1.5 * DX * SIN + 1e-9)
    assert r.z_particle == pytest.approx(z_tip - DX * SIN, abs=1.5 * DX * SIN)


def test_the_connected_front_leaves_out_water_stranded_above_the_swash():
    """A swash tongue one layer thick up to s_tip (from below the still-water line, where the lattice's wedge
    is thinner than a layer) and a cluster of 3 x 2 particles 0.5 m further up the slope (water an earlier
    uprush left behind): the top-down kernel front reads the cluster, the connected front the tongue's tip,
    also when the tongue misses a particle (particles within the support radius of each other are linked),
    and not past a gap longer than that. On still water it is the highest particle."""
    x, z = _slope_water(0.0)
    still = _wet(x, z)
    assert still.z_connected == pytest.approx(still.z_particle, abs=1e-9)  # the highest particle, linked
    assert still.x_connected == pytest.approx(GEOM.toe_x + (still.z_connected - GEOM.toe_z) / TAN, abs=1e-9)
    s_tip = 0.5 / SIN + 0.2
    st = np.arange(0.5 / SIN - 0.2, s_tip, DX)
    tx, tz = _on_slope(st, np.full(st.size, 0.5 * DX))
    cs, cn = np.meshgrid(s_tip + 0.5 + np.array([0.0, DX, 2 * DX]), np.array([0.5, 1.5]) * DX)
    cx, cz = _on_slope(cs.ravel(), cn.ravel())
    r = _wet(np.concatenate([x, tx, cx]), np.concatenate([z, tz, cz]))
    z_tip = GEOM.toe_z + s_tip * SIN
    assert r.z_kernel > z_tip + 0.5 * SIN - 2 * DX  # the cluster, 0.5 m further up the slope
    assert r.z_connected == pytest.approx(z_tip - DX * SIN, abs=1.5 * DX * SIN + 1e-9)
    holed = np.abs(st - (s_tip - 0.1)) > 0.5 * DX  # one particle of the tongue missing, 0.1 m below its tip
    r = _wet(np.concatenate([x, tx[holed], cx]), np.concatenate([z, tz[holed], cz]))
    assert (~holed).sum() == 1 and r.z_connected == pytest.approx(z_tip - DX * SIN, abs=1.5 * DX * SIN + 1e-9)
    cut = np.abs(st - (s_tip - 0.1)) > 3 * DX  # seven missing: a gap of 8 dx0, past the support radius (3.6 dx0)
    r = _wet(np.concatenate([x, tx[cut], cx]), np.concatenate([z, tz[cut], cz]))
    assert r.z_connected < z_tip - 0.1 * SIN
    # no water at the scan's start (half the toe depth below still water): no connected front
    dry = _wet(cx, cz)
    assert math.isnan(dry.z_connected) and dry.z_kernel == pytest.approx(r.z_kernel)


def test_kernel_front_matches_a_numpy_twin():
    x, z = _slope_water(0.05)
    level = 0.5 * wall_fraction(0.5 * DX, H_SM, GAUSSIAN)
    r = _wet(x, z)
    assert r.z_kernel == pytest.approx(_naive_front(x, z, 0.5 * DX, level), abs=0.25 * DX * SIN + 1e-9)


def test_a_particle_behind_the_slope_is_counted():
    """More than dx0/2 behind the slope counts as crossed; a shallower dip only shows in the distance."""
    x, z = _slope_water(0.0)
    bx, bz = _on_slope([1.0, 1.5], [-0.7 * DX, -0.3 * DX])
    r = _wet(np.concatenate([x, bx]), np.concatenate([z, bz]))
    assert r.n_below == 1 and r.min_normal_distance == pytest.approx(-0.7 * DX)


# --------------------------------------------------------------- metrics

def test_runup_statistics_of_a_synthetic_series():
    T = 2.0
    t = np.arange(0, 20.0 + 1e-9, 0.02)
    runup = 0.15 * np.cos(2 * math.pi * t / T) + 0.01 * (t > 10) * np.cos(2 * math.pi * t / T)
    st = runup_statistics(t, runup, T, (10.0, 20.0))
    assert st["n_periods"] == 5
    assert st["mean"] == pytest.approx(0.16, abs=1e-6)
    assert st["max"] == pytest.approx(0.16, abs=1e-6)
    growing = np.minimum(t / 10.0, 1.0) * 0.2 * np.cos(2 * math.pi * t / T)
    st2 = runup_statistics(t, growing, T, (4.0, 20.0))
    assert st2["n_periods"] == 8 and st2["max"] == pytest.approx(0.2, abs=1e-6)
    assert st2["maxima"][0] < st2["mean"] < 0.2  # the ramp-up periods pull the mean down


def test_a_lone_run_up_reading_is_dropped_and_the_swash_maximum_kept():
    """One sample 0.3 m above the swash (a pair of particles skidding up the slope, as paper-beach at
    0.02 m showed at 29.14 s) makes the raw per-period maximum; the running median drops it, and the
    swash maxima stay within the median's half-a-step-squared of the raw ones."""
    T = 2.0
    t = np.arange(0, 20.0 + 1e-9, 0.02)
    swash = 0.17 * np.cos(2 * math.pi * t / T)
    spiky = swash.copy()
    k = int(np.argmin(np.abs(t - 15.14)))
    spiky[k] = 0.47
    spiky[k + 50] = np.nan  # a sample without a front (t = 16.14 s) is skipped
    raw = runup_statistics(t, spiky, T, (10.0, 20.0))
    clean = runup_statistics(t, despike(spiky), T, (10.0, 20.0))
    assert max(raw["maxima"]) == pytest.approx(0.47)
    assert max(clean["maxima"]) < 0.171
    assert np.allclose(clean["maxima"], 0.17 * math.cos(2 * math.pi * 0.02 / T), atol=1e-9)
    with pytest.raises(ValueError, match="odd"):
        despike(spiky, 4)


def test_the_run_up_csv_reads_back_into_the_same_keys(tmp_path):
    from validation.beach import read_runup_csv, runup_keys
    from workflows.beach_observers import write_runup_csv

    spec = builtin_spec("paper-beach", {"resolution.dx": 0.04, "numerics.dt": None, "duration": 20.0})
    rec = BeachRecord(band=noise_band(spec))
    for tk in np.arange(0, 20.0 + 1e-9, 0.02):
        z = 0.15 * math.cos(math.pi * tk)
        rec.add_runup(float(tk), RunupSample(z, 6.0 + (0.7 + z) * 6, z - 0.01, 6.0, 0.01, 0))
    write_runup_csv(rec, tmp_path / "runup.csv")
    a, b = runup_keys(spec, rec.arrays()), runup_keys(spec, read_runup_csv(tmp_path / "runup.csv"))
    assert a["runup_periods"] >= 3 and a["runup_m"] == pytest.approx(0.15 * math.cos(math.pi * 0.02), rel=1e-6)
    for key in ("runup_m", "runup_max_m", "runup_raw_m", "runup_particle_m", "runup_periods"):
        assert b[key] == pytest.approx(a[key], rel=1e-5), key  # the CSV keeps 6 significant digits
    assert "runup_connected_m" not in a  # the samples above have no connected front
    # with one, it is kept; a CSV written before the column existed still reads (the series NaN)
    rec2 = BeachRecord(band=noise_band(spec))
    for tk, zk, xk, zp, xp, mnd, nb in zip(*(rec.arrays()[k] for k in ("runup_t", "runup_z", "runup_x",
                                                                        "runup_particle_z", "runup_particle_x",
                                                                        "min_normal_distance", "n_below"))):
        rec2.add_runup(float(tk), RunupSample(zk, xk, zp, xp, mnd, int(nb), zk - 0.02, xk - 0.12))
    write_runup_csv(rec2, tmp_path / "runup2.csv")
    c = runup_keys(spec, read_runup_csv(tmp_path / "runup2.csv"))
    assert c["runup_connected_m"] == pytest.approx(a["runup_m"] - 0.02, rel=1e-5)
    assert c["runup_connected_ratio"] == pytest.approx(c["runup_connected_m"] / c["runup_hunt_m"])
    lines = (tmp_path / "runup2.csv").read_text().splitlines()
    cols = lines[0].split(",")
    keep = [i for i, name in enumerate(cols) if not name.startswith("runup_connected")]
    (tmp_path / "old.csv").write_text("\n".join(",".join(ln.split(",")[i] for i in keep) for ln in lines) + "\n")
    old = read_runup_csv(tmp_path / "old.csv")
    assert "runup_connected_z" not in old and runup_keys(spec, old)["runup_m"] == pytest.approx(c["runup_m"])
    back = BeachRecord()
    back.set_series(old)
    assert np.isnan(back.arrays()["runup_connected_z"]).all() and len(back.runup_connected_z) == len(back.runup_t)


def test_runup_statistics_short_window_is_one_period():
    t = np.linspace(0, 1, 51)
    st = runup_statistics(t, t, 2.0, (0.5, 1.0))
    assert st["n_periods"] == 1 and st["max"] == pytest.approx(1.0)


def test_hunt_reference_for_paper_beach_uses_deep_water_height():
    spec = builtin_spec("paper-beach", {"resolution.dx": 0.04, "numerics.dt": None})
    ref = hunt_reference(spec)
    assert ref["h0_m"] == pytest.approx(0.173, abs=0.002)  # references.md: K_s 0.924, H0 0.173 m
    assert ref["l0_m"] == pytest.approx(6.245, abs=0.001)
    assert ref["iribarren_h0"] == pytest.approx(1.0, abs=0.01)
    assert ref["runup_hunt_m"] == pytest.approx(0.17, abs=0.005)
    toe = metrics.hunt_runup(0.16, 2.0, spec.beach.slope)
    assert ref["runup_hunt_toe_m"] == pytest.approx(toe["runup_m"])
    assert ref["iribarren_toe"] > ref["iribarren_h0"]  # smaller height, larger xi


def test_beach_metrics_from_a_synthetic_record():
    spec = builtin_spec("paper-beach", {"resolution.dx": 0.04, "numerics.dt": None, "duration": 40.0})
    T, H = 2.0, 0.16
    t = np.arange(0, 40.0 + 1e-9, 0.02)
    hunt = hunt_reference(spec)["runup_hunt_m"]
    rec = BeachRecord(band=noise_band(spec))
    for tk in t:
        z = 0.8 * hunt * math.cos(2 * math.pi * tk / T)
        rec.runup_t.append(tk)
        rec.runup_z.append(z)
        rec.runup_x.append(6.0 + (0.7 + z) / spec.beach.slope)
        rec.runup_particle_z.append(z - 0.01)
        rec.runup_particle_x.append(6.0)
        rec.min_normal_distance.append(0.01)
        rec.n_below.append(0)
    rec.noise.append({"t": 39.0, "n": 100, "std": 0.03, "std_hf": 0.01, "mean": 0.0, "std_linear": 0.02})
    rec.noise.append({"t": 39.5, "n": 100, "std": 0.04, "std_hf": 0.01, "mean": 0.0, "std_linear": 0.02})
    h1 = metrics.linear_shoaling_height(H, T, 0.7, 0.7 - 1.02 * spec.beach.slope)
    eta = np.stack([0.5 * h1 * np.cos(2 * math.pi * t / T) - 0.003, 0.6 * H * np.cos(2 * math.pi * t / T)], axis=1)
    m = beach_metrics(spec, rec, t, eta, floor=0.01)
    assert m["mean_level_G1_m"] == pytest.approx(-0.003, abs=1e-4)  # over the steady window's whole periods
    assert m["setdown_G1_m"] == pytest.approx(metrics.wave_setdown(h1, T, 0.7 - 1.02 * spec.beach.slope), rel=2e-3)
    net = ((-0.003 - m["setdown_G1_m"]) + (m["mean_level_G2_m"] - m["setdown_G2_m"])) / 2
    assert m["water_level_drift_net_m"] == pytest.approx(net, rel=1e-9) and m["setdown_G2_m"] < m["setdown_G1_m"] < 0
    # the running median of 5 samples lowers a cosine's peak to its value one sample away:
    # A (1 - cos(2 pi 0.02 / T)) = 0.27 mm here; the raw series keeps it exactly
    assert m["runup_m"] == pytest.approx(0.8 * hunt * math.cos(2 * math.pi * 0.02 / T), rel=1e-6)
    assert m["runup_raw_m"] == pytest.approx(0.8 * hunt, rel=1e-6)
    assert m["runup_ratio"] == pytest.approx(0.8, rel=2e-3)
    assert m["runup_max_m"] == pytest.approx(0.8 * hunt, rel=2e-3)
    assert m["shoaling_G1_m"] == pytest.approx(h1)
    assert m["wave_height_G1_m"] == pytest.approx(h1, rel=1e-3)
    assert m["wave_height_G1_ratio"] == pytest.approx(1.0, rel=1e-3)
    assert m["wave_height_G2_m"] == pytest.approx(1.2 * H, rel=1e-3)
    assert m["boundary_pressure_noise"] == pytest.approx(math.sqrt((0.03**2 + 0.04**2) / 2))
    assert m["boundary_pressure_noise_over_floor"] == pytest.approx(m["boundary_pressure_noise"] / 0.01)
    assert m["slope_particles_behind"] == 0


def test_a_beach_gets_a_reflection_pair_on_its_flat():
    from validation.analysis import MIN_PAIR_SPACING, reflection_gauges

    for dx in (0.04, 0.02, 0.01):
        spec = builtin_spec("paper-beach", {"resolution.dx": dx, "numerics.dt": None})
        lay = layout(spec)
        (xa, xb), = reflection_gauges(spec)
        assert xa >= lay.fluid_x0 + dx - 1e-9 and xb <= lay.toe_x - dx + 1e-9 and xa < xb
        # L/4 (1.17 m) is longer than the 1 m flat: the longest spacing that fits, well above the floor
        assert xb - xa == pytest.approx(1.0 - 2 * dx)
        assert (xb - xa) / lay.wavelength > 1.9 * MIN_PAIR_SPACING  # 0.20-0.21 L


def test_travel_phase_is_k_dx_on_the_flat_and_grows_up_the_slope():
    from validation.beach import travel_phase

    spec = builtin_spec("paper-beach", {"resolution.dx": 0.02, "numerics.dt": None})
    lay = layout(spec)
    k0 = waves.wavenumber(2.0, 0.7)
    assert travel_phase(spec, lay.fluid_x0, lay.toe_x) == pytest.approx(k0 * (lay.toe_x - lay.fluid_x0), rel=1e-9)
    up = travel_phase(spec, lay.toe_x, lay.toe_x + 1.02)
    k1 = waves.wavenumber(2.0, 0.7 - 1.02 * spec.beach.slope)
    assert k0 * 1.02 < up < k1 * 1.02


def test_g1_read_against_the_incident_wave_of_a_synthetic_partial_standing_wave():
    """Linear incident and reflected waves shoaled by WKB to G1: the pair on the flat gives back the
    incident height, and G1's height over the standing-wave factor is the shoaled incident height."""
    from validation.analysis import reflection
    from validation.beach import incident_keys, reflected_arrival, travel_phase

    base = builtin_spec("paper-beach", {"resolution.dx": 0.02, "numerics.dt": None, "duration": 40.0})
    from workflows.runner import with_analysis_gauges

    spec = with_analysis_gauges(base)
    names = [g.name for g in spec.gauges]
    xa = spec.gauges[names.index("kr_a")].x
    T, H, d = 2.0, 0.16, 0.7
    om = 2 * math.pi / T
    t = np.arange(0, 40.0 + 1e-9, 0.02)
    a_i, kr = 0.5 * H * 0.97, 0.15
    # the reflected wave's phase that puts G1 at an antinode of the envelope: the factor is 1 + kr there
    eps = 2 * travel_phase(spec, xa, spec.gauges[names.index("G1")].x)
    eta = np.zeros((t.size, len(names)))
    for n, g in enumerate(spec.gauges):
        ph = travel_phase(spec, xa, g.x)
        ks = math.sqrt(waves.group_velocity(T, d) / waves.group_velocity(T, layout(spec).depth_at(g.x)))
        eta[:, n] = ks * (a_i * np.cos(ph - om * t) + kr * a_i * np.cos(-ph - om * t + eps))
    m = incident_keys(spec, t, eta, metrics.wave_height(t, eta[:, names.index("G1")],
                                                         window=(reflected_arrival(spec, xa), 40.0)))
    assert m["incident_height_m"] == pytest.approx(2 * a_i, rel=1e-3)
    assert m["incident_height_ratio"] == pytest.approx(0.97, rel=1e-3)
    assert m["reflected_height_m"] == pytest.approx(2 * kr * a_i, rel=1e-2)
    assert m["reflection_factor_G1"] == pytest.approx(1 + kr, rel=1e-3)
    h1 = metrics.linear_shoaling_height(2 * a_i, T, d, 0.7 - 1.02 * spec.beach.slope)
    assert m["wave_height_G1_incident_m"] == pytest.approx(h1, rel=2e-3)
    assert reflection(spec, t, eta)["reflection_coefficient"] == pytest.approx(kr, rel=1e-2)
    # the window starts once the reflected wave is back: later than the incident wave's own window
    from validation.analysis import analysis_window

    assert m["incident_window_s"][0] == pytest.approx(reflected_arrival(spec, xa))
    assert m["incident_window_s"][0] > analysis_window(spec, xa)[0] + T


def test_noise_band_is_a_wavelength_centred_on_r1_edge():
    spec = builtin_spec("paper-beach", {"resolution.dx": 0.04, "numerics.dt": None})
    lay = layout(spec)
    lo, hi = noise_band(spec)
    assert hi - lo == pytest.approx(lay.wavelength)
    assert 0.5 * (lo + hi) == pytest.approx(lay.fluid_x0)
    still = still_water_companion(spec)
    assert still.scene == "still_water" and layout(still).toe_x == pytest.approx(lay.toe_x)
    # the beach's wall model, which nulls would resolve otherwise on a still-water scene
    from engine.simulation import Simulation
    b, c = Simulation(spec), Simulation(still)
    def model(s):
        return s.no_slip, s.no_penetration, s.ghost_dry_taper, s.ghost_continuity_wall

    assert model(c) == model(b) == (True, True, 0.5, True)
    # and elsewhere the nulls resolve to the method: free slip, no correction, no taper, mirrored ghosts
    assert model(Simulation(builtin_spec("paper-stokes", {"resolution.dx": 0.04}))) == (False, False, 0.0, False)
    assert still_water_companion(builtin_spec("paper-beach", {"resolution.dx": 0.04, "numerics.wall_slip": "free_slip",
                                                              "numerics.ghost_dry_taper": 0})).numerics.wall_slip == "free_slip"
    slo, shi = noise_band(still)
    assert shi - slo == pytest.approx(lay.wavelength) and 0 < slo and shi < lay.toe_x


def test_noise_instants_cover_the_last_two_periods_and_fit_short_runs():
    assert noise_times(builtin_spec("paper-beach", {"resolution.dx": 0.04, "numerics.dt": None})) == \
        pytest.approx([36.5 + 0.5 * i for i in range(8)])
    assert noise_times(builtin_spec("still-water", {"duration": 0.3})) == pytest.approx([0.3])


def test_pressure_noise_is_zero_for_hydrostatic_and_sees_added_noise():
    dx, d, H = 0.02, 0.5, 0.1
    xs = (np.arange(100) + 0.5) * dx
    zs = -d + (np.arange(25) + 0.5) * dx
    X, Z = (a.ravel().astype(np.float32) for a in np.meshgrid(xs, zs, indexing="ij"))
    p = (1000 * 9.81 * -Z).astype(np.float32)
    zeros = np.zeros_like(X)
    snap = Snapshot(0.0, X, Z, zeros, zeros, p, np.full_like(X, 1000), np.zeros(X.size, np.int8), 0)
    quiet = pressure_noise(snap, (0.0, 2.0), dx, H)
    assert quiet["std"] < 1e-4 and quiet["std_hf"] < 1e-4
    rng = np.random.default_rng(1)
    noisy = Snapshot(0.0, X, Z, zeros, zeros, p + rng.normal(0, 0.05 * 1000 * 9.81 * H, X.size).astype(np.float32),
                     snap.rho, snap.kind, 0)
    r = pressure_noise(noisy, (0.0, 2.0), dx, H)
    assert r["std"] == pytest.approx(0.05, rel=0.1)
    assert r["std_hf"] == pytest.approx(0.05 * math.sqrt(8 / 9), rel=0.1)


# ------------------------------------------------------------- snapshots

class _P:
    def __init__(self, n=7, ng=3):
        rng = np.random.default_rng(0)
        self.n, self.ng = n, ng
        for f in ("x", "z", "u", "w", "p", "rho"):
            setattr(self, f, rng.random(n + 5))
        self.kind = np.array([WALL] * ng + [FLUID] * (n - ng) + [-1] * 5, dtype=np.int8)


def test_snapshot_copies_mobile_particles_and_optionally_ghosts():
    P = _P()
    s = take_snapshot(P, 1.5)
    assert s.n == 4 and s.n_ghosts == 0 and s.t == 1.5 and (s.kind == FLUID).all()
    assert np.allclose(s.p, P.p[3:7])
    P.p[3] = 99.0
    assert s.p[0] != 99.0  # a copy, not a view
    g = take_snapshot(P, 1.5, include_ghosts=True)
    assert g.n == 7 and g.n_ghosts == 3 and (g.kind[:3] == WALL).all()
    P.kind[4] = -1  # a deleted particle awaiting compaction
    assert take_snapshot(P, 1.5).n == 3


def test_vtk_file_is_a_binary_vtu_point_cloud_with_the_fields(tmp_path):
    s = take_snapshot(_P(), 0.25, include_ghosts=True)
    path = write_vtk(s, tmp_path / "p.vtu")
    head = path.read_bytes()[:400]
    assert b'<VTKFile type="UnstructuredGrid"' in head and b'compressor="vtkZLibDataCompressor"' in head
    assert b'format="binary"' in head and b'format="ascii"' not in path.read_bytes()
    assert [f.name for f in tmp_path.iterdir()] == ["p.vtu"]  # the temporary file is renamed into place
    v = meshio.read(path)
    assert v.points.shape == (7, 3) and [(c.type, c.data.shape) for c in v.cells] == [("vertex", (7, 1))]
    assert set(v.point_data) == {"pressure", "density", "speed", "kind", "velocity"}
    assert np.allclose(v.points[:, 0], s.x, atol=1e-6) and np.allclose(v.points[:, 2], s.z, atol=1e-6)
    assert (v.points[:, 1] == 0).all()
    assert np.allclose(v.point_data["pressure"], s.p, rtol=1e-6)
    assert np.allclose(v.point_data["speed"], np.hypot(s.u, s.w), rtol=1e-6)
    assert np.allclose(v.point_data["velocity"], np.c_[s.u, np.zeros(s.n), s.w], rtol=1e-6)
    assert list(v.point_data["kind"]) == [1, 1, 1, 0, 0, 0, 0]


def test_pressure_png_is_written(tmp_path):
    snaps = [take_snapshot(_P(40, 10), t, include_ghosts=True) for t in (1.0, 2.0, 3.0)]
    path = pressure_figure(snaps, tmp_path / "fig" / "pressure.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


# ---------------------------------------------------------------- runs

def _count_behind(sim):
    from engine.scene.walls import count_behind_walls

    P, sc = sim.P, sim.scene
    # crossed = more than dx0/2 behind the wall line, as the engine's guard counts it
    return count_behind_walls(P.ng, P.n, P.x, P.z, P.kind, FLUID, sc.walls, sc.wall_normals, 0.5 * sc.dx)


def test_closed_slope_tank_with_observers(tmp_path):
    from engine.simulation import Simulation
    from workflows.beach_observers import attach_beach_observers, write_beach_outputs

    spec = builtin_spec("still-water", {"beach": {"slope": 1 / 6, "toe_distance": 0.5}, "duration": 0.5,
                                        "resolution": {"dx": 0.025}, "gauges": [{"name": "flat", "x": 0.25}],
                                        "probes": []})
    sim = Simulation(spec)
    rec = attach_beach_observers(sim, spec, snapshots=True, out_dir=tmp_path / "snapshots")
    t0 = time.perf_counter()
    res = sim.run()
    wall = time.perf_counter() - t0
    assert res.status == "completed", res.reason
    a = rec.arrays()
    assert a["runup_t"].size == 26 and a["runup_t"][-1] == pytest.approx(0.5)
    d = spec.water_depth
    assert np.isfinite(a["runup_z"]).all() and np.abs(a["runup_z"]).max() < 0.2 * d
    assert np.abs(a["runup_particle_z"]).max() < 0.2 * d
    assert a["n_below"].max() == 0 and _count_behind(sim) == 0
    m = beach_metrics(spec, sim, res.times, res.eta)
    assert abs(m["runup_m"]) < 0.2 * d and m["slope_particles_behind"] == 0
    assert m["boundary_pressure_noise"] is not None and m["boundary_pressure_noise"] < 0.2
    files = write_beach_outputs(rec, spec, tmp_path)
    assert (tmp_path / "runup.csv").is_file() and (tmp_path / "snapshots" / "pressure.png").stat().st_size > 0
    vtks = [f for f in files if f.endswith(".vtu")]
    assert len(vtks) == 14  # every 0.05 s from 0 (11) and the three picture instants
    assert meshio.read(vtks[-1]).points.shape[0] == sim.P.n
    print(f"closed slope tank: {res.steps} steps, {sim.P.n} particles, {wall:.1f} s")


def test_coarse_paper_beach_runs_up_and_stays_above_the_slope(tmp_path):
    from engine.simulation import Simulation
    from workflows.beach_observers import attach_beach_observers

    # The literal per-step relaxation blend: at this coarse size the beach survives only ~4.5 s with
    # either blend (literal: density at the run-up tongue at 4.49 s; per-time: a particle through the
    # slope at x = 7.72 m at 4.64 s), and with the per-time default the first wave's
    # run-up is still -1.8 mm at 4 s (it peaks at +2.5 mm at 4.2 s). The literal blend drives the first
    # wave up the slope (+56 mm) inside the window this CI test can afford.
    spec = builtin_spec("paper-beach", {"resolution.dx": 0.04, "numerics.dt": None, "duration": 4.0,
                                        "wave.ramp_periods": 0.5, "tank.relaxation_length": 2.5,
                                        "numerics.relaxation_steps_per_period": None,
                                        "gauges": [], "probes": []})
    sim = Simulation(spec)
    rec = attach_beach_observers(sim, spec)
    res = sim.run()
    assert res.status == "completed", res.reason
    # the beach's wall model as run, which summary.json keeps under `boundary`
    assert (res.extra["wall_slip"], res.extra["ghost_dry_taper"], res.extra["ghost_continuity"]) == ("no_slip", 0.5, "wall")
    a = rec.arrays()
    assert np.isfinite(a["runup_z"]).all()
    hunt = hunt_reference(spec)["runup_hunt_m"]
    assert a["runup_z"].max() > 0.0  # the first waves reach above the still-water line
    assert a["runup_z"].max() < 3 * hunt and a["runup_z"].max() < layout(spec).beach_top_z
    assert a["n_below"].max() == 0 and _count_behind(sim) == 0
    # the no-penetration rule of scene: beach holds particles at the slope's line; it must be a
    # safeguard for a few particles, not what keeps the water out of the slope
    corrections = res.extra["wall_corrections"]
    particle_steps = sim.steps * (sim.P.n - sim.P.ng)
    print(f"no-penetration corrections: {corrections} in {particle_steps:.3g} particle-steps")
    assert corrections < 1e-3 * particle_steps


def test_mass_by_region_holds_the_tank_and_sees_water_moved_between_regions():
    """paper-beach at dx0 = 0.04 m as built: the regions hold all fluid mass, R1 and the flat bottom a level
    of the water depth (within half a particle), the wet slope half of it (a triangle), the dry slope none.
    Moving k particles from the flat bottom into R1 moves k m between them, as a level change of k m /
    (rho0 L) over each region's length L."""
    from engine.scene.build import build_scene
    from validation.beach import REGIONS, mass_by_region, mass_change_by_region, region_edges

    spec = builtin_spec("paper-beach", {"resolution.dx": 0.04})
    sc = build_scene(spec)
    d, dx = spec.water_depth, spec.resolution.dx
    start = mass_by_region(spec, sc.x, sc.m, sc.kind, rho0=sc.rho0)
    fluid = (sc.kind == FLUID) & (sc.x >= 0)
    assert sum(start[r]["mass_kg_per_m"] for r in REGIONS) == pytest.approx(float(sc.m[fluid].sum()), rel=1e-12)
    assert start["relaxation"]["water_m"] == pytest.approx(d, abs=dx / 2)
    assert start["flat"]["water_m"] == pytest.approx(d, abs=dx / 2)
    assert start["slope_wet"]["water_m"] == pytest.approx(d / 2, abs=dx)
    assert start["slope_dry"]["water_area_m2"] == 0.0
    a, b = region_edges(spec)["flat"]
    idx = np.flatnonzero((sc.kind == FLUID) & (sc.x >= a) & (sc.x < b))[:25]
    x = sc.x.copy()
    x[idx] = 0.5 * region_edges(spec)["relaxation"][1]
    moved = float(sc.m[idx].sum())
    ch = mass_change_by_region(mass_by_region(spec, x, sc.m, sc.kind, rho0=sc.rho0), start)
    assert ch["flat"]["mass_change_kg_per_m"] == pytest.approx(-moved, rel=1e-9)
    assert ch["relaxation"]["mass_change_kg_per_m"] == pytest.approx(moved, rel=1e-9)
    assert ch["flat"]["level_change_m"] == pytest.approx(-moved / sc.rho0 / (b - a), rel=1e-9)
    assert ch["slope_wet"]["mass_change_kg_per_m"] == 0.0
