"""The divergence guard: cheap per-step checks that stop a run with a reason code."""

import math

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
