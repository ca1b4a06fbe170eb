"""Beach analysis: run-up against Hunt, shoaling at the gauges, and the
pressure noise next to the open boundary.

Inputs are plain data: the run-up series and pressure-noise samples a
`BeachRecord` collects during a run (workflows/beach_observers.py fills it),
the gauge series (times, eta) and the case spec. `beach_metrics` returns the
summary.json keys; every key is present, None with a `<key>_reason` when it
cannot be computed (no wave, window too short).

Definitions (docs/method.md, "How the figures are measured", has the reasoning):
- run-up R(t): elevation above still water of the highest wet point on the
  slope (engine.diagnostics.runup, kernel-sum front; the highest-particle
  estimate is reported beside it), after a running median of 5 samples
  (0.1 s: `despike`) that drops readings which stand alone. `runup_m` is the
  mean of the per-period maxima of R over the whole periods of the steady
  window, counted back from the end of the run; `runup_max_m` the largest of
  them; `runup_raw_m` the same without the median.
- Hunt (1959): R = H0 xi0, xi0 = tan(beta) / sqrt(H0 / L0), with H0 the
  deep-water height H / K_s of the case's wave (H is given at the toe depth)
  -- the primary figure, as references.md states the formula; the same with
  the toe height H in place of H0 (as many laboratory studies do) is reported
  as `runup_hunt_toe_m`.
- gauge heights: mean crest-to-trough height (validation.metrics.wave_height)
  over the steady window at each gauge; the linear-shoaling prediction for
  G1 (and G2) from the toe depth to the still-water depth under the gauge.
- `boundary_pressure_noise`: at a few instants, over the fluid particles of a
  band one wavelength wide centred on R1's fluid-side edge, the standard
  deviation of P - rho0 g (eta_local - z), eta_local the column's highest
  particle + dx0/2; the RMS over the instants, divided by rho0 g H. A
  noise-free linear wave is not zero on this measure (its dynamic pressure
  decays with depth): that value on the same particles is reported as
  `boundary_pressure_noise_linear`, and the same statistic after removing
  the 3 x 3-cell local mean (the particle-scale part only) as
  `boundary_pressure_noise_hf`. The floor is the same figure for a still-water
  tank with the same depth, slope and dx (`still_water_companion`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from engine.case import BEACH_WALLS, CaseSpec, layout, scene_defaults
from engine.diagnostics.snapshot import Snapshot
from engine.kernels.forces import FLUID
from engine.waves.stokes import G, eta_array, group_velocity, wavelength, wavenumber
from validation import metrics

RHO0 = 1000.0

BEACH_KEYS = ("runup_m", "runup_max_m", "runup_hunt_m", "runup_ratio", "wave_height_G1_m",
              "wave_height_G2_m", "shoaling_G1_m", "boundary_pressure_noise")


# --------------------------------------------------------------------- record

@dataclass
class BeachRecord:
    """What the beach observers collect during a run (plain lists; `arrays()` for analysis)."""

    band: tuple[float, float] | None = None  # x range of the pressure-noise band (m)
    runup_t: list = field(default_factory=list)
    runup_z: list = field(default_factory=list)  # kernel-sum front, m above still water
    runup_x: list = field(default_factory=list)
    runup_particle_z: list = field(default_factory=list)  # highest wet particle
    runup_particle_x: list = field(default_factory=list)
    runup_connected_z: list = field(default_factory=list)  # front connected to the sea
    runup_connected_x: list = field(default_factory=list)
    min_normal_distance: list = field(default_factory=list)  # m; < 0: a particle behind the slope
    n_below: list = field(default_factory=list)
    noise: list = field(default_factory=list)  # dicts from pressure_noise(), with "t"
    figure_snapshots: list = field(default_factory=list)  # Snapshot objects for the picture
    figure_files: list = field(default_factory=list)  # the same snapshots as files (a resumed run reads them)
    files: list = field(default_factory=list)  # paths written during the run (VTK, picture snapshots)
    vtk_series: list = field(default_factory=list)  # (VTK file name, t) of the run's VTK files
    done: set = field(default_factory=set)  # names of the once-only observers that have acted

    def add_runup(self, t: float, sample) -> None:
        self.runup_t.append(float(t))
        self.runup_z.append(sample.z_kernel)
        self.runup_x.append(sample.x_kernel)
        self.runup_particle_z.append(sample.z_particle)
        self.runup_particle_x.append(sample.x_particle)
        self.runup_connected_z.append(sample.z_connected)
        self.runup_connected_x.append(sample.x_connected)
        self.min_normal_distance.append(sample.min_normal_distance)
        self.n_below.append(sample.n_below)

    SERIES = ("runup_t", "runup_z", "runup_x", "runup_particle_z", "runup_particle_x",
              "runup_connected_z", "runup_connected_x", "min_normal_distance", "n_below")
    ADDED = ("runup_connected_z", "runup_connected_x")  # NaN in checkpoints and CSVs written before they existed

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(getattr(self, k), dtype=np.float64) for k in self.SERIES}

    def state(self) -> dict:
        """The record as arrays, for a checkpoint (Simulation.add_record). Of the snapshots it keeps
        the names of the files written (the VTK series and the picture snapshots' files), not the
        particles: a resumed run reads the picture snapshots back from figure_files."""
        st = dict(self.arrays())
        st["noise_json"] = np.array(json.dumps(self.noise))
        st["done"] = np.array(sorted(self.done), dtype=str)
        st["snapshots_json"] = np.array(json.dumps({"files": self.files, "figure_files": self.figure_files,
                                                    "vtk_series": self.vtk_series}))
        return st

    def set_series(self, series: dict) -> None:
        """The run-up series from arrays keyed as SERIES (arrays(), a checkpoint, read_runup_csv); a series
        added since the arrays were written (ADDED) is NaN throughout."""
        n = np.size(series["runup_t"])
        for k in self.SERIES:
            vals = (np.asarray(series[k], dtype=np.float64) if k in series or k not in self.ADDED
                    else np.full(n, np.nan)).tolist()
            setattr(self, k, [int(v) for v in vals] if k == "n_below" else vals)

    def load_state(self, st: dict) -> None:
        self.set_series(st)
        self.noise = json.loads(str(np.asarray(st["noise_json"]).item()))
        self.done = {str(x) for x in np.atleast_1d(st["done"])} if np.size(st["done"]) else set()
        if "snapshots_json" in st:  # older checkpoints have none (and no snapshot observers)
            snaps = json.loads(str(np.asarray(st["snapshots_json"]).item()))
            self.files = list(snaps["files"])
            self.figure_files = list(snaps["figure_files"])
            self.vtk_series = [(str(name), float(t)) for name, t in snaps["vtk_series"]]
            self.figure_snapshots = []  # read back from figure_files when the picture is drawn


# ------------------------------------------------------------------- timing

def _along_depth(spec: CaseSpec, x0: float, x1: float, of_depth, shallow) -> float:
    """The integral over x from x0 to x1 of of_depth(d), d the tank's still-water depth at x (200 points,
    trapezoids); where the water is 2 dx0 deep or less (the shoreline), of shallow(2 dx0) instead."""
    lay = layout(spec)
    d_min = 2 * spec.resolution.dx
    xs = np.linspace(x0, x1, 200)
    vals = [of_depth(d) if d > d_min else shallow(d_min) for d in (lay.depth_at(float(x)) for x in xs)]
    return float(np.trapezoid(vals, xs) if hasattr(np, "trapezoid") else np.trapz(vals, xs))


def travel_time(spec: CaseSpec, x_to: float, x_from: float | None = None) -> float:
    """Linear group-velocity travel time (s) from x_from (default R1's fluid-side edge) to x_to.

    Integrates dx / c_g(depth(x)) over the varying depth; where the water is shallower than 2 dx0 (the
    shoreline) the shallow-water speed sqrt(g * 2 dx0) is used.
    """
    x0 = layout(spec).fluid_x0 if x_from is None else x_from
    if x_to <= x0:
        return 0.0
    T = spec.wave.period
    return _along_depth(spec, x0, x_to, lambda d: 1.0 / group_velocity(T, d), lambda d: 1.0 / math.sqrt(G * d))


def shoreline_x(spec: CaseSpec) -> float:
    lay = layout(spec)
    return float(lay.toe_x + lay.depth / lay.slope)


REGIONS = ("relaxation", "flat", "slope_wet", "slope_dry")


def region_edges(spec: CaseSpec) -> dict[str, tuple[float, float]]:
    """x ranges (m) of a beach tank's regions: R1 (from the inflow open boundary, x = 0, to its fluid-side
    edge), the flat bottom between R1 and the toe, the slope below the still-water shoreline, and the slope
    above it (swash). A closed still-water slope tank has no relaxation region."""
    lay = layout(spec)
    xs = shoreline_x(spec)
    return {"relaxation": (0.0, lay.fluid_x0), "flat": (lay.fluid_x0, lay.toe_x), "slope_wet": (lay.toe_x, xs),
            "slope_dry": (xs, math.inf)}


def mass_by_region(spec: CaseSpec, x, m, kind, rho0: float = 1000.0) -> dict[str, dict]:
    """The fluid particles' mass (kg per metre of tank width) in each of REGIONS (region_edges), and the
    same as a water level: mass / (rho0 * the region's length), in m (the dry slope: its area, m^2).
    Open buffer particles (x < 0) and wall ghosts are not counted."""
    x = np.asarray(x, dtype=np.float64)
    m = np.asarray(m, dtype=np.float64)
    fluid = np.asarray(kind) == FLUID
    out = {}
    for name, (a, b) in region_edges(spec).items():
        sel = fluid & (x >= a) & (x < b)
        mass = float(m[sel].sum())
        r = {"x_m": [a, b if math.isfinite(b) else None], "mass_kg_per_m": mass}
        if not math.isfinite(b):
            r["water_area_m2"] = mass / rho0
        else:  # a region of no length (a closed tank's R1) has no level
            r["water_m"] = mass / rho0 / (b - a) if b > a else None
        out[name] = r
    return out


def mass_change_by_region(now: dict, start: dict) -> dict[str, dict]:
    """mass_by_region now against the same at t = 0: where a tank's mass change sits, in kg/m and as the
    rise of the mean level over each region (the dry slope: the area of water on it, m^2)."""
    out = {}
    for name in REGIONS:
        a, b = now[name], start[name]
        d = {"mass_change_kg_per_m": a["mass_kg_per_m"] - b["mass_kg_per_m"]}
        for key, change in (("water_m", "level_change_m"), ("water_area_m2", "area_change_m2")):
            if key in a:
                d[change] = None if a[key] is None or b[key] is None else a[key] - b[key]
        out[name] = d
    return out


def steady_start(spec: CaseSpec, x: float) -> float:
    """Time (s) after which the wave at x is fully ramped up: ramp + travel + one period."""
    T = spec.wave.period
    return spec.wave.ramp_periods * T + travel_time(spec, x) + T


def reflected_arrival(spec: CaseSpec, x: float) -> float:
    """Time (s) after which the wave the slope reflects is fully ramped up at x (seaward of the
    shoreline): ramp + travel from the open boundary (x = 0, as validation.analysis.analysis_window
    counts it) to the still-water shoreline and back to x + one period."""
    T = spec.wave.period
    xs = shoreline_x(spec)
    there = travel_time(spec, xs, x_from=0.0)
    back = there - travel_time(spec, x, x_from=0.0)
    return spec.wave.ramp_periods * T + there + back + T


def travel_phase(spec: CaseSpec, x0: float, x1: float) -> float:
    """The integral of k dx (rad) from x0 to x1 over the tank's depth, k from linear dispersion at the
    local depth (the WKB phase of a slowly shoaling wave); where the water is shallower than 2 dx0 the
    shallow-water k of that depth is used, as travel_time does."""
    if x1 == x0:
        return 0.0
    T = spec.wave.period
    return _along_depth(spec, x0, x1, lambda d: wavenumber(T, d), lambda d: 2 * math.pi / T / math.sqrt(G * d))


def incident_keys(spec: CaseSpec, times, eta, wave_height_g1: float | None) -> dict:
    """The incident and reflected waves on the flat (the reflection pair kr_a, kr_b), and G1 read
    against them: a gauge on the slope records the incident wave and the one the slope reflects
    together, while linear shoaling predicts the incident wave alone.

    incident_height_m (2 |Z_I| at kr_a, first harmonic) and its ratio to the case's H; reflection_factor_G1,
    |Z_I + Z_R| / |Z_I| carried to G1 by the WKB phase (metrics.standing_wave_factor: how much the
    partial standing wave raises or lowers G1's first harmonic); wave_height_G1_incident_m, G1's measured
    height over that factor, an estimate of the incident wave's height there."""
    from validation.analysis import reflection_pair  # validation.analysis imports this module

    pair = reflection_pair(spec, times)  # the pair and window of `reflection_coefficient`
    if pair == "no_pair":
        return {"incident_height_m": None, "incident_height_m_reason": "no reflection gauge pair (kr_a, kr_b)"}
    if pair == "short":
        return {"incident_height_m": None,
                "incident_height_m_reason": "no two periods after the reflected wave is back at kr_a"}
    T, win = spec.wave.period, pair.window
    z_i, z_r = metrics.wave_components(times, [eta[:, pair.ia], eta[:, pair.ib]], [pair.xa, pair.xb], pair.k, T,
                                       window=win)
    out = {"incident_height_m": 2 * abs(z_i), "incident_height_ratio": 2 * abs(z_i) / spec.wave.height,
           "reflected_height_m": 2 * abs(z_r), "incident_window_s": list(win)}
    gi = _gauge_index(spec, "G1", 0)
    if gi is not None and abs(z_i) > 0:
        fac = metrics.standing_wave_factor(z_i, z_r, travel_phase(spec, pair.xa, spec.gauges[gi].x))
        out["reflection_factor_G1"] = fac
        if wave_height_g1 is not None:
            out["wave_height_G1_incident_m"] = wave_height_g1 / fac
    return out


# ------------------------------------------------------------------- run-up

DESPIKE_SAMPLES = 5
"""Run-up samples in the running median (0.1 s at the 1/50 s sampling of workflows.beach_observers)."""


def despike(r, k: int = DESPIKE_SAMPLES) -> np.ndarray:
    """The running median of k samples (k odd; NaN ignored, fewer samples at the ends).

    A run-up front reading that stands alone -- a lone pair of particles skidding up the frictionless
    slope for one sample, 2 m above the swash (paper-beach, 0.02 m, t = 29.14 s) -- is not the swash's
    edge: at the swash's highest point the front stands still, so a median over 0.1 s keeps it."""
    r = np.asarray(r, dtype=np.float64)
    if k < 1 or k % 2 == 0:
        raise ValueError(f"despike: k must be a positive odd number, got {k}")
    if r.size == 0 or k == 1:
        return r.copy()
    half = k // 2
    padded = np.concatenate([np.full(half, np.nan), r, np.full(half, np.nan)])
    windows = np.lib.stride_tricks.sliding_window_view(padded, k)
    out = np.full(r.size, np.nan)
    ok = np.isfinite(windows).any(axis=1)
    with np.errstate(all="ignore"):
        out[ok] = np.nanmedian(windows[ok], axis=1)
    return out


def runup_statistics(t, runup, period: float, window: tuple[float, float]) -> dict:
    """Per-period maxima of a run-up series over the whole periods of a window.

    Periods are counted back from the window's end: [t1 - k T, t1 - (k-1) T]
    for k = 1, 2, ... while the period starts at or after t0. A window
    shorter than one period gives a single "period", the window itself.
    Returns dict(mean, max, maxima (list), n_periods, window); mean/max None
    when the window holds no finite sample.
    """
    t = np.asarray(t, dtype=np.float64)
    r = np.asarray(runup, dtype=np.float64)
    t0, t1 = float(window[0]), min(float(window[1]), float(t[-1]) if t.size else float(window[1]))
    if not t1 > t0:
        return {"mean": None, "max": None, "maxima": [], "n_periods": 0, "window": None}
    edges = []
    k = 1
    while t1 - k * period >= t0 - 1e-9:
        edges.append((t1 - k * period, t1 - (k - 1) * period))
        k += 1
    if not edges and t1 > t0:
        edges = [(t0, t1)]
    maxima = []
    for a, b in reversed(edges):
        sel = (t >= a - 1e-9) & (t <= b + 1e-9) & np.isfinite(r)
        if sel.any():
            maxima.append(float(r[sel].max()))
    out = {"mean": None, "max": None, "maxima": maxima, "n_periods": len(maxima), "window": [t0, t1]}
    if maxima:
        out["mean"] = float(np.mean(maxima))
        out["max"] = float(np.max(maxima))
    return out


def hunt_reference(spec: CaseSpec) -> dict:
    """Hunt's run-up for the case's wave: with H0 = H / K_s (primary) and with the toe height H."""
    w = spec.wave
    slope = layout(spec).slope
    deep = metrics.hunt_runup(w.height, w.period, slope, depth=spec.water_depth)
    toe = metrics.hunt_runup(w.height, w.period, slope)
    return {"runup_hunt_m": deep["runup_m"], "iribarren_h0": deep["xi"], "h0_m": deep["h0"],
            "l0_m": deep["l0"], "runup_hunt_toe_m": toe["runup_m"], "iribarren_toe": toe["xi"]}


# ------------------------------------------------------------ pressure noise

def noise_band(spec: CaseSpec) -> tuple[float, float]:
    """x range (m) of the pressure-noise band: one wavelength wide.

    Centred on R1's fluid-side edge when there is an R1; [0, L] for an open
    inflow without R1; for a closed still-water slope tank (the floor) centred
    half-way between the left wall and the toe, kept 3 h off the wall.
    L is the case's linear wavelength at the toe depth (a still-water spec
    uses its `wave.period`, so a companion can carry the beach's wave).
    """
    lay = layout(spec)
    L = lay.wavelength or wavelength(spec.wave.period, spec.water_depth)
    if lay.relaxation_length > 0:
        c = lay.fluid_x0
        lo, hi = c - L / 2, c + L / 2
    elif lay.inflow_open:
        lo, hi = 0.0, L
    else:
        x_end = lay.toe_x if lay.toe_x is not None else lay.length
        c = 0.5 * x_end
        lo, hi = c - L / 2, c + L / 2
    margin = 3 * spec.resolution.h_over_dx * spec.resolution.dx if lay.wall_left else 0.0
    return (max(lo, lay.x_min + margin, 0.0), min(hi, lay.length))


def _local_surface(x, z, x_lo, x_hi, dx0):
    """eta_local at each particle: its column's highest particle + dx0/2, 3-column running mean."""
    nb = max(int(math.ceil((x_hi - x_lo) / dx0)), 1)
    idx = np.clip(((x - x_lo) / dx0).astype(np.int64), 0, nb - 1)
    top = np.full(nb, -np.inf)
    np.maximum.at(top, idx, z)
    good = np.isfinite(top)
    if not good.any():
        return np.full(x.size, np.nan)
    centres = np.arange(nb)
    top = np.interp(centres, centres[good], top[good])
    padded = np.concatenate([top[:1], top, top[-1:]])
    smooth = (padded[:-2] + padded[1:-1] + padded[2:]) / 3.0
    return smooth[idx] + 0.5 * dx0


def _high_pass(x, z, r, dx0):
    """r minus its mean over the 3 x 3 cells (of size dx0) around each particle."""
    ix = ((x - x.min()) / dx0).astype(np.int64) + 1
    iz = ((z - z.min()) / dx0).astype(np.int64) + 1
    shape = (ix.max() + 2, iz.max() + 2)
    s = np.zeros(shape)
    c = np.zeros(shape)
    np.add.at(s, (ix, iz), r)
    np.add.at(c, (ix, iz), 1.0)
    bs = np.zeros((shape[0] - 2, shape[1] - 2))
    bc = np.zeros_like(bs)
    for a in range(3):
        for b in range(3):
            bs += s[a: a + bs.shape[0], b: b + bs.shape[1]]
            bc += c[a: a + bs.shape[0], b: b + bs.shape[1]]
    return r - bs[ix - 1, iz - 1] / bc[ix - 1, iz - 1]


def pressure_noise(snap: Snapshot, band: tuple[float, float], dx0: float, height: float,
                   rho0: float = RHO0, g: float = G, spec: CaseSpec | None = None) -> dict:
    """The pressure-noise statistics of one snapshot over the fluid particles in the band.

    std, std_hf (after the local 3 x 3-cell mean is removed) and mean of
    P - rho0 g (eta_local - z), each divided by rho0 g height; n particles.
    With a wave spec, std_linear is the same std for the linear incident wave
    evaluated at the same particles (what a noise-free Airy field gives).
    """
    x_lo, x_hi = band
    sel = (snap.kind == FLUID) & (snap.x >= x_lo) & (snap.x <= x_hi)
    x = snap.x[sel].astype(np.float64)
    z = snap.z[sel].astype(np.float64)
    p = snap.p[sel].astype(np.float64)
    out = {"t": snap.t, "n": int(x.size), "std": None, "std_hf": None, "mean": None, "std_linear": None}
    if x.size < 10:
        return out
    scale = rho0 * g * height
    r = p - rho0 * g * (_local_surface(x, z, x_lo, x_hi, dx0) - z)
    out["std"] = float(np.std(r) / scale)
    out["mean"] = float(np.mean(r) / scale)
    out["std_hf"] = float(np.std(_high_pass(x, z, r, dx0)) / scale)
    if spec is not None and spec.scene != "still_water":
        w, d = spec.wave, spec.water_depth
        k = wavenumber(w.period, d)
        eta_th = eta_array(x, snap.t, w.height, w.period, d, k, 1, w.ramp_periods * w.period)
        below = z < 0.0
        kp = np.cosh(k * (np.minimum(z, 0.0) + d)) / math.cosh(k * d)
        r_th = np.where(below, rho0 * g * eta_th * (kp - 1.0), 0.0)
        out["std_linear"] = float(np.std(r_th) / scale)
    return out


def _rms(values) -> float | None:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return float(math.sqrt(np.mean(np.square(v)))) if v else None


def noise_summary(samples: list[dict]) -> dict:
    """RMS over the instants of each pressure-noise statistic."""
    return {
        "boundary_pressure_noise": _rms(s["std"] for s in samples),
        "boundary_pressure_noise_hf": _rms(s["std_hf"] for s in samples),
        "boundary_pressure_noise_linear": _rms(s["std_linear"] for s in samples),
        "boundary_pressure_noise_mean": (float(np.mean([s["mean"] for s in samples if s["mean"] is not None]))
                                         if any(s["mean"] is not None for s in samples) else None),
        "boundary_pressure_noise_instants": [s["t"] for s in samples],
    }


def noise_times(spec: CaseSpec) -> list[float]:
    """Instants for the pressure-noise samples: every T/4 over the last two periods
    (still water: every 0.25 s over the last second)."""
    D = spec.duration
    if spec.scene == "still_water":
        step, span = 0.25, min(1.0, 0.5 * D)
    else:
        step, span = spec.wave.period / 4, min(2 * spec.wave.period, 0.5 * D)
    n = max(int(round(span / step)), 1)
    return [D - span + (i + 1) * span / n for i in range(n)]


# numerics fields resolved by scene that are not the walls' model: a beach's values do not fit a closed tank
TANK_NOT_WALLS = tuple(k for k in scene_defaults("beach", "open_relaxation") if k not in BEACH_WALLS)


def still_water_companion(spec: CaseSpec, duration: float | None = None) -> CaseSpec:
    """The floor's case: a closed still-water tank with the beach's depth, slope, dx, numerics and
    toe position (the wall stands where the open boundary was), carrying the beach's wave only for
    the noise band's width and the scale rho0 g H. Default duration: four wave periods.

    The beach's spec holds its wall model as resolved by scene (no-slip slope, no-penetration rule, ghosts at
    rest in continuity, dry-ghost taper), so the still-water scene runs it; the fields that concern the open
    boundary and the guard's allowance go back to null and resolve for the closed tank."""
    lay = layout(spec)
    data = spec.model_dump(mode="json")
    data["numerics"].update({k: None for k in TANK_NOT_WALLS})
    data.update({
        "name": f"{spec.name}-still"[:64],
        "scene": "still_water",
        "boundary": "open_relaxation",
        "beach": {"slope": lay.slope, "toe_distance": lay.toe_x},
        "tank": {"length": lay.length, "relaxation_length": None},
        "duration": duration if duration is not None else 4 * spec.wave.period,
        "gauges": [{"name": "flat", "x": round(0.5 * lay.toe_x, 6)}],
        "probes": [],
        "analysis": {"window": None},
    })
    return CaseSpec.model_validate(data)


# ------------------------------------------------------------------ metrics

def _gauge_index(spec: CaseSpec, name: str, fallback: int) -> int | None:
    names = [g.name for g in spec.gauges]
    if name in names:
        return names.index(name)
    lay = layout(spec)
    on_slope = [i for i, g in enumerate(spec.gauges) if lay.toe_x is not None and g.x > lay.toe_x
                and g.name not in ("kr_a", "kr_b")]
    return on_slope[fallback] if len(on_slope) > fallback else None


def runup_keys(spec: CaseSpec, arr: dict) -> dict:
    """The run-up keys of summary.json from a run-up record's arrays (BeachRecord.arrays(), or runup.csv
    read by read_runup_csv): runup_m and runup_max_m (despiked), runup_raw_m, the particle estimate,
    the periods and window, how close fluid came to the slope, and Hunt's run-up with the ratios."""
    lay = layout(spec)
    wave = spec.scene != "still_water" and lay.toe_x is not None
    T = spec.wave.period
    out: dict = {}
    t_end = float(arr["runup_t"][-1]) if arr["runup_t"].size else 0.0
    out["runup_method"] = ("kernel-sum front on the line 0.5 dx0 above the slope (level 0.5 of the "
                           "wall-truncated full fraction), running median of "
                           f"{DESPIKE_SAMPLES} samples; per-period maxima, mean and max "
                           "(runup_raw_m: without the median)")
    if arr["runup_t"].size:
        if wave:
            win = (steady_start(spec, shoreline_x(spec)), t_end)
        else:
            win = (min(1.0, 0.5 * t_end), t_end)
        st = runup_statistics(arr["runup_t"], despike(arr["runup_z"]), T, win)
        sp = runup_statistics(arr["runup_t"], despike(arr["runup_particle_z"]), T, win)
        raw = runup_statistics(arr["runup_t"], arr["runup_z"], T, win)
        out["runup_m"], out["runup_max_m"] = st["mean"], st["max"]
        out["runup_raw_m"], out["runup_raw_max_m"] = raw["mean"], raw["max"]
        out["runup_particle_m"], out["runup_particle_max_m"] = sp["mean"], sp["max"]
        zc = arr.get("runup_connected_z")
        if zc is not None and np.isfinite(zc).any():
            sc = runup_statistics(arr["runup_t"], despike(zc), T, win)
            out["runup_connected_m"], out["runup_connected_max_m"] = sc["mean"], sc["max"]
            out["runup_connected_maxima_m"] = sc["maxima"]
        out["runup_periods"] = st["n_periods"]
        out["runup_window_s"] = st["window"]
        out["runup_maxima_m"] = st["maxima"]
        if st["window"] is None:
            out["runup_m_reason"] = (f"the run ended (t = {t_end:.2f} s) before the steady window "
                                     f"starts at {win[0]:.2f} s (ramp + travel to the shoreline + T)")
        elif st["mean"] is None:
            out["runup_m_reason"] = "no wet point found on the slope in the window"
        mnd = arr["min_normal_distance"]
        out["slope_min_normal_distance_m"] = float(np.nanmin(mnd)) if np.isfinite(mnd).any() else None
        out["slope_particles_behind"] = int(np.max(arr["n_below"]))
    else:
        out["runup_m_reason"] = "no run-up samples"
    if wave:
        ref = hunt_reference(spec)
        out.update(ref)
        out["runup_hunt_basis"] = "H0 = H / K_s (deep water, linear shoaling from the toe depth)"
        if out.get("runup_m") is not None:
            out["runup_ratio"] = out["runup_m"] / ref["runup_hunt_m"]
            out["runup_ratio_toe"] = out["runup_m"] / ref["runup_hunt_toe_m"]
        if out.get("runup_connected_m") is not None:
            out["runup_connected_ratio"] = out["runup_connected_m"] / ref["runup_hunt_m"]
    return out


RUNUP_CSV_COLUMNS = {"runup_t": "t_s", "runup_z": "runup_m", "runup_x": "runup_x_m",
                     "runup_particle_z": "runup_particle_m", "runup_particle_x": "runup_particle_x_m",
                     "runup_connected_z": "runup_connected_m", "runup_connected_x": "runup_connected_x_m",
                     "min_normal_distance": "min_normal_distance_m", "n_below": "particles_behind_slope"}
"""runup.csv's column for each of BeachRecord.SERIES (workflows.beach_observers.write_runup_csv)."""


def read_runup_csv(path) -> dict:
    """runup.csv (workflows.beach_observers.write_runup_csv) as the arrays of BeachRecord.arrays()."""
    a = np.genfromtxt(path, delimiter=",", names=True, ndmin=1)
    return {k: np.asarray(a[c], dtype=np.float64) for k, c in RUNUP_CSV_COLUMNS.items()
            if c in a.dtype.names or k not in BeachRecord.ADDED}


def beach_metrics(spec: CaseSpec, sim_or_holder, times, eta, floor: float | None = None) -> dict:
    """The beach keys of summary.json (BEACH_KEYS and their companions).

    sim_or_holder: a BeachRecord, or a Simulation that attach_beach_observers
    gave one (``sim.beach_record``). times (s) and eta (time, gauge) (m) are
    the gauge series of the run. floor: the still-water figure of
    `boundary_pressure_noise` (a companion run), reported beside it.
    """
    rec = sim_or_holder if isinstance(sim_or_holder, BeachRecord) else getattr(sim_or_holder, "beach_record", None)
    out: dict = {k: None for k in BEACH_KEYS}
    if rec is None:
        out["runup_m_reason"] = "no beach observers were attached"
        return out
    times = np.asarray(times, dtype=np.float64)
    eta = np.asarray(eta, dtype=np.float64)
    eta = eta.reshape(times.size, -1) if times.size else np.zeros((0, len(spec.gauges)))
    lay = layout(spec)
    wave = spec.scene != "still_water" and lay.toe_x is not None
    T = spec.wave.period
    out.update(runup_keys(spec, rec.arrays()))
    if wave:
        # gauges on the slope
        for label, fb in (("G1", 0), ("G2", 1)):
            gi = _gauge_index(spec, label, fb)
            if gi is None or times.size == 0:
                out[f"wave_height_{label}_m_reason"] = f"no gauge {label}"
                continue
            xg = spec.gauges[gi].x
            win = (steady_start(spec, xg), float(times[-1]))
            if win[1] - win[0] >= 2 * T:
                hgt = metrics.wave_height(times, eta[:, gi], window=win)
                out[f"wave_height_{label}_m"] = None if not math.isfinite(hgt) else hgt
                out[f"wave_height_{label}_window_s"] = list(win)
                # the mean level over the window's whole periods, counted back from its end (the wave's
                # set-down is in it)
                t0 = win[1] - math.floor((win[1] - win[0]) / T + 1e-9) * T
                sel = (times >= t0) & (times < win[1])
                out[f"mean_level_{label}_m"] = float(np.nanmean(eta[sel, gi]))
            else:
                out[f"wave_height_{label}_m_reason"] = "steady window shorter than two periods"
            d_g = lay.depth_at(xg)
            out[f"depth_{label}_m"] = d_g
            if d_g > 0:
                out[f"shoaling_{label}_m"] = metrics.linear_shoaling_height(spec.wave.height, T,
                                                                            spec.water_depth, d_g)
            if out.get(f"wave_height_{label}_m") is not None and out.get(f"shoaling_{label}_m"):
                out[f"wave_height_{label}_ratio"] = out[f"wave_height_{label}_m"] / out[f"shoaling_{label}_m"]
            if out.get(f"wave_height_{label}_m") is not None and d_g > 0:
                # radiation-stress set-down of the measured wave at the gauge's depth, to read the mean
                # level against (water_level_drift_m counts it as drift)
                out[f"setdown_{label}_m"] = metrics.wave_setdown(out[f"wave_height_{label}_m"], T, d_g)
        out.update(incident_keys(spec, times, eta, out.get("wave_height_G1_m")))
        if out.get("wave_height_G1_incident_m") is not None and out.get("shoaling_G1_m"):
            out["wave_height_G1_incident_ratio"] = out["wave_height_G1_incident_m"] / out["shoaling_G1_m"]
        # the level at the slope gauges less the set-down their measured wave explains: what of
        # water_level_drift_m is not the wave's physics (paper-beach at 0.02 m: G2's mean level -11.6 mm
        # against a set-down of -11.7 mm)
        net = [out[f"mean_level_{g}_m"] - out[f"setdown_{g}_m"] for g in ("G1", "G2")
               if out.get(f"mean_level_{g}_m") is not None and out.get(f"setdown_{g}_m") is not None]
        if net:
            out["water_level_drift_net_m"] = float(np.mean(net))
    else:
        for k in ("runup_hunt_m", "runup_ratio", "wave_height_G1_m", "wave_height_G2_m", "shoaling_G1_m"):
            out[f"{k}_reason"] = "no wave (still water)" if lay.toe_x is not None else "no slope in this scene"
    if rec.noise:
        out.update(noise_summary(rec.noise))
        out["boundary_pressure_noise_band_m"] = list(rec.band) if rec.band else None
    else:
        out["boundary_pressure_noise_reason"] = "no pressure-noise samples (run shorter than the sampling instants?)"
    out["boundary_pressure_noise_floor"] = floor
    if floor and out["boundary_pressure_noise"] is not None:
        out["boundary_pressure_noise_over_floor"] = out["boundary_pressure_noise"] / floor
    return out
