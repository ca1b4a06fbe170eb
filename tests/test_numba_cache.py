"""Numba kernels are cached on disk: a second process loads them and compiles nothing.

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
import json, sys
from numba.core.dispatcher import Dispatcher
from engine.cases import builtin_spec
from engine.simulation import Simulation

spec = builtin_spec("still-water", {
    "water_depth": 0.2, "tank.length": 0.2, "resolution.dx": 0.02, "duration": 0.01,
    "gauges": [{"name": "g", "x": 0.1}], "probes": [{"name": "p", "x": 0.1, "z": -0.15}],
})
res = Simulation(spec).run()
assert res.status == "completed", res.reason
# every njit kernel of the engine that this process used (wrappers and kernels alike: found by type)
stats = {}
for modname, mod in list(sys.modules.items()):
    if not (modname == "engine" or modname.startswith("engine.")):
        continue
    for name, obj in vars(mod).items():
        if isinstance(obj, Dispatcher) and obj.__module__ == modname and obj.signatures:
            st = obj.stats
            stats[f"{modname}.{name}"] = {"hits": sum(st.cache_hits.values()), "misses": sum(st.cache_misses.values())}
print(json.dumps(stats))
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
    # the passes of a step: each of these modules has at least one kernel that the run called
    for module in ("engine.kernels.forces", "engine.kernels.density_gradient", "engine.kernels.ghosts",
                   "engine.neighbors", "engine.integrators", "engine.diagnostics.gauges", "engine.diagnostics.guard"):
        assert any(name.startswith(module + ".") for name in stats), f"no kernel of {module} ran: {sorted(stats)}"
    recompiled = {name: s for name, s in stats.items() if s["misses"] or not s["hits"]}
    assert not recompiled, f"recompiled in the second process: {recompiled}"
