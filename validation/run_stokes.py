"""Validation runs of the open relaxation boundary: paper-stokes and other waves.

    python -m validation.run_stokes --dx 0.02 0.01 --duration 20 --out validation-runs
    python -m validation.run_stokes --boundary open_relaxation relaxation_only open_only --dx 0.02
    python -m validation.run_stokes --set wave.period=0.9 --set wave.height=0.06 --dx 0.01
    python -m validation.run_stokes --coarse        # what CI runs: dx0 = 0.04 m, 8 s

Each run writes gauges.nc, summary.json and case.yaml into OUT/<label>/ and prints a
markdown table row: MAE_a, MAE_p, K_r, drift, mass change, wall time, particle-steps/s.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from workflows.runner import run_case
from workflows.specs import parse_sets, resolve

HEADER = ("| case | boundary | dx0 (m) | T (s) | H (m) | duration (s) | status | MAE_a | MAE_p | H_gauge/H | K_r | "
          "drift/H | mass change | particles | wall (s) | particle-steps/s |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")


def _pct(v):
    return "–" if v is None else f"{100 * v:.2f} %"


def row(spec, s) -> str:
    H = spec.wave.height
    hr = None if s.get("wave_height_m") is None else s["wave_height_m"] / H
    drift = None if s.get("water_level_drift_m") is None else s["water_level_drift_m"] / H
    return (f"| {spec.name} | {spec.boundary} | {spec.resolution.dx:g} | {spec.wave.period:g} | {H:g} | {spec.duration:g} | "
            f"{s['status']} | {_pct(s.get('mae_a'))} | {_pct(s.get('mae_p'))} | {'–' if hr is None else f'{hr:.3f}'} | "
            f"{_pct(s.get('reflection_coefficient'))} | {_pct(drift)} | {_pct(s.get('mass_change_rel'))} | "
            f"{s['particles']} | {s['wall_time_s']:.0f} | {s['particle_steps_per_s']:.3g} |")


def _progress_printer(label: str, every_s: float = 60.0):
    last = [0.0]

    def show(info: dict) -> None:
        now = time.monotonic()
        if now - last[0] >= every_s:
            last[0] = now
            print(f"# {label}: t = {info['t']:.2f} / {info['duration']:g} s, {info['particles']} particles, "
                  f"{info['steps_per_s']:.0f} steps/s", file=sys.stderr, flush=True)

    return show


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case", nargs="?", default="paper-stokes")
    ap.add_argument("--dx", type=float, nargs="+", default=[0.02, 0.01])
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--boundary", nargs="+", default=[None])
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", default="runs/validation")
    ap.add_argument("--coarse", action="store_true", help="CI size: dx0 = 0.04 m, 9.5 s")
    args = ap.parse_args(argv)
    if args.coarse:
        args.dx, args.duration = [0.04], 9.5
    print(HEADER, flush=True)
    for boundary in args.boundary:
        for dx in args.dx:
            over = parse_sets(args.set)
            over["resolution.dx"] = dx
            if args.duration is not None:
                over["duration"] = args.duration
            if boundary:
                over["boundary"] = boundary
            spec = resolve(args.case, over)
            label = f"{spec.name}_{spec.boundary}_dx{dx:g}_T{spec.wave.period:g}_H{spec.wave.height:g}_{spec.duration:g}s"
            summary = run_case(spec, Path(args.out) / label, progress=_progress_printer(label))
            print(row(spec, summary), flush=True)
            (Path(args.out) / label / "row.md").write_text(row(spec, summary) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
