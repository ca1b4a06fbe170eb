"""Throughput of the engine: particle-steps per second, pair evaluations per second, and the phases of a step.

    python -m benchmarks.throughput [--particles N ...] [--threads T ...] [--steps S]
                                    [--scene still_water|paper_stokes|both] [--dx DX] [--tiny]

For each scene, size and thread count it prints particles, steps, wall seconds,
particle-steps/s (a whole predictor-corrector step counted once), neighbour-pair
evaluations/s and the split of a step into the phases that `Simulation.timings`
keeps (neighbors, walls, density_gradient, forces, integration, open_boundary,
diagnostics; "other" is the rest: the guard, the wall-crossing check, Python).

- Still water: d = 0.5 m at dx = 0.01 m (or --dx), the tank length chosen so
  that the scene holds about N particles (ghosts included).
- paper_stokes: the built-in paper-stokes case with dx chosen for about N
  particles (dx is clamped to what the case accepts, H/dx >= 4).

Before timing, warm-up steps run so that compilation (or loading the Numba
cache) is not counted; that time is reported apart as compile_s. The loop
mirrors `Simulation.run`: gauges are sampled when due, at the case's rate.

Pair evaluations: the (i, j) pairs with i a mobile particle and j any particle
within the kernel support (3h Gaussian, 2h Wendland), counted at the start and
the end of the timed steps, times 2 evaluations per step; so kernels of
different support compare fairly, whatever list layout (full, half, Verlet
skin) the engine uses internally.

`--tiny` (CI): about 2,000 particles, a few steps, one thread count; it prints
and asserts nothing about time.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import subprocess
import sys
import time

import numba
import numpy as np

PHASES = ("neighbors", "walls", "density_gradient", "forces", "integration", "open_boundary", "diagnostics")
D_STILL = 0.5


# ------------------------------------------------------------------ scenes

def _still_spec(length: float, dx: float):
    from engine.cases import builtin_spec

    xc = round(0.5 * length, 6)
    return builtin_spec("still-water", {
        "tank.length": length, "water_depth": D_STILL, "resolution.dx": dx, "duration": 100.0,
        "gauges": [{"name": "centre", "x": xc}], "probes": [{"name": "bottom", "x": xc, "z": -0.48}],
    })


def _count(spec) -> int:
    from engine.scene import build_scene

    return int(build_scene(spec).x.size)


def still_water_spec(n_target: int, dx: float):
    """A still-water tank with about n_target particles: the count is affine in the tank length."""
    l1, l2 = 20 * dx, 40 * dx
    n1, n2 = _count(_still_spec(l1, dx)), _count(_still_spec(l2, dx))
    per_m = (n2 - n1) / (l2 - l1)
    length = max(l1, l1 + (n_target - n1) / per_m)
    return _still_spec(round(length / dx) * dx, dx)


def paper_stokes_spec(n_target: int):
    from engine.cases import builtin_spec

    spec = builtin_spec("paper-stokes")
    dx_max = spec.wave.height / 4  # the case refuses H/dx < 4
    n0 = _count(spec)
    dx = spec.resolution.dx
    for _ in range(2):  # n ~ 1/dx^2 (plus a boundary term): two fixed-point steps
        dx = min(dx_max, dx * math.sqrt(n0 / n_target))
        spec = builtin_spec("paper-stokes", {"resolution.dx": round(dx, 6)})
        n0 = _count(spec)
        if dx >= dx_max:
            break
    return spec


def with_kernel(spec, kernel: str):
    """The same case with numerics.kernel set (method.md: the Gaussian, 3h, is the default; Wendland C2,
    2h, the cheaper option): the pair evaluations per second compare kernels of different support."""
    from engine.case import resolve_case

    return resolve_case(spec, {"numerics.kernel": kernel})


# ------------------------------------------------------------- measuring

def memory_per_particle(sim) -> float:
    """Bytes of every array the simulation holds (particles with spare capacity, lists, buffers,
    scene) per particle."""
    seen: dict[int, int] = {}
    for owner in (sim, sim.P, sim.nlist, sim.mlist, sim.scene, sim.grid):
        for value in vars(owner).values():
            if isinstance(value, np.ndarray):
                seen[id(value)] = value.nbytes
    return sum(seen.values()) / max(sim.P.n, 1)


def support_pairs(sim) -> int:
    """Directed pairs (i mobile, j any live particle, |r_ij| < support) in the current state."""
    from engine.neighbors import CellGrid, NeighborList, bin_particles

    P = sim.P
    n = P.n
    grid = CellGrid(*sim.scene.bounds, cell=sim.rc)
    cell_id = np.zeros(n, dtype=np.int64)
    order = np.zeros(n, dtype=np.int64)
    bin_particles(P.x, P.z, n, grid.x_lo, grid.z_lo, 1.0 / grid.cell, grid.ncx, grid.ncz, cell_id,
                  grid.cell_start, grid.cursor, order)
    kind = np.where(P.kind[:n] < 0, -99, P.kind[:n]).astype(P.kind.dtype)  # deleted particles (kind < 0) skipped
    nl = NeighborList(n, int(math.pi * (sim.rc / sim.scene.dx) ** 2) + 16)
    nl.build(P.x, P.z, P.ng, n, P.x, P.z, kind, -99, grid, order, sim.rc, True)
    live = kind[P.ng:n] >= 0
    return int(nl.nnb[P.ng:n][live].sum())


@numba.njit(cache=True)
def _listed_in_support(n, x, z, nbr, nnb, rc2):
    listed = 0
    inside = 0
    for i in range(n):
        for k in range(nnb[i]):
            j = nbr[i, k]
            listed += 1
            if (x[i] - x[j]) ** 2 + (z[i] - z[j]) ** 2 < rc2:
                inside += 1
    return listed, inside


def list_support_fraction(sim) -> float:
    """Share of the Verlet list's pairs (support + skin) that lie inside the kernel support now: the
    pair passes skip the rest. A fresh lattice puts whole rings of neighbours in the skin (0.82 on
    paper-stokes at dx0 = 0.01 m), a developed wave far fewer (0.91 at t = 4 s), so a lattice times
    ~10 % less pair work per listed pair than a real run."""
    P = sim.P
    listed, inside = _listed_in_support(P.n, P.x, P.z, sim.nlist.nbr, sim.nlist.nnb, sim.rc ** 2)
    return inside / max(listed, 1)


def _advance(sim) -> None:
    """One step of `Simulation.run`'s loop: sample when due, then step up to the next sample time."""
    if sim.sampler.due(sim.t):
        sim.sample()
        sim.sampler.advance()
    sim.step(sim.sampler.next_time - sim.t)


def measure(spec, threads: int, steps: int, warmup: int) -> dict:
    from engine.simulation import Simulation

    numba.set_num_threads(threads)
    t0 = time.perf_counter()
    sim = Simulation(spec)
    setup_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(warmup):
        _advance(sim)
    compile_s = time.perf_counter() - t0
    t_start = sim.t
    for k in sim.timings:
        sim.timings[k] = 0.0
    n_sum = 0
    pairs0 = support_pairs(sim)
    t0 = time.perf_counter()
    for _ in range(steps):
        _advance(sim)
        n_sum += sim.P.n
    wall = time.perf_counter() - t0
    pairs = 0.5 * (pairs0 + support_pairs(sim)) * 2 * steps  # two evaluations per step
    P = sim.P
    return {
        "particles": P.n, "fluid": int((P.kind[P.ng:P.n] == 0).sum()), "ghosts": P.ng, "threads": threads,
        "steps": steps, "wall_s": wall, "setup_s": setup_s, "compile_s": compile_s,
        "particle_steps_per_s": n_sum / wall, "pair_evals_per_s": pairs / wall,
        "neighbours_mean": pairs / (2 * steps) / max(P.n - P.ng, 1), "dt": sim.t / max(sim.steps, 1),
        "bytes_per_particle": memory_per_particle(sim),
        "list_in_support": list_support_fraction(sim), "t_start": t_start,
        "phases_s": {k: sim.timings.get(k, 0.0) for k in PHASES},
    }


# ---------------------------------------------------------------- report

def machine() -> str:
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__)))).stdout.strip()
    except OSError:
        commit = "?"
    return (f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
            f"numba {numba.__version__} ({numba.config.THREADING_LAYER} layer, max {numba.config.NUMBA_NUM_THREADS} "
            f"threads), numpy {np.__version__}, python {platform.python_version()}, commit {commit or '?'}")


def print_row(scene: str, r: dict) -> None:
    step_ms = 1e3 * r["wall_s"] / r["steps"]
    print(f"{scene:12s} particles {r['particles']:>9,d}  threads {r['threads']}  steps {r['steps']:>4d}  "
          f"wall {r['wall_s']:8.3f} s  particle-steps/s {r['particle_steps_per_s']:12,.0f}  "
          f"pair-evals/s {r['pair_evals_per_s']:14,.0f}  compile {r['compile_s']:6.2f} s")
    ph = r["phases_s"]
    other = max(r["wall_s"] - sum(ph.values()), 0.0)
    parts = [f"{k} {1e3 * v / r['steps']:.2f}" for k, v in ph.items()] + [f"other {1e3 * other / r['steps']:.2f}"]
    print(f"{'':12s}   step {step_ms:.2f} ms = " + ", ".join(parts) + " (ms/step)")
    print(f"{'':12s}   fluid {r['fluid']:,d}, ghosts {r['ghosts']:,d}, {r['neighbours_mean']:.1f} neighbours/particle, "
          f"dt {r['dt']:.3g} s, {r['bytes_per_particle']:.0f} bytes/particle, setup {r['setup_s']:.2f} s")
    print(f"{'':12s}   timed from t = {r['t_start']:.3f} s; {100 * r['list_in_support']:.1f} % of the listed pairs "
          f"inside the support (the rest is the Verlet skin)")
    sys.stdout.flush()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.throughput", description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, nargs="+", default=None, help="target particle counts (default 30000)")
    ap.add_argument("--threads", type=int, nargs="+", default=None, help="Numba thread counts (default 1 2)")
    ap.add_argument("--steps", type=int, default=None, help="timed steps per measurement (default 20)")
    ap.add_argument("--warmup", type=int, default=2, help="untimed steps first (compilation, cache loading); "
                    "thousands of them time a developed wave instead of the initial lattice")
    ap.add_argument("--scene", choices=("still_water", "paper_stokes", "both"), default="both")
    ap.add_argument("--dx", type=float, default=0.01, help="still-water particle spacing (m)")
    ap.add_argument("--tiny", action="store_true", help="CI smoke run: ~2,000 particles, a few steps")
    ap.add_argument("--kernel", choices=("gaussian", "wendland"), default="gaussian",
                    help="smoothing kernel (numerics.kernel; default the method's Gaussian)")
    a = ap.parse_args(argv)
    if a.tiny:
        particles, threads, steps = a.particles or [2000], a.threads or [numba.config.NUMBA_NUM_THREADS], a.steps or 3
    else:
        particles, threads, steps = a.particles or [30000], a.threads or [1, 2], a.steps or 20
    tmax = numba.config.NUMBA_NUM_THREADS
    for t in threads:
        if not 1 <= t <= tmax:
            ap.error(f"--threads {t}: this process allows 1..{tmax} (NUMBA_NUM_THREADS)")
    scenes = ("still_water", "paper_stokes") if a.scene == "both" else (a.scene,)
    print(machine())
    print(f"kernel {a.kernel}; warm-up {a.warmup} step(s) untimed; phases from Simulation.timings; "
          "pair-evals = pairs (mobile i, any j) within the kernel support x 2 evaluations per step")
    for scene in scenes:
        for n in particles:
            spec = with_kernel(still_water_spec(n, a.dx) if scene == "still_water" else paper_stokes_spec(n),
                               a.kernel)
            for t in threads:
                try:
                    r = measure(spec, t, steps, a.warmup)
                except ImportError as e:
                    if scene == "paper_stokes" and (e.name or "").startswith("engine.boundary"):
                        print("paper_stokes: open boundary not available")
                        break
                    raise
                print_row(scene, r)
            else:
                continue
            break
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
