"""Relaxation zones: blend the horizontal velocity of fluid particles towards a target.

u = a_r u_sph + (1 - a_r) u_target,  a_r(chi) = 1 - (exp(chi^beta) - 1)/(e - 1),
chi = |x - x_r| / L_r with x_r the zone's fluid-side edge (a_r = 1 there, 0 at the open zone).
"""

import math

import numpy as np
from numba import njit, prange

from engine.kernels.forces import FLUID
from engine.waves.theory import front_ramp, wave_u_at, wave_u_factors

_E1 = math.e - 1.0


@njit(cache=True)
def blend_factor(chi, beta):
    if chi <= 0.0:
        return 1.0
    if chi >= 1.0:
        return 0.0
    # the method's beta = 3.5: chi^3.5 = chi^3 sqrt(chi), without a call to pow
    s = chi * chi * chi * math.sqrt(chi) if beta == 3.5 else chi**beta
    return 1.0 - (math.exp(s) - 1.0) / _E1


@njit(cache=True)
def zone_members(first, n, kind, x, x_edge, length, direction, out):
    """Indices of the fluid particles with 0 < chi <= 1 into out (increasing order); returns the count."""
    cnt = 0
    for i in range(first, n):
        if kind[i] != FLUID:
            continue
        chi = direction * (x_edge - x[i]) / length
        if chi <= 0.0 or chi > 1.0:
            continue
        out[cnt] = i
        cnt += 1
    return cnt


@njit(parallel=True, cache=True)
def _relax_members(idx, x, z, u, t, x_edge, length, direction, wave_target,
                   height, period, depth, k, order, t_ramp, coeffs, beta, wall_taper, power, u_offset=0.0,
                   front_x0=0.0, front_inv_c=0.0):
    r, den1, qd = wave_u_factors(t, depth, k, order, t_ramp)  # once for the zone
    for q in prange(idx.shape[0]):
        i = idx[q]
        chi = direction * (x_edge - x[i]) / length
        a = blend_factor(chi, beta)
        if power != 1.0:
            a = a**power
        ut = 0.0
        if wave_target:
            ri = r if front_inv_c == 0.0 else front_ramp(x[i], t, t_ramp, front_x0, front_inv_c)
            ut = wave_u_at(x[i], z[i], t, height, period, depth, k, order, coeffs, ri, den1, qd)
            if wall_taper > 0.0:
                ut *= min((1.0 - chi) * length / wall_taper, 1.0)
            ut += u_offset
        u[i] = a * u[i] + (1.0 - a) * ut


@njit(cache=True)
def relax_zone(first, n, kind, x, z, u, t, x_edge, length, direction, wave_target,
               height, period, depth, k, order, t_ramp, coeffs, beta, wall_taper, power=1.0, scratch=None,
               u_offset=0.0, front_x0=0.0, front_inv_c=0.0):
    """Blend u of fluid particles with 0 < chi <= 1, chi = direction * (x_edge - x) / length.

    direction = +1 for R1 (the zone lies at x < x_edge), -1 for R2 (x > x_edge).
    wave_target: 1 blends towards the incident wave, 0 towards still water.
    height .. coeffs: the wave (engine.waves.theory.wave_tuple): a regular wave or an irregular sea.
    wall_taper > 0: a wall stands at the zone's outer end (relaxation_only); the target
    velocity is tapered linearly to zero over that distance from it, or it would drive
    particles through the wall.
    power: the blend weight is a_r^power (power = N dt / T for relaxation_steps_per_period = N).
    scratch: an int64 work array of at least n entries (allocated when None).
    u_offset: a uniform current added to the wave target (the return current of a closed tank).
    front_x0, front_inv_c: the target's ramp is the travelling front's (engine.waves.theory.front_ramp);
    front_inv_c = 0: the plain ramp.

    The zone's particles are gathered first and the blend runs in parallel over them: particles
    are stored in cell order, so a zone is one contiguous stretch of the arrays, and a parallel
    loop over all of them gave one thread the whole zone (no gain from a second thread, measured).
    """
    if scratch is None:
        scratch = np.empty(n, dtype=np.int64)
    cnt = zone_members(first, n, kind, x, x_edge, length, direction, scratch)
    _relax_members(scratch[:cnt], x, z, u, t, x_edge, length, direction, wave_target,
                   height, period, depth, k, order, t_ramp, coeffs, beta, wall_taper, power, u_offset,
                   front_x0, front_inv_c)
