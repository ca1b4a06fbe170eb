"""CI keeps the throughput benchmark working: it runs at a tiny size and prints; no timing is asserted."""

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


def _pairs_per_particle_step(*args):
    out = subprocess.run([sys.executable, "-m", "benchmarks.throughput", "--tiny", "--scene", "still_water", *args],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    row = next(ln for ln in out.stdout.splitlines() if ln.startswith("still_water "))
    ps = float(re.search(r"particle-steps/s\s+([\d,]+)", row).group(1).replace(",", ""))
    pe = float(re.search(r"pair-evals/s\s+([\d,]+)", row).group(1).replace(",", ""))
    return pe / ps, out.stdout


def test_the_benchmark_takes_the_kernel_and_counts_its_support():
    """--kernel wendland: the pair evaluations follow the support, 2h against the Gaussian's 3h. On the
    square lattice at h = 1.2 dx0 that is 20 neighbours within 2.4 dx0 against 36 within 3.6 dx0 (0.56;
    the continuum's (2/3)^2 = 0.44); a tiny tank, mostly surface and walls, measured 0.65."""
    gauss, _ = _pairs_per_particle_step()
    wend, text = _pairs_per_particle_step("--kernel", "wendland")
    assert "kernel wendland" in text
    assert 0.45 < wend / gauss < 0.75, (wend, gauss)
