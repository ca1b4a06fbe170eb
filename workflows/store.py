"""A content-addressed run store: a finished run is never recomputed.

Layout under the root:

    runs/<key>/        spec.json, case.yaml, gauges.nc, summary.json (summary written last)
    tmp/               runs in progress (<key>-<token>/), their progress files (<key>.progress.json)
                       and checkpoints (<key>.checkpoint/checkpoint.npz)

A run's key is the SHA-256 of the canonical JSON of its resolved case plus the
engine version (`Store.key`). A run is computed into a private directory under
tmp/ and renamed into runs/<key>/ in one step, so a crash leaves either nothing
or a whole run; `has(key)` also requires summary.json, which the runner writes
last.

Every attempt of a run checkpoints its particle state into tmp/<key>.checkpoint/,
which does not change with the attempt (workflows.checkpoints): an attempt
killed mid-run (a Dask worker SIGKILLed, then the task retried) or failing on
a write leaves it there, and the next attempt resumes from it instead of from
t = 0. It is removed once the run is stored. Runs with observers (the beach
observers) restart from t = 0, as run_case does.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import uuid
from pathlib import Path
from typing import Callable, Iterator

import engine
from engine.case import CaseSpec
from workflows.netcdf import write_atomic_bytes

RUN_FILES = ("spec.json", "case.yaml", "gauges.nc", "summary.json")
KEY_LENGTH = 16
CHECKPOINT_EVERY_ENV = "WAVETANK_CHECKPOINT_EVERY_S"
CHECKPOINT_FRACTION = 0.1  # default interval: a tenth of the run's duration


def default_store_root() -> Path:
    """`$WAVETANK_DATA/store` (default `var/store`): the store the CLI and the service share."""
    return Path(os.environ.get("WAVETANK_DATA", "var")) / "store"


def canonical_json(spec: CaseSpec) -> str:
    """The resolved case as JSON with sorted keys and no whitespace (the hashed form)."""
    return json.dumps(spec.model_dump(mode="json"), sort_keys=True, separators=(",", ":"), allow_nan=False)


def _write_error(exc: OSError, path: Path, what: str) -> OSError:
    reason = exc.strerror or str(exc)
    return OSError(exc.errno or errno.EIO, f"cannot write {what} to {path}: {reason}", str(path))


def _checkpoint_every_from_env() -> float | None:
    raw = os.environ.get(CHECKPOINT_EVERY_ENV, "").strip()
    if not raw:
        return None
    try:
        value = float(raw)
    except ValueError:
        raise ValueError(f"{CHECKPOINT_EVERY_ENV}={raw!r}: not a number of seconds") from None
    if not (value >= 0 and value < float("inf")):
        raise ValueError(f"{CHECKPOINT_EVERY_ENV}={raw!r}: must be a finite number >= 0 (0: no checkpoints)")
    return value


class Store:
    """Runs stored by key under `root/runs/<key>/`.

    checkpoint_every_s: simulated seconds between checkpoints of a run computed here; None (default): from
    $WAVETANK_CHECKPOINT_EVERY_S if set, else a tenth of the run's duration; 0: no checkpoints.
    """

    def __init__(self, root: str | Path, checkpoint_every_s: float | None = None):
        self.root = Path(root)
        self.runs_root = self.root / "runs"
        self.tmp_root = self.root / "tmp"
        if checkpoint_every_s is None:
            checkpoint_every_s = _checkpoint_every_from_env()
        if checkpoint_every_s is not None and not (0 <= checkpoint_every_s < float("inf")):
            raise ValueError(f"checkpoint_every_s must be finite and >= 0, not {checkpoint_every_s!r}")
        self.checkpoint_every_s = checkpoint_every_s

    def __repr__(self) -> str:
        return f"Store({str(self.root)!r})"

    # ----------------------------------------------------------------- keys
    @staticmethod
    def key(spec: CaseSpec) -> str:
        payload = json.dumps({"case": json.loads(canonical_json(spec)), "engine": engine.__version__},
                             sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(payload.encode()).hexdigest()[:KEY_LENGTH]

    # -------------------------------------------------------------- lookups
    def run_dir(self, key: str) -> Path:
        return self.runs_root / key

    def gauges_path(self, key: str) -> Path:
        return self.run_dir(key) / "gauges.nc"

    def summary_path(self, key: str) -> Path:
        return self.run_dir(key) / "summary.json"

    def has(self, key: str) -> bool:
        return self.summary_path(key).is_file()

    def summary(self, key: str) -> dict | None:
        try:
            return json.loads(self.summary_path(key).read_text(encoding="utf-8"))
        except (FileNotFoundError, json.JSONDecodeError):
            return None

    def spec(self, key: str) -> CaseSpec | None:
        """The resolved case a stored run was computed from."""
        try:
            data = json.loads((self.run_dir(key) / "spec.json").read_text(encoding="utf-8"))
        except (FileNotFoundError, json.JSONDecodeError):
            return None
        return CaseSpec.model_validate(data)

    def keys(self) -> list[str]:
        """Keys of every whole run on record."""
        if not self.runs_root.is_dir():
            return []
        return sorted(p.name for p in self.runs_root.iterdir() if (p / "summary.json").is_file())

    def records(self) -> Iterator[tuple[str, CaseSpec, dict]]:
        """(key, spec, summary) of every whole run on record that still validates."""
        for key in self.keys():
            try:
                spec = self.spec(key)
            except ValueError:
                continue
            summary = self.summary(key)
            if spec is not None and summary is not None:
                yield key, spec, summary

    # ------------------------------------------------------------- progress
    def progress_path(self, key: str) -> Path:
        return self.tmp_root / f"{key}.progress.json"

    def progress(self, key: str) -> dict | None:
        """The latest progress of a run being computed here ({t, duration, particles, steps, ...}) or None."""
        try:
            return json.loads(self.progress_path(key).read_text(encoding="utf-8"))
        except (FileNotFoundError, json.JSONDecodeError):
            return None

    def _progress_writer(self, key: str, forward: Callable[[dict], None] | None) -> Callable[[dict], None]:
        path = self.progress_path(key)

        def update(info: dict) -> None:
            try:
                write_atomic_bytes(path, json.dumps({"key": key, **info}).encode())
                os.chmod(path, 0o600)  # write_atomic_bytes shares its files (0644); progress is the owner's
            except OSError:
                pass  # progress is advisory; the run itself reports write failures
            if forward is not None:
                forward(info)

        return update

    def _clear_progress(self, key: str) -> None:
        """Remove run `key`'s progress file and any half-written copy of it (write_atomic_bytes's
        .<name>.*.tmp, which stays behind when a worker is killed while it writes progress)."""
        path = self.progress_path(key)
        path.unlink(missing_ok=True)
        for stray in self.tmp_root.glob(f".{path.name}.*.tmp"):
            stray.unlink(missing_ok=True)

    # ---------------------------------------------------------- checkpoints
    def checkpoint_dir(self, key: str) -> Path:
        """Where every attempt of run `key` checkpoints (and resumes from): tmp/<key>.checkpoint/."""
        return self.tmp_root / f"{key}.checkpoint"

    def checkpoint_interval(self, spec: CaseSpec) -> float | None:
        """Simulated seconds between the checkpoints of spec's run here (None: no checkpoints)."""
        every = self.checkpoint_every_s
        if every is None:
            every = CHECKPOINT_FRACTION * spec.duration
        return every if every > 0 else None

    # ------------------------------------------------------------------ run
    def _make_dirs(self) -> None:
        for d in (self.runs_root, self.tmp_root):
            try:
                d.mkdir(mode=0o700, parents=True, exist_ok=True)
            except OSError as e:
                raise _write_error(e, d, "the run store") from e

    def run(self, spec: CaseSpec, progress: Callable[[dict], None] | None = None,
            should_stop: Callable[[], bool] | None = None) -> tuple[str, dict]:
        """(key, summary): the stored result, or compute it now and store it atomically.

        A cancelled run (should_stop) is returned but not stored. A failure to
        write raises OSError naming the path. A run killed or failed before it
        is stored leaves its checkpoint in tmp/<key>.checkpoint/ (and so does a
        cancelled one), and the next attempt resumes from it.
        """
        from workflows.runner import run_case

        key = self.key(spec)
        stored = self.summary(key) if self.has(key) else None
        if stored is not None:
            return key, stored
        self._make_dirs()
        work = self.tmp_root / f"{key}-{uuid.uuid4().hex[:8]}"
        try:
            try:
                work.mkdir(mode=0o700)
                write_atomic_bytes(work / "spec.json", (canonical_json(spec) + "\n").encode())
                os.chmod(work / "spec.json", 0o600)
            except OSError as e:
                raise _write_error(e, work, f"run {key}") from e
            try:
                summary = run_case(spec, work, progress=self._progress_writer(key, progress), should_stop=should_stop,
                                   checkpoint_every_s=self.checkpoint_interval(spec), resume=True,
                                   checkpoint_dir=self.checkpoint_dir(key))
            except OSError as e:
                raise _write_error(e, work, f"run {key}") from e
            if summary.get("status") == "cancelled":
                return key, summary
            committed = self._commit(key, work, summary)
            shutil.rmtree(self.checkpoint_dir(key), ignore_errors=True)
            return key, committed
        finally:
            shutil.rmtree(work, ignore_errors=True)
            self._clear_progress(key)

    @staticmethod
    def _make_private(d: Path) -> None:
        """A run directory owner-only (0700, its files 0600) whatever the writer's umask: results may be
        confidential, and the store is shared by the service, its workers and the CLI of one user."""
        try:
            os.chmod(d, 0o700)
            for p in d.iterdir():
                if p.is_file() and not p.is_symlink():
                    os.chmod(p, 0o600)
        except OSError:
            pass  # best effort: a store on a file system without modes

    def _commit(self, key: str, work: Path, summary: dict) -> dict:
        """Rename a finished work directory into runs/<key>; another writer's whole run wins a race."""
        final = self.run_dir(key)
        self._make_private(work)
        for _ in range(3):
            try:
                os.rename(work, final)
                return summary
            except OSError as e:
                if self.has(key):
                    return self.summary(key) or summary
                if e.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                    raise _write_error(e, final, f"run {key}") from e
                shutil.rmtree(final, ignore_errors=True)  # a stray partial directory: not a run
        raise OSError(errno.EEXIST, f"cannot move run {key} into {final}: the directory keeps reappearing", str(final))

    def sweep_tmp(self, max_age_s: float = 86400.0) -> int:
        """Remove work directories and progress files left in tmp/ by crashed runs older than max_age_s."""
        import time

        if not self.tmp_root.is_dir():
            return 0
        now, n = time.time(), 0
        for p in self.tmp_root.iterdir():
            try:
                if now - p.stat().st_mtime < max_age_s:
                    continue
                shutil.rmtree(p) if p.is_dir() else p.unlink()
                n += 1
            except OSError:
                pass
        return n

    # ------------------------------------------------------ purge and gc
    def purge(self, key: str) -> int:
        """Remove stored run `key` and its leftovers in tmp/; returns the bytes freed (0: nothing was there).

        The run directory is first renamed out of runs/ in one step, so a reader sees either the
        whole run or none, never half of one."""
        freed = 0
        final = self.run_dir(key)
        if final.exists():
            self._make_dirs()
            doomed = self.tmp_root / f"purge-{key}-{uuid.uuid4().hex[:8]}"
            try:
                os.rename(final, doomed)
            except FileNotFoundError:
                doomed = None
            if doomed is not None:
                freed += disk_usage(doomed)
                shutil.rmtree(doomed, ignore_errors=True)
        return freed + self.discard_tmp(key)

    def discard_tmp(self, key: str) -> int:
        """Remove what run `key` left in tmp/: work directories of stopped or killed attempts, its checkpoint
        and its progress file; returns the bytes freed. Only for a key nothing is computing now."""
        if not self.tmp_root.is_dir():
            return 0
        freed = 0
        prefix = f"{key}-"
        for p in list(self.tmp_root.iterdir()):
            name = p.name
            ours = (name.startswith(prefix) and len(name) == len(prefix) + 8) or name in (
                f"{key}.checkpoint", f"{key}.progress.json") or name.startswith(f".{key}.progress.json.")
            if not ours:
                continue
            freed += disk_usage(p)
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
        return freed

    def finished_at(self, key: str) -> float | None:
        """When run `key` was stored (its summary.json's modification time), or None."""
        try:
            return self.summary_path(key).stat().st_mtime
        except OSError:
            return None

    def gc(self, older_than_s: float, keep: set[str] | frozenset[str] = frozenset(), dry_run: bool = False,
           now: float | None = None) -> dict:
        """Remove stored runs finished more than older_than_s ago (except the keys in `keep`) and anything in
        tmp/ untouched for as long; returns {"runs": [keys], "tmp": n, "bytes": freed} (what would go with
        dry_run)."""
        import time

        if not (older_than_s >= 0 and older_than_s < float("inf")):
            raise ValueError(f"older_than_s must be finite and >= 0, not {older_than_s!r}")
        now = time.time() if now is None else now
        gone, freed = [], 0
        if self.runs_root.is_dir():
            for p in sorted(self.runs_root.iterdir()):
                key = p.name
                if key in keep:
                    continue
                t = self.finished_at(key)
                if t is None:  # not a whole run (a stray directory): by its own age
                    try:
                        t = p.stat().st_mtime
                    except OSError:
                        continue
                if now - t < older_than_s:
                    continue
                gone.append(key)
                freed += disk_usage(p) if dry_run else self.purge(key)
        n_tmp = 0
        if self.tmp_root.is_dir():
            for p in list(self.tmp_root.iterdir()):
                if any(p.name.startswith(k) or p.name.startswith(f".{k}") for k in keep):
                    continue
                try:
                    if now - p.stat().st_mtime < older_than_s:
                        continue
                except OSError:
                    continue
                n_tmp += 1
                size = disk_usage(p)
                if not dry_run:
                    shutil.rmtree(p, ignore_errors=True) if p.is_dir() and not p.is_symlink() else p.unlink(missing_ok=True)
                freed += size
        return {"runs": gone, "tmp": n_tmp, "bytes": freed}

    def usage(self) -> dict:
        """Disk use of the store: {"bytes", "runs", "tmp_bytes"} (bytes counted as allocated blocks)."""
        return {"bytes": disk_usage(self.root), "runs": len(self.keys()), "tmp_bytes": disk_usage(self.tmp_root)}

    # --------------------------------------------------------------- ingest
    def read_files(self, key: str) -> dict[str, bytes]:
        """The stored files of a run, by name (for shipping a run from a remote worker)."""
        return {name: (self.run_dir(key) / name).read_bytes() for name in RUN_FILES
                if (self.run_dir(key) / name).is_file()}

    def adopt(self, run_dir: str | Path) -> tuple[str, bool]:
        """Store a run computed outside the store (`wavetank run --out DIR`, with or without `--checkpoint-every`)
        under its case's key: (key, False when that key was already here).

        The directory must hold case.yaml (the resolved case), gauges.nc and summary.json; the case
        is validated and re-serialised, so the key is the one the store gives the same case, and a
        study asking for it later finds it instead of computing it again. A run that was stopped
        (`cancelled`) or still has a checkpoint beside it is refused: it is not a finished run."""
        import yaml

        d = Path(run_dir)
        missing = [n for n in ("case.yaml", "gauges.nc", "summary.json") if not (d / n).is_file()]
        if missing:
            raise ValueError(f"{d}: not a finished run (missing {', '.join(missing)})")
        if (d / "checkpoint.npz").exists():
            raise ValueError(f"{d}: a checkpoint is still there (the run has not finished)")
        files = {"summary.json": (d / "summary.json").read_bytes()}
        summary = json.loads(files["summary.json"])
        if summary.get("status") not in ("completed", "diverged"):
            raise ValueError(f"{d}: status {summary.get('status')!r} is not a finished run")
        files.update({name: (d / name).read_bytes() for name in ("case.yaml", "gauges.nc")})
        from workflows.runner import case_as_asked

        # case.yaml holds the case as run, with the reflection gauges the runner adds; the store keys
        # the case as asked for
        spec = case_as_asked(CaseSpec.model_validate(yaml.safe_load(files["case.yaml"])))
        key = self.key(spec)
        files["spec.json"] = (canonical_json(spec) + "\n").encode()
        return key, self.ingest(key, files)

    def ingest(self, key: str, files: dict[str, bytes]) -> bool:
        """Store a run computed elsewhere (its files by name); False when it was already here."""
        if self.has(key):
            return False
        if "summary.json" not in files:
            raise ValueError(f"run {key}: cannot ingest without summary.json")
        self._make_dirs()
        work = self.tmp_root / f"{key}-{uuid.uuid4().hex[:8]}"
        try:
            try:
                work.mkdir()
                for name in sorted(files, key=lambda n: n == "summary.json"):  # summary last
                    if name not in RUN_FILES:
                        raise ValueError(f"run {key}: unexpected file {name!r}")
                    write_atomic_bytes(work / name, files[name])
            except OSError as e:
                raise _write_error(e, work, f"run {key}") from e
            self._commit(key, work, {})
            return True
        finally:
            shutil.rmtree(work, ignore_errors=True)


def disk_usage(path: str | Path) -> int:
    """Bytes a file or a directory tree takes on disk (allocated blocks; symlinks not followed); 0 if gone."""
    total = 0
    stack = [str(path)]
    while stack:
        p = stack.pop()
        try:
            st = os.lstat(p)
        except OSError:
            continue
        total += getattr(st, "st_blocks", 0) * 512 or st.st_size
        if os.path.isdir(p) and not os.path.islink(p):
            try:
                stack.extend(e.path for e in os.scandir(p))
            except OSError:
                pass
    return total
