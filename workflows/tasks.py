"""The plain functions a Dask worker executes (module level, so external workers can import them).

`run_case_task(spec_json, store_root)` validates the case, runs it through the
store (a stored run is returned, not recomputed) and returns {"key", "summary"}.
With `return_files=True` it also returns the run's files, so a client whose
store is not on the worker's disk can ingest the run (`Store.ingest`): that is
how the gauges come back from a remote cluster.

On a worker, `$WAVETANK_WORKER_STORE` (if set) replaces the store root the
client sent: point it at the worker machine's own disk or a shared mount.
Progress is published as Dask events on the topic `PROGRESS_TOPIC` (and in the
store's tmp/<key>.progress.json).
"""

from __future__ import annotations

import os
import time
from typing import Any

from engine.case import CaseSpec

PROGRESS_TOPIC = "wavetank-progress"
WORKER_STORE_ENV = "WAVETANK_WORKER_STORE"
NUMBA_THREADS_ENV = "WAVETANK_NUMBA_THREADS"


def _pin_numba_threads() -> None:
    """One Numba thread per task (override with $WAVETANK_NUMBA_THREADS), whatever the worker's env."""
    try:
        import numba

        wanted = int(os.environ.get(NUMBA_THREADS_ENV, "1"))
        numba.set_num_threads(max(1, min(wanted, numba.config.NUMBA_NUM_THREADS)))
    except (ImportError, ValueError):
        pass


def event_publisher(key: str, min_interval_s: float = 1.0):
    """A progress callback that logs a Dask event (at most one per min_interval_s); None outside a worker."""
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        return None
    last = [0.0]

    def publish(info: dict) -> None:
        now = time.monotonic()
        if now - last[0] < min_interval_s:
            return
        last[0] = now
        msg = {"key": key, "t": float(info.get("t", 0.0)), "duration": float(info.get("duration", 0.0)),
               "particles": int(info.get("particles", 0)), "steps": int(info.get("steps", 0))}
        try:
            worker.log_event(PROGRESS_TOPIC, msg)
        except Exception:  # progress is advisory
            pass

    return publish


def run_case_task(spec_json: dict, store_root: str, return_files: bool = False) -> dict[str, Any]:
    """Run (or fetch) one case in the store; returns {"key", "summary"} (+ "files" when asked)."""
    from workflows.store import Store

    _pin_numba_threads()
    spec = CaseSpec.model_validate(spec_json)
    store = Store(os.environ.get(WORKER_STORE_ENV) or store_root)
    key = store.key(spec)
    key, summary = store.run(spec, progress=event_publisher(key))
    out: dict[str, Any] = {"key": key, "summary": summary}
    if return_files and store.has(key):
        out["files"] = store.read_files(key)
    return out


def submit_run(client, spec: CaseSpec, store_root: str | os.PathLike, key: str | None = None, retries: int = 2,
               return_files: bool = False):
    """Submit one run as one Dask task; returns its Future (result: run_case_task's dict).

    key: the Dask task key (default "run-<store key>-<token>", unique per submission).
    """
    import uuid

    from workflows.store import Store

    if key is None:
        key = f"run-{Store.key(spec)}-{uuid.uuid4().hex[:8]}"
    return client.submit(run_case_task, spec.model_dump(mode="json"), str(store_root), return_files,
                         key=key, pure=False, retries=retries)


class ProgressFeed:
    """The latest progress event of each run (by store key), fed by the client's subscription to PROGRESS_TOPIC.

    One feed per client (`progress_feed(client)`), shared by everything that client runs.
    """

    def __init__(self, client):
        self.latest: dict[str, dict] = {}
        # A client holds one handler per topic: keep calling one that someone else subscribed before us.
        self._previous = getattr(client, "_event_handlers", {}).get(PROGRESS_TOPIC)
        client.subscribe_topic(PROGRESS_TOPIC, self._handle)

    def _handle(self, event) -> None:
        _, msg = event
        if isinstance(msg, dict) and "key" in msg:
            self.latest[msg["key"]] = msg
        if self._previous is not None:
            try:
                self._previous(event)
            except Exception:
                pass

    def get(self, key: str) -> dict | None:
        return self.latest.get(key)

    def forget(self, key: str) -> None:
        self.latest.pop(key, None)


def progress_feed(client) -> ProgressFeed:
    feed = getattr(client, "_wavetank_progress_feed", None)
    if feed is None:
        feed = ProgressFeed(client)
        client._wavetank_progress_feed = feed
    return feed
