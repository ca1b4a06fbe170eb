"""Open (buffer) zones: interpolation nodes, Orlanski pressure, prescribed velocities.

Each open particle has a node one dx0 inside the relaxation zone along the boundary
normal, at the particle's height. Values and gradients at the node come from
quadratic MLS over the fluid particles (engine.kernels.mls.quadratic_mls2, both
fields at once; it falls back to linear and Shepard near the free surface).
"""

import math

import numpy as np

from numba import njit, prange

from engine.kernels.forces import DEAD, FLUID, OPEN
from engine.kernels.mls import quadratic_mls2
from engine.waves.stokes import ramp
from engine.waves.theory import front_ramp, wave_u_at, wave_u_factors
from engine.waves.theory import wave_pressure_r as p_theory


@njit(cache=True)
def species_by_position(first, n, x, kind, length, width, inflow, outflow, entered, flows):
    """Species changes of method.md section 4 over particles [first, n), in one pass:
    fluid beyond an open boundary (x < 0 with an inflow zone, x > length with an outflow
    zone) becomes open; open inside [0, length] becomes fluid and its index goes to
    entered (in increasing order); open beyond an open zone's outer edge (x < -width,
    x > length + width), or past x = length when there is no outflow zone, is deleted
    (kind DEAD). Returns (number entered, number deleted); entered needs n - first room.
    flows (int64[4]) counts on: fluid -> open at the inflow, open -> fluid on the inflow's half of
    the tank, fluid -> open at the outflow, open -> fluid on the outflow's half."""
    n_in = 0
    n_dead = 0
    for i in range(first, n):
        k = kind[i]
        xi = x[i]
        if k == FLUID and ((inflow and xi < 0.0) or (outflow and xi > length)):
            k = OPEN
            flows[0 if xi < 0.0 else 2] += 1
        if k == OPEN:
            if xi >= 0.0 and xi <= length:
                k = FLUID
                entered[n_in] = i
                n_in += 1
                flows[1 if xi < 0.5 * length else 3] += 1
            elif xi < -width or xi > length + width or (inflow and not outflow and xi > length):
                k = DEAD
                n_dead += 1
        kind[i] = k
    return n_in, n_dead


@njit(cache=True)
def open_top_row(first, n, x, z, kind, x_lo, x_hi, dx, top):
    """The open particles with x_lo <= x <= x_hi: their highest z, and in top (increasing
    index order) those within dx/2 of it. Returns (number in the zone, highest z, number in top)."""
    cnt = 0
    z_top = -math.inf
    for i in range(first, n):
        if kind[i] == OPEN and x[i] >= x_lo and x[i] <= x_hi:
            cnt += 1
            z_top = max(z_top, z[i])
    n_top = 0
    if cnt:
        for i in range(first, n):
            if kind[i] == OPEN and x[i] >= x_lo and x[i] <= x_hi and z[i] > z_top - 0.5 * dx:
                top[n_top] = i
                n_top += 1
    return cnt, z_top, n_top


@njit(cache=True)
def indices_of_kind(first, n, kind, which, out):
    """Indices i in [first, n) with kind[i] == which into out, in increasing order; returns the count."""
    cnt = 0
    for i in range(first, n):
        if kind[i] == which:
            out[cnt] = i
            cnt += 1
    return cnt


@njit(parallel=True, cache=True)
def node_fields(idx, node_x, node_z, nbr, nnb, x, z, rho, m, w, p, h, kernel,
                w_node, p_node, dpdx_node, dpdz_node, order_used):
    """For open particle idx[q] with node (node_x[q], node_z[q]): w, P, dP/dx, dP/dz at the node."""
    for q in prange(idx.shape[0]):
        # one moment matrix for both fields: the order used is the same for w and P
        wv, _, _, pv, gx, gz, o = quadratic_mls2(node_x[q], node_z[q], nbr[q], nnb[q], x, z, rho, m, w, p,
                                                  h, kernel)
        w_node[q] = wv
        p_node[q] = pv
        dpdx_node[q] = gx
        dpdz_node[q] = gz
        order_used[q] = o


@njit(cache=True, inline="always")
def _node_pressure(mode, p_old, dt, c_w, ui, wi, p_n, gx, gz, order_used, rx, rz, rho0, gravity):
    """An open particle's pressure from its node (modes 0, 1, 2 of set_open_particles); (rx, rz) is
    the particle's offset from the node."""
    if mode == 2:
        return p_old + dt * (-(c_w - ui) * gx + wi * gz)
    # Extrapolation trusts only a full quadratic reconstruction's gradient, bounded by what a wave
    # can have (|dP/dx| <= rho0 g, -2 rho0 g <= dP/dz <= 0); near the free surface (fallback orders)
    # the gradient is hydrostatic. A free surface holds no tension: P >= 0 (a negative open-particle
    # pressure drew fluid into the open zone).
    if order_used < 2:
        gx = 0.0
        gz = -rho0 * gravity
    gx = min(max(gx, -rho0 * gravity), rho0 * gravity)
    gz = min(max(gz, -2.0 * rho0 * gravity), 0.0)
    return max(p_n + gx * rx + gz * rz, 0.0)


@njit(cache=True, inline="always")
def _radiated_deviation(p_old, xi, zi, t, dt, c_w, normal, gx_node, xn, zn,
                        height, period, depth, k, order, r_now, r_prev, coeffs, rho0, gravity):
    """Orlanski's radiation condition dP'/dt + C_w dP'/dn = 0 (method.md section 4) on the deviation
    P' = P - P_theory of an open particle's pressure from the incident wave, n the boundary's outward
    normal (normal = -1 at the inflow, +1 at the outflow): what differs from the incident wave leaves
    the tank. dP'/dn is the node's MLS gradient, fitted over fluid, ghosts and open particles so that
    it spans the boundary, less the theory's at the node (a central difference over a tenth of the
    particle's distance to its node). r_now, r_prev: the theory's ramp at t and t - dt."""
    e = 0.05 * abs(xn - xi) if xn != xi else 1e-4
    g_th = (p_theory(xn + e, zn, t, height, period, depth, k, order, r_now, coeffs, rho0, gravity)
            - p_theory(xn - e, zn, t, height, period, depth, k, order, r_now, coeffs, rho0, gravity)) / (2.0 * e)
    dev_old = p_old - p_theory(xi, zi, t - dt, height, period, depth, k, order, r_prev, coeffs, rho0, gravity)
    return dev_old - dt * c_w * normal * (gx_node - g_th)


@njit(parallel=True, cache=True)
def set_open_particles(idx, x, z, u, w, p, rho, w_node, p_node, dpdx_node, dpdz_node, order_used, node_x, node_z,
                       t, dt, c_w, rho0, c0, gravity, pressure_mode,
                       height, period, depth, k, order, t_ramp, coeffs, x_mid=0.0, u_in=0.0, u_out=0.0,
                       z_bottom_row=-math.inf, front_x0=0.0, front_inv_c=0.0):
    """u from theory (a regular wave or an irregular sea: engine.waves.theory.wave_tuple), plus a uniform
    current (u_in at x < x_mid, u_out beyond: the mean-level control of engine.boundary.level_control); w
    from the node; rho from the equation of state; P by
    mode 0: Orlanski's radiation condition (method.md section 4) on the deviation from the incident
            wave, with the boundary's outward normal (_radiated_deviation);
    mode 1: first-order extrapolation from the node, P = P_node + grad P_node . (r - r_node)
            (Tafuni et al. 2018);
    mode 2: Orlanski for a particle that moves with (u, w): dP/dt = -(C_w - u) dP/dx + w dP/dz;
    mode 3: the theory's pressure (engine.waves.theory.wave_pressure) at the particle;
    mode 4: the theory's at the inflow (x < x_mid), mode 1 at the outflow: the default (`theory_inflow`);
            extrapolated at the inflow, a pressure hole grew at the floor corner (one-sided node fits
            there) until the floor ghosts, which mirror into the open zone, no longer held the fluid
            (docs/method.md, "Open-particle pressure at the inflow").
    front_x0, front_inv_c: the outflow's theory (x >= x_mid) ramps with the travelling front
    (engine.waves.theory.front_ramp); the inflow's with the plain ramp.
    """
    inv_c2 = 1.0 / (c0 * c0)
    r, den1, qd = wave_u_factors(t, depth, k, order, t_ramp)
    r_prev = ramp(t - dt, t_ramp)
    for q in prange(idx.shape[0]):
        i = idx[q]
        ri = r
        ri_prev = r_prev
        if front_inv_c != 0.0 and x[i] >= x_mid:
            ri = front_ramp(x[i], t, t_ramp, front_x0, front_inv_c)
            ri_prev = front_ramp(x[i], t - dt, t_ramp, front_x0, front_inv_c)
        ut = wave_u_at(x[i], z[i], t, height, period, depth, k, order, coeffs, ri, den1, qd)
        u[i] = ut + (u_in if x[i] < x_mid else u_out)
        # the theory's pressure needs no node (it is 0 above the theoretical surface)
        theory_p = pressure_mode == 3 or (pressure_mode == 4 and x[i] < x_mid)
        if theory_p or pressure_mode == 0:
            p_target = p_theory(x[i], z[i], t, height, period, depth, k, order, ri, coeffs, rho0, gravity)
        if theory_p:
            p[i] = p_target
        if order_used[q] >= 0:
            w[i] = w_node[q]
            # The floor does not act on open particles (they feel no forces), and the node's one-sided
            # MLS next to it can give a small downward w: at dx0 = 0.01 m an outflow open particle
            # sank 5 mm into the floor and re-entered the tank there (wall_penetration at 6.71 s).
            # Below the bottom row of the lattice an open particle may only rise.
            if z[i] < z_bottom_row and w[i] < 0.0:
                w[i] = 0.0
            if pressure_mode == 0:
                p[i] = p_target + _radiated_deviation(
                    p[i], x[i], z[i], t, dt, c_w, -1.0 if x[i] < x_mid else 1.0, dpdx_node[q], node_x[q],
                    node_z[q], height, period, depth, k, order, ri, ri_prev, coeffs, rho0, gravity)
            elif not theory_p:
                p[i] = _node_pressure(pressure_mode, p[i], dt, c_w, u[i], w[i], p_node[q], dpdx_node[q],
                                      dpdz_node[q], order_used[q], x[i] - node_x[q], z[i] - node_z[q],
                                      rho0, gravity)
        else:
            w[i] = 0.0  # no fluid around the node: the particle is above the water
        rho[i] = rho0 + p[i] * inv_c2


def outer_column_sites(depth, height, dz):
    """Heights (m) of an open zone's outer-column sites: the lattice's rows, dz apart from dz/2 above the
    floor to above the highest crest (the refill uses those below the theoretical surface)."""
    return -depth + (np.arange(int((depth + 2.0 * height) / dz) + 2) + 0.5) * dz


@njit(cache=True)
def free_sites(first, n, x, z, kind, x_site, z_sites, r_block, free):
    """free[j] = True when no live mobile particle lies within r_block of (x_site, z_sites[j]).

    The refill of an open zone's outer column (engine.boundary.tank): z_sites are spaced dx0 apart
    from the bottom, r_block < dx0, so a particle blocks at most the two sites around its height."""
    m = z_sites.shape[0]
    for j in range(m):
        free[j] = True
    if m == 0:
        return
    z0 = z_sites[0]
    dz = z_sites[1] - z_sites[0] if m > 1 else 1.0
    r2 = r_block * r_block
    for i in range(first, n):
        if kind[i] == DEAD:
            continue
        ddx = x[i] - x_site
        if ddx * ddx >= r2:
            continue
        jc = int(math.floor((z[i] - z0) / dz + 0.5))
        for j in range(max(jc - 1, 0), min(jc + 2, m)):
            ddz = z[i] - z_sites[j]
            if ddx * ddx + ddz * ddz < r2:
                free[j] = False
