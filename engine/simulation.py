"""The simulation loop: a container of state, scheme, schedules and observers.

`Simulation(spec).run()` steps the particles until `duration`, asking each
schedule whether an observer is due; gauge sampling lands exactly on its times
(the step is shortened to meet it). The engine returns arrays: writing files is
the caller's business (workflows/).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from engine.case import CaseSpec
from engine.diagnostics.gauges import probe_values, surface_levels
from engine.diagnostics.guard import (DENSITY_BAND, DENSITY_HARD_BAND, MAX_EXCURSIONS_KEPT, REASONS, PhysicsGuard,
                                      field_extremes)
from engine.integrators import corrector, predictor
from engine.kernels.density_gradient import density_gradient, volumes
from engine.kernels.forces import DEAD, FLUID, WALL, fluid_rates
from engine.kernels.ghosts import update_ghosts
import numba

from engine.kernels.density_gradient import N_GRAD_COMPONENTS
from engine.kernels.forces import N_RATE_COMPONENTS
from engine.neighbors import CellGrid, NeighborList, balanced_chunks, bin_particles, max_displacement2
from engine.scene import Scene, build_scene
from engine.scene.walls import behind_walls, hold_off_walls

PARTICLE_FIELDS = ("x", "z", "u", "w", "rho", "p", "m", "kind", "x_ref", "z_ref",
                   "x0", "z0", "u0", "w0", "rho_0", "ax", "az", "drho", "gradx", "gradz", "vol", "cell_id")

# Verlet skin of the neighbour lists, in h: lists hold pairs within rc + skin and are
# rebuilt when some particle has moved more than skin/2 since the last build.
SKIN_OVER_H = 0.15

class Particles:
    """Structure of arrays with spare capacity: ghosts in [0, ng), the rest in [ng, n)."""

    def __init__(self, scene: Scene, spare: float = 0.1):
        n = scene.x.size
        self.n = n
        self.ng = scene.ng
        cap = int(n * (1 + spare)) + 1024
        f64 = lambda: np.zeros(cap)  # noqa: E731
        self.x, self.z, self.u, self.w = f64(), f64(), f64(), f64()
        self.rho, self.p, self.m = f64(), f64(), f64()
        self.kind = np.full(cap, -1, dtype=np.int8)
        self.x0, self.z0, self.u0, self.w0, self.rho_0 = f64(), f64(), f64(), f64(), f64()
        self.ax, self.az, self.drho, self.gradx, self.gradz = f64(), f64(), f64(), f64(), f64()
        self.x_ref, self.z_ref, self.vol = f64(), f64(), f64()
        self.cell_id = np.zeros(cap, dtype=np.int64)
        for name in ("x", "z", "rho", "p", "m", "kind"):
            getattr(self, name)[:n] = getattr(scene, name)
        self.sorted_idx = np.zeros(cap, dtype=np.int64)

    @property
    def capacity(self) -> int:
        return self.x.size

    def reserve(self, n_needed: int) -> bool:
        """Grow (by half again) when n_needed exceeds capacity; True when arrays moved."""
        if n_needed <= self.capacity:
            return False
        cap = max(n_needed, int(self.capacity * 1.5))
        for name in PARTICLE_FIELDS + ("sorted_idx",):
            old = getattr(self, name)
            new = np.zeros(cap, dtype=old.dtype) if name != "kind" else np.full(cap, -1, dtype=np.int8)
            new[: old.size] = old
            setattr(self, name, new)
        return True

    def permute(self, order: np.ndarray) -> None:
        """Reorder the mobile particles: new position k takes old particle ng + order[k]."""
        idx = self.ng + order
        for name in PARTICLE_FIELDS:
            arr = getattr(self, name)
            arr[self.ng: self.n] = arr[idx]

    def compact(self, keep: np.ndarray) -> None:
        """Remove particles [ng, n) where keep is False (keep has length n - ng), preserving order."""
        idx = self.ng + np.flatnonzero(keep)
        k = idx.size
        for name in PARTICLE_FIELDS:
            arr = getattr(self, name)
            arr[self.ng: self.ng + k] = arr[idx]
        self.n = self.ng + k

    def fluid_mass(self, x_lo: float, x_hi: float) -> float:
        s = slice(self.ng, self.n)
        sel = (self.kind[s] == FLUID) & (self.x[s] >= x_lo) & (self.x[s] <= x_hi)
        return math.fsum(self.m[s][sel])  # exactly rounded: independent of the particles' order


# ------------------------------------------------------------------ schedules

@dataclass
class TimeInterval:
    """Due every `interval` simulated seconds, starting at t = 0."""

    interval: float
    next_time: float = 0.0

    def due(self, t: float) -> bool:
        return t >= self.next_time - 1e-9 * self.interval

    def advance(self) -> None:
        self.next_time += self.interval


class Diverged(Exception):
    def __init__(self, code: str, t: float, detail: str):
        super().__init__(f"{REASONS.get(code, code)} at t = {t:.4f} s: {detail}")
        self.code, self.t, self.detail = code, t, detail


@dataclass
class SimulationResult:
    status: str  # completed | diverged
    reason_code: str | None
    reason: str | None
    t_end: float
    steps: int
    wall_time_s: float
    particles: int  # mean number of particles (all kinds) over the run
    particle_steps: float
    dt_mean: float
    c0: float
    nu: float
    dx: float
    h: float
    times: np.ndarray
    eta: np.ndarray  # (time, gauge)
    pressure: np.ndarray  # (time, probe)
    mass: np.ndarray  # fluid mass in [0, length] at each sample time
    n_particles: np.ndarray  # particle count at each sample time
    max_speed: np.ndarray  # max fluid speed at each sample time
    timings: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)


class Simulation:
    """Owns particles, neighbour structures, boundary and observers; `run()` steps to the end."""

    def __init__(self, spec: CaseSpec, progress: Callable[[dict], None] | None = None,
                 progress_interval_s: float = 0.5, should_stop: Callable[[], bool] | None = None):
        self.spec = spec
        self.scene = build_scene(spec)
        sc = self.scene
        self.P = Particles(sc)
        self.skin = SKIN_OVER_H * sc.h
        self.r_list = sc.rc + self.skin
        self.grid = CellGrid(*sc.bounds, cell=self.r_list)
        width = int(math.pi * (self.r_list / sc.dx) ** 2 * 1.3) + 16
        # a half list holds each pair once: about half the neighbours; rows grow on overflow
        self.nlist = NeighborList(self.P.capacity, int(math.pi * (self.r_list / sc.dx) ** 2 * 0.6) + 8)
        # the pair passes' kernel factors, flat: row i's at pair_f[pair_off[i]:pair_off[i] + nnb[i]]
        self.pair_off = np.zeros(1, dtype=np.int64)
        self.pair_f = np.zeros(1)
        self.mlist = NeighborList(max(sc.ng, 1), width)
        self.bounds = np.array([0, self.P.n], dtype=np.int64)
        self.grad_buf = np.zeros((1, N_GRAD_COMPONENTS, 1))
        self.rate_buf = np.zeros((1, N_RATE_COMPONENTS, 1))
        self.rebuild_needed = True
        self.rebuilds = 0
        num = spec.numerics
        self.h, self.rc, self.kernel = sc.h, sc.rc, sc.kernel
        self.c0, self.rho0, self.gravity = sc.c0, sc.rho0, sc.gravity
        self.alpha, self.delta, self.cfl = num.alpha, num.delta, num.cfl
        # the walls' options, which the spec resolved by scene when it was built (engine.case.scene_defaults)
        self.ghost_tension = num.experimental.ghost_tension
        self.ghost_continuity_wall = num.ghost_continuity == "wall"
        self.ghost_dry_taper = float(num.ghost_dry_taper)
        self.dt_fixed = num.dt
        self.no_penetration = bool(num.no_penetration)
        self.no_slip = num.wall_slip == "no_slip"
        # the ghosts' velocity in the viscous term (engine.kernels.ghosts.update_ghosts); ghosts never move
        self.visc_ug = np.zeros(max(sc.ng, 1))
        self.visc_wg = np.zeros(max(sc.ng, 1))
        self.wall_corrections = 0  # particle corrections of the no-penetration rule, run total
        self.particles_lost = 0  # particles deleted for leaving the domain box, run total
        self.restarts: list[dict] = []  # restarts from a state of another time stepping (engine.checkpoint)
        # spells of fluid density outside DENSITY_BAND that ended in it (impacts): count, the first
        # MAX_EXCURSIONS_KEPT of them, and the one open now (engine.diagnostics.guard, _guard)
        self.density_excursions: dict = {"count": 0, "longest_s": 0.0, "rho_min": 1.0, "rho_max": 1.0, "list": []}
        self._excursion: dict | None = None
        self.nu = self.alpha * self.h * self.c0 / (2 * (2 + 2))
        self.t = 0.0
        self.steps = 0
        self.progress = progress
        self.progress_interval_s = progress_interval_s
        self.should_stop = should_stop
        self.timings = {k: 0.0 for k in ("neighbors", "walls", "density_gradient", "forces",
                                          "integration", "open_boundary", "diagnostics")}
        self.boundary = None
        if spec.scene != "still_water":
            from engine.boundary import make_boundary

            self.boundary = make_boundary(self)
        lay = sc.layout
        self.tank_x = (0.0, lay.length)
        self.gauge_x = np.array([g.x for g in spec.gauges], dtype=np.float64)
        self.probe_x = np.array([p.x for p in spec.probes], dtype=np.float64)
        self.probe_z = np.array([p.z for p in spec.probes], dtype=np.float64)
        self.sampler = TimeInterval(1.0 / spec.output.gauge_rate_hz)
        self._samples: dict[str, list] = {k: [] for k in ("t", "eta", "p", "mass", "n", "umax")}
        self._umax = 0.0
        self._amax = 0.0
        self.n_initial = self.P.n
        self.lost_allowed = int(spec.numerics.lost_particles_fraction * (self.n_initial - self.P.ng))
        self.observers: dict[str, tuple[TimeInterval, Callable[["Simulation"], None]]] = {}
        self.checkpointers: dict = {}  # name -> engine.checkpoint.Checkpointer (never shortens a step)
        self.records: dict = {}  # name -> (get_state, set_state) of observers' records (add_record)
        self.observer_records: dict[str, str | None] = {}  # observer name -> the record keeping its data
        self.physics_guard = PhysicsGuard(self)  # water level and kinetic energy, after each sample
        # run totals on the instance, so that a checkpoint (engine.checkpoint) carries them
        self.dt_sum = 0.0
        self.n_sum = 0.0
        self.wall_before_s = 0.0  # compute time of earlier sessions of a resumed run

    def add_observer(self, name: str, interval_s: float, fn: Callable[["Simulation"], None],
                     record: str | None = None) -> None:
        """Call fn(sim) every interval_s simulated seconds (from t = 0); fn reads, never writes, state.

        record: the name of the record (add_record) that keeps what fn collects, if one does; a run
        whose observers all keep their data in registered records can resume from a checkpoint."""
        self.observers[name] = (TimeInterval(interval_s), fn)
        self.observer_records[name] = record

    @property
    def resumable(self) -> bool:
        """Whether a checkpoint holds all this run collects: every observer's data is a registered record."""
        return all(r is not None and r in self.records for r in self.observer_records.values())

    def add_record(self, name: str, get_state: Callable[[], dict], set_state: Callable[[dict], None]) -> None:
        """Register what observers collect outside the engine (e.g. a beach run's run-up series) so that a
        checkpoint carries it: get_state() returns arrays and scalars, set_state(d) restores them."""
        self.records[name] = (get_state, set_state)

    def add_checkpointer(self, interval_s: float, fn: Callable[["Simulation"], None], name: str = "checkpoint") -> None:
        """Call fn(sim) at the first step end past each multiple of interval_s; unlike an observer it
        never shortens a step, so it changes no result (engine.checkpoint.state_dict(sim) is what fn saves)."""
        from engine.checkpoint import Checkpointer

        self.checkpointers[name] = Checkpointer(interval_s, fn, self.t)

    def memory_bytes(self) -> int:
        """Bytes held by particle arrays, neighbour tables and pair buffers (the per-particle cost)."""
        P = self.P
        total = sum(getattr(P, name).nbytes for name in PARTICLE_FIELDS) + P.sorted_idx.nbytes
        total += self.nlist.nbr.nbytes + self.nlist.nnb.nbytes + self.pair_f.nbytes + self.pair_off.nbytes
        total += self.grad_buf.nbytes + self.rate_buf.nbytes + self.mlist.nbr.nbytes
        return int(total)

    # ---------------------------------------------------------------- physics
    def _bin(self) -> int:
        P, g = self.P, self.grid
        return bin_particles(P.x, P.z, P.n, g.x_lo, g.z_lo, 1.0 / g.cell, g.ncx, g.ncz,
                             P.cell_id, g.cell_start, g.cursor, P.sorted_idx)

    def _box(self) -> tuple[float, float, float, float]:
        g = self.grid
        return g.x_lo, g.x_lo + g.ncx * g.cell, g.z_lo, g.z_lo + g.ncz * g.cell

    def _escaped(self) -> np.ndarray:
        """Indices (from ng) of the mobile particles outside the cell grid's box."""
        P = self.P
        x0, x1, z0, z1 = self._box()
        x, z = P.x[P.ng:P.n], P.z[P.ng:P.n]
        return np.nonzero(~((x >= x0) & (x < x1) & (z >= z0) & (z < z1)))[0]

    def _lose_escaped(self, gone: np.ndarray) -> bool:
        """Delete the particles `gone` if the run's allowance covers them (True: deleted)."""
        P = self.P
        if gone.size == 0 or self.particles_lost + gone.size > self.lost_allowed:
            return False
        keep = np.ones(P.n - P.ng, dtype=bool)
        keep[gone] = False
        P.compact(keep)
        self.particles_lost += int(gone.size)
        return True

    def neighbor_search(self) -> None:
        """Rebuild the Verlet lists when needed: compact deleted particles, reorder by cell, list."""
        P = self.P
        if not self.rebuild_needed:
            d2 = max_displacement2(P.ng, P.n, P.x, P.z, P.x_ref, P.z_ref)
            if d2 <= (0.5 * self.skin) ** 2:
                return
        t0 = time.perf_counter()
        dead = P.kind[P.ng:P.n] == DEAD
        if dead.any():
            P.compact(~dead)
        out = self._bin()
        gone = self._escaped() if out else None
        if out and self._lose_escaped(gone):
            out = self._bin()
        if out:
            x0, x1, z0, z1 = self._box()
            where = ""
            if gone.size:
                i = P.ng + int(gone[0])
                where = (f", first at x = {P.x[i]:.3f} m, z = {P.z[i]:.3f} m, u = {P.u[i]:.2f}, w = {P.w[i]:.2f} m/s "
                         f"(box x {x0:.3f}..{x1:.3f}, z {z0:.3f}..{z1:.3f} m)")
            raise Diverged("escaped_domain", self.t, f"{out} particle(s) outside the domain box{where}")
        # locality: mobile particles in cell order (ghosts keep [0, ng))
        order = P.sorted_idx[: P.n]
        order = order[order >= P.ng] - P.ng
        P.permute(order)
        self._bin()
        if P.capacity > self.nlist.nbr.shape[0]:
            self.nlist = NeighborList(P.capacity, self.nlist.nbr.shape[1])
        self.nlist.build(P.x, P.z, 0, P.n, P.x, P.z, P.kind, DEAD, self.grid, P.sorted_idx,
                         self.r_list, True, half=True, wall_kind=WALL, ordered=True)
        self.layout_pairs()
        nch = numba.get_num_threads()
        self.bounds = balanced_chunks(self.nlist.nnb, P.n, nch)
        if self.grad_buf.shape[0] != nch or self.grad_buf.shape[2] < P.capacity:
            self.grad_buf = np.zeros((nch, N_GRAD_COMPONENTS, P.capacity))
            self.rate_buf = np.zeros((nch, N_RATE_COMPONENTS, P.capacity))
        sc = self.scene
        if sc.ng:
            self.mlist.build(sc.xm, sc.zm, 0, sc.ng, P.x, P.z, P.kind, WALL, self.grid, P.sorted_idx,
                             self.r_list, False)
        P.x_ref[: P.n] = P.x[: P.n]
        P.z_ref[: P.n] = P.z[: P.n]
        self.rebuild_needed = False
        self.rebuilds += 1
        self.timings["neighbors"] += time.perf_counter() - t0

    def layout_pairs(self) -> None:
        """Offsets of the rows of the flat pair cache (pair_off, from the list's row lengths) and room for it.

        Rows past P.n (particles created after the build) have no pairs; the cache grows by a quarter
        again when the list outgrows it, so that a rebuild seldom allocates."""
        P, nnb = self.P, self.nlist.nnb
        if self.pair_off.size < P.capacity + 1:
            self.pair_off = np.zeros(P.capacity + 1, dtype=np.int64)
        off = self.pair_off
        off[0] = 0
        np.cumsum(nnb[: P.n], out=off[1: P.n + 1])
        off[P.n + 1:] = off[P.n]
        if self.pair_f.size < off[P.n]:
            self.pair_f = np.zeros(int(1.25 * off[P.n]) + 64)

    def evaluate(self) -> None:
        """Rates (ax, az, drho) at the current positions and fields."""
        P, sc = self.P, self.scene
        t0 = time.perf_counter()
        if sc.ng:
            update_ghosts(sc.ng, P.x, P.z, sc.xm, sc.zm, sc.nx, sc.nz, self.mlist.nbr, self.mlist.nnb,
                          P.x, P.z, P.u, P.w, P.rho, P.p, P.m, self.h, self.kernel, self.rho0, self.c0,
                          self.gravity, self.no_slip, self.visc_ug, self.visc_wg, self.ghost_dry_taper)
        t1 = time.perf_counter()
        volumes(P.n, P.m, P.rho, P.vol)
        density_gradient(P.ng, P.n, self.bounds, P.x, P.z, P.rho, P.vol, self.nlist.nbr, self.nlist.nnb,
                         self.pair_off, self.h, self.kernel, self.grad_buf, self.pair_f, P.gradx, P.gradz)
        t2 = time.perf_counter()
        fluid_rates(P.ng, P.n, self.bounds, P.x, P.z, P.u, P.w, P.rho, P.p, P.vol, P.kind, P.gradx, P.gradz,
                    self.nlist.nbr, self.nlist.nnb, self.pair_off, self.pair_f, self.rate_buf, self.h, self.c0,
                    self.rho0, self.alpha, self.delta, self.gravity, P.ax, P.az, P.drho, self.visc_ug,
                    self.visc_wg, self.ghost_tension, self.ghost_continuity_wall)
        t3 = time.perf_counter()
        self.timings["walls"] += t1 - t0
        self.timings["density_gradient"] += t2 - t1
        self.timings["forces"] += t3 - t2

    def stable_dt(self) -> float:
        h = self.h
        umax, amax = self._umax, self._amax
        bound = min(h / (self.c0 + umax), math.sqrt(h / amax) if amax > 0 else math.inf, h * h / self.nu if self.nu > 0 else math.inf)
        if self.dt_fixed is not None:
            limit = 0.3 * min(h / (self.c0 + umax), math.sqrt(h / amax) if amax > 0 else math.inf)
            if self.dt_fixed > limit:
                raise Diverged("dt_bound", self.t, f"fixed dt {self.dt_fixed:g} s > 0.3 h/(c0+|u|max) = {limit:.3g} s (|u|max = {umax:.3g} m/s)")
            return self.dt_fixed
        return self.cfl * bound

    def _guard(self) -> None:
        P = self.P
        umax, amax, rmin, rmax, bad = field_extremes(P.ng, P.n, P.kind, P.u, P.w, P.rho, P.ax, P.az)
        if bad:
            raise Diverged("nan", self.t, f"{bad} fluid particle(s) with non-finite fields")
        lo, hi = rmin / self.rho0, rmax / self.rho0
        if lo < DENSITY_BAND[0] or hi > DENSITY_BAND[1]:
            self._density_excursion(lo, hi)
        elif self._excursion is not None:
            self._end_excursion()
        if P.n - P.ng > 2 * (self.n_initial - P.ng):
            raise Diverged("particle_count_runaway", self.t, f"{P.n - P.ng} mobile particles, started with {self.n_initial - P.ng}")
        self._umax, self._amax = umax, amax

    def _worst_density(self) -> tuple[float, float]:
        P = self.P
        s = slice(P.ng, P.n)
        dev = np.where(P.kind[s] == FLUID, np.abs(P.rho[s] - self.rho0), 0.0)
        i = P.ng + int(np.argmax(dev))
        return float(P.x[i]), float(P.z[i])

    def _density_excursion(self, lo: float, hi: float) -> None:
        """Fluid density outside DENSITY_BAND this step: stop the run past DENSITY_HARD_BAND, or when the
        spell has lasted longer than numerics.density_excursion_acoustic h/c0; else keep it open."""
        x, z = self._worst_density()
        where = f"rho/rho0 in [{lo:.3f}, {hi:.3f}], worst at x = {x:.3f} m, z = {z:.3f} m"
        limit = self.density_excursion_limit_s
        if limit == 0:  # numerics.density_excursion_acoustic = 0: the band stops the run at once
            raise Diverged("density_out_of_band", self.t, where)
        if lo < DENSITY_HARD_BAND[0] or hi > DENSITY_HARD_BAND[1]:
            raise Diverged("density_out_of_band", self.t, f"{where}, past [{DENSITY_HARD_BAND[0]}, {DENSITY_HARD_BAND[1]}]")
        ex = self._excursion
        if ex is None:
            ex = self._excursion = {"t": self.t, "duration_s": 0.0, "steps": 0, "rho_min": lo, "rho_max": hi,
                                    "x": x, "z": z}
        ex["duration_s"] = self.t - ex["t"]
        ex["steps"] += 1
        if hi > ex["rho_max"] or lo < ex["rho_min"]:
            ex["x"], ex["z"] = x, z
        ex["rho_min"], ex["rho_max"] = min(ex["rho_min"], lo), max(ex["rho_max"], hi)
        if ex["duration_s"] > limit:
            raise Diverged("density_out_of_band", self.t,
                           f"{where}; out of the band since t = {ex['t']:.4f} s ({1e3 * ex['duration_s']:.2f} ms > "
                           f"{self.spec.numerics.density_excursion_acoustic:g} h/c0 = {1e3 * limit:.2f} ms)")

    def _end_excursion(self) -> None:
        ex, rec = self._excursion, self.density_excursions
        ex["duration_s"] = self.t - ex["t"]
        rec["count"] += 1
        rec["longest_s"] = max(rec["longest_s"], ex["duration_s"])
        rec["rho_min"], rec["rho_max"] = min(rec["rho_min"], ex["rho_min"]), max(rec["rho_max"], ex["rho_max"])
        if len(rec["list"]) < MAX_EXCURSIONS_KEPT:
            rec["list"].append(ex)
        self._excursion = None

    def density_excursion_report(self) -> dict:
        """The density excursions of the run so far: count, longest (s), extremes (rho/rho0), the first
        MAX_EXCURSIONS_KEPT (start t, duration, steps, extremes, where), the one still open, the band and limit."""
        rec = self.density_excursions
        return {**rec, "list": [dict(e) for e in rec["list"]],
                "open": dict(self._excursion) if self._excursion is not None else None,
                "band": list(DENSITY_BAND), "hard_band": list(DENSITY_HARD_BAND),
                "limit_s": self.density_excursion_limit_s}

    @property
    def density_excursion_limit_s(self) -> float:
        """How long fluid density may stay outside DENSITY_BAND (an impact): numerics.density_excursion_acoustic h/c0."""
        return self.spec.numerics.density_excursion_acoustic * self.h / self.c0

    def step(self, dt_limit: float = math.inf) -> float:
        P = self.P
        if self.boundary is not None:
            t0 = time.perf_counter()
            self.boundary.before_step(self.t)
            self.timings["open_boundary"] += time.perf_counter() - t0
        self.neighbor_search()
        self.evaluate()
        self._guard()
        dt = min(self.stable_dt(), dt_limit)
        t0 = time.perf_counter()
        predictor(P.ng, P.n, P.kind, P.x, P.z, P.u, P.w, P.rho, P.p, P.ax, P.az, P.drho,
                  P.x0, P.z0, P.u0, P.w0, P.rho_0, dt, self.rho0, self.c0)
        self.timings["integration"] += time.perf_counter() - t0
        if self.boundary is not None:
            t0 = time.perf_counter()
            self.boundary.mid_step(self.t + 0.5 * dt)
            self.timings["open_boundary"] += time.perf_counter() - t0
        self.evaluate()
        t0 = time.perf_counter()
        corrector(P.ng, P.n, P.kind, P.x, P.z, P.u, P.w, P.rho, P.p, P.ax, P.az, P.drho,
                  P.x0, P.z0, P.u0, P.w0, P.rho_0, dt, self.rho0, self.c0)
        self.timings["integration"] += time.perf_counter() - t0
        if self.no_penetration:
            sc = self.scene
            self.wall_corrections += hold_off_walls(P.ng, P.n, P.x, P.z, P.u, P.w, P.kind, FLUID, sc.walls,
                                                    sc.wall_normals, 0.0)
        self.t += dt
        self.steps += 1
        if self.boundary is not None:
            t0 = time.perf_counter()
            self.boundary.after_step(self.t, dt)
            self.timings["open_boundary"] += time.perf_counter() - t0
        if self.steps % 20 == 0:
            sc = self.scene
            # The ghost layer does not make a wall exactly impermeable: a particle may dip a fraction
            # of dx0 behind the wall line and come back. One more than dx0/2 behind it has crossed.
            crossed, i, depth = behind_walls(P.ng, P.n, P.x, P.z, P.kind, FLUID, sc.walls, sc.wall_normals,
                                             0.5 * sc.dx)
            if crossed:
                raise Diverged("wall_penetration", self.t,
                               f"{crossed} fluid particle(s) behind a wall; the deepest {depth:.4f} m behind it "
                               f"at x = {P.x[i]:.4f} m, z = {P.z[i]:.4f} m, moving at u = {P.u[i]:.3f}, "
                               f"w = {P.w[i]:.3f} m/s")
        return dt

    # ------------------------------------------------------------ observation
    def sample(self) -> None:
        t0 = time.perf_counter()
        P, g, sc = self.P, self.grid, self.scene
        self._bin()
        eta = np.full(self.gauge_x.size, np.nan)
        if self.gauge_x.size:
            surface_levels(self.gauge_x, sc.z_crest + self.rc, -sc.spec.water_depth, sc.dx / 5, P.x, P.z,
                           P.m, P.rho, P.kind, g.cell_start, P.sorted_idx, g.x_lo, g.z_lo, 1.0 / g.cell,
                           g.ncx, g.ncz, self.h, self.kernel, eta)
        pr = np.full(self.probe_x.size, np.nan)
        if self.probe_x.size:
            probe_values(self.probe_x, self.probe_z, P.x, P.z, P.m, P.rho, P.kind, P.p, g.cell_start,
                         P.sorted_idx, g.x_lo, g.z_lo, 1.0 / g.cell, g.ncx, g.ncz, self.h, self.kernel, pr)
        s = self._samples
        s["t"].append(self.t)
        s["eta"].append(eta)
        s["p"].append(pr)
        s["mass"].append(P.fluid_mass(*self.tank_x))
        s["n"].append(P.n)
        s["umax"].append(self._umax)
        self.timings["diagnostics"] += time.perf_counter() - t0

    def run(self) -> SimulationResult:
        duration = self.spec.duration
        status, code, reason = "completed", None, None
        last_report = time.perf_counter()
        wall0 = self._wall0 = last_report - self.wall_before_s
        report_steps = self.steps
        try:
            while True:
                if self.sampler.due(self.t):
                    self.sample()
                    self.sampler.advance()
                    hit = self.physics_guard.check(self)
                    if hit is not None:
                        raise Diverged(hit[0], self.t, hit[1])
                for sched, fn in self.observers.values():
                    if sched.due(self.t):
                        fn(self)
                        sched.advance()
                if self.t >= duration - 1e-12:
                    break
                for ckpt in self.checkpointers.values():
                    ckpt.maybe_run(self)
                next_due = min([self.sampler.next_time] + [s.next_time for s, _ in self.observers.values()])
                limit = min(next_due, duration) - self.t
                dt = self.step(limit)
                self.dt_sum += dt
                self.n_sum += self.P.n
                now = time.perf_counter()
                if now - last_report >= self.progress_interval_s:
                    if self.progress is not None:
                        self.progress({"t": self.t, "duration": duration, "particles": self.P.n,
                                       "steps": self.steps,
                                       "steps_per_s": (self.steps - report_steps) / (now - last_report)})
                    if self.should_stop is not None and self.should_stop():
                        status, code, reason = "cancelled", "cancelled", f"cancelled at t = {self.t:.3f} s"
                        break
                    last_report, report_steps = now, self.steps
        except Diverged as e:
            status, code, reason = "diverged", e.code, str(e)
        wall = time.perf_counter() - wall0
        s = self._samples
        steps = max(self.steps, 1)
        return SimulationResult(
            status=status, reason_code=code, reason=reason, t_end=self.t, steps=self.steps,
            wall_time_s=wall, particles=int(round(self.n_sum / steps)) if self.steps else self.P.n,
            particle_steps=self.n_sum, dt_mean=self.dt_sum / steps, c0=self.c0, nu=self.nu,
            dx=self.scene.dx, h=self.h,
            times=np.array(s["t"]), eta=np.array(s["eta"]).reshape(len(s["t"]), -1),
            pressure=np.array(s["p"]).reshape(len(s["t"]), -1), mass=np.array(s["mass"]),
            n_particles=np.array(s["n"]), max_speed=np.array(s["umax"]),
            timings=dict(self.timings),
            extra={**(self.boundary.report() if self.boundary is not None else {}),
                   "wall_slip": "no_slip" if self.no_slip else "free_slip",
                   "ghost_dry_taper": self.ghost_dry_taper,
                   "ghost_continuity": "wall" if self.ghost_continuity_wall else "mirror",
                   **({"wall_corrections": self.wall_corrections} if self.no_penetration else {}),
                   **({"particles_lost": self.particles_lost, "particles_lost_allowed": self.lost_allowed}
                      if self.lost_allowed else {}),
                   "density_excursions": self.density_excursion_report()},
        )
