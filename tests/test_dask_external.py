"""A tiny resolution study on a real external Dask cluster: `dask scheduler` and two `dask worker`
processes on 127.0.0.1, started here and stopped in the fixture's finalizer.

The workers keep their own store ($WAVETANK_WORKER_STORE, as on another machine), so the runs
reach the client's store only by coming back with the task results.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import xarray as xr

from workflows.campaigns import run_campaign, study_campaign
from workflows.store import Store

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
START_TIMEOUT_S = 90


def _dask_command(*args: str) -> list[str]:
    exe = BIN / "dask"
    return [str(exe), *args] if exe.exists() else [sys.executable, "-m", "distributed.cli.dask_" + args[0], *args[1:]]


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in reversed(procs):  # workers first, then the scheduler
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in reversed(procs):
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=10)


@pytest.fixture(scope="module")
def external_cluster(tmp_path_factory):
    base = tmp_path_factory.mktemp("dask-external")
    sched_file = base / "scheduler.json"
    worker_store = base / "worker-store"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "1",
           "WAVETANK_WORKER_STORE": str(worker_store)}
    env.pop("WAVETANK_SCHEDULER", None)
    procs: list[subprocess.Popen] = []
    logs = []

    def spawn(name: str, cmd: list[str]) -> None:
        log = open(base / f"{name}.log", "wb")
        logs.append(log)
        procs.append(subprocess.Popen(cmd, cwd=base, env=env, stdout=log, stderr=subprocess.STDOUT,
                                      start_new_session=True))

    try:
        spawn("scheduler", _dask_command("scheduler", "--host", "127.0.0.1", "--port", "0",
                                         "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                                         "--scheduler-file", str(sched_file)))
        deadline = time.monotonic() + START_TIMEOUT_S
        while not sched_file.exists() and time.monotonic() < deadline:
            assert procs[0].poll() is None, (base / "scheduler.log").read_text()
            time.sleep(0.2)
        assert sched_file.exists(), "the scheduler did not start"
        time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        for i in range(2):
            spawn(f"worker{i}", _dask_command("worker", address, "--nthreads", "1", "--nworkers", "1",
                                              "--host", "127.0.0.1", "--no-dashboard", "--name", f"w{i}"))
        from distributed import Client

        with Client(address, timeout=30) as c:
            c.wait_for_workers(2, timeout=START_TIMEOUT_S)
        yield {"address": address, "worker_store": worker_store, "dir": base}
    finally:
        _stop(procs)
        for log in logs:
            log.close()


def test_tiny_study_on_an_external_cluster(tmp_path, external_cluster):
    address = external_cluster["address"]
    assert re.match(r"tcp://127\.0\.0\.1:\d+$", address)
    store_root = tmp_path / "client-store"
    campaign = study_campaign("still-water", [0.05, 0.045, 0.04], {"duration": 0.05}, name="external")
    result = run_campaign(campaign, store_root, scheduler=address, out_dir=tmp_path / "out")
    reasons = [(r["label"], r["status"], r["reason"]) for r in result.rows]
    assert result.n_failed == 0 and result.n_computed == 3, reasons
    client_store, worker_store = Store(store_root), Store(external_cluster["worker_store"])
    assert sorted(client_store.keys()) == sorted(worker_store.keys()) == sorted(r["key"] for r in result.rows)
    for key in client_store.keys():  # the gauges came back from the workers
        assert client_store.gauges_path(key).stat().st_size > 0
        with xr.open_dataset(client_store.gauges_path(key)) as g:
            assert "eta" in g
    with xr.open_dataset(tmp_path / "out" / "campaign.nc") as ds:
        assert ds.sizes["dx"] == 3 and list(ds["status"].values) == ["completed"] * 3
    html = (tmp_path / "out" / "report.html").read_text()
    assert not re.search(r"https?://", html)
    # A second submission computes nothing: not on the client's side ...
    again = run_campaign(campaign, store_root, scheduler=address, out_dir=tmp_path / "again")
    assert again.n_computed == 0
    # ... nor on the workers': a task for a run they hold returns the stored summary.
    from distributed import Client

    from workflows.tasks import submit_run

    spec = result.rows[0]["spec"]
    mtime = worker_store.summary_path(result.rows[0]["key"]).stat().st_mtime_ns
    with Client(address, timeout=30) as c:
        res = submit_run(c, spec, str(tmp_path / "elsewhere")).result(timeout=60)
    assert res["summary"]["started_at"] == client_store.summary(res["key"])["started_at"]
    assert worker_store.summary_path(res["key"]).stat().st_mtime_ns == mtime
