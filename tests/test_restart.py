"""Kill the service while runs are queued and running, start it again: every run completes, once.

Given `wavetank serve` as a real process (its own embedded Dask cluster, one
worker) and four runs submitted, when the service is killed with SIGKILL while
one run is running and the others are queued, and started again on the same
data directory, then every run ends `completed`, each was finished exactly
once in the registry, the store holds one whole result per run (the killed
run's private work directory is the only thing left in tmp/), and no worker
outlived the killed service. The first service's running run stands at a
simulated time until the kill (workflows.fault_injection's hold), so the kill
always finds it there.
"""

from __future__ import annotations

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from tests.helpers import wait_run
from workflows import fault_injection

ROOT = Path(__file__).resolve().parents[1]
RUNS = [  # distinct specs: distinct store keys
    # long: running at the kill, held at HOLD_AT_S of its 1 s (1,174 particles); the others never get there
    {"case": "still-water", "set": {"duration": 1.0, "resolution.dx": 0.025}},
    {"case": "still-water", "set": {"duration": 0.2, "resolution.dx": 0.05}},
    {"case": "still-water", "set": {"duration": 0.2, "resolution.dx": 0.045}},
    {"case": "still-water", "set": {"duration": 0.25, "resolution.dx": 0.05}},
]
HOLD_AT_S = 0.5


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Service:
    def __init__(self, data: Path, log: Path, **env_extra: str):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        env = {**os.environ, "WAVETANK_DATA": str(data), "WAVETANK_WORKERS": "1", "WAVETANK_POLL_INTERVAL_S": "0.25",
               "PYTHONPATH": str(ROOT), **env_extra}
        env.pop("WAVETANK_TOKEN", None)
        env.pop("WAVETANK_SCHEDULER", None)
        self.log = open(log, "ab")
        self.proc = subprocess.Popen([sys.executable, "-m", "service.cli", "serve", "--port", str(self.port),
                                      "--log-level", "info"], cwd=ROOT, env=env, stdout=self.log,
                                     stderr=subprocess.STDOUT, start_new_session=True)
        self.http = httpx.Client(base_url=self.url, timeout=10)

    def wait_ready(self, timeout: float = 120) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, "the service exited"
            try:
                if self.http.get("/api/health").json()["workers"] >= 1:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.25)
        raise AssertionError("the service did not become ready")

    def run(self, run_id: str) -> dict:
        return self.http.get(f"/api/runs/{run_id}").json()

    def group_alive(self) -> bool:
        try:
            os.killpg(self.proc.pid, 0)
            return True
        except ProcessLookupError:
            return False

    def kill(self) -> None:
        """SIGKILL the service process only (its workers must notice and go by themselves)."""
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)

    def cleanup(self) -> None:
        self.http.close()
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        if self.group_alive():
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.log.close()


@pytest.fixture
def services(tmp_path):
    started: list[Service] = []

    def start(**env: str) -> Service:
        svc = Service(tmp_path / "data", tmp_path / "service.log", **env)
        started.append(svc)
        return svc

    yield start
    for svc in started:
        svc.cleanup()


def test_kill_and_restart_loses_nothing_and_runs_nothing_twice(services, tmp_path):
    data = tmp_path / "data"
    first = services(**{fault_injection.HOLD_ENV: str(HOLD_AT_S)})
    first.wait_ready()
    ids = []
    for body in RUNS:
        r = first.http.post("/api/runs", json=body)
        assert r.status_code == 202, r.text
        ids.append(r.json()["id"])

    # kill while the long run stands at HOLD_AT_S and the others wait behind it (one worker)
    wait_run(first.http, ids[0], until=("running",), min_progress=0.99 * HOLD_AT_S / RUNS[0]["set"]["duration"])
    statuses = [first.run(i)["status"] for i in ids]
    assert statuses[0] == "running" and "queued" in statuses[1:], statuses
    first.kill()

    # no orphan: the embedded cluster's worker processes end with the service
    deadline = time.monotonic() + 30
    while first.group_alive() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not first.group_alive(), "a worker outlived the killed service"

    second = services()
    second.wait_ready()
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        runs = [second.run(i) for i in ids]
        if all(r["status"] not in ("queued", "running") for r in runs):
            break
        time.sleep(0.25)
    assert [r["status"] for r in runs] == ["completed"] * len(ids), [(r["status"], r["reason"]) for r in runs]
    assert runs[0]["attempts"] >= 2  # the interrupted run was handed to Dask again
    keys = {r["key"] for r in runs}
    assert len(keys) == len(ids)
    assert all(r["progress"] == 1.0 and r["summary"]["t_end"] == pytest.approx(r["duration"]) for r in runs)

    # the killed attempt's work directory goes once its run has completed: tmp/ empties
    tmp = data / "store" / "tmp"
    deadline = time.monotonic() + 30
    while tmp.exists() and any(tmp.iterdir()) and time.monotonic() < deadline:
        time.sleep(0.2)

    # a graceful stop (SIGTERM: uvicorn shuts down, then re-raises the signal) ends the service and its cluster
    second.proc.send_signal(signal.SIGTERM)
    assert second.proc.wait(60) in (0, -signal.SIGTERM)
    deadline = time.monotonic() + 30
    while second.group_alive() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not second.group_alive()

    # the registry on disk: each run finished exactly once
    with sqlite3.connect(data / "registry.sqlite") as db:
        rows = db.execute("SELECT id, status, completions FROM runs").fetchall()
    assert sorted(rows) == sorted((i, "completed", 1) for i in ids)
    # the store: one whole result per run, nothing half-written left behind
    stored = sorted(p.name for p in (data / "store" / "runs").iterdir())
    assert stored == sorted(keys)
    for key in keys:
        assert {p.name for p in (data / "store" / "runs" / key).iterdir()} >= {"gauges.nc", "summary.json"}
    leftovers = [p.name for p in tmp.iterdir()] if tmp.exists() else []
    assert leftovers == [], leftovers
    # the second service said what it found
    log = (tmp_path / "service.log").read_text(errors="replace")
    assert f"re-queued 1 run(s) interrupted by the last stop: {ids[0]}" in log, log[-3000:]
