"""`wavetank gc --older-than DAYS [--data DIR] [--dry-run]`: remove old results from the store.

Removes every stored run finished more than DAYS days ago (its summary.json's
time) and whatever is left in the store's tmp/ untouched for as long. Runs that
the service's registry (in the same data directory) has queued or running are
kept. Runs on record whose results are removed keep their rows: their gauges
and summary then answer 409. Exit 0, or 2 with one line for bad input.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

DAY_S = 86400.0


def _days(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of days") from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"{text!r}: give a finite number of days >= 0")
    return v


def cmd_gc(args: argparse.Namespace) -> int:
    from workflows.store import Store

    data = Path(args.data or os.environ.get("WAVETANK_DATA") or "var")
    store = Store(data / "store")
    if not store.root.is_dir():
        print(f"wavetank gc: no store at {store.root}", file=sys.stderr)
        return 2
    keep: set[str] = set()
    registry_path = data / "registry.sqlite"
    if registry_path.is_file():
        from service.registry import Registry

        keep = Registry(registry_path).active_keys()
    result = store.gc(args.older_than * DAY_S, keep=keep, dry_run=args.dry_run)
    verb = "would remove" if args.dry_run else "removed"
    print(f"wavetank gc: {verb} {len(result['runs'])} run(s) and {result['tmp']} temporary item(s) older than "
          f"{args.older_than:g} day(s), {result['bytes'] / 1e6:.1f} MB; kept {len(keep)} active run(s)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("gc", help="remove stored results older than DAYS days (and stale temporary files)")
    p.add_argument("--older-than", type=_days, required=True, metavar="DAYS",
                   help="remove runs finished more than DAYS days ago (0: every run not queued or running)")
    p.add_argument("--data", default=None, metavar="DIR", help="data directory (default $WAVETANK_DATA, else ./var)")
    p.add_argument("--dry-run", action="store_true", help="say what would go, remove nothing")
    p.set_defaults(func=cmd_gc)
