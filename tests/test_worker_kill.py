"""A Dask worker killed with SIGKILL in the middle of a run (issue 6, Faults).

A real embedded cluster (workflows.cluster.get_client: one nanny-supervised worker process per slot). The
test finds the worker process that is running a case (its progress file is fresh), and kills it with
SIGKILL. The scheduler hands the task to a live worker (the nanny restarts the dead one) and the study
completes with every run in the store. Worker deaths are bounded: the scheduler's
`distributed.scheduler.allowed-failures` (1 here, 3 by default) deaths of workers running the same task
mark it erred with KilledWorker, and the study's row is `failed` with that reason. (A task that raises
is retried `retries` times by submit_run; a worker death is not an exception and does not use them.)
"""

from __future__ import annotations

import os
import signal
import threading
import time

import dask
import pytest

from workflows.campaigns import execute
from workflows.cluster import close_client, get_client
from workflows.specs import resolve
from workflows.store import Store

ALLOWED_FAILURES = 1


@pytest.fixture(scope="module")
def client():
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
        c = get_client(n_workers=2)
    try:
        yield c
    finally:
        close_client(c)


def _spec(duration: float, name: str):
    return resolve("still-water", {"resolution.dx": 0.05, "duration": duration, "name": name})


def _kill_worker_running(client, store: Store, key: str, after: float, deadline_s: float = 120.0) -> int:
    """SIGKILL the worker process running store key `key` once its progress file is newer than `after`."""
    progress = store.progress_path(key)
    deadline = time.monotonic() + deadline_s
    while time.monotonic() < deadline:
        fresh = progress.exists() and progress.stat().st_mtime > after
        if fresh:
            for addr, keys in client.processing().items():
                if any(str(k).startswith(f"run-{key}") for k in keys):
                    pid = client.run(os.getpid, workers=[addr])[addr]
                    os.kill(pid, signal.SIGKILL)
                    return pid
        time.sleep(0.05)
    raise AssertionError(f"run {key} never reported progress on a worker")


def _execute_in_thread(runs, store, client):
    out: dict = {}

    def target():
        try:
            out["rows"] = execute(runs, store, client, poll_s=0.2)
        except BaseException as e:  # surfaced by the test
            out["error"] = e

    th = threading.Thread(target=target, daemon=True)
    th.start()
    return th, out


def test_a_killed_worker_is_replaced_and_the_study_completes(client, tmp_path):
    store = Store(tmp_path / "store")
    runs = [("long", _spec(4.0, "kill-long")), ("short", _spec(1.0, "kill-short"))]
    key = store.key(runs[0][1])
    th, out = _execute_in_thread(runs, store, client)
    pid = _kill_worker_running(client, store, key, after=0.0)
    th.join(timeout=300)
    assert not th.is_alive(), "the study did not finish"
    assert "error" not in out, out.get("error")
    rows = out["rows"]
    assert [r["status"] for r in rows] == ["completed", "completed"], [(r["status"], r["reason"]) for r in rows]
    assert sorted(store.keys()) == sorted(store.key(s) for _, s in runs)  # runs lost: 0
    assert store.summary(key)["t_end"] == pytest.approx(4.0)
    assert pid not in client.run(os.getpid).values()  # the killed process is gone; a fresh one serves


def test_a_run_whose_workers_keep_dying_fails_with_the_reason(client, tmp_path):
    store = Store(tmp_path / "store")
    spec = _spec(30.0, "kill-always")
    key = store.key(spec)
    th, out = _execute_in_thread([("doomed", spec)], store, client)
    after, killed = 0.0, []
    for _ in range(ALLOWED_FAILURES + 1):
        killed.append(_kill_worker_running(client, store, key, after=after))
        after = time.time()
    assert len(set(killed)) == ALLOWED_FAILURES + 1  # a fresh worker process each time, each killed mid-run
    th.join(timeout=120)
    assert not th.is_alive(), "the study did not finish"
    assert "error" not in out, out.get("error")
    (row,) = out["rows"]
    assert row["status"] == "failed"
    assert "KilledWorker" in row["reason"], row["reason"]
    assert not store.has(key)
