"""A Dask worker killed with SIGKILL in the middle of a run.

A real embedded cluster (workflows.cluster.get_client: one nanny-supervised worker process per slot). The
workers' environment (the nannies' `distributed.nanny.environ`, kept across restarts) has
WAVETANK_TEST_KILL_AT: a worker running a case from t = 0 kills itself with SIGKILL at KILL_AT_S of simulated
time and leaves test-kill.json (its pid and t) in the attempt's work directory (workflows.fault_injection). The
scheduler hands the task to a live worker (the nanny restarts the dead one) and the study
completes with every run in the store. The retried attempt resumes from the checkpoint the killed one left in
the store's tmp/<key>.checkpoint/ (workflows.store), not from t = 0, and its gauges equal those of an
uninterrupted run (the same steps; one Numba thread on both sides). Worker deaths are bounded: the scheduler's
`distributed.scheduler.allowed-failures` (1 here, 3 by default) deaths of workers running the same task
mark it erred with KilledWorker, and the study's row is `failed` with that reason. (A task that raises
is retried `retries` times by submit_run; a worker death is not an exception and does not use them.)
"""

from __future__ import annotations

import json
import os
import threading

import dask
import numba
import numpy as np
import pytest
import xarray as xr

from workflows import fault_injection
from workflows.campaigns import execute
from workflows.cluster import close_client, get_client
from workflows.specs import resolve
from workflows.store import Store

ALLOWED_FAILURES = 1
KILL_AT_S = 1.5  # after the long run's checkpoint at 1.2 s, before the doomed run's first at 3 s
TOL = {"rtol": 1e-9, "atol": 1e-12}


@pytest.fixture(scope="module")
def client():
    environ = {**dask.config.get("distributed.nanny.environ", default={}), fault_injection.KILL_ENV: str(KILL_AT_S)}
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                          "distributed.nanny.environ": environ}):
        c = get_client(n_workers=2)
    try:
        yield c
    finally:
        close_client(c)


def _spec(duration: float, name: str):
    return resolve("still-water", {"resolution.dx": 0.05, "duration": duration, "name": name})


def _kills(store: Store, key: str) -> list[dict]:
    """The records of the attempts of run `key` that killed themselves (each in its own work directory)."""
    return [json.loads(p.read_text()) for p in sorted(store.tmp_root.glob(f"{key}-*/{fault_injection.KILL_RECORD}"))]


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


def _uninterrupted(spec, out_dir):
    """The same case run here from t = 0 to the end, without checkpoints, on one Numba thread (as a worker)."""
    from workflows.runner import run_case

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return run_case(spec, out_dir)
    finally:
        numba.set_num_threads(threads)


def test_a_killed_worker_is_replaced_and_the_study_completes(client, tmp_path):
    store = Store(tmp_path / "store")
    runs = [("long", _spec(4.0, "kill-long")), ("short", _spec(1.0, "kill-short"))]
    key = store.key(runs[0][1])
    assert store.checkpoint_interval(runs[0][1]) == pytest.approx(0.4)  # a tenth of the duration
    workers = set(client.run(os.getpid).values())
    th, out = _execute_in_thread(runs, store, client)
    th.join(timeout=300)
    assert not th.is_alive(), "the study did not finish"
    assert "error" not in out, out.get("error")
    rows = out["rows"]
    assert [r["status"] for r in rows] == ["completed", "completed"], [(r["status"], r["reason"]) for r in rows]
    assert sorted(store.keys()) == sorted(store.key(s) for _, s in runs)  # runs lost: 0
    summary = store.summary(key)
    assert summary["t_end"] == pytest.approx(4.0)
    (kill,) = _kills(store, key)  # one worker process killed itself, running the long case, at KILL_AT_S
    assert kill["pid"] in workers and KILL_AT_S - 1e-6 <= kill["t"] < KILL_AT_S + 0.01
    assert kill["pid"] not in client.run(os.getpid).values()  # the killed process is gone; a fresh one serves

    # the retry resumed from the killed attempt's last checkpoint (every 0.4 s: the one at 1.2 s), and the
    # checkpoint is gone once stored
    t_killed = summary["checkpoints"]["resumed_from_t"]
    assert 1.2 - 1e-6 <= t_killed < KILL_AT_S
    assert not store.checkpoint_dir(key).exists()
    # only the killed attempt's work directory is left (sweep_tmp's to clear), not a progress file or a
    # half-written copy of one
    entries = sorted(p.name for p in store.tmp_root.iterdir())
    assert len(entries) == 1, entries
    left = store.tmp_root / entries[0]
    assert left.name.startswith(f"{key}-") and not (left / "summary.json").exists()
    # ... and its gauges are those of an uninterrupted run
    plain = _uninterrupted(runs[0][1], tmp_path / "plain")
    assert plain["status"] == "completed" and "checkpoints" not in plain
    with (xr.open_dataset(store.gauges_path(key), decode_times=False) as a,
          xr.open_dataset(tmp_path / "plain" / "gauges.nc", decode_times=False) as b):
        assert a["eta"].shape == b["eta"].shape
        assert np.allclose(a["time"].values, b["time"].values, **TOL)
        assert np.allclose(a["eta"].values, b["eta"].values, equal_nan=True, **TOL)
        assert np.allclose(a["pressure"].values, b["pressure"].values, equal_nan=True, **TOL)
        print(f"resumed from t = {t_killed:.4f} s; max |d eta| = {float(np.nanmax(np.abs(a['eta'] - b['eta']))):.3g} m")
    for name in ("steps", "particles", "dt_mean", "water_level_drift_m"):
        assert summary[name] == pytest.approx(plain[name], rel=1e-9, abs=1e-12), name


def test_a_run_whose_workers_keep_dying_fails_with_the_reason(client, tmp_path):
    store = Store(tmp_path / "store")
    spec = _spec(30.0, "kill-always")
    key = store.key(spec)
    assert store.checkpoint_interval(spec) == pytest.approx(3.0)  # none before the kill: each attempt from 0
    th, out = _execute_in_thread([("doomed", spec)], store, client)
    th.join(timeout=120)
    assert not th.is_alive(), "the study did not finish"
    assert "error" not in out, out.get("error")
    (row,) = out["rows"]
    assert row["status"] == "failed"
    assert "KilledWorker" in row["reason"], row["reason"]
    assert not store.has(key)
    kills = _kills(store, key)  # a fresh worker process each time, each killed mid-run
    assert len({k["pid"] for k in kills}) == len(kills) == ALLOWED_FAILURES + 1, kills
    assert all(KILL_AT_S - 1e-6 <= k["t"] < KILL_AT_S + 0.01 for k in kills), kills
