"""Numba kernels are cached on disk: a second process loads them and compiles nothing (issue 2).

Two fresh interpreters each run a tiny still-water case; the second must find
every main kernel in the cache (`dispatcher.stats`: hits, no misses).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = r"""
import json
from engine.cases import builtin_spec
from engine.simulation import Simulation
from engine.diagnostics import gauges, guard
from engine.kernels import density_gradient, forces, ghosts, smoothing, mls
from engine import integrators, neighbors
from engine.scene import walls

spec = builtin_spec("still-water", {
    "water_depth": 0.2, "tank.length": 0.2, "resolution.dx": 0.02, "duration": 0.01,
    "gauges": [{"name": "g", "x": 0.1}], "probes": [{"name": "p", "x": 0.1, "z": -0.15}],
})
res = Simulation(spec).run()
assert res.status == "completed", res.reason
kernels = {
    "fluid_rates": forces.fluid_rates, "density_gradient": density_gradient.density_gradient,
    "update_ghosts": ghosts.update_ghosts, "linear_mls_weights": mls.linear_mls_weights,
    "kernel_w": smoothing.kernel_w, "kernel_f": smoothing.kernel_f,
    "bin_particles": neighbors.bin_particles, "build_list": neighbors.build_list,
    "save_state": integrators.save_state, "predictor": integrators.predictor, "corrector": integrators.corrector,
    "field_extremes": guard.field_extremes, "surface_levels": gauges.surface_levels,
    "probe_values": gauges.probe_values, "count_behind_walls": walls.count_behind_walls,
}
print(json.dumps({name: {"hits": sum(d.stats.cache_hits.values()), "misses": sum(d.stats.cache_misses.values()),
                         "signatures": len(d.signatures)} for name, d in kernels.items()}))
"""


def _run() -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    out = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT") == "1", reason="JIT disabled (coverage run)")
def test_second_process_compiles_nothing():
    _run()  # the first process may compile (fresh checkout, edited sources) and fills the cache
    stats = _run()
    used = {name: s for name, s in stats.items() if s["signatures"]}
    # the kernels a step calls directly, and ones only inlined into others (kernel_w/f, MLS weights), are
    # loaded from disk or compiled into their callers' cached code
    for name in ("fluid_rates", "density_gradient", "update_ghosts", "bin_particles", "build_list", "predictor",
                 "corrector", "field_extremes", "surface_levels", "probe_values", "count_behind_walls"):
        assert name in used, f"{name} was not called by the tiny run"
    recompiled = {name: s for name, s in used.items() if s["misses"] or not s["hits"]}
    assert not recompiled, f"recompiled in the second process: {recompiled}"
