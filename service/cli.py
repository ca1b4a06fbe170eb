"""The `wavetank` command line: run, info, reanalyse, cases, study, campaign, plan, serve, gc.

Exit codes: 0 completed, 1 completed but --keep-final could not keep the end state, 2 invalid input (one
line saying what to fix), 3 diverged.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

EXIT_OK, EXIT_FINAL_NOT_KEPT, EXIT_INVALID, EXIT_DIVERGED = 0, 1, 2, 3


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        sys.stderr.write(f"wavetank: {message}\n")
        raise SystemExit(EXIT_INVALID)


def _progress_bar(duration: float):
    from tqdm import tqdm

    bar = tqdm(total=round(duration, 3), unit="s sim", bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s {postfix}",
               file=sys.stderr, disable=None)

    def update(info: dict) -> None:
        bar.n = round(min(info["t"], duration), 3)
        bar.set_postfix_str(f"{info['particles']} particles, {info['steps_per_s']:.0f} steps/s", refresh=False)
        bar.refresh()

    return bar, update


def cmd_cases(args) -> int:
    from engine.cases import BUILTIN, DESCRIPTIONS

    for name in sorted(BUILTIN):
        print(f"{name:14s} {DESCRIPTIONS.get(name, '')}")
    return EXIT_OK


def progress_lines(every_s: float, file=None):
    """A run_case progress callback that prints one line every every_s seconds of wall time: simulated time,
    steps, particles, particle-steps/s and the time left at that pace."""
    import time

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
            print(f"wavetank: t = {info['t']:.3f} of {info['duration']:g} s, {info['steps']} steps, "
                  f"{info['particles']} particles, {steps_s * info['particles'] / 1e6:.2f} M particle-steps/s, "
                  f"{left / 60:.1f} min left", file=file or sys.stderr, flush=True)
        last = (now, info["t"], info["steps"])

    return report


def _resumed_case(run_dir: Path):
    """The case of the checkpoint in run_dir (what `--resume DIR` continues)."""
    from engine.case import CaseSpec
    from workflows.checkpoints import checkpoint_path, read_checkpoint

    state = read_checkpoint(checkpoint_path(run_dir))
    if state is None:
        raise ValueError(f"--resume {run_dir}: no checkpoint there ({checkpoint_path(run_dir)})")
    return CaseSpec.model_validate_json(str(state["case"]))


def cmd_run(args) -> int:
    from workflows.specs import SpecError, parse_sets, resolve

    if args.case is None and args.resume is None:
        print("wavetank: run: give a CASE, or --resume DIR", file=sys.stderr)
        return EXIT_INVALID
    try:
        if args.resume is not None and args.case is None:
            spec = resolve(_resumed_case(Path(args.resume)), parse_sets(args.set))
        else:
            spec = resolve(args.case, parse_sets(args.set))
    except (SpecError, ValueError) as e:
        print(f"wavetank: invalid case: {e}", file=sys.stderr)
        return EXIT_INVALID
    from engine.case import case_warnings
    from workflows.checkpoints import RestartError
    from workflows.runner import run_case

    for warning in case_warnings(spec):
        print(f"wavetank: warning: {warning}", file=sys.stderr)
    out = Path(args.resume or args.out or Path("runs") / spec.name)
    if args.progress:
        bar, update = None, progress_lines(args.progress)
    else:
        bar, update = _progress_bar(spec.duration)
    try:
        summary = run_case(spec, out, progress=update, snapshots=args.snapshots,
                           checkpoint_every_s=args.checkpoint_every, restart_from=args.restart_from,
                           keep_final=args.keep_final)
    except RestartError as e:
        print(f"wavetank: --restart-from: {e}", file=sys.stderr)
        return EXIT_INVALID
    except OSError as e:
        print(f"wavetank: cannot write results to {out}: {e}", file=sys.stderr)
        return EXIT_INVALID
    finally:
        if bar is not None:
            bar.close()
    keys = ("status", "particles", "steps", "wall_time_s", "particle_steps_per_s", "dx", "c0", "dt_mean",
            "water_level_drift_m", "mass_change_rel", "mae_a", "mae_p", "reflection_coefficient",
            "runup_m", "runup_hunt_m", "runup_ratio", "wave_height_G1_m", "shoaling_G1_m", "boundary_pressure_noise")
    keys = tuple(k for k in keys if k in summary)
    print(json.dumps({k: summary.get(k) for k in keys}, indent=2))
    print(f"results in {out}/ (gauges.nc, summary.json, case.yaml)")
    final_error = (summary.get("checkpoints") or {}).get("final_error")
    if final_error:
        print(f"wavetank: --keep-final: the end state was not kept ({final_error}); the run's files are written",
              file=sys.stderr)
        return EXIT_FINAL_NOT_KEPT
    if summary["status"] == "diverged":
        print(f"wavetank: diverged: {summary['reason']}", file=sys.stderr)
        return EXIT_DIVERGED
    return EXIT_OK


def cmd_info(args) -> int:
    from validation.report import jsonable
    from validation.runinfo import load_run, summarise

    rc = EXIT_OK
    for d in map(Path, args.runs):
        try:
            info = summarise(load_run(d, prefer_checkpoint=args.checkpoint))
        except (FileNotFoundError, ValueError, KeyError) as e:
            print(f"wavetank: info: {d}: {e}", file=sys.stderr)
            rc = EXIT_INVALID
            continue
        print(json.dumps(jsonable({"run": str(d), **info})))
    return rc


def cmd_reanalyse(args) -> int:
    from validation.reanalyse import reanalyse, updated_summary
    from validation.report import jsonable
    from workflows.netcdf import write_atomic_bytes

    for d in map(Path, args.runs):
        if not (d / "case.yaml").exists() or not (d / "gauges.nc").exists():
            print(f"wavetank: reanalyse: {d} lacks case.yaml or gauges.nc", file=sys.stderr)
            return EXIT_INVALID
        result = reanalyse(d)
        if args.update and (d / "summary.json").exists():
            summary = updated_summary(json.loads((d / "summary.json").read_text()), result)
            write_atomic_bytes(d / "summary.json", (json.dumps(summary, indent=1) + "\n").encode())
        print(json.dumps(jsonable({"run": str(d), **result})))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="wavetank", description="delta-SPH numerical wave tank with an open relaxation boundary")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run one case (a built-in name or a YAML/JSON file)")
    r.add_argument("case", nargs="?", help="a built-in case or a YAML/JSON case file (optional with --resume)")
    r.add_argument("--out", help="output directory (default runs/<case name>)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a dotted key; VALUE is YAML")
    r.add_argument("--snapshots", action="store_true", help="also write particle snapshots (PNG and VTK)")
    r.add_argument("--checkpoint-every", type=float, metavar="S",
                   help="write the particle state to OUT/checkpoint.npz every S simulated seconds; the same "
                        "command (or --resume OUT) continues from it after a kill")
    r.add_argument("--resume", metavar="DIR",
                   help="continue the run whose checkpoint is in DIR (its case comes from the checkpoint)")
    r.add_argument("--keep-final", action="store_true",
                   help="keep a completed run's end state as OUT/final.npz, to lengthen it later "
                        "(--set duration=... --restart-from OUT)")
    r.add_argument("--restart-from", metavar="CHECKPOINT",
                   help="start from a checkpoint of this case with another dt, CFL or duration")
    r.add_argument("--progress", type=float, metavar="S",
                   help="a progress line on stderr every S seconds of wall time instead of the bar")
    r.set_defaults(func=cmd_run)
    i = sub.add_parser("info", help="figures of a finished or running run (its directory)")
    i.add_argument("runs", nargs="+", metavar="RUN")
    i.add_argument("--checkpoint", action="store_true", help="read the checkpoint even where gauges.nc exists")
    i.set_defaults(func=cmd_info)
    a = sub.add_parser("reanalyse", help="recompute a run's metrics from its gauges.nc with today's analysis")
    a.add_argument("runs", nargs="+", metavar="RUN")
    a.add_argument("--update", action="store_true",
                   help="write the new metrics into summary.json (the old ones kept under reanalysed.previous)")
    a.set_defaults(func=cmd_reanalyse)
    c = sub.add_parser("cases", help="list the built-in cases")
    c.set_defaults(func=cmd_cases)
    # Sub-commands owned by other modules register themselves here (study, campaign, plan, serve, gc).
    import importlib

    for mod in ("service.cli_campaigns", "service.cli_serve", "service.cli_gc"):
        try:
            importlib.import_module(mod).register(sub)
        except ModuleNotFoundError as e:
            if e.name != mod:
                raise
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
