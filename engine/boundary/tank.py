"""The boundary of a wave scene along x (method.md section 4):

    [inflow open zone | R1 | fluid zone | R2 | outflow open zone]

`open_relaxation` has all five, `open_only` the open zones without relaxation,
`relaxation_only` walls at x = 0 and x = length behind R1 and R2 (R2 relaxes to
still water there: a wall cannot pass a progressive wave). A beach has only the
inflow side. After every step: relaxation blending, species changes by
position, particle creation and deletion, open-particle fields, top layers.
"""

from __future__ import annotations

import math

import numpy as np

from engine.boundary.open_zone import (free_sites, indices_of_kind, node_fields, open_top_row,
                                       outer_column_sites, set_open_particles, species_by_position)
from engine.boundary.flux_balance import FluxBalance
from engine.boundary.level_control import LevelControl
from engine.boundary.relaxation import relax_zone
from engine.kernels.forces import DEAD, FLUID, OPEN, WALL
from engine.neighbors import NeighborList
from engine.waves.stokes import group_velocity, ramp
from engine.waves.theory import front_ramp, volume_flux, wave_eta_r, wave_tuple

BETA = 3.5
REFILL_BLOCK = 0.9  # the refill: a site is free when no particle lies within this many dx0
PRESSURE_MODES = {"orlanski": 0, "extrapolate": 1, "orlanski_lagrangian": 2, "theory": 3,
                  "theory_inflow": 4}


class WaveBoundary:
    def __init__(self, sim):
        self.sim = sim
        spec = sim.spec
        lay = sim.scene.layout
        self.lay = lay
        w = spec.wave
        self.d = spec.water_depth
        # (H, T, d, k, order, t_ramp, coeffs): k is the theory's own (the stream function's is not the linear one)
        self.wave = wave_tuple(w, self.d, sim.gravity)
        self.k = self.wave[3]
        # the wave's mean Stokes transport (m^2/s): g H^2 / (8 c), or a sea's sum over its components; the
        # refill's balance, the return current and the long-wave current ahead of the front carry it
        self.transport = volume_flux(self.wave, sim.gravity)
        self.dx = sim.scene.dx
        # the refill and the top layers follow the scene's lattice, whose vertical spacing fills the depth
        # with whole layers (sz = d / round(d / dx0)): new particles sit and weigh as the lattice's do
        self.sx, self.sz = sim.scene.sx, sim.scene.sz
        self.width = lay.open_width
        self.c_w = math.sqrt(sim.gravity * self.d)
        self.pressure_mode = PRESSURE_MODES[spec.numerics.open_pressure_rule]
        # the particles the nodes fit: the fluid; for Orlanski's condition also the ghosts and the open
        # particles, so that the normal gradient spans the boundary and feels the open particles' own
        # pressure (fitted to the fluid alone it ignored them, and the fluid piling against the open
        # zone fed their pressure back: paper-stokes at 0.04 m diverged at 0.92 s)
        self.node_kinds = (FLUID, WALL, OPEN) if self.pressure_mode == 0 else FLUID
        self.relax = lay.relaxation_length > 0
        self.relax_n = spec.numerics.relaxation_steps_per_period
        n2 = spec.numerics.experimental.relaxation_outflow_steps_per_period
        self.relax_n2 = self.relax_n if n2 is None else n2
        self.refill = spec.numerics.experimental.open_creation == "refill"
        self.inflow = lay.inflow_open
        self.outflow = lay.outflow_open
        self.z_sites = outer_column_sites(self.d, w.height, self.sz)
        self._free = np.zeros(self.z_sites.size, dtype=np.bool_)
        # x of each open zone's outer column (the refill's sites)
        self.outer_x = ([-self.width + 0.5 * self.sx] if self.inflow else []) + \
                       ([lay.length + self.width - 0.5 * self.sx] if self.outflow else [])
        # R2 exists for wave tanks; its target is the incident wave when the outflow is open
        self.has_r2 = self.relax and spec.scene == "wave_tank"
        self.r2_wave_target = 1 if self.outflow else 0
        # R2 and the outflow ramp their target as the wave front reaches them: it leaves R1's fluid-side edge
        # at t = 0 and travels at the group velocity. With the start-up ramp alone they prescribed the wave
        # before it arrived and sent it back into the tank (a 4-wavelength tank, W3 at dx0 = 0.0155 m: a
        # left-going wave of 17 % of the incident one until the front reached R2)
        self.front_x0 = lay.relaxation_length if self.relax else 0.0
        self.front_inv_c = 1.0 / group_velocity(w.period, self.d, sim.gravity) if self.outflow else 0.0
        # Until the front arrives the inflow's Stokes transport M = g H^2 / (8 c) runs ahead of it as a free
        # long wave (celerity C_w = sqrt(g d)); mass across the front, which moves at c_g, gives its current
        # M / d * C_w / (C_w - c_g). R2 and the outflow pass that current from the long wave's arrival until
        # the wave's own drift takes over, or they reflect it (W3 at dx0 = 0.031 m: without it the level rose
        # 10 mm and the mass 2 %; with M / d alone 6 mm and 1 %)
        self.u_front = 0.0
        if self.inflow and self.outflow and self.front_inv_c > 0.0:
            c_g = 1.0 / self.front_inv_c
            self.u_front = self.transport / self.d * self.c_w / max(self.c_w - c_g, 0.1 * self.c_w)
        self.long_inv_c = 1.0 / self.c_w
        self.nodes = NeighborList(256, sim.nlist.nbr.shape[1])
        self.created = 0
        self.deleted = 0
        self.layers_added = 0
        self.layers_removed = 0
        self.node_fallbacks = 0
        self._scratch = np.empty(0, dtype=np.int64)
        self._flows = np.zeros(4, dtype=np.int64)  # FluxBalance.flows when there is no balance
        # the refill's block radius (dx0), set each period by the flux balance when it is on
        self.balance = None
        balance = spec.numerics.refill_balance  # resolved by scene with the spec (engine.case.scene_defaults)
        if self.refill and balance and (self.inflow or self.outflow):
            stokes = self.transport * w.period / (self.sx * self.sz)
            # it balances once the front has reached the outflow, which takes nothing out before
            t_start = w.ramp_periods * w.period + max(lay.length - self.front_x0, 0.0) * self.front_inv_c
            self.balance = FluxBalance(w.period, t_start, stokes, REFILL_BLOCK)
        # mean-level control at the inflow when there is one (it is the inflow that under-delivers the
        # wave's mass transport: level_control.py), else at the outflow; on the open particles only, so
        # the mass enters at the boundary itself; a closed tank (relaxation_only) conserves its mass
        self.level = None
        self.u_in = self.u_out = 0.0  # uniform currents added to the prescribed velocity, +x
        # the return current of a tank closed at the far end (numerics.return_current, on there by default),
        # full value
        self.u_return = 0.0
        closed_far_end = bool(self.inflow) and not self.outflow
        if closed_far_end and spec.numerics.return_current:
            self.u_return = -self.transport / self.d  # the current that carries it back (engine.waves.stokes)
        n_ctl = spec.numerics.experimental.level_control_periods
        if n_ctl is not None and (self.inflow or self.outflow):
            self.level = LevelControl(w.period, self.d, sim.rho0, n_ctl, sim.P.fluid_mass(0.0, lay.length))
        self._open_fields(0.0, 0.0)

    # -------------------------------------------------------------- hooks
    def before_step(self, t: float) -> None:
        pass

    def mid_step(self, t_half: float) -> None:
        pass

    def after_step(self, t: float, dt: float) -> None:
        sim, P = self.sim, self.sim.P
        if self.level is not None and self.level.due(t) and \
                self.level.update(t, P.fluid_mass(0.0, self.lay.length)):
            # u_c > 0 carries fluid into the tank: +x at the inflow, -x at the outflow
            if self.inflow:
                self.u_in = self.level.u_c
            else:
                self.u_out = -self.level.u_c
        if self.relax:
            L = self.lay.relaxation_length
            taper_in = 0.0 if self.inflow else 3.0 * sim.h  # a wall behind R1 (relaxation_only)
            taper_out = 0.0 if self.outflow else 3.0 * sim.h
            power = self._blend_power(self.relax_n, dt)
            scratch = self._index_scratch(P.n)
            relax_zone(P.ng, P.n, P.kind, P.x, P.z, P.u, t, L, L, 1.0, 1, *self.wave, BETA, taper_in, power,
                       scratch, self._return_now(t))
            if self.has_r2:
                power2 = self._blend_power(self.relax_n2, dt)
                relax_zone(P.ng, P.n, P.kind, P.x, P.z, P.u, t, self.lay.length - L, L, -1.0,
                           self.r2_wave_target, *self.wave, BETA, taper_out, power2, scratch,
                           self._front_current(t), self.front_x0, self.front_inv_c)
        if self.inflow or self.outflow:
            self._species(t)
            self._top_layers(t)
            self._open_fields(t, dt)

    # ------------------------------------------------------------ species
    def _species(self, t: float) -> None:
        P = self.sim.P
        entered = self._index_scratch(P.n)
        flows = self._flows if self.balance is None else self.balance.flows
        n_in, n_dead = species_by_position(P.ng, P.n, P.x, P.kind, self.lay.length, self.width,
                                           self.inflow, self.outflow, entered, flows)
        if self.balance is not None:
            self.balance.update(t)
        # the deleted are tombstones: outside every fluid particle's support, compacted at the
        # next list rebuild
        self.deleted += n_dead
        if self.refill:
            self._refill(t)
        elif n_in:
            self._create(entered[:n_in].copy())

    def _refill(self, t: float) -> None:
        """Fill the free sites of each open zone's outer column (x = -W + dx0/2 at the inflow,
        length + W - dx0/2 at the outflow) up to dx0/2 below the theoretical surface there.

        The paper's rule (`numerics.experimental.open_creation: clone`, _create) puts a new particle
        4 dx0 out for each one that enters the tank; in an oscillating flow most clones are carried back out
        and deleted, and the zone empties: moving particles with the theory's (u, w) alone
        (paper-stokes, 12 periods, dx0 = 0.02 m) the inflow zone
        ended 39 % full and passed 8.6 particles per period into the tank against 22.8 through a zone
        too wide to empty; filling the outer sites kept it 104 % full and passed 23.2 (docs/method.md).
        A site is free when no particle lies within 0.9 dx0 of it. The new particles lie 3.5 dx0
        from the tank, at the edge of fluid particles' support (the kernel there is 2e-4 of its
        peak): like the clones they join the neighbour lists at the next rebuild."""
        P = self.sim.P
        rho0, g, c0 = self.sim.rho0, self.sim.gravity, self.sim.c0
        for x_c in self.outer_x:
            level = self._eta_target(x_c, t)
            m = int(np.searchsorted(self.z_sites, level - 0.5 * self.sz, side="right"))
            if m == 0:
                continue
            free = self._free[:m]
            r_block = REFILL_BLOCK if self.balance is None else self.balance.r_block
            free_sites(P.ng, P.n, P.x, P.z, P.kind, x_c, self.z_sites[:m], r_block * self.dx, free)
            zs = self.z_sites[:m][free]
            if zs.size == 0:
                continue
            dst = self._append(zs.size)
            P.x[dst] = x_c
            P.z[dst] = zs
            P.x_ref[dst] = x_c
            P.z_ref[dst] = zs
            P.u[dst] = 0.0
            P.w[dst] = 0.0
            P.p[dst] = rho0 * g * np.maximum(level - zs, 0.0)
            P.rho[dst] = rho0 + P.p[dst] / c0 ** 2
            P.m[dst] = P.rho[dst] * self.sx * self.sz  # as the scene builds its hydrostatic lattice
            P.vol[dst] = self.sx * self.sz
            P.kind[dst] = OPEN
            P.n += zs.size
            self.created += zs.size

    def _append(self, k: int) -> slice:
        """Room for k new particles after the last one (the caller fills them and raises P.n): the
        arrays grow if needed (then the lists are rebuilt), and the new rows have no neighbours."""
        P = self.sim.P
        if P.reserve(P.n + k):
            self.sim.rebuild_needed = True
        nnb = self.sim.nlist.nnb
        nnb[P.n: min(P.n + k, nnb.size)] = 0
        return slice(P.n, P.n + k)

    def _index_scratch(self, n: int) -> np.ndarray:
        """An int64 work array of at least n entries (reused from step to step)."""
        if self._scratch.size < n:
            self._scratch = np.empty(int(n * 1.5) + 64, dtype=np.int64)
        return self._scratch

    def _create(self, src: np.ndarray) -> None:
        """A new open particle 4 dx0 further out, at the same height, for each particle in src.

        It lands outside every fluid particle's support, so the lists need no rebuild for it;
        it has no neighbours of its own until the next rebuild."""
        P = self.sim.P
        L = self.lay.length
        shift = np.where(P.x[src] < 0.5 * L, -self.width, self.width)
        k = src.size
        dst = self._append(k)
        for name in ("z", "u", "w", "rho", "p", "m", "vol"):
            getattr(P, name)[dst] = getattr(P, name)[src]
        P.x[dst] = P.x[src] + shift
        P.x_ref[dst] = P.x[dst]
        P.z_ref[dst] = P.z[dst]
        P.kind[dst] = OPEN
        P.n += k
        self.created += k

    def _top_layers(self, t: float) -> None:
        """Add or remove the top layer of an open zone when its level and theory differ by > dx0."""
        P = self.sim.P
        zones = []
        if self.inflow:
            zones.append((-self.width, 0.0, 0.0))
        if self.outflow:
            zones.append((self.lay.length, self.lay.length + self.width, self.lay.length))
        for x_lo, x_hi, x_b in zones:
            top = self._index_scratch(P.n)
            cnt, z_top, n_top = open_top_row(P.ng, P.n, P.x, P.z, P.kind, x_lo, x_hi, self.sz, top)
            if cnt == 0:
                continue
            level = z_top + 0.5 * self.sz
            target = self._eta_target(x_b, t)
            top_row = top[:n_top].copy()
            if target - level > self.dx:
                k = top_row.size
                dst = self._append(k)
                for name in ("x", "u", "w", "m", "vol"):
                    getattr(P, name)[dst] = getattr(P, name)[top_row]
                P.z[dst] = P.z[top_row] + self.sz
                P.p[dst] = 0.0
                P.rho[dst] = self.sim.rho0
                P.kind[dst] = OPEN
                P.n += k
                self.layers_added += 1
                self.sim.rebuild_needed = True
            elif level - target > self.dx:
                P.kind[top_row] = DEAD
                self.layers_removed += 1
                self.sim.rebuild_needed = True

    # ------------------------------------------------------ open fields
    def _open_fields(self, t: float, dt: float) -> None:
        sim, P = self.sim, self.sim.P
        idx = self._index_scratch(P.n)
        idx = idx[: indices_of_kind(P.ng, P.n, P.kind, OPEN, idx)].copy()
        if idx.size == 0:
            return
        inside = np.where(P.x[idx] < 0.5 * self.lay.length, self.dx, self.lay.length - self.dx)
        node_x = inside.astype(np.float64)
        node_z = P.z[idx].copy()
        # the cell binning is the last rebuild's (or a gauge sample's): particles have moved less
        # than skin/2 since, so searching rc + skin finds every fluid particle within rc
        self.nodes.build(node_x, node_z, 0, idx.size, P.x, P.z, P.kind, -99, sim.grid, P.sorted_idx,
                         sim.r_list, False, keep_kind=self.node_kinds)
        k = idx.size
        w_node, p_node, gx, gz = np.zeros(k), np.zeros(k), np.zeros(k), np.zeros(k)
        used = np.zeros(k, dtype=np.int64)
        node_fields(idx, node_x, node_z, self.nodes.nbr, self.nodes.nnb, P.x, P.z, P.rho, P.m, P.w, P.p,
                    sim.h, sim.kernel, w_node, p_node, gx, gz, used)
        self.node_fallbacks += int((used < 2).sum())
        set_open_particles(idx, P.x, P.z, P.u, P.w, P.p, P.rho, w_node, p_node, gx, gz, used, node_x, node_z,
                           t, dt, self.c_w, sim.rho0, sim.c0, sim.gravity, self.pressure_mode, *self.wave,
                           0.5 * self.lay.length, self.u_in + self._return_now(t),
                           self.u_out + self._front_current(t),
                           -self.d + 0.5 * self.sz, self.front_x0, self.front_inv_c)

    def _front_current(self, t: float) -> float:
        """The current (+x) that carries the inflow's transport out between the long wave's arrival at the
        outflow and the wave's: M / d (r_long^2 - r_front^2), the transport going as H^2."""
        if self.u_front == 0.0:
            return 0.0
        t_ramp, x_out = self.wave[5], self.lay.length
        r_long = front_ramp(x_out, t, t_ramp, self.front_x0, self.long_inv_c)
        r_wave = front_ramp(x_out, t, t_ramp, self.front_x0, self.front_inv_c)
        return self.u_front * (r_long * r_long - r_wave * r_wave)

    def _eta_target(self, x: float, t: float) -> float:
        """The theory's surface at x that the open zones keep, ramped as the front reaches x."""
        H, T, d, k, order, t_ramp, coeffs = self.wave
        r = front_ramp(x, t, t_ramp, self.front_x0, self.front_inv_c)
        return wave_eta_r(x, t, H, T, d, k, order, r, coeffs)

    def _blend_power(self, n, dt: float) -> float:
        """The exponent of a zone's blend weight: N dt / T for N blends a period, 1 (literal) for None."""
        return 1.0 if n is None else n * dt / self.wave[1]

    def _return_now(self, t: float) -> float:
        """The return current at t: the transport goes as H^2, so the ramp enters squared."""
        if self.u_return == 0.0:
            return 0.0
        return self.u_return * ramp(t, self.wave[5]) ** 2

    def report(self) -> dict:
        out = {"created": self.created, "deleted": self.deleted, "layers_added": self.layers_added,
               "layers_removed": self.layers_removed, "node_fallbacks": self.node_fallbacks,
               "pressure": [k for k, v in PRESSURE_MODES.items() if v == self.pressure_mode][0]}
        if self.balance is not None:
            b = self.balance
            out["refill_block"] = b.r_block
            out["refill_balance"] = [{"t": t, "in": i, "out": o, "block": r} for t, i, o, r in b.history]
        if self.u_return != 0.0:
            out["return_current_m_s"] = self.u_return
        if self.level is not None:
            out["level_control_current_m_s"] = self.level.u_c
            out["level_control_current_max_m_s"] = self.level.u_c_max
        return out

    # ------------------------------------------------------ checkpoints
    def extra_state(self) -> dict:
        st = {"u_in": float(self.u_in), "u_out": float(self.u_out)}
        if self.level is not None:
            st.update({f"level.{k}": v for k, v in self.level.state_dict().items()})
        if self.balance is not None:
            st.update({f"balance.{k}": v for k, v in self.balance.state_dict().items()})
        return st

    def load_extra_state(self, st: dict) -> None:
        self.u_in = float(np.asarray(st["u_in"]).item())
        self.u_out = float(np.asarray(st["u_out"]).item())
        if self.level is not None:
            self.level.load_state({k[len("level."):]: v for k, v in st.items() if k.startswith("level.")})
        if self.balance is not None:
            self.balance.load_state({k[len("balance."):]: v for k, v in st.items() if k.startswith("balance.")})
