"""Validation run of regular-wave run-up on the 1:6 beach (paper-beach).

    python -m workflows.beach_run --dx 0.02 --out beach-0.02      # 20 periods
    python -m workflows.beach_run --dx 0.01 --out beach-0.01
    python -m workflows.beach_run --coarse --out beach-coarse     # CI-sized

It drives the product the way a user does -- `wavetank run <case> --snapshots`
(python -m service.cli) in a subprocess -- once for paper-beach at the given
dx and once for its still-water companion (validation.beach.still_water_companion:
the same depth, slope, toe and dx, closed, at rest) whose pressure-noise
figure is the floor. Running the CLI rather than importing the runner checks
exactly the path whose outputs the numbers come from; of workflows/ this driver
script uses only the `--set` parser (workflows.specs.parse_sets) and the VTK series'
file name (workflows.snapshots.SERIES_NAME). Each run writes its
directory (summary.json, gauges.nc, case.yaml, runup.csv, snapshots/ with
pressure.png and the VTK series); this script adds beach_validation.json
and prints each figure with its check (docs/results.md, paper-beach).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

from engine.cases import builtin_spec
from validation.beach import shoreline_x, steady_start, still_water_companion
from workflows.snapshots import SERIES_NAME
from workflows.specs import SpecError, parse_sets

RUNUP_TOLERANCE = 0.25  # |R / R_Hunt - 1|
SHOALING_TOLERANCE = 0.10  # |H_G1 / H_shoal - 1|
DRIFT_FRACTION = 0.05  # |drift| / H


def beach_spec(dx: float, periods: float | None, coarse: bool, sets: dict | None = None):
    """paper-beach at dx for `periods` wave periods (default 20; coarse: three steady periods), with
    the case's own overrides `sets` ({dotted key: value}, as `--set`) applied last but for duration.
    The still-water companion is built from this spec, so it shares the overrides' numerics."""
    over: dict = {"resolution.dx": dx}
    if coarse:
        over.update({"numerics.dt": None, "wave.ramp_periods": 1})
    over.update(sets or {})
    base = builtin_spec("paper-beach", over)
    T = base.wave.period
    if periods is None:
        periods = 20 if not coarse else math.ceil(steady_start(base, shoreline_x(base)) / T) + 3
    over["duration"] = periods * T
    return builtin_spec("paper-beach", over)


def run_cli(case_file: Path, out: Path, snapshots: bool = True) -> dict:
    cmd = [sys.executable, "-m", "service.cli", "run", str(case_file), "--out", str(out)]
    if snapshots:
        cmd.append("--snapshots")
    print("+", " ".join(cmd), flush=True)
    proc = subprocess.run(cmd)
    summary_path = out / "summary.json"
    if not summary_path.is_file():
        raise SystemExit(f"beach_run: `wavetank run` exited {proc.returncode} without {summary_path}")
    return json.loads(summary_path.read_text())


def checks(spec, beach: dict, still: dict | None) -> dict:
    H = spec.wave.height
    res: dict = {"status": beach.get("status"), "reason": beach.get("reason"), "dx": beach.get("dx"),
                 "duration_s": spec.duration, "periods": spec.duration / spec.wave.period}
    for key in ("runup_m", "runup_max_m", "runup_particle_m", "runup_hunt_m", "runup_hunt_toe_m", "runup_ratio",
                "runup_ratio_toe", "iribarren_h0", "wave_height_G1_m", "shoaling_G1_m", "wave_height_G1_ratio",
                "wave_height_G2_m", "shoaling_G2_m", "water_level_drift_m", "water_level_drift_net_m",
                "mean_level_G1_m", "setdown_G1_m", "mean_level_G2_m", "setdown_G2_m", "boundary_pressure_noise",
                "boundary_pressure_noise_hf", "boundary_pressure_noise_linear", "slope_particles_behind",
                "wall_time_s", "particles", "reflection_coefficient", "incident_height_m", "incident_height_ratio",
                "reflection_factor_G1", "wave_height_G1_incident_m", "wave_height_G1_incident_ratio"):
        res[key] = beach.get(key)
    if "runup_m" not in beach:
        res["error"] = ("summary.json has no beach keys: run_case does not merge validation.beach.beach_metrics "
                        "(workflows/runner.py)")
    if still is not None:
        res["boundary_pressure_noise_floor"] = still.get("boundary_pressure_noise")
        res["boundary_pressure_noise_hf_floor"] = still.get("boundary_pressure_noise_hf")
        res["still_status"] = still.get("status")

    def within(v, tol):
        return None if v is None else abs(v - 1.0) <= tol

    drift = res["water_level_drift_m"]
    res["pass"] = {
        "no_divergence": res["status"] == "completed",
        "runup_within_25pct_of_hunt": within(res["runup_ratio"], RUNUP_TOLERANCE),
        "G1_within_10pct_of_shoaling": within(res["wave_height_G1_ratio"], SHOALING_TOLERANCE),
        "drift_below_0.05H": None if drift is None else abs(drift) < DRIFT_FRACTION * H,
        # the same less the set-down of the measured wave at G1 and G2 (physics, not drift)
        "net_drift_below_0.05H": (None if res["water_level_drift_net_m"] is None
                                  else abs(res["water_level_drift_net_m"]) < DRIFT_FRACTION * H),
        "no_particle_behind_slope": None if res["slope_particles_behind"] is None else res["slope_particles_behind"] == 0,
    }
    return res


def _fmt(v, unit="", digits=4):
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        return f"{v:.{digits}g}{unit}"
    return f"{v}{unit}"


def report(r: dict) -> str:
    lines = [
        f"paper-beach dx0 = {_fmt(r['dx'], ' m')}, {r['periods']:.0f} periods: status {r['status']}"
        + (f" ({r['reason']})" if r.get("reason") else ""),
        f"  run-up R (mean of per-period maxima) {_fmt(r['runup_m'], ' m')}, max {_fmt(r['runup_max_m'], ' m')}"
        f" (highest-particle estimate {_fmt(r['runup_particle_m'], ' m')})",
        f"  Hunt R = H0 xi0 {_fmt(r['runup_hunt_m'], ' m')} (xi0 {_fmt(r['iribarren_h0'])}), R/R_Hunt "
        f"{_fmt(r['runup_ratio'])}; with the toe height: R_Hunt {_fmt(r['runup_hunt_toe_m'], ' m')}, "
        f"ratio {_fmt(r['runup_ratio_toe'])}",
        f"  G1 height {_fmt(r['wave_height_G1_m'], ' m')} vs linear shoaling {_fmt(r['shoaling_G1_m'], ' m')}"
        f" (ratio {_fmt(r['wave_height_G1_ratio'])}); G2 {_fmt(r['wave_height_G2_m'], ' m')} vs "
        f"{_fmt(r['shoaling_G2_m'], ' m')}",
        f"  on the flat (kr_a, kr_b): incident height {_fmt(r.get('incident_height_m'), ' m')} "
        f"({_fmt(r.get('incident_height_ratio'))} H), K_r {_fmt(r.get('reflection_coefficient'))}; G1's "
        f"standing-wave factor {_fmt(r.get('reflection_factor_G1'))}, G1 incident estimate "
        f"{_fmt(r.get('wave_height_G1_incident_m'), ' m')} (ratio to shoaling {_fmt(r.get('wave_height_G1_incident_ratio'))})",
        f"  water-level drift {_fmt(r['water_level_drift_m'], ' m')}; less the set-down of the measured wave "
        f"{_fmt(r['water_level_drift_net_m'], ' m')} (mean level G1 {_fmt(r['mean_level_G1_m'], ' m')}, set-down "
        f"{_fmt(r['setdown_G1_m'], ' m')}; G2 {_fmt(r['mean_level_G2_m'], ' m')}, {_fmt(r['setdown_G2_m'], ' m')})",
        f"  boundary pressure noise {_fmt(r['boundary_pressure_noise'])} rho0 g H (still-water floor "
        f"{_fmt(r.get('boundary_pressure_noise_floor'))}; a noise-free linear wave gives "
        f"{_fmt(r['boundary_pressure_noise_linear'])}); particle-scale part {_fmt(r['boundary_pressure_noise_hf'])}"
        f" (floor {_fmt(r.get('boundary_pressure_noise_hf_floor'))})",
        "  checks: " + ", ".join(f"{k} {_fmt(v)}" for k, v in r["pass"].items()),
    ]
    if r.get("error"):
        lines.append(f"  error: {r['error']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m workflows.beach_run", description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, default=None, help="particle spacing dx0 in m (default 0.02; coarse 0.04)")
    ap.add_argument("--periods", type=float, default=None, help="run length in wave periods (default 20)")
    ap.add_argument("--out", default=None, help="output directory (default runs/beach-<dx>)")
    ap.add_argument("--coarse", action="store_true", help="CI-sized: dx0 0.04 m, adaptive dt, 1-period ramp, "
                                                           "three steady periods at the shoreline")
    ap.add_argument("--floor-periods", type=float, default=4, help="length of the still-water run (periods)")
    ap.add_argument("--no-floor", action="store_true", help="skip the still-water companion run")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a case key of paper-beach, e.g. numerics.dt=null (repeatable; "
                         "use --dx and --periods for those two)")
    args = ap.parse_args(argv)
    dx = args.dx if args.dx is not None else (0.04 if args.coarse else 0.02)
    try:
        sets = parse_sets(args.set)
        if {"resolution.dx", "duration"} & set(sets):
            raise SpecError("--set resolution.dx / duration: use --dx and --periods")
        spec = beach_spec(dx, args.periods, args.coarse, sets)
    except ValueError as e:  # SpecError and the case validation's one-line errors
        print(f"beach_run: {str(e).splitlines()[0]}", file=sys.stderr)
        return 2
    out = Path(args.out or f"runs/beach-{dx:g}")
    out.mkdir(parents=True, exist_ok=True)
    beach_case = out / "paper-beach.json"
    beach_case.write_text(json.dumps(spec.model_dump(mode="json"), indent=1))
    beach = run_cli(beach_case, out / "beach")
    still = None
    if not args.no_floor:
        sw = still_water_companion(spec, duration=args.floor_periods * spec.wave.period)
        still_case = out / "still-water-beach.json"
        still_case.write_text(json.dumps(sw.model_dump(mode="json"), indent=1))
        still = run_cli(still_case, out / "still")
    r = checks(spec, beach, still)
    r["pictures"] = {"pressure_png": str(out / "beach" / "snapshots" / "pressure.png"),
                     "vtk_series": str(out / "beach" / "snapshots" / SERIES_NAME)}
    (out / "beach_validation.json").write_text(json.dumps(r, indent=2) + "\n")
    print(report(r))
    print(f"written: {out / 'beach_validation.json'}")
    return 0 if r["status"] == "completed" and not r.get("error") else 1


if __name__ == "__main__":
    raise SystemExit(main())
