"""Helpers shared by the tests that drive a live service over HTTP (test_api, test_service_process, test_restart)."""

from __future__ import annotations

import time

import httpx

FINAL = ("completed", "diverged", "failed", "cancelled")


def wait_run(http: httpx.Client, run_id: str, until: tuple = FINAL, timeout: float = 120,
             min_progress: float = 0.0) -> dict:
    """Poll GET /api/runs/{run_id} until its status is one of `until` (with progress >= min_progress there);
    returns the run. AssertionError when it ends in another status or is not there within timeout s."""
    deadline = time.monotonic() + timeout
    while True:
        r = http.get(f"/api/runs/{run_id}").json()
        if r["status"] in until and r["progress"] >= min_progress:
            return r
        if r["status"] in FINAL and r["status"] not in until:
            raise AssertionError(f"run {run_id} ended {r['status']} ({r.get('reason')}), waiting for {until}")
        if time.monotonic() > deadline:
            raise AssertionError(f"run {run_id} still {r['status']} at progress {r['progress']:.3f} "
                                 f"after {timeout} s, waiting for {until}")
        time.sleep(0.2)
