"""The service's view of a run's progress: the further on of its Dask event and its store progress file.

Given a run in flight whose Dask progress event (at most one a second) and progress file (every report) say
different times, the runner takes the later one; a file older than the task's submission (left by a run
killed before a restart) is not this task's progress.
"""

from __future__ import annotations

import os
import time

from service.jobs import JobRunner, _Inflight
from workflows.store import Store


def _runner(tmp_path):
    store = Store(tmp_path / "store")
    store.tmp_root.mkdir(parents=True, exist_ok=True)
    return JobRunner(settings=None, registry=None, store=store), store


def _write_file(store, key, t, mtime=None):
    store._progress_writer(key, None)({"t": t, "duration": 3.0})  # as a run in the store writes it
    if mtime is not None:
        os.utime(store.progress_path(key), (mtime, mtime))


def test_progress_takes_the_later_of_event_and_file(tmp_path):
    runner, store = _runner(tmp_path)
    job = _Inflight(future=None, store_key="k1", duration=3.0, submitted_at=time.time())
    assert runner._progress_of(job) is None

    runner._on_progress_event((0.0, {"key": "k1", "t": 0.5, "duration": 3.0}))
    assert runner._progress_of(job)["t"] == 0.5  # the event alone
    _write_file(store, "k1", 1.2)
    assert runner._progress_of(job)["t"] == 1.2  # the file is further on than the event
    runner._on_progress_event((0.0, {"key": "k1", "t": 1.5, "duration": 3.0}))
    assert runner._progress_of(job)["t"] == 1.5  # and now the event is


def test_a_file_from_before_the_submission_is_not_this_tasks_progress(tmp_path):
    runner, store = _runner(tmp_path)
    job = _Inflight(future=None, store_key="k2", duration=3.0, submitted_at=time.time())
    _write_file(store, "k2", 2.9, mtime=job.submitted_at - 60)
    assert runner._progress_of(job) is None
    runner._on_progress_event((0.0, {"key": "k2", "t": 0.1, "duration": 3.0}))
    assert runner._progress_of(job)["t"] == 0.1
