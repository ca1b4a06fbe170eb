"""Run stability cases and print their rows for docs/reliability.md.

    NUMBA_NUM_THREADS=1 python -m tests.stability.table                 # the quick (CI) cases
    NUMBA_NUM_THREADS=1 python -m tests.stability.table --slow          # the slow ones as well
    NUMBA_NUM_THREADS=1 python -m tests.stability.table --found         # and the failing settings found
    NUMBA_NUM_THREADS=1 python -m tests.stability.table NAME [NAME ...] # chosen cases (tests/stability/cases.py)

One markdown row per case: expected and observed status / reason code, simulated time of the stop, the
guard's last level drift and KE against their bounds, particles and wall time. --json FILE also writes them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from engine.cases import builtin_spec
from engine.simulation import Simulation
from tests.stability.cases import ALL, FOUND


def run_case(case) -> dict:
    spec = builtin_spec(case.case, case.overrides)
    t0 = time.perf_counter()
    sim = Simulation(spec)
    res = sim.run()
    g = sim.physics_guard
    return {"name": case.name, "expected": case.code or case.status, "status": res.status, "code": res.reason_code,
            "ok": res.status == case.status and res.reason_code == case.code, "t_end": res.t_end,
            "duration": spec.duration, "reason": res.reason, "level_drift_m": g.level_drift,
            "level_bound_m": g.level_bound, "ke": g.kinetic_energy, "ke_bound": g.energy_bound,
            "particles": res.particles, "steps": res.steps, "wall_s": time.perf_counter() - t0}


def row(r: dict) -> str:
    got = r["code"] or r["status"]
    return (f"| {r['name']} | {r['expected']} | {got} | {'yes' if r['ok'] else '**NO**'} | "
            f"{r['t_end']:.3f} / {r['duration']:g} | {r['level_drift_m']:+.4f} / {r['level_bound_m']:.3f} | "
            f"{r['ke']:.3g} / {r['ke_bound']:.3g} | {r['particles']} | {r['wall_s']:.0f} |")


HEADER = ("| case | expected | observed | caught | t stop / duration (s) | level drift / bound (m) | "
          "KE / bound (J/m) | particles | wall (s) |\n|---|---|---|---|---|---|---|---|---|")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*")
    ap.add_argument("--slow", action="store_true", help="include the slow cases")
    ap.add_argument("--found", action="store_true", help="include the failing settings outside the suite (FOUND)")
    ap.add_argument("--json", help="also write the rows to this file")
    args = ap.parse_args(argv)
    found = {c.name for c in FOUND}
    names = args.names or [n for n, c in ALL.items() if (args.slow or not c.slow) and (args.found or n not in found)]
    unknown = [n for n in names if n not in ALL]
    if unknown:
        print(f"unknown case(s) {unknown}; known: {', '.join(ALL)}", file=sys.stderr)
        return 2
    print(HEADER, flush=True)
    rows = []
    for n in names:
        r = run_case(ALL[n])
        rows.append(r)
        print(row(r), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
