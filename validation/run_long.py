"""Long runs that survive a killed session: one case as a checkpointed, resumable `run_case`.

    python -m validation.run_long paper-stokes --set resolution.dx=0.02 --set duration=60 \\
        --out runs/long/paper_stokes_60s_dx0.02 --checkpoint-every 2

The particle state is written to OUT/checkpoint.npz every so many simulated seconds (atomically);
running the same command again resumes from it (same case, engine version and Numba thread count
give the same gauges as an uninterrupted run). Prints the summary's headline figures as JSON.

    python -m validation.run_long paper-beach --set resolution.dx=0.01 --set numerics.dt=null \\
        --out runs/beach01_cfl --restart-from runs/beach01/checkpoint.npz

--restart-from starts from a checkpoint of the same case with another time stepping or duration (a run whose
fixed dt broke the stability bound, continued with the CFL step), when OUT holds no checkpoint of the case
to resume; the restart (time, changed fields, source) is kept in summary.json under checkpoints.restarts.
A checkpoint that differs in anything else is refused (exit 2).

--keep-final keeps the end state of a completed run as OUT/final.npz, so that the run can be lengthened later
without starting again from t = 0 (a 20 s run taken on to 40 s):

    python -m validation.run_long paper-beach --set resolution.dx=0.02 --set numerics.dt=null \\
        --set duration=40 --out runs/beach02 --restart-from runs/beach02 --keep-final
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from workflows.checkpoints import RestartError
from workflows.runner import run_case
from workflows.specs import parse_sets, resolve

KEYS = ("status", "reason_code", "reason", "t_end", "wall_time_s", "mae_a", "mae_p", "reflection_coefficient",
        "wave_height_m", "water_level_drift_m", "mass_change_rel", "particles", "particle_steps_per_s")


def progress_printer(every_s: float, file=None):
    """A `run_case` progress callback that prints one line every every_s seconds of wall time."""
    last = None  # (wall, t, steps) at the last line, or at the first call

    def report(info: dict) -> None:
        nonlocal last
        now = time.perf_counter()
        if last is not None and now - last[0] < every_s:
            return
        if last is not None:
            wall = now - last[0]
            sim_rate = (info["t"] - last[1]) / wall if wall > 0 else 0.0
            left = (info["duration"] - info["t"]) / sim_rate if sim_rate > 0 else float("inf")
            steps_s = (info["steps"] - last[2]) / wall if wall > 0 else 0.0
            print(f"run_long: t = {info['t']:.3f} of {info['duration']:g} s, {info['steps']} steps, "
                  f"{info['particles']} particles, {steps_s * info['particles'] / 1e6:.2f} M particle-steps/s, "
                  f"{left / 60:.1f} min left", file=file or sys.stderr, flush=True)
        last = (now, info["t"], info["steps"])

    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", required=True)
    ap.add_argument("--checkpoint-every", type=float, default=2.0, metavar="S")
    ap.add_argument("--snapshots", action="store_true",
                    help="also write particle snapshots (VTK every T/2, the pressure picture), as wavetank run "
                         "--snapshots; a checkpoint taken with snapshots resumes only with them")
    ap.add_argument("--restart-from", metavar="CHECKPOINT",
                    help="a checkpoint (file or run directory) of this case with another dt, CFL or duration to start "
                         "from when OUT has none of the case to resume")
    ap.add_argument("--keep-final", action="store_true",
                    help="keep the end state of a completed run as OUT/final.npz, to lengthen it later with "
                         "--set duration=... --restart-from OUT")
    ap.add_argument("--progress", type=float, metavar="S",
                    help="print a line to stderr every S seconds of wall time: simulated time, steps, "
                         "particle-steps/s and the time left at that pace")
    args = ap.parse_args(argv)
    spec = resolve(args.case, parse_sets(args.set))
    try:
        s = run_case(spec, args.out, checkpoint_every_s=args.checkpoint_every, snapshots=args.snapshots,
                     restart_from=args.restart_from, keep_final=args.keep_final,
                     progress=progress_printer(args.progress) if args.progress else None)
    except RestartError as e:
        print(f"run_long: --restart-from: {e}", file=sys.stderr)
        return 2
    print(json.dumps({k: s.get(k) for k in KEYS}))
    final_error = (s.get("checkpoints") or {}).get("final_error")
    if final_error:
        print(f"run_long: --keep-final: the end state was not kept ({final_error}); the run's files are written",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
