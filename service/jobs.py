"""The job runner: queued runs in the registry become Dask tasks, and their outcomes become registry rows.

The API process never runs a simulation. `JobRunner` is one background thread
that, every `poll_interval_s`:

- submits each queued run that has no task yet (a run whose result is already
  in the store is finished from the store, without Dask);
- reads progress (Dask events on `workflows.tasks.PROGRESS_TOPIC`, else the
  store's progress file) and moves `queued` to `running` when a worker starts;
- collects finished tasks: `completed` / `diverged` with the summary, a
  cancelled one as `cancelled`, an exception (a killed worker included) is
  re-submitted up to `max_retries` times, then the run is `failed` with the
  reason;
- cancels the task of a run whose cancel was requested (the worker notices
  within half a second, see `execute_run`);
- finishes a study once all its runs are terminal, by a Dask task that writes
  its report (`build_study_report`).

Restarts: `start()` first moves what was `running` back to `queued`, so work
interrupted by a crash is submitted again; a result that reached the store
before the crash is picked up from the store and never computed twice. Every
state change goes through `Registry`, whose updates only move forward, so a
run is finished once.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from engine.case import CaseSpec
from service.core.config import Settings
from service.registry import FINISHED, TERMINAL, Registry, RunRecord, StudyRecord
from workflows.store import Store
from workflows.tasks import event_publisher

log = logging.getLogger("wavetank.jobs")

MAX_REASON_CHARS = 600
EXECUTION_TOPIC = "wavetank-execution"  # one event per execution of a run's task, Dask's retries included
TASK_PREFIX = "wavetank-run-"
# A run's leftovers in the store's tmp/ are removed once it ends and nothing else computes its key:
# not while its progress file is younger than this (a worker still stopping, or another process on it) ...
TMP_BUSY_S = 10.0
# ... and at the latest this long after the run ended.
TMP_CLEANUP_MAX_WAIT_S = 120.0


# ---------------------------------------------------------------- worker side

def _pin_numba_threads() -> None:
    """One Numba thread per task (like workflows.tasks): workers are single-core slots."""
    try:
        import numba

        wanted = int(os.environ.get("WAVETANK_NUMBA_THREADS", "1"))
        numba.set_num_threads(max(1, min(wanted, numba.config.NUMBA_NUM_THREADS)))
    except (ImportError, ValueError):
        pass


def _task_cancelled() -> Callable[[], bool]:
    """should_stop for the simulation: True once this Dask task is cancelled or released.

    The scheduler releases a task when its future is cancelled (DELETE /api/runs/{id})
    or when the client that wanted it is gone (the service died): either way the
    worker's state for the key leaves `executing`, and the run stops at its next
    progress report instead of computing a result nobody waits for.
    """
    try:
        from distributed import get_worker

        worker = get_worker()
        key = worker.get_current_task()
    except (ImportError, ValueError, AttributeError):
        return lambda: False

    def should_stop() -> bool:
        ts = worker.state.tasks.get(key)
        return ts is None or ts.state in ("cancelled", "released", "forgotten")

    return should_stop


def _announce_execution() -> None:
    """Tell the service that this task's execution began (it counts attempts, Dask's reschedules included)."""
    try:
        from distributed import get_worker

        worker = get_worker()
        worker.log_event(EXECUTION_TOPIC, {"task": str(worker.get_current_task()), "worker": worker.address,
                                           "t": time.time()})
    except Exception:  # outside a worker, or no scheduler to tell: the submission count stands
        pass


def run_id_of_task(task_key: str) -> str | None:
    """The run id in a task key `wavetank-run-<id>-<n>` (JobRunner._submit), or None."""
    if not task_key.startswith(TASK_PREFIX):
        return None
    rid = task_key[len(TASK_PREFIX):].split("-", 1)[0]
    return rid if len(rid) == 32 else None


def execute_run(spec_json: dict, store_root: str, return_files: bool = False) -> dict[str, Any]:
    """The Dask task of one run (worker side): `workflows.tasks.run_case_task` that can be stopped.

    Returns {"key", "summary", "cached"} (+ "files" with return_files, for a
    worker whose store is not the service's disk); a stopped run has
    summary["status"] == "cancelled" and is not stored.
    """
    from workflows.tasks import WORKER_STORE_ENV

    _pin_numba_threads()
    _announce_execution()
    spec = CaseSpec.model_validate(spec_json)
    store = Store(os.environ.get(WORKER_STORE_ENV) or store_root)
    key = store.key(spec)
    cached = store.has(key)
    key, summary = store.run(spec, progress=event_publisher(key), should_stop=_task_cancelled())
    out: dict[str, Any] = {"key": key, "summary": summary, "cached": cached}
    if return_files and store.has(key):
        out["files"] = store.read_files(key)
    return out


def json_safe(v: Any) -> Any:
    """Plain JSON: NaN and infinities to None, numpy scalars and arrays to Python, unknown objects to str."""
    if isinstance(v, dict):
        return {str(k): json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if isinstance(v, int):
        return v
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    try:
        import numpy as np

        if isinstance(v, np.ndarray):
            return json_safe(v.tolist())
        if isinstance(v, np.generic):
            return json_safe(v.item())
    except ImportError:
        pass
    if isinstance(v, Path):
        return str(v)
    return str(v)


def build_study_report(campaign_json: dict, store_root: str, out_dir: str,
                       failures: dict[str, str] | None = None) -> dict[str, Any]:
    """The Dask task that writes a study's campaign outputs once its runs are done (worker side).

    Every run is already in the store or failed (failures: store key -> reason), so
    nothing is simulated here: `workflows.campaigns.collect_rows` + `write_outputs`
    write campaign.nc, report.json, report.html and the figures into out_dir.
    Returns report.json's content.
    """
    from workflows.campaigns import CampaignSpec, collect_rows, write_outputs

    campaign = CampaignSpec.model_validate(campaign_json)
    store = Store(os.environ.get("WAVETANK_WORKER_STORE") or store_root)
    rows = collect_rows(campaign, store, failures)
    result = write_outputs(campaign, rows, out_dir, store)
    return json_safe(result.report)


# ---------------------------------------------------------------- service side

def _reason(exc: BaseException | None) -> str:
    if exc is None:
        return "the task failed without an exception"
    name = type(exc).__name__
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    if name == "KilledWorker":
        text = "the worker process died while running it"
    msg = f"{name}: {text}" if text else name
    return msg[:MAX_REASON_CHARS]


@dataclass
class _Inflight:
    future: Any
    store_key: str
    duration: float
    submitted_at: float = 0.0
    last_t: float = -1.0
    started: bool = False
    cancelling: bool = False


class JobRunner:
    """One thread between the registry and Dask (see the module docstring)."""

    def __init__(self, settings: Settings, registry: Registry, store: Store, client: Any = None,
                 client_factory: Callable[[], Any] | None = None):
        self.settings = settings
        self.registry = registry
        self.store = store
        self._own_client = client is None
        self._client = client
        self._client_factory = client_factory
        self._inflight: dict[str, _Inflight] = {}
        self._reports: dict[str, Any] = {}  # study id -> report future
        self._events: dict[str, dict] = {}  # store key -> latest progress event
        self._events_lock = threading.Lock()
        self._executions: list[str] = []  # run ids whose task began an execution, from EXECUTION_TOPIC
        self._cleanup: dict[str, float] = {}  # store key -> when its tmp/ leftovers are removed at the latest
        self._started_logged: set[str] = set()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.workers = 0
        self.dask_state = "stopped"
        self.requeued_at_start: list[str] = []
        self._remote = False  # an external cluster: results come back as files
        self.last_error: str | None = None

    # ------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Recover the registry after a stop or a crash, then start the thread (returns at once)."""
        cancelled = self.registry.cancel_pending_requests()
        if cancelled:
            log.info("cancelled %d run(s) whose cancel was requested before the last stop: %s", len(cancelled),
                     ", ".join(cancelled))
        self.requeued_at_start = self.registry.requeue_interrupted()
        if self.requeued_at_start:
            log.info("re-queued %d run(s) interrupted by the last stop: %s", len(self.requeued_at_start),
                     ", ".join(self.requeued_at_start))
        queued = len(self.registry.active_runs())
        if queued:
            log.info("%d run(s) queued from before the start", queued)
        self.settings.studies_dir.mkdir(parents=True, exist_ok=True)
        try:
            self.store.sweep_tmp()  # work directories of runs that crashed long ago
        except OSError:
            pass
        self._stop.clear()
        self.dask_state = "connecting"
        self._thread = threading.Thread(target=self._main, name="wavetank-jobs", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 30.0) -> None:
        """Stop the thread and close the Dask client (and an embedded cluster), in `timeout` seconds at most.

        The thread is a daemon and may be waiting on the scheduler; it is given a third of the time, and the
        closing goes on in the background after the timeout (the embedded workers end with the process)."""
        deadline = time.monotonic() + timeout
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout / 3)
            self._thread = None
        if self._own_client and self._client is not None:
            from workflows.cluster import close_client

            try:
                if not close_client(self._client, timeout_s=max(0.1, deadline - time.monotonic())):
                    log.warning("the Dask client did not close within %.1f s; leaving it", timeout)
            except Exception:  # closing is best effort at shutdown
                log.exception("closing the Dask client")
            self._client = None
        self.dask_state = "stopped"

    def kick(self) -> None:
        """Wake the loop now (after a submission or a cancel) instead of at the next poll."""
        self._wake.set()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # ------------------------------------------------------------ the loop
    def _connect(self) -> bool:
        if self._client is not None:
            return True
        try:
            if self._client_factory is not None:
                self._client = self._client_factory()
            else:
                from workflows.cluster import get_client, insecure_scheduler_reason

                if self.settings.scheduler and not self.settings.allow_insecure_scheduler:
                    reason = insecure_scheduler_reason(self.settings.scheduler)  # a scheduler file's address
                    if reason:
                        self.dask_state = f"refused: {reason}"
                        log.error(self.dask_state)
                        return False

                self._client = get_client(self.settings.scheduler, n_workers=self.settings.workers)
            return True
        except Exception as e:  # an unreachable scheduler: keep the API up and retry
            self.dask_state = f"cannot reach the Dask scheduler: {_reason(e)}"
            log.warning(self.dask_state)
            return False

    def _main(self) -> None:
        backoff = 1.0
        while not self._stop.is_set():
            if self._connect():
                break
            self._stop.wait(backoff)
            backoff = min(backoff * 2, 30.0)
        if self._stop.is_set():
            return
        try:
            from workflows.tasks import PROGRESS_TOPIC

            self._client.subscribe_topic(PROGRESS_TOPIC, self._on_progress_event)
        except Exception:  # progress then comes from the store's files only
            log.warning("cannot subscribe to progress events", exc_info=True)
        try:
            self._client.subscribe_topic(EXECUTION_TOPIC, self._on_execution_event)
        except Exception:  # attempts then count submissions only
            log.warning("cannot subscribe to execution events", exc_info=True)
        try:
            from workflows.cluster import is_embedded

            self._remote = not is_embedded(self._client)
        except Exception:
            self._remote = False
        self.dask_state = "ready"
        while not self._stop.is_set():
            try:
                self.tick()
                self.last_error = None
            except Exception as e:  # never let one bad tick kill the runner
                self.last_error = _reason(e)
                log.error("job runner tick failed: %s\n%s", self.last_error, traceback.format_exc())
            self._wake.wait(self.settings.poll_interval_s)
            self._wake.clear()

    def _on_progress_event(self, event) -> None:
        try:
            _, msg = event
            if isinstance(msg, dict) and isinstance(msg.get("key"), str):
                with self._events_lock:
                    self._events[msg["key"]] = msg
        except (TypeError, ValueError):
            pass

    def _on_execution_event(self, event) -> None:
        try:
            _, msg = event
            rid = run_id_of_task(str(msg.get("task", ""))) if isinstance(msg, dict) else None
        except (TypeError, ValueError):
            return
        if rid is not None:
            with self._events_lock:
                self._executions.append(rid)
            self._wake.set()

    def _count_executions(self) -> None:
        with self._events_lock:
            rids, self._executions = self._executions, []
        for rid in rids:
            self.registry.note_execution(rid)

    def _progress_of(self, job: _Inflight) -> dict | None:
        """The latest progress of a task: the further on of its Dask event (at most one a second) and the
        store's progress file (every progress report, on this machine's disk only) if written since."""
        with self._events_lock:
            ev = self._events.get(job.store_key)
        file = None
        try:  # a file left by a run interrupted before a restart is not this task's progress
            if self.store.progress_path(job.store_key).stat().st_mtime >= job.submitted_at - 1.0:
                file = self.store.progress(job.store_key)
        except OSError:
            pass
        found = [x for x in (ev, file) if x is not None]
        return max(found, key=lambda x: float(x.get("t", 0.0))) if found else None

    def _count_workers(self) -> int:
        try:
            from workflows.cluster import n_workers

            return n_workers(self._client)
        except Exception:
            return 0

    def tick(self) -> None:
        """One pass: collect, cancel, progress, submit, studies."""
        self.workers = self._count_workers()
        self._count_executions()
        active = {r.id: r for r in self.registry.active_runs()}
        # tasks of runs that left the active states (cancelled while queued, ...)
        for rid in [rid for rid in self._inflight if rid not in active]:
            self._inflight.pop(rid).future.cancel()
        for rid, run in active.items():
            job = self._inflight.get(rid)
            if job is None:
                self._submit(run)
            else:
                self._follow(run, job)
        self._studies()
        self._clean_tmp()

    # ------------------------------------------------------------ runs
    def _submit(self, run: RunRecord) -> None:
        if run.cancel_requested:
            self._end(run.id, "cancelled", reason="cancelled by request")
            return
        if self.store.has(run.store_key):  # computed before (by this run before a crash, or another run)
            summary = self.store.summary(run.store_key)
            if summary is not None:
                self._finish_with(run.id, summary)
                return
        future = self._client.submit(execute_run, run.spec, str(self.store.root.resolve()), self._remote,
                                     key=f"wavetank-run-{run.id}-{run.submissions}", pure=False, retries=0)
        self.registry.note_submitted(run.id)
        self._inflight[run.id] = _Inflight(future, run.store_key, run.duration, submitted_at=time.time())
        with self._events_lock:
            self._events.pop(run.store_key, None)

    def _finish_with(self, run_id: str, summary: dict) -> None:
        status = summary.get("status")
        if status in FINISHED:
            reason = summary.get("reason") if status == "diverged" else None
            self._end(run_id, status, summary=summary, reason=reason)
        elif status == "cancelled":
            self._end(run_id, "cancelled", reason=summary.get("reason") or "cancelled")
        else:
            self._end(run_id, "failed", summary=summary, reason=f"unexpected run status {status!r}")

    def _end(self, run_id: str, status: str, summary: dict | None = None, reason: str | None = None) -> bool:
        """Finish a run in the registry (once), log it with its wall time, and schedule its tmp/ cleanup."""
        if not self.registry.finish(run_id, status, summary=summary, reason=reason):
            return False
        self._started_logged.discard(run_id)
        run = self.registry.get_run(run_id)
        if run is None:
            return True
        if run.started_at and run.finished_at:
            when = f" after {run.finished_at - run.started_at:.1f} s wall"
        elif summary is not None and run.submissions == 0:
            when = " from the store (computed before)"
        else:
            when = " before it started"
        log.info("run %s (%s) %s%s%s", run.id, run.case_name, status, when,
                 f": {reason}" if reason and status != "completed" else "")
        self._cleanup.setdefault(run.store_key, time.time() + TMP_CLEANUP_MAX_WAIT_S)
        return True

    def _clean_tmp(self) -> None:
        """Remove the tmp/ leftovers (work directories of stopped or killed attempts, checkpoint, progress file)
        of runs that ended, once nothing computes their key (see TMP_BUSY_S)."""
        if not self._cleanup:
            return
        now = time.time()
        active = self.registry.active_keys()
        for key, latest in list(self._cleanup.items()):
            if key in active:  # another run of the same case owns these files now
                self._cleanup.pop(key)
                continue
            try:
                busy = now - self.store.progress_path(key).stat().st_mtime < TMP_BUSY_S
            except OSError:
                busy = False
            if busy and now < latest:
                continue
            self._cleanup.pop(key)
            try:
                freed = self.store.discard_tmp(key)
            except OSError as e:
                log.warning("cannot remove the temporary files of %s: %s", key, e)
                continue
            if freed:
                log.debug("removed %d bytes of temporary files of %s", freed, key)

    def _follow(self, run: RunRecord, job: _Inflight) -> None:
        fut = job.future
        if run.cancel_requested and not job.cancelling:
            job.cancelling = True
            fut.cancel()
            self._inflight.pop(run.id, None)
            self._end(run.id, "cancelled", reason="cancelled by request")
            return
        status = fut.status
        if status in ("finished", "error", "cancelled", "lost"):
            with self._events_lock:
                self._events.pop(job.store_key, None)
        if status == "finished":
            self._inflight.pop(run.id, None)
            try:
                result = fut.result(timeout=60)
                if result.get("files") and not self.store.has(result["key"]):
                    self.store.ingest(result["key"], result["files"])  # computed on another machine's disk
            except Exception as e:
                self._failed(run, e)
                return
            self._finish_with(run.id, result["summary"])
            return
        if status in ("error", "cancelled", "lost"):
            self._inflight.pop(run.id, None)
            exc = None
            if status == "error":
                try:
                    exc = fut.exception(timeout=10)
                except Exception as e:  # the exception itself could not be fetched
                    exc = e
            else:
                exc = RuntimeError(f"the Dask task was {status} by the scheduler")
            self._failed(run, exc)
            return
        info = self._progress_of(job)
        if info is not None:
            t = float(info.get("t", 0.0))
            if t != job.last_t:
                job.last_t = t
                duration = run.duration or float(info.get("duration") or 1.0)
                self.registry.mark_running(run.id, t, t / duration if duration > 0 else 0.0)
                job.started = True
                if run.id not in self._started_logged:
                    self._started_logged.add(run.id)
                    log.info("run %s (%s) started: %g s of simulated time", run.id, run.case_name, run.duration)

    def _failed(self, run: RunRecord, exc: BaseException | None) -> None:
        reason = _reason(exc)
        failures = self.registry.requeue_after_failure(run.id, reason)
        if failures is None:
            return
        if failures > self.settings.max_retries:
            self._end(run.id, "failed", reason=f"{reason} (after {failures} attempt{'s' if failures != 1 else ''})")
        else:
            log.info("run %s: attempt %d failed (%s); submitting it again", run.id, failures, reason)

    # ------------------------------------------------------------ studies
    def _studies(self) -> None:
        for study in self.registry.active_studies():
            self._follow_study(study)

    def _follow_study(self, study: StudyRecord) -> None:
        runs, _ = self.registry.list_runs(limit=10_000, study_id=study.id)
        if any(r.status == "running" for r in runs) and study.status == "queued":
            self.registry.set_study_status(study.id, "running")
        if not all(r.status in TERMINAL for r in runs):
            return
        fut = self._reports.get(study.id)
        if fut is None:
            if not any(r.status in FINISHED for r in runs):
                self.registry.set_study_status(study.id, "failed", reason="no run of the study produced a result")
                return
            failures = {r.store_key: r.reason or r.status for r in runs if r.status not in FINISHED}
            self._reports[study.id] = self._client.submit(
                build_study_report, study.spec["campaign"], str(self.store.root.resolve()),
                str(report_dir(self.settings, study.id).resolve()),
                failures, key=f"wavetank-study-{study.id}-{int(time.time() * 1000)}", pure=False, retries=1)
            self.registry.set_study_status(study.id, "running")
            return
        if fut.status == "finished":
            self._reports.pop(study.id, None)
            try:
                result = fut.result(timeout=30)
            except Exception as e:
                self.registry.set_study_status(study.id, "failed", reason=_reason(e))
                return
            _make_private(report_dir(self.settings, study.id))
            self.registry.set_study_status(study.id, "completed", result=json_safe(result))
        elif fut.status in ("error", "cancelled", "lost"):
            self._reports.pop(study.id, None)
            try:
                exc = fut.exception(timeout=10) if fut.status == "error" else None
            except Exception as e:
                exc = e
            self.registry.set_study_status(study.id, "failed", reason=f"report: {_reason(exc)}")


def _make_private(d: Path) -> None:
    """A study's report files owner-only (the campaign writers make them 0644 inside the 0700 data directory)."""
    try:
        for p in [d, *d.rglob("*")]:
            if not p.is_symlink():
                os.chmod(p, 0o700 if p.is_dir() else 0o600)
    except OSError:
        pass


def report_dir(settings: Settings, study_id: str) -> Path:
    return settings.studies_dir / study_id
