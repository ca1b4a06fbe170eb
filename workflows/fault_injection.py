"""Faults at a simulated time, for the tests of kills and cancels: set in the environment of the process
that runs a case (a Dask worker's included), read by `run_case` when the run starts.

    WAVETANK_TEST_KILL_AT=T        at the first step end at or after T simulated seconds the process writes
                                   <out_dir>/test-kill.json ({"pid", "t"}) and sends itself SIGKILL
    WAVETANK_TEST_HOLD_AT=T        at the first step end at or after T the run reports its progress and waits
                                   there until its process is killed or the run is cancelled

A value "CASE:T" acts on the runs of the case named CASE only. Only a run that starts from t = 0 acts: an
attempt resumed from a checkpoint goes on to its end, as a retry after a real crash would. Both are
checkpointers (Simulation.add_checkpointer), which never shorten a step, so they change no result; added
after the checkpoint writer, a checkpoint due at the same step is written first.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

from workflows.netcdf import write_atomic_bytes

KILL_ENV = "WAVETANK_TEST_KILL_AT"
HOLD_ENV = "WAVETANK_TEST_HOLD_AT"
KILL_RECORD = "test-kill.json"
HOLD_POLL_S = 0.05


def stop_time(env: str, case: str) -> float | None:
    """The simulated time in $env for a run of `case` ("T", or "CASE:T" naming it), else None."""
    raw = os.environ.get(env, "").strip()
    if not raw:
        return None
    name, _, value = raw.rpartition(":")
    if name and name != case:
        return None
    try:
        t = float(value)
    except ValueError:
        raise ValueError(f"{env}={raw!r}: expected T or CASE:T with T in simulated seconds") from None
    if not t > 0:
        raise ValueError(f"{env}={raw!r}: T must be a positive number of simulated seconds")
    return t


def attach(sim, case: str, out_dir: str | os.PathLike) -> None:
    """Add the faults the environment asks for to sim, a run of `case` writing into out_dir."""
    if sim.t != 0.0:
        return
    kill_t = stop_time(KILL_ENV, case)
    if kill_t is not None:
        record = Path(out_dir) / KILL_RECORD

        def kill(s) -> None:
            try:
                write_atomic_bytes(record, json.dumps({"pid": os.getpid(), "t": s.t}).encode())
            finally:  # the kill is the point; the record only tells the test which process it was
                os.kill(os.getpid(), signal.SIGKILL)

        sim.add_checkpointer(kill_t, kill, name="test_kill")
    hold_t = stop_time(HOLD_ENV, case)
    if hold_t is not None:
        held = []

        def hold(s) -> None:
            if held:
                return
            held.append(s.t)
            if s.progress is not None:  # the service and the tests see the run standing at T
                s.progress({"t": s.t, "duration": s.spec.duration, "particles": s.P.n, "steps": s.steps,
                            "steps_per_s": 0.0})
            while s.should_stop is None or not s.should_stop():
                time.sleep(HOLD_POLL_S)

        sim.add_checkpointer(hold_t, hold, name="test_hold")
