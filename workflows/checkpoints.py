"""Checkpoint files of a run: the particle state every N simulated seconds, written atomically, and resuming.

    <checkpoint dir>/checkpoint.npz    the latest state of the run (engine.checkpoint.state_dict)
    <checkpoint dir>/final.npz         the state at the end of a completed run, kept only when asked for
                                       (`run_case(keep_final=True)`): a later run restarts from it to go on
                                       with a longer duration (`restart`)

A checkpoint is written to a temporary file in the same directory, flushed and fsync'ed, then renamed over
the previous one with os.replace (and the directory fsync'ed): a crash at any moment leaves the previous
checkpoint or the new one, never a torn file. `resume(sim, dir)` loads the checkpoint into a fresh
simulation of the same case; a checkpoint of another case (or a torn or foreign file) is ignored, and the
run starts from t = 0.

A failed checkpoint write (disk full, directory gone) does not stop the run: a checkpoint is insurance, not a
result. The error is kept (`CheckpointWriter.errors`) and reported in summary.json.
"""

from __future__ import annotations

import logging
import os
import time
import uuid
import zipfile
from pathlib import Path

import numpy as np

from engine.checkpoint import check_compatible, load_state, state_dict

CHECKPOINT_NAME = "checkpoint.npz"
FINAL_NAME = "final.npz"
log = logging.getLogger(__name__)


def checkpoint_path(directory: str | os.PathLike) -> Path:
    return Path(directory) / CHECKPOINT_NAME


def final_path(directory: str | os.PathLike) -> Path:
    return Path(directory) / FINAL_NAME


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_checkpoint(path: str | os.PathLike, state: dict) -> None:
    """Write state as .npz at path atomically (temp file + fsync + os.replace). OSError names the path."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **state)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise OSError(e.errno, f"cannot write checkpoint {path}: {e.strerror or e}", str(path)) from e
    _fsync_dir(path.parent)


def read_checkpoint(path: str | os.PathLike) -> dict | None:
    """The state stored at path, or None when there is none or it cannot be read (logged)."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as e:
        log.warning("ignoring unreadable checkpoint %s: %s", path, e)
        return None


def remove_checkpoint(directory: str | os.PathLike) -> None:
    """Remove the checkpoint and any temporary file a killed writer left."""
    directory = Path(directory)
    checkpoint_path(directory).unlink(missing_ok=True)
    if directory.is_dir():
        for p in directory.glob(f".{CHECKPOINT_NAME}.*.tmp"):
            p.unlink(missing_ok=True)


class CheckpointWriter:
    """The checkpointer body: state_dict(sim) to <directory>/checkpoint.npz every interval (see the module doc)."""

    def __init__(self, directory: str | os.PathLike, every_s: float):
        self.directory = Path(directory)
        self.every_s = float(every_s)
        self.path = checkpoint_path(self.directory)
        self.written = 0
        self.last_t: float | None = None
        self.write_s = 0.0
        self.errors: list[str] = []

    def __call__(self, sim) -> None:
        t0 = time.perf_counter()
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            write_checkpoint(self.path, state_dict(sim))
        except OSError as e:
            self.errors.append(f"t = {sim.t:.4f} s: {e}")
            log.warning("checkpoint at t = %.4f s failed: %s", sim.t, e)
        else:
            self.written += 1
            self.last_t = sim.t
        self.write_s += time.perf_counter() - t0

    def report(self) -> dict:
        return {"every_s": self.every_s, "written": self.written, "last_t": self.last_t,
                "write_time_s": self.write_s, "errors": self.errors[-5:], "n_errors": len(self.errors)}


def attach(sim, directory: str | os.PathLike, every_s: float) -> CheckpointWriter:
    """Write a checkpoint of sim into directory every every_s simulated seconds (no step is shortened)."""
    writer = CheckpointWriter(directory, every_s)
    sim.add_checkpointer(every_s, writer, name="checkpoint_file")
    return writer


def write_final(sim, directory: str | os.PathLike) -> Path:
    """The end state of a completed run, to <directory>/final.npz (atomically, as a checkpoint); its path."""
    path = final_path(directory)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_checkpoint(path, state_dict(sim))
    return path


class RestartError(ValueError):
    """A checkpoint asked for by name (`restart`) that cannot be read or does not fit the case."""


def restart(sim, path: str | os.PathLike) -> float:
    """Load the checkpoint at path (a file, or a directory holding checkpoint.npz) into sim, whose case may
    differ from the checkpoint's in its time stepping or duration (engine.checkpoint.RESTART_FIELDS); the time
    restarted from. Unlike `resume`, asked for by name: RestartError when it cannot be read or does not fit.
    A directory gives its checkpoint.npz (a run that stopped), else its final.npz (a completed run that kept
    its end state: restarted with a longer duration, it goes on)."""
    p = Path(path)
    if p.is_dir():
        p = checkpoint_path(p) if checkpoint_path(p).is_file() else final_path(p)
    if not p.is_file():
        raise RestartError(f"no checkpoint at {p}")
    state = read_checkpoint(p)
    if state is None:
        raise RestartError(f"cannot read the checkpoint {p}")
    try:
        load_state(sim, state, restart=True, source=str(p))
    except KeyError as e:
        raise RestartError(f"checkpoint {p} lacks {e}") from e
    except ValueError as e:
        raise RestartError(f"checkpoint {p}: {e}") from e
    return sim.t


def resume(sim, directory: str | os.PathLike) -> float | None:
    """Load the checkpoint in directory into sim (a fresh simulation); the time resumed from, or None.

    None when there is no checkpoint, or it is unreadable or of another case (logged): the run starts at 0."""
    path = checkpoint_path(directory)
    state = read_checkpoint(path)
    if state is None:
        return None
    try:
        check_compatible(sim, state)
        load_state(sim, state)
    except (ValueError, KeyError) as e:
        log.warning("not resuming from %s: %s", path, e)
        return None
    return sim.t
