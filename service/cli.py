"""The `wavetank` command line: run, cases, study, campaign, plan, serve, gc.

Exit codes: 0 completed, 2 invalid input (one line saying what to fix), 3 diverged.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

EXIT_OK, EXIT_INVALID, EXIT_DIVERGED = 0, 2, 3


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


def cmd_run(args) -> int:
    from workflows.specs import SpecError, parse_sets, resolve

    try:
        spec = resolve(args.case, parse_sets(args.set))
    except SpecError as e:
        print(f"wavetank: invalid case: {e}", file=sys.stderr)
        return EXIT_INVALID
    from engine.case import case_warnings
    from workflows.runner import run_case

    for warning in case_warnings(spec):
        print(f"wavetank: warning: {warning}", file=sys.stderr)
    out = Path(args.out or Path("runs") / spec.name)
    bar, update = _progress_bar(spec.duration)
    try:
        summary = run_case(spec, out, progress=update, snapshots=args.snapshots)
    except OSError as e:
        bar.close()
        print(f"wavetank: cannot write results to {out}: {e}", file=sys.stderr)
        return EXIT_INVALID
    bar.close()
    keys = ("status", "particles", "steps", "wall_time_s", "particle_steps_per_s", "dx", "c0", "dt_mean",
            "water_level_drift_m", "mass_change_rel", "mae_a", "mae_p", "reflection_coefficient",
            "runup_m", "runup_hunt_m", "runup_ratio", "wave_height_G1_m", "shoaling_G1_m", "boundary_pressure_noise")
    keys = tuple(k for k in keys if k in summary)
    print(json.dumps({k: summary.get(k) for k in keys}, indent=2))
    print(f"results in {out}/ (gauges.nc, summary.json, case.yaml)")
    if summary["status"] == "diverged":
        print(f"wavetank: diverged: {summary['reason']}", file=sys.stderr)
        return EXIT_DIVERGED
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="wavetank", description="delta-SPH numerical wave tank with an open relaxation boundary")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run one case (a built-in name or a YAML/JSON file)")
    r.add_argument("case")
    r.add_argument("--out", help="output directory (default runs/<case name>)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a dotted key; VALUE is YAML")
    r.add_argument("--snapshots", action="store_true", help="also write particle snapshots (PNG and VTK)")
    r.set_defaults(func=cmd_run)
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
