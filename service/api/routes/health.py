"""GET /api/health: is the service up, how many Dask workers it has, which version it runs, its disk use."""

from __future__ import annotations

import shutil
import threading
import time

from fastapi import APIRouter
from starlette.concurrency import run_in_threadpool

import engine
from service.api.deps import RunnerDep, SettingsDep, StoreDep

router = APIRouter(prefix="/api", tags=["health"])

USAGE_TTL_S = 30.0  # the store is walked at most this often (health is polled)
_usage: dict = {}
_usage_lock = threading.Lock()


def _cached_usage(store) -> dict | None:
    with _usage_lock:
        hit = _usage.get(str(store.root))
    return hit[1] if hit is not None and time.monotonic() - hit[0] < USAGE_TTL_S else None


def store_usage(store, data_dir) -> dict:
    """{"store_bytes", "runs", "tmp_bytes", "free_bytes"}, cached for USAGE_TTL_S."""
    key = str(store.root)
    hit = _cached_usage(store)
    if hit is not None:
        return hit
    u = store.usage()
    try:
        free = shutil.disk_usage(data_dir).free
    except OSError:
        free = None
    value = {"store_bytes": u["bytes"], "runs": u["runs"], "tmp_bytes": u["tmp_bytes"], "free_bytes": free}
    with _usage_lock:
        _usage[key] = (time.monotonic(), value)
    return value


def forget_usage() -> None:
    """Drop the cached figures (after a purge, so the next health answer counts again)."""
    with _usage_lock:
        _usage.clear()


@router.get("/health")
async def health(runner: RunnerDep, store: StoreDep, settings: SettingsDep) -> dict:
    """`{"status": "ok", "workers": N, "version": ..., "dask": ..., "disk": {...}}`.

    `dask` says whether the cluster is connected; `disk` is the store's use in bytes (results and temporary
    files, counted at most every 30 s) and the space left on the data directory's file system."""
    # Answered on the event loop (it is polled, and reads only memory); the store is walked in a thread.
    disk = _cached_usage(store)
    if disk is None:
        disk = await run_in_threadpool(store_usage, store, settings.data_dir)
    return {"status": "ok", "workers": runner.workers, "version": engine.__version__, "dask": runner.dask_state,
            "disk": disk}
