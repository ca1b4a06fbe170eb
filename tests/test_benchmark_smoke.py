"""CI keeps the throughput benchmark working (issue 8): it runs at a tiny size and prints; no timing is asserted."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_tiny_benchmark_prints_particle_steps_per_second():
    out = subprocess.run([sys.executable, "-m", "benchmarks.throughput", "--tiny"], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    rows = [ln for ln in out.stdout.splitlines() if ln.startswith("still_water ")]
    assert rows, out.stdout
    m = re.search(r"particle-steps/s\s+([\d,]+)", rows[0])
    assert m and int(m.group(1).replace(",", "")) > 0
    assert re.search(r"particles\s+[\d,]+", rows[0]) and "pair-evals/s" in rows[0]
    for phase in ("neighbors", "walls", "density_gradient", "forces", "integration", "open_boundary", "diagnostics"):
        assert phase in out.stdout
    # paper_stokes either ran or said why not
    assert re.search(r"^paper_stokes( |: open boundary not available)", out.stdout, re.M), out.stdout
