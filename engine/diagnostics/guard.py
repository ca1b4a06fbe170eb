"""The divergence guard: cheap per-step checks that stop a run with a reason code."""

import math

import numpy as np
from numba import njit, prange

from engine.kernels.forces import FLUID

REASONS = {
    "nan": "a field became NaN or infinite",
    "density_out_of_band": "fluid density left the band [0.8, 1.2] rho0",
    "escaped_domain": "particles left the computational domain",
    "wall_penetration": "fluid particles crossed a wall",
    "dt_bound": "the fixed time step broke the stability bound (fast flow)",
    "particle_count_runaway": "the particle count at an open boundary ran away",
    "water_level_drift": "the mean water level drifted past its bound",
    "energy_growth": "kinetic energy grew without a source",
}


@njit(parallel=True, cache=True)
def field_extremes(first, n, kind, u, w, rho, ax, az):
    """(max |u|, max |a|, min rho, max rho, any non-finite) over fluid particles."""
    umax = 0.0
    amax = 0.0
    rmin = 1e300
    rmax = -1e300
    bad = 0
    for i in prange(first, n):
        if kind[i] != FLUID:
            continue
        s2 = u[i] * u[i] + w[i] * w[i]
        a2 = ax[i] * ax[i] + az[i] * az[i]
        if not (math.isfinite(s2) and math.isfinite(a2) and math.isfinite(rho[i])):
            bad += 1
            continue
        umax = max(umax, s2)
        amax = max(amax, a2)
        rmin = min(rmin, rho[i])
        rmax = max(rmax, rho[i])
    return math.sqrt(umax), math.sqrt(amax), rmin, rmax, bad


DENSITY_BAND = (0.8, 1.2)  # rho/rho0: outside it for longer than numerics.density_excursion_acoustic h/c0 stops a run
DENSITY_HARD_BAND = (0.7, 1.3)  # rho/rho0: outside it stops a run at once
MAX_EXCURSIONS_KEPT = 100  # density excursions listed in the report (all are counted)


# ------------------------------------------------------------- slow checks
# Bounds of the checks made on the samples (every gauge sample, see PhysicsGuard).
LEVEL_DRIFT_OVER_H = 0.5  # waves: the period-mean level may drift by at most 0.5 H
LEVEL_DRIFT_OVER_D = 0.1  # still water: by at most 0.1 d
ENERGY_OVER_INCIDENT = 3.0  # waves: KE over the fluid zone <= 3 x the incident wave energy rho g H^2/8 per m
SETTLING_S = 1.0  # still water: the first second is the lattice settling to hydrostatic
ENERGY_OVER_SETTLING = 4.0  # still water: afterwards KE <= 4 x the peak of the settling ...
# ... and never flagged below 1e-4 x the water's potential energy rho g d^2 L/2: that is an rms speed of 1 % of
# sqrt(g d), the still-water acceptance bound on the largest speed (tests/test_still_water.py)
ENERGY_FLOOR_OVER_PE = 1e-4


class PhysicsGuard:
    """Checks on the samples that the per-step guard cannot make: the mean water level and the kinetic energy.

    `check(sim)` is called after every gauge sample and returns (reason code, detail) when a bound is broken,
    else None (the simulation raises `Diverged`). Its running quantities travel in checkpoints
    (`state_dict` / `load_state`).

    - water_level_drift: the mean level over the tank [0, length] is the fluid volume sum(m/rho) there over the
      free-surface width (the tank length, or up to the shoreline on a slope). Its mean over the last wave period
      (1 s in still water) may differ from its value at t = 0 by at most 0.5 H (0.1 d in still water). It catches
      a leaking or flooding open boundary and a drifting density (volume) as well as lost particles.
    - energy_growth: the kinetic energy sum(m |u|^2)/2 over the fluid zone. With waves it may reach at most
      3 x the incident wave's energy rho g H^2/8 per metre times the zone length (linear theory puts half that
      energy in KE: the bound is six times the expected). In still water nothing drives the flow after the
      lattice settles: past the first second KE may not exceed 4 x the peak of that settling (or a floor of
      1e-4 of the water's potential energy rho g d^2 L/2, an rms speed of 1 % of sqrt(g d), whichever is
      larger). During the settling there is no reference: a blow-up then is left to the per-step checks
      (density band, NaN, walls), which catch it within a few steps.
    """

    def __init__(self, sim):
        spec = sim.spec
        lay = sim.scene.layout
        d = spec.water_depth
        self.rho0 = sim.rho0
        self.wave = spec.scene != "still_water"
        self.tank_x = (0.0, lay.length)
        self.zone_x = (lay.fluid_x0, lay.fluid_x1)
        shoreline = lay.toe_x + d / lay.slope if lay.toe_x is not None else lay.length
        self.surface_width = max(min(shoreline, lay.length), 1e-12)
        g = sim.gravity
        if self.wave:
            H = spec.wave.height
            self.window_s = spec.wave.period
            self.level_bound = LEVEL_DRIFT_OVER_H * H
            zone = max(self.zone_x[1] - self.zone_x[0], 0.0)
            self.energy_bound = ENERGY_OVER_INCIDENT * self.rho0 * g * H * H / 8.0 * zone
        else:
            self.window_s = 1.0
            self.level_bound = LEVEL_DRIFT_OVER_D * d
        self.energy_floor = ENERGY_FLOOR_OVER_PE * 0.5 * self.rho0 * g * d * d * lay.length
        if not self.wave:
            self.energy_bound = math.inf  # set once the settling is over
        self.volume0 = math.nan
        self.settle_peak = 0.0
        self._vol: list[float] = []  # volumes over the current averaging window
        self._tvol: list[float] = []
        self.level_drift = 0.0  # the latest window-mean drift (m)
        self.kinetic_energy = 0.0  # the latest KE over the fluid zone (J/m)

    # ------------------------------------------------------------ measures
    def measure(self, sim) -> tuple[float, float]:
        """(fluid volume in the tank per m of width, KE over the fluid zone per m of width)."""
        P = sim.P
        s = slice(P.ng, P.n)
        x, kind, m = P.x[s], P.kind[s], P.m[s]
        fluid = kind == FLUID
        in_tank = fluid & (x >= self.tank_x[0]) & (x <= self.tank_x[1])
        volume = float((m[in_tank] / P.rho[s][in_tank]).sum())
        in_zone = fluid & (x >= self.zone_x[0]) & (x <= self.zone_x[1])
        u, w = P.u[s][in_zone], P.w[s][in_zone]
        ke = float(0.5 * (m[in_zone] * (u * u + w * w)).sum())
        return volume, ke

    def check(self, sim) -> tuple[str, str] | None:
        t = sim.t
        volume, ke = self.measure(sim)
        self.kinetic_energy = ke
        if not (math.isfinite(volume) and math.isfinite(ke)):
            return None  # the per-step guard reports non-finite fields
        if math.isnan(self.volume0):
            self.volume0 = volume
        self._vol.append(volume)
        self._tvol.append(t)
        while self._tvol and self._tvol[0] < t - self.window_s - 1e-9:
            self._vol.pop(0)
            self._tvol.pop(0)
        if t >= self.window_s - 1e-9:
            self.level_drift = (sum(self._vol) / len(self._vol) - self.volume0) / self.surface_width
            if abs(self.level_drift) > self.level_bound:
                what = f"{LEVEL_DRIFT_OVER_H:g} H" if self.wave else f"{LEVEL_DRIFT_OVER_D:g} d"
                return ("water_level_drift",
                        f"mean level over the last {self.window_s:g} s moved {self.level_drift:+.4f} m "
                        f"(bound {what} = {self.level_bound:.4f} m)")
        if not self.wave:
            if t <= SETTLING_S + 1e-9:
                self.settle_peak = max(self.settle_peak, ke)
                return None
            self.energy_bound = max(ENERGY_OVER_SETTLING * self.settle_peak, self.energy_floor)
        if ke > self.energy_bound:
            if self.wave:
                ref = f"{ENERGY_OVER_INCIDENT:g} x the incident wave energy"
            else:
                ref = f"max({ENERGY_OVER_SETTLING:g} x the settling peak {self.settle_peak:.3g} J/m, floor)"
            return ("energy_growth", f"kinetic energy {ke:.4g} J/m over the fluid zone > {ref} = {self.energy_bound:.4g} J/m")
        return None

    # ---------------------------------------------------------- checkpoints
    def state_dict(self) -> dict:
        return {"volume0": self.volume0, "settle_peak": self.settle_peak, "energy_bound": self.energy_bound,
                "level_drift": self.level_drift, "kinetic_energy": self.kinetic_energy,
                "window_volume": np.array(self._vol, dtype=np.float64),
                "window_t": np.array(self._tvol, dtype=np.float64)}

    def load_state(self, state: dict) -> None:
        self.volume0 = float(state["volume0"])
        self.settle_peak = float(state["settle_peak"])
        self.energy_bound = float(state["energy_bound"])
        self.level_drift = float(state["level_drift"])
        self.kinetic_energy = float(state["kinetic_energy"])
        self._vol = [float(v) for v in np.asarray(state["window_volume"])]
        self._tvol = [float(v) for v in np.asarray(state["window_t"])]
