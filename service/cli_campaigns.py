"""`wavetank study`, `wavetank campaign` and `wavetank plan` (registered into service.cli).

    wavetank study CASE --dx 0.04 0.02 0.01 [--scheduler ADDR] [--out DIR]
    wavetank campaign CAMPAIGN.yaml [--scheduler ADDR] [--out DIR]
    wavetank plan CASE --target-mae 0.02

Bad input exits 2 with one line on stderr; a campaign whose runs diverge or fail
still completes (exit 0) and says so.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

EXIT_OK, EXIT_INVALID = 0, 2


def _fail(message: str) -> int:
    print(f"wavetank: {message}", file=sys.stderr)
    return EXIT_INVALID


def _campaign_bar(name: str):
    """A tqdm bar of runs done / total whose postfix shows the running runs' simulated time."""
    from tqdm import tqdm

    bar = tqdm(total=0, unit="run", desc=name, file=sys.stderr, disable=None,
               bar_format="{desc}: {n}/{total} runs |{bar}| {elapsed} {postfix}")

    def update(info: dict) -> None:
        bar.total = info["total"]
        bar.n = info["done"]
        running = [f"{_label(r['label'])} {r['t']:.2f}/{r['duration']:.2f} s" for r in info["running"]]
        failed = f"{info['failed']} failed; " if info["failed"] else ""
        bar.set_postfix_str(failed + ("; ".join(running) if running else ""), refresh=False)
        bar.refresh()

    return bar, update


def _label(label: dict) -> str:
    return ",".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in label.items())


def _pct(v) -> str:
    return "-" if v is None or v != v else f"{100 * v:.3g} %"


def _print_result(result) -> None:
    print(f"{'run':32s} {'status':10s} {'outcome':11s} {'wall (s)':>9s} {'MAE_a':>9s} {'MAE_p':>9s}  key")
    for run in result.report["runs"]:
        m = run["metrics"]
        wall = "-" if m.get("wall_time_s") is None else f"{m['wall_time_s']:.3g}"
        print(f"{_label(run['label']):32s} {run['status']:10s} {run['outcome']:11s} {wall:>9s} "
              f"{_pct(m.get('mae_a')):>9s} {_pct(m.get('mae_p')):>9s}  {run['key']}")
        if run["status"] in ("failed", "diverged") and run.get("reason"):
            print(f"    {run['reason']}")
    gci = (result.report.get("analysis") or {}).get("gci")
    if gci:
        for name, g in (gci.get("gauges") or {}).items():
            order = "-" if g.get("order") is None else f"{g['order']:.3g}"
            print(f"GCI {gci['quantity']} at {name}: order {order}, GCI fine {_pct(g.get('gci_fine'))}, "
                  f"extrapolated {g.get('f_extrapolated')} {('(' + g['note'] + ')') if g.get('note') else ''}")
        if not gci.get("gauges"):
            print(f"GCI: {gci.get('note')}")
    print(f"computed {result.n_computed} of {len(result.rows)} runs "
          f"({len(result.rows) - result.n_computed - result.n_failed} from the store, {result.n_failed} failed)")
    print(f"results in {result.out_dir}/ (campaign.nc, report.html, report.json, figures)")


def _execute(campaign, args) -> int:
    from workflows.campaigns import run_campaign
    from workflows.store import default_store_root

    store_root = Path(args.store) if args.store else default_store_root()
    out = Path(args.out) if args.out else Path("campaigns") / campaign.name
    bar, update = _campaign_bar(campaign.name)
    try:
        result = run_campaign(campaign, store_root, progress=update, out_dir=out, scheduler=args.scheduler)
    except OSError as e:  # an unwritable store or out dir (the message names the path), or no scheduler
        bar.close()
        return _fail(f"campaign {campaign.name}: {str(e).splitlines()[0] if str(e) else type(e).__name__}")
    bar.close()
    _print_result(result)
    return EXIT_OK


def cmd_study(args) -> int:
    from workflows.campaigns import expand, study_campaign
    from workflows.specs import SpecError, parse_sets

    try:
        campaign = study_campaign(args.case, args.dx, parse_sets(args.set), name=args.name)
        runs = expand(campaign)
    except SpecError as e:
        return _fail(f"invalid study: {e}")
    _warn_runs(runs)
    return _execute(campaign, args)


def _warn_runs(runs) -> None:
    """The runs whose duration leaves too short an analysis window, or that set an experimental option, one
    line each on stderr."""
    from engine.case import experimental_warnings, window_warning

    for label, spec in runs:
        short = window_warning(spec)
        for w in experimental_warnings(spec) + ([short] if short is not None else []):
            print(f"wavetank: warning: run {', '.join(f'{k}={v}' for k, v in label.items())}: {w}", file=sys.stderr)


def cmd_campaign(args) -> int:
    from workflows.campaigns import expand, load_campaign
    from workflows.specs import SpecError

    try:
        campaign = load_campaign(args.file)
        runs = expand(campaign)
    except SpecError as e:
        return _fail(f"invalid campaign: {e}")
    _warn_runs(runs)
    return _execute(campaign, args)


def _print_plan(p: dict) -> None:
    print(f"case {p['case']}, target MAE {_pct(p['target_mae'])} (max of MAE_a, MAE_p)")
    if p["recommended_dx"] is not None:
        est = p["estimate"]
        print(f"recommended dx0 = {p['recommended_dx']:g} m (basis: {p['basis']}; predicted error "
              f"{_pct(p['predicted_error'])})")
        if est.get("valid"):
            print(f"  about {est['particles']:,} particles, {est['steps']:,} steps, "
                  f"{est['wall_time_s']:.3g} s wall time at {p['rate']['particle_steps_per_s']:.3g} particle-steps/s "
                  f"({p['rate']['basis']})")
    else:
        print(f"no recommendation (basis: {p['basis']})")
    if p["note"]:
        print(f"note: {p['note']}")
    if p["records"]:
        print("on record: " + ", ".join(f"dx {r['dx']:g} m: {_pct(r['error'])} ({r['status']})" for r in p["records"]))
    print(f"{'dx (m)':>8s} {'particles':>11s} {'steps':>9s} {'wall (s)':>10s}")
    for e in p["estimates"]:
        if e["valid"]:
            print(f"{e['dx']:8g} {e['particles']:11,d} {e['steps']:9,d} {e['wall_time_s']:10.3g}")
        else:
            print(f"{e['dx']:8g}   refused: {e['reason']}")


def cmd_plan(args) -> int:
    from workflows.planner import plan
    from workflows.specs import SpecError, parse_sets, resolve
    from workflows.store import Store, default_store_root

    if not (0 < args.target_mae < 1):
        return _fail(f"--target-mae {args.target_mae:g}: give a fraction between 0 and 1 (0.02 for 2 %)")
    try:
        spec = resolve(args.case, parse_sets(args.set))
    except SpecError as e:
        return _fail(f"invalid case: {e}")
    result = plan(spec, args.target_mae, Store(args.store or default_store_root()))
    if args.json:
        from validation.report import to_json

        sys.stdout.write(to_json(result))
    else:
        _print_plan(result)
    return EXIT_OK


def cmd_adopt(args) -> int:
    from workflows.store import Store, default_store_root

    store = Store(args.store or default_store_root())
    for d in args.dirs:
        try:
            key, new = store.adopt(d)
        except (ValueError, OSError) as e:
            return _fail(f"cannot adopt {d}: {e}")
        print(f"{d}: {'stored as' if new else 'already in the store as'} {key}")
    return EXIT_OK


def _common(p, out_help: str) -> None:
    p.add_argument("--scheduler", metavar="ADDR",
                   help="Dask scheduler (tcp://HOST:PORT or a scheduler JSON file); default $WAVETANK_SCHEDULER, "
                        "else an embedded LocalCluster")
    p.add_argument("--out", metavar="DIR", help=out_help)
    p.add_argument("--store", metavar="DIR", help="run store (default $WAVETANK_DATA/store, i.e. var/store)")


def register(sub) -> None:
    s = sub.add_parser("study", help="resolution study of a case: runs, GCI, report")
    s.add_argument("case", help="a built-in case name or a YAML/JSON case file")
    s.add_argument("--dx", type=float, nargs="+", metavar="DX", help="dx0 values in m (default 0.04 0.02 0.01)")
    s.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a dotted key of the case; VALUE is YAML")
    s.add_argument("--name", help="campaign name (default <case>-study)")
    _common(s, "output directory (default campaigns/<case>-study)")
    s.set_defaults(func=cmd_study)
    c = sub.add_parser("campaign", help="run a campaign file (resolution, methods or stability)")
    c.add_argument("file", help="campaign YAML/JSON: name, kind, case, set, dx, methods, grid")
    _common(c, "output directory (default campaigns/<name>)")
    c.set_defaults(func=cmd_campaign)
    p = sub.add_parser("plan", help="recommend the coarsest dx0 meeting a target MAE, with its cost")
    p.add_argument("case", help="a built-in case name or a YAML/JSON case file")
    p.add_argument("--target-mae", type=float, required=True, metavar="FRACTION",
                   help="target max(MAE_a, MAE_p) as a fraction (0.02 for 2 %%)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a dotted key of the case")
    p.add_argument("--store", metavar="DIR", help="run store (default $WAVETANK_DATA/store)")
    p.add_argument("--json", action="store_true", help="print the plan as JSON")
    p.set_defaults(func=cmd_plan)
    a = sub.add_parser("adopt", help="put runs made outside the store (wavetank run --out) into it")
    a.add_argument("dirs", nargs="+", metavar="DIR", help="run directories: case.yaml, gauges.nc, summary.json")
    a.add_argument("--store", metavar="DIR", help="run store (default $WAVETANK_DATA/store)")
    a.set_defaults(func=cmd_adopt)
