"""The registry checks its schema version and migrates an older one in numbered steps."""

import sqlite3

import pytest

from service.registry import SCHEMA_VERSION, NewRun, Registry, RegistryVersionError

V1_RUNS = """CREATE TABLE runs (id TEXT PRIMARY KEY, created_at REAL NOT NULL, updated_at REAL NOT NULL,
    status TEXT NOT NULL, case_name TEXT NOT NULL, spec_json TEXT NOT NULL, store_key TEXT NOT NULL,
    duration REAL NOT NULL, particles_est INTEGER NOT NULL DEFAULT 0, client TEXT NOT NULL DEFAULT '',
    study_id TEXT, study_index INTEGER, sim_time REAL NOT NULL DEFAULT 0, progress REAL NOT NULL DEFAULT 0,
    submissions INTEGER NOT NULL DEFAULT 0, failures INTEGER NOT NULL DEFAULT 0,
    completions INTEGER NOT NULL DEFAULT 0, cancel_requested INTEGER NOT NULL DEFAULT 0, reason TEXT,
    summary_json TEXT, started_at REAL, finished_at REAL)"""


def _version(path) -> int:
    with sqlite3.connect(path) as c:
        return int(c.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0])


def test_a_new_registry_is_at_the_current_version(tmp_path):
    reg = Registry(tmp_path / "r.sqlite")
    assert reg.migrated_from is None and _version(tmp_path / "r.sqlite") == SCHEMA_VERSION


def test_a_version_1_registry_is_migrated_and_keeps_its_runs(tmp_path):
    path = tmp_path / "r.sqlite"
    with sqlite3.connect(path) as c:
        c.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
        c.execute("INSERT INTO meta VALUES ('schema_version', '1')")
        c.execute(V1_RUNS)
        c.execute("INSERT INTO runs (id, created_at, updated_at, status, case_name, spec_json, store_key, duration) "
                  "VALUES ('a' || hex(randomblob(15)), 1.0, 1.0, 'completed', 'old', '{}', 'k', 1.0)")
    reg = Registry(path)
    assert reg.migrated_from == 1 and _version(path) == SCHEMA_VERSION
    with sqlite3.connect(path) as c:
        cols = {r[1] for r in c.execute("PRAGMA table_info(runs)")}
        assert "executions" in cols
        assert c.execute("SELECT case_name, executions FROM runs").fetchall() == [("old", 0)]
    rec = reg.create_run(NewRun("new", {}, "k2", 1.0))
    assert rec is not None and Registry(path).migrated_from is None  # once migrated, it stays current


def test_a_registry_from_a_newer_wavetank_is_refused(tmp_path):
    path = tmp_path / "r.sqlite"
    Registry(path)
    with sqlite3.connect(path) as c:
        c.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(SCHEMA_VERSION + 1),))
    with pytest.raises(RegistryVersionError, match="newer"):
        Registry(path)
