"""The job registry: runs and studies as rows in one SQLite file under the data directory.

It is the service's memory across restarts: a run is a row from the moment POST
/api/runs answers 202, and every change of state is one transaction. Status moves
only forward (queued -> running -> completed | diverged | failed | cancelled), the
UPDATE statements say which states they leave from, so a late or repeated event
can never finish a run twice (`completions` counts the transitions to a finished
result and is 1 at most).

The file is in WAL mode (readers never block the job runner's writes) with
synchronous=FULL: a 202 answer means the row is on disk. Each write opens its own
connection; reads reuse a small pool of connections (in autocommit, each SELECT
sees the latest commit), since opening one costs more than the read.
"""

from __future__ import annotations

import json
import os
import sqlite3
import threading
import time
import uuid
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

RUN_STATUSES = ("queued", "running", "completed", "diverged", "failed", "cancelled")
ACTIVE = ("queued", "running")
FINISHED = ("completed", "diverged")  # a result is in the store
TERMINAL = ("completed", "diverged", "failed", "cancelled")
STUDY_STATUSES = ("queued", "running", "completed", "failed", "cancelled")

READ_POOL = 16  # idle read connections kept open at most (one per concurrent reader is enough)
DX_CACHE = 10_000  # runs whose dx0 a listing remembers (a run's spec never changes)
_UNKNOWN = object()
# What a run listing shows of a row: everything but the spec, and the summary of a finished run only.
_PAGE_COLUMNS = ("id, created_at, updated_at, status, case_name, store_key, duration, particles_est, study_id,"
                 " sim_time, progress, submissions, failures, executions, cancel_requested, reason,"
                 " started_at, finished_at,"
                 " CASE WHEN status IN ('completed', 'diverged') THEN summary_json END AS summary_json")

SCHEMA_VERSION = 2  # the schema below; MIGRATIONS take an older registry up to it

_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS runs (
    id               TEXT PRIMARY KEY,
    created_at       REAL NOT NULL,
    updated_at       REAL NOT NULL,
    status           TEXT NOT NULL CHECK (status IN ({", ".join(repr(s) for s in RUN_STATUSES)})),
    case_name        TEXT NOT NULL,
    spec_json        TEXT NOT NULL,
    store_key        TEXT NOT NULL,
    duration         REAL NOT NULL,
    particles_est    INTEGER NOT NULL DEFAULT 0,
    client           TEXT NOT NULL DEFAULT '',
    study_id         TEXT,
    study_index      INTEGER,
    sim_time         REAL NOT NULL DEFAULT 0,
    progress         REAL NOT NULL DEFAULT 0,
    submissions      INTEGER NOT NULL DEFAULT 0,
    failures         INTEGER NOT NULL DEFAULT 0,
    completions      INTEGER NOT NULL DEFAULT 0,
    executions       INTEGER NOT NULL DEFAULT 0,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    reason           TEXT,
    summary_json     TEXT,
    started_at       REAL,
    finished_at      REAL
);
CREATE INDEX IF NOT EXISTS runs_status ON runs (status);
CREATE INDEX IF NOT EXISTS runs_study ON runs (study_id, study_index);
CREATE INDEX IF NOT EXISTS runs_client ON runs (client, status);
CREATE INDEX IF NOT EXISTS runs_created ON runs (created_at);
CREATE TABLE IF NOT EXISTS studies (
    id          TEXT PRIMARY KEY,
    created_at  REAL NOT NULL,
    updated_at  REAL NOT NULL,
    status      TEXT NOT NULL CHECK (status IN ({", ".join(repr(s) for s in STUDY_STATUSES)})),
    name        TEXT NOT NULL,
    kind        TEXT NOT NULL,
    spec_json   TEXT NOT NULL,
    client      TEXT NOT NULL DEFAULT '',
    n_runs      INTEGER NOT NULL,
    reason      TEXT,
    result_json TEXT,
    finished_at REAL
);
CREATE INDEX IF NOT EXISTS studies_status ON studies (status);
CREATE INDEX IF NOT EXISTS studies_created ON studies (created_at);
"""


def _add_executions(conn: sqlite3.Connection) -> None:
    """Version 2: runs count every execution (0 in older rows: counted by their submissions)."""
    cols = {r[1] for r in conn.execute("PRAGMA table_info(runs)").fetchall()}
    if "executions" not in cols:
        conn.execute("ALTER TABLE runs ADD COLUMN executions INTEGER NOT NULL DEFAULT 0")


MIGRATIONS = {2: _add_executions}
"""Step n takes a registry at schema version n - 1 to n; each is applied once, in order, in one transaction."""


class RegistryVersionError(RuntimeError):
    """A registry written by a newer wavetank than this one (its schema version is above SCHEMA_VERSION)."""


def new_id() -> str:
    """32 lowercase hex digits; route parameters that are not of this shape are 404 without a query."""
    return uuid.uuid4().hex


@dataclass
class RunRecord:
    id: str
    created_at: float
    updated_at: float
    status: str
    case_name: str
    spec: dict
    store_key: str
    duration: float
    particles_est: int
    client: str
    study_id: str | None
    study_index: int | None
    sim_time: float
    progress: float
    submissions: int
    failures: int
    completions: int
    executions: int
    cancel_requested: bool
    reason: str | None
    summary: dict | None
    started_at: float | None
    finished_at: float | None

    @classmethod
    def from_row(cls, row: sqlite3.Row) -> "RunRecord":
        d = dict(row)
        d["spec"] = json.loads(d.pop("spec_json"))
        s = d.pop("summary_json")
        d["summary"] = json.loads(s) if s else None
        d["cancel_requested"] = bool(d["cancel_requested"])
        return cls(**d)


@dataclass
class StudyRecord:
    id: str
    created_at: float
    updated_at: float
    status: str
    name: str
    kind: str
    spec: dict
    client: str
    n_runs: int
    reason: str | None
    result: dict | None
    finished_at: float | None
    run_ids: list[str] = field(default_factory=list)

    @classmethod
    def from_row(cls, row: sqlite3.Row) -> "StudyRecord":
        d = dict(row)
        d["spec"] = json.loads(d.pop("spec_json"))
        r = d.pop("result_json")
        d["result"] = json.loads(r) if r else None
        return cls(**d)


@dataclass(frozen=True)
class NewRun:
    """What the API knows about a run when it accepts it."""

    case_name: str
    spec: dict
    store_key: str
    duration: float
    particles_est: int = 0


def _run_filter(status: str | None, study_id: str | None) -> tuple[str, list, str]:
    """The WHERE clause, its arguments and the ORDER BY of a run listing: newest first, a study's in its order."""
    where, args = [], []
    if status is not None:
        where.append("status = ?")
        args.append(status)
    if study_id is not None:
        where.append("study_id = ?")
        args.append(study_id)
    clause = f"WHERE {' AND '.join(where)}" if where else ""
    order = "study_index ASC" if study_id is not None else "created_at DESC, rowid DESC"
    return clause, args, order


class Registry:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._pool: list[sqlite3.Connection] = []
        self._pool_lock = threading.Lock()
        self._dx: dict[str, float | None] = {}
        conn = self._connect()
        try:
            conn.execute("PRAGMA journal_mode=WAL")  # persistent: stored in the file
            with self._tx(conn):
                self.migrated_from = self._migrate(conn)
            try:
                os.chmod(self.path, 0o600)  # the registry holds every client's specs: owner-only
            except OSError:
                pass
        finally:
            conn.close()

    @staticmethod
    def _migrate(conn: sqlite3.Connection) -> int | None:
        """Create a new registry at SCHEMA_VERSION, or take an existing one up to it step by step; returns the
        version it was migrated from (None when it was new or current). A newer registry is refused."""
        existed = conn.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'runs'").fetchone()
        version = SCHEMA_VERSION
        if existed:
            conn.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
            row = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
            version = int(row[0]) if row else 1
            if version > SCHEMA_VERSION:
                raise RegistryVersionError(f"the registry is at schema version {version}, written by a newer "
                                           f"wavetank; this one reads up to {SCHEMA_VERSION}")
            for step in range(version + 1, SCHEMA_VERSION + 1):
                MIGRATIONS[step](conn)
        for stmt in _SCHEMA.split(";"):
            if stmt.strip():
                conn.execute(stmt)
        conn.execute("INSERT INTO meta (key, value) VALUES ('schema_version', ?) "
                     "ON CONFLICT (key) DO UPDATE SET value = excluded.value", (str(SCHEMA_VERSION),))
        return version if version < SCHEMA_VERSION else None

    # ------------------------------------------------------------ plumbing
    def _connect(self) -> sqlite3.Connection:
        conn = sqlite3.connect(str(self.path), timeout=30.0, isolation_level=None, check_same_thread=False)
        conn.row_factory = sqlite3.Row
        conn.execute("PRAGMA busy_timeout=30000")
        conn.execute("PRAGMA synchronous=FULL")
        conn.execute("PRAGMA foreign_keys=ON")
        return conn

    @staticmethod
    @contextmanager
    def _tx(conn: sqlite3.Connection) -> Iterator[sqlite3.Connection]:
        conn.execute("BEGIN IMMEDIATE")
        try:
            yield conn
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        conn.execute("COMMIT")

    @contextmanager
    def write(self) -> Iterator[sqlite3.Connection]:
        """One write transaction on a fresh connection (BEGIN IMMEDIATE ... COMMIT, ROLLBACK on error)."""
        conn = self._connect()
        try:
            with self._tx(conn):
                yield conn
        finally:
            conn.close()

    @contextmanager
    def read(self) -> Iterator[sqlite3.Connection]:
        """A connection for reads, taken from the pool (or opened) and put back after; autocommit, so nothing
        stays open between statements. One that failed is closed, not put back."""
        with self._pool_lock:
            conn = self._pool.pop() if self._pool else None
        if conn is None:
            conn = self._connect()
        try:
            yield conn
        except BaseException:
            conn.close()
            raise
        if conn.in_transaction:  # a read left a transaction open: it must not reach the next reader
            conn.close()
            return
        with self._pool_lock:
            if len(self._pool) < READ_POOL:
                self._pool.append(conn)
                conn = None
        if conn is not None:
            conn.close()

    def close(self) -> None:
        """Close the pooled read connections (a later read opens new ones)."""
        with self._pool_lock:
            pool, self._pool = self._pool, []
        for conn in pool:
            conn.close()

    def journal_mode(self) -> str:
        with self.read() as c:
            return c.execute("PRAGMA journal_mode").fetchone()[0]

    # ------------------------------------------------------------ runs
    @staticmethod
    def _insert_run(c: sqlite3.Connection, run: NewRun, client: str, now: float,
                    study_id: str | None = None, study_index: int | None = None) -> str:
        rid = new_id()
        c.execute(
            "INSERT INTO runs (id, created_at, updated_at, status, case_name, spec_json, store_key, duration,"
            " particles_est, client, study_id, study_index) VALUES (?, ?, ?, 'queued', ?, ?, ?, ?, ?, ?, ?, ?)",
            (rid, now, now, run.case_name, json.dumps(run.spec), run.store_key, float(run.duration),
             int(run.particles_est), client, study_id, study_index))
        return rid

    def create_run(self, run: NewRun, client: str = "", max_active: int | None = None) -> RunRecord | None:
        """Insert a queued run; None (and nothing written) when the client already has max_active active runs."""
        now = time.time()
        with self.write() as c:
            if max_active is not None and self._count_active(c, client) + 1 > max_active:
                return None
            rid = self._insert_run(c, run, client, now)
            row = c.execute("SELECT * FROM runs WHERE id = ?", (rid,)).fetchone()
        return RunRecord.from_row(row)

    @staticmethod
    def _count_active(c: sqlite3.Connection, client: str) -> int:
        return c.execute("SELECT COUNT(*) FROM runs WHERE client = ? AND status IN ('queued', 'running')",
                         (client,)).fetchone()[0]

    def get_run(self, run_id: str) -> RunRecord | None:
        with self.read() as c:
            row = c.execute("SELECT * FROM runs WHERE id = ?", (run_id,)).fetchone()
        return RunRecord.from_row(row) if row else None

    def list_runs(self, limit: int = 50, offset: int = 0, status: str | None = None,
                  study_id: str | None = None) -> tuple[list[RunRecord], int]:
        clause, args, order = _run_filter(status, study_id)
        with self.read() as c:
            total = c.execute(f"SELECT COUNT(*) FROM runs {clause}", args).fetchone()[0]
            rows = c.execute(f"SELECT * FROM runs {clause} ORDER BY {order} LIMIT ? OFFSET ?",
                             [*args, int(limit), int(offset)]).fetchall()
        return [RunRecord.from_row(r) for r in rows], total

    def run_page(self, limit: int = 50, offset: int = 0, status: str | None = None,
                 study_id: str | None = None) -> tuple[list[dict], int]:
        """list_runs for a listing, as plain dicts: every column but spec_json, whose resolution.dx alone is
        given (`dx`), and `summary` parsed for a finished run (None otherwise). The spec is read and parsed
        once per run (it never changes), not on every page."""
        clause, args, order = _run_filter(status, study_id)
        with self.read() as c:
            total = c.execute(f"SELECT COUNT(*) FROM runs {clause}", args).fetchone()[0]
            rows = [dict(r) for r in c.execute(f"SELECT {_PAGE_COLUMNS} FROM runs {clause} ORDER BY {order}"
                                               " LIMIT ? OFFSET ?", [*args, int(limit), int(offset)])]
            dx = {r["id"]: self._dx.get(r["id"], _UNKNOWN) for r in rows}
            missing = [rid for rid, v in dx.items() if v is _UNKNOWN]
            if missing:
                found = {rid: (json.loads(spec).get("resolution") or {}).get("dx") for rid, spec in c.execute(
                    f"SELECT id, spec_json FROM runs WHERE id IN ({', '.join('?' for _ in missing)})", missing)}
                if len(self._dx) + len(found) > DX_CACHE:
                    self._dx.clear()
                self._dx.update(found)
                dx.update(found)
        for r in rows:
            s = r.pop("summary_json")
            r["summary"] = json.loads(s) if s else None
            r["cancel_requested"] = bool(r["cancel_requested"])
            v = dx[r["id"]]
            r["dx"] = None if v is _UNKNOWN else v  # deleted between the two queries
        return rows, total

    def active_runs(self) -> list[RunRecord]:
        """Queued and running runs, oldest first (the order they are submitted in)."""
        with self.read() as c:
            rows = c.execute("SELECT * FROM runs WHERE status IN ('queued', 'running') ORDER BY created_at, rowid").fetchall()
        return [RunRecord.from_row(r) for r in rows]

    def note_submitted(self, run_id: str) -> None:
        with self.write() as c:
            c.execute("UPDATE runs SET submissions = submissions + 1, updated_at = ? WHERE id = ? AND status IN"
                      " ('queued', 'running')", (time.time(), run_id))

    def note_execution(self, run_id: str) -> bool:
        """One more execution of an active run began on a worker (a Dask retry or reschedule included)."""
        with self.write() as c:
            cur = c.execute("UPDATE runs SET executions = executions + 1, updated_at = ? WHERE id = ? AND status IN"
                            " ('queued', 'running')", (time.time(), run_id))
            return cur.rowcount == 1

    def key_in_use(self, store_key: str, exclude: tuple[str, ...] = (), active_only: bool = False) -> bool:
        """True when a run other than those in `exclude` refers to store_key (an active one, with active_only)."""
        marks = ", ".join("?" for _ in exclude)
        clause = f" AND id NOT IN ({marks})" if exclude else ""
        clause += " AND status IN ('queued', 'running')" if active_only else ""
        with self.read() as c:
            row = c.execute(f"SELECT 1 FROM runs WHERE store_key = ?{clause} LIMIT 1", (store_key, *exclude)).fetchone()
        return row is not None

    def active_keys(self) -> set[str]:
        with self.read() as c:
            return {r[0] for r in c.execute("SELECT store_key FROM runs WHERE status IN ('queued', 'running')")}

    def delete_run(self, run_id: str) -> RunRecord | None:
        """Delete a finished (terminal) run's row; returns it, or None when it is missing or still active."""
        with self.write() as c:
            row = c.execute("SELECT * FROM runs WHERE id = ? AND status NOT IN ('queued', 'running')",
                            (run_id,)).fetchone()
            if row is None:
                return None
            c.execute("DELETE FROM runs WHERE id = ?", (run_id,))
        return RunRecord.from_row(row)

    def delete_study(self, study_id: str) -> list[RunRecord] | None:
        """Delete a finished study and its runs (none of them active); returns the runs, or None when the
        study is missing or it or one of its runs is still active."""
        with self.write() as c:
            st = c.execute("SELECT status FROM studies WHERE id = ?", (study_id,)).fetchone()
            if st is None or st[0] in ("queued", "running"):
                return None
            rows = c.execute("SELECT * FROM runs WHERE study_id = ?", (study_id,)).fetchall()
            if any(r["status"] in ("queued", "running") for r in rows):
                return None
            c.execute("DELETE FROM runs WHERE study_id = ?", (study_id,))
            c.execute("DELETE FROM studies WHERE id = ?", (study_id,))
        return [RunRecord.from_row(r) for r in rows]

    def mark_running(self, run_id: str, sim_time: float = 0.0, progress: float = 0.0) -> bool:
        """queued -> running (or a progress update while running); False when the run is no longer active."""
        now = time.time()
        with self.write() as c:
            cur = c.execute(
                "UPDATE runs SET status = 'running', sim_time = ?, progress = ?, updated_at = ?,"
                " started_at = COALESCE(started_at, ?) WHERE id = ? AND status IN ('queued', 'running')",
                (float(sim_time), min(max(float(progress), 0.0), 1.0), now, now, run_id))
            return cur.rowcount == 1

    def finish(self, run_id: str, status: str, summary: dict | None = None, reason: str | None = None) -> bool:
        """An active run to a terminal state, once: False (nothing changed) when it was already terminal."""
        if status not in TERMINAL:
            raise ValueError(f"not a terminal status: {status}")
        now = time.time()
        done = 1 if status in FINISHED else 0
        with self.write() as c:
            cur = c.execute(
                "UPDATE runs SET status = ?, summary_json = COALESCE(?, summary_json), reason = ?, updated_at = ?,"
                " finished_at = ?, completions = completions + ?,"
                " progress = CASE WHEN ? THEN 1.0 ELSE progress END,"
                " sim_time = CASE WHEN ? THEN duration ELSE sim_time END"
                " WHERE id = ? AND status IN ('queued', 'running')",
                (status, json.dumps(summary) if summary is not None else None, reason, now, now, done,
                 status == "completed", status == "completed", run_id))
            return cur.rowcount == 1

    def requeue_after_failure(self, run_id: str, reason: str) -> int | None:
        """running -> queued with failures + 1; returns the new failure count (None if not active)."""
        with self.write() as c:
            cur = c.execute(
                "UPDATE runs SET status = 'queued', failures = failures + 1, reason = ?, updated_at = ?,"
                " sim_time = 0, progress = 0 WHERE id = ? AND status IN ('queued', 'running')",
                (reason, time.time(), run_id))
            if cur.rowcount != 1:
                return None
            return c.execute("SELECT failures FROM runs WHERE id = ?", (run_id,)).fetchone()[0]

    def request_cancel(self, run_id: str) -> RunRecord | None:
        """A queued run is cancelled at once; a running one is flagged for the job runner to stop."""
        now = time.time()
        with self.write() as c:
            c.execute("UPDATE runs SET status = 'cancelled', reason = 'cancelled by request', cancel_requested = 1,"
                      " updated_at = ?, finished_at = ? WHERE id = ? AND status = 'queued'", (now, now, run_id))
            c.execute("UPDATE runs SET cancel_requested = 1, updated_at = ? WHERE id = ? AND status = 'running'",
                      (now, run_id))
            row = c.execute("SELECT * FROM runs WHERE id = ?", (run_id,)).fetchone()
        return RunRecord.from_row(row) if row else None

    def requeue_interrupted(self) -> list[str]:
        """On start: what was running when the service stopped is queued again (progress reset)."""
        with self.write() as c:
            ids = [r[0] for r in c.execute("SELECT id FROM runs WHERE status = 'running'").fetchall()]
            c.execute("UPDATE runs SET status = 'queued', sim_time = 0, progress = 0, updated_at = ?"
                      " WHERE status = 'running'", (time.time(),))
        return ids

    def cancel_pending_requests(self) -> list[str]:
        """On start: a run whose cancel was requested before a restart is cancelled, not re-run."""
        now = time.time()
        with self.write() as c:
            ids = [r[0] for r in c.execute(
                "SELECT id FROM runs WHERE status IN ('queued', 'running') AND cancel_requested = 1").fetchall()]
            c.execute("UPDATE runs SET status = 'cancelled', reason = 'cancelled by request', updated_at = ?,"
                      " finished_at = ? WHERE status IN ('queued', 'running') AND cancel_requested = 1", (now, now))
        return ids

    # ------------------------------------------------------------ studies
    def create_study(self, name: str, kind: str, spec: dict, runs: list[NewRun], client: str = "",
                     max_active: int | None = None) -> StudyRecord | None:
        """The study row and all its runs in one transaction; None when over the client's active-run limit."""
        now = time.time()
        sid = new_id()
        with self.write() as c:
            if max_active is not None and self._count_active(c, client) + len(runs) > max_active:
                return None
            c.execute("INSERT INTO studies (id, created_at, updated_at, status, name, kind, spec_json, client, n_runs)"
                      " VALUES (?, ?, ?, 'queued', ?, ?, ?, ?, ?)",
                      (sid, now, now, name, kind, json.dumps(spec), client, len(runs)))
            for i, run in enumerate(runs):
                self._insert_run(c, run, client, now, study_id=sid, study_index=i)
        return self.get_study(sid)

    def get_study(self, study_id: str) -> StudyRecord | None:
        with self.read() as c:
            row = c.execute("SELECT * FROM studies WHERE id = ?", (study_id,)).fetchone()
            if row is None:
                return None
            ids = [r[0] for r in c.execute("SELECT id FROM runs WHERE study_id = ? ORDER BY study_index",
                                           (study_id,)).fetchall()]
        s = StudyRecord.from_row(row)
        s.run_ids = ids
        return s

    def list_studies(self, limit: int = 50, offset: int = 0) -> tuple[list[StudyRecord], int]:
        with self.read() as c:
            total = c.execute("SELECT COUNT(*) FROM studies").fetchone()[0]
            rows = c.execute("SELECT * FROM studies ORDER BY created_at DESC, rowid DESC LIMIT ? OFFSET ?",
                             (int(limit), int(offset))).fetchall()
        return [StudyRecord.from_row(r) for r in rows], total

    def active_studies(self) -> list[StudyRecord]:
        with self.read() as c:
            rows = c.execute("SELECT id FROM studies WHERE status IN ('queued', 'running') ORDER BY created_at").fetchall()
        return [s for s in (self.get_study(r[0]) for r in rows) if s is not None]

    def set_study_status(self, study_id: str, status: str, *, result: dict | None = None,
                         reason: str | None = None) -> bool:
        """Move an active study on (queued -> running -> a terminal state); False when it was already terminal."""
        if status not in STUDY_STATUSES:
            raise ValueError(f"not a study status: {status}")
        now = time.time()
        terminal = status in ("completed", "failed", "cancelled")
        with self.write() as c:
            cur = c.execute(
                "UPDATE studies SET status = ?, result_json = COALESCE(?, result_json), reason = COALESCE(?, reason),"
                " updated_at = ?, finished_at = CASE WHEN ? THEN ? ELSE finished_at END"
                " WHERE id = ? AND status IN ('queued', 'running')",
                (status, json.dumps(result) if result is not None else None, reason, now, terminal, now, study_id))
            return cur.rowcount == 1

    def cancel_study(self, study_id: str) -> list[str]:
        """Cancel a study and request the cancel of its active runs; returns the run ids flagged."""
        now = time.time()
        with self.write() as c:
            ids = [r[0] for r in c.execute("SELECT id FROM runs WHERE study_id = ? AND status IN ('queued', 'running')",
                                           (study_id,)).fetchall()]
            c.execute("UPDATE runs SET status = 'cancelled', reason = 'study cancelled', cancel_requested = 1,"
                      " updated_at = ?, finished_at = ? WHERE study_id = ? AND status = 'queued'", (now, now, study_id))
            c.execute("UPDATE runs SET cancel_requested = 1, updated_at = ? WHERE study_id = ? AND status = 'running'",
                      (now, study_id))
            c.execute("UPDATE studies SET status = 'cancelled', reason = 'cancelled by request', updated_at = ?,"
                      " finished_at = ? WHERE id = ? AND status IN ('queued', 'running')", (now, now, study_id))
        return ids
