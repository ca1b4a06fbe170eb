"""Load on a live service: concurrent submissions and reads while two workers are busy.

    python -m benchmarks.service_load [--runs 100] [--reads 1000] [--workers 2] [--check]

Starts `wavetank serve` (embedded cluster with `--workers` workers, a fresh data directory), submits
`--runs` distinct small still-water cases at once (one thread each), then, while the workers compute
them, sends `--reads` reads from 8 threads (a run, the run list, the health). It waits until every run
has ended, reads each run's `completions` in the registry, stops the service with SIGTERM and prints the
p50/p99 latency of the submissions and of the reads, the errors (any non-2xx answer or transport error),
how many runs were completed once, and the SIGTERM time. Targets: 0 errors, every run completed exactly
once, read p99 < 100 ms; `--check` exits 1 when one is missed.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pct(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(len(v) - 1, int(round(q * (len(v) - 1))))]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--reads", type=int, default=1000)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--timeout", type=float, default=1800.0, help="longest wait for the runs to end (s)")
    p.add_argument("--check", action="store_true", help="exit 1 when a target is missed")
    args = p.parse_args(argv)

    data = Path(tempfile.mkdtemp(prefix="wavetank-load-"))
    port = _free_port()
    url = f"http://127.0.0.1:{port}"
    env = {**os.environ, "WAVETANK_DATA": str(data), "WAVETANK_WORKERS": str(args.workers),
           "WAVETANK_MAX_QUEUED_PER_CLIENT": str(max(100, 2 * args.runs)), "PYTHONPATH": str(ROOT)}
    env.pop("WAVETANK_TOKEN", None)
    env.pop("WAVETANK_SCHEDULER", None)
    log = open(data / "service.log", "wb")
    proc = subprocess.Popen([sys.executable, "-m", "service.cli", "serve", "--port", str(port), "--log-level",
                             "warning"], cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    errors: Counter = Counter()
    try:
        with httpx.Client(base_url=url, timeout=30) as http:
            deadline = time.monotonic() + 180
            while True:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise SystemExit(f"the service did not start; see {data / 'service.log'}")
                try:
                    if http.get("/api/health").json()["workers"] >= args.workers:
                        break
                except httpx.HTTPError:
                    pass
                time.sleep(0.25)

        def submit(i: int) -> tuple[float, str | None]:
            body = {"case": "still-water", "set": {"duration": round(0.1 + 0.001 * i, 4), "resolution.dx": 0.05}}
            t0 = time.perf_counter()
            try:
                r = httpx.post(url + "/api/runs", json=body, timeout=60)
            except httpx.HTTPError as e:
                errors[f"submit {type(e).__name__}"] += 1
                return time.perf_counter() - t0, None
            dt = time.perf_counter() - t0
            if r.status_code != 202:
                errors[f"submit {r.status_code}"] += 1
                return dt, None
            return dt, r.json()["id"]

        t_start = time.perf_counter()
        with ThreadPoolExecutor(max_workers=args.runs) as pool:
            submitted = list(pool.map(submit, range(args.runs)))
        submit_lat = [dt for dt, _ in submitted]
        ids = [rid for _, rid in submitted if rid is not None]

        read_lat: list[float] = []
        lock = threading.Lock()
        paths = [f"/api/runs/{rid}" for rid in ids] + ["/api/runs?limit=20", "/api/health"]

        def reader(n: int, k: int) -> None:
            with httpx.Client(base_url=url, timeout=30) as c:
                for j in range(n):
                    path = paths[(k * 7919 + j * 31) % len(paths)]
                    t0 = time.perf_counter()
                    try:
                        r = c.get(path)
                        ok = r.status_code == 200
                    except httpx.HTTPError:
                        ok = False
                    dt = time.perf_counter() - t0
                    with lock:
                        read_lat.append(dt)
                        if not ok:
                            errors["read"] += 1

        n_threads = 8
        threads = [threading.Thread(target=reader, args=(args.reads // n_threads + (k < args.reads % n_threads), k))
                   for k in range(n_threads)]
        for t in threads:
            t.start()
        with httpx.Client(base_url=url, timeout=30) as http:
            busy = http.get("/api/health").json()
        for t in threads:
            t.join()

        with httpx.Client(base_url=url, timeout=30) as http:
            deadline = time.monotonic() + args.timeout
            while time.monotonic() < deadline:
                runs = http.get("/api/runs", params={"limit": 500}).json()["items"]
                if all(r["status"] not in ("queued", "running") for r in runs):
                    break
                time.sleep(0.5)
        t_all = time.perf_counter() - t_start
        statuses = Counter(r["status"] for r in runs)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        proc.wait(60)
        t_term = time.monotonic() - t0
        with sqlite3.connect(data / "registry.sqlite") as db:
            completions = Counter(c for (c,) in db.execute("SELECT completions FROM runs"))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        log.close()

    once = completions.get(1, 0)
    n_err = sum(errors.values())
    print(f"service: {args.workers} workers, {args.runs} runs submitted at once, {args.reads} reads from "
          f"{n_threads} threads while the workers were busy (health during the reads: {busy['workers']} workers)")
    print(f"submit latency: p50 {1e3 * _pct(submit_lat, 0.5):.1f} ms, p99 {1e3 * _pct(submit_lat, 0.99):.1f} ms, "
          f"max {1e3 * max(submit_lat):.1f} ms")
    print(f"read latency:   p50 {1e3 * _pct(read_lat, 0.5):.1f} ms, p99 {1e3 * _pct(read_lat, 0.99):.1f} ms, "
          f"mean {1e3 * statistics.fmean(read_lat):.1f} ms over {len(read_lat)} reads")
    print(f"errors: {n_err} {dict(errors) if errors else ''}")
    print(f"runs: {dict(statuses)}; completions per run: {dict(sorted(completions.items()))} "
          f"({once} of {len(ids)} completed exactly once); all ended in {t_all:.1f} s; SIGTERM took {t_term:.1f} s")
    met = n_err == 0 and once == args.runs and _pct(read_lat, 0.99) < 0.100
    print(f"targets (0 errors, every run completed once, read p99 < 100 ms): {'met' if met else 'MISSED'}")
    return 1 if args.check and not met else 0


if __name__ == "__main__":
    raise SystemExit(main())
