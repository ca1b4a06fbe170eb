"""Open (buffer) zones: interpolation nodes, Orlanski pressure, prescribed velocities.

Each open particle has a node one dx0 inside the relaxation zone along the boundary
normal, at the particle's height. Values and gradients at the node come from
quadratic MLS over the fluid particles (engine.kernels.mls.quadratic_mls, which
falls back to linear and Shepard near the free surface).
"""

from numba import njit, prange

from engine.kernels.mls import quadratic_mls
from engine.waves.stokes import velocity


@njit(parallel=True, cache=True)
def node_fields(idx, node_x, node_z, nbr, nnb, x, z, rho, m, w, p, h, kernel,
                w_node, p_node, dpdx_node, dpdz_node, order_used):
    """For open particle idx[q] with node (node_x[q], node_z[q]): w, P, dP/dx, dP/dz at the node."""
    for q in prange(idx.shape[0]):
        wv, _, _, o1 = quadratic_mls(node_x[q], node_z[q], nbr[q], nnb[q], x, z, rho, m, w, h, kernel)
        pv, gx, gz, o2 = quadratic_mls(node_x[q], node_z[q], nbr[q], nnb[q], x, z, rho, m, p, h, kernel)
        w_node[q] = wv
        p_node[q] = pv
        dpdx_node[q] = gx
        dpdz_node[q] = gz
        order_used[q] = min(o1, o2)


@njit(parallel=True, cache=True)
def set_open_particles(idx, x, z, u, w, p, rho, w_node, p_node, dpdx_node, dpdz_node, order_used, node_x, node_z,
                       t, dt, c_w, rho0, c0, gravity, pressure_mode,
                       height, period, depth, k, order, t_ramp):
    """u from theory; w from the node; rho from the equation of state; P by
    mode 0: Orlanski's radiation condition as method.md states it, P += -C_w dt dP/dx|node
            (the wave travels in +x at both boundaries: inflow into the tank, outflow out of it);
    mode 1: first-order extrapolation from the node, P = P_node + grad P_node . (r - r_node)
            (Tafuni et al. 2018), the default: it was stable where mode 0 drifted (docs/validation.md);
    mode 2: Orlanski for a particle that moves with (u, w): dP/dt = -(C_w - u) dP/dx + w dP/dz.
    """
    inv_c2 = 1.0 / (c0 * c0)
    for q in prange(idx.shape[0]):
        i = idx[q]
        ut, _ = velocity(x[i], z[i], t, height, period, depth, k, order, t_ramp)
        u[i] = ut
        if order_used[q] >= 0:
            w[i] = w_node[q]
            if pressure_mode == 0:
                p[i] = p[i] - dt * c_w * dpdx_node[q]
            elif pressure_mode == 2:
                p[i] = p[i] + dt * (-(c_w - u[i]) * dpdx_node[q] + w[i] * dpdz_node[q])
            else:
                # Extrapolation trusts only a full quadratic reconstruction's gradient, bounded by
                # what a wave can have (|dP/dx| <= rho0 g, -2 rho0 g <= dP/dz <= 0); near the free
                # surface (fallback orders) the gradient is hydrostatic. A free surface holds no
                # tension: P >= 0 (a negative open-particle pressure drew fluid into the open zone).
                gx = dpdx_node[q]
                gz = dpdz_node[q]
                if order_used[q] < 2:
                    gx = 0.0
                    gz = -rho0 * gravity
                gx = min(max(gx, -rho0 * gravity), rho0 * gravity)
                gz = min(max(gz, -2.0 * rho0 * gravity), 0.0)
                p[i] = max(p_node[q] + gx * (x[i] - node_x[q]) + gz * (z[i] - node_z[q]), 0.0)
        else:
            w[i] = 0.0  # no fluid around the node: the particle is above the water
        rho[i] = rho0 + p[i] * inv_c2
