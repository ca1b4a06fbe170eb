"""The service's data: purge of finished runs and studies, `wavetank gc`, and the temporary files of runs that end.

Given the app with its job runner off and runs computed here through its store (as a worker would) and
finished in its registry, when a client deletes a finished run or study with `purge=true`, then its rows
go, its results leave the store unless another run on record shares them, and /api/health counts less.
Given a store with old and new results, `wavetank gc --older-than DAYS` removes the old ones except those
of active runs. Given a run that ends cancelled or failed, the job runner removes its work directories,
checkpoint and progress file, once nothing is computing its key.
"""

from __future__ import annotations

import os
import time

import pytest
from fastapi.testclient import TestClient

from engine.case import CaseSpec
from service.cli import main
from service.core.config import Settings
from service.jobs import TMP_BUSY_S, JobRunner
from service.main import create_app
from service.registry import NewRun, Registry
from workflows.store import Store

LOCAL = "http://127.0.0.1"
TINY = {"duration": 0.05, "resolution.dx": 0.05}


@pytest.fixture
def app_client(tmp_path):
    with TestClient(create_app(Settings(data_dir=tmp_path), start_runner=False), base_url=LOCAL) as c:
        c.data_dir = tmp_path
        yield c


def _submit(c, **overrides) -> str:
    r = c.post("/api/runs", json={"case": "still-water", "set": {**TINY, **overrides}})
    assert r.status_code == 202, r.text
    return r.json()["id"]


def _compute(c, run_id: str) -> str:
    """Run the queued run here through the app's store and finish it in the registry, as the runner would."""
    registry, store = c.app.state.registry, c.app.state.store
    run = registry.get_run(run_id)
    _, summary = store.run(CaseSpec.model_validate(run.spec))
    assert summary["status"] == "completed" and registry.finish(run_id, "completed", summary=summary)
    return run.store_key


def test_purge_a_finished_run_frees_its_store_entry(app_client):
    c = app_client
    a = _submit(c)
    b = _submit(c)  # the same case: the same store key
    key = _compute(c, a)
    assert _compute(c, b) == key
    store = c.app.state.store
    before = c.get("/api/health").json()["disk"]
    assert before["runs"] == 1 and before["store_bytes"] > 0

    r = c.delete(f"/api/runs/{a}", params={"purge": "true"})
    assert r.status_code == 200, r.text
    assert r.json() == {"id": a, "purged": True, "store_key": key, "store_freed": False, "bytes_freed": 0}
    assert c.get(f"/api/runs/{a}").status_code == 404
    assert store.has(key)  # run b still refers to it
    assert c.get(f"/api/runs/{b}/gauges.nc").status_code == 200

    r = c.delete(f"/api/runs/{b}", params={"purge": "true"})
    assert r.status_code == 200 and r.json()["store_freed"] is True and r.json()["bytes_freed"] > 0
    assert not store.has(key) and not store.run_dir(key).exists()
    assert not any(store.tmp_root.iterdir())  # the purge left nothing behind in tmp/
    after = c.get("/api/health").json()["disk"]
    assert after["runs"] == 0 and after["store_bytes"] < before["store_bytes"]
    assert c.delete(f"/api/runs/{b}", params={"purge": "true"}).status_code == 404


def test_purge_refuses_an_active_run_and_cancel_refuses_a_finished_one(app_client):
    c = app_client
    queued = _submit(c, duration=0.06)
    r = c.delete(f"/api/runs/{queued}", params={"purge": "true"})
    assert r.status_code == 409 and "cancel it first" in r.json()["detail"]
    assert c.get(f"/api/runs/{queued}").json()["status"] == "queued"
    assert c.delete(f"/api/runs/{queued}").status_code == 202  # cancelled at once (queued)
    r = c.delete(f"/api/runs/{queued}", params={"purge": "true"})  # a cancelled run has no results; its row goes
    assert r.status_code == 200 and r.json()["purged"] is True
    assert c.delete(f"/api/runs/{_submit(c, duration=0.07)}", params={"purge": "maybe"}).status_code == 422


def test_purge_a_finished_study(app_client):
    c = app_client
    r = c.post("/api/studies", json={"case": "still-water", "dx": [0.05, 0.045], "set": {"duration": 0.05}})
    assert r.status_code == 202
    study_id, run_ids = r.json()["id"], r.json()["runs"]
    assert c.delete(f"/api/studies/{study_id}", params={"purge": "true"}).status_code == 409  # still queued
    keys = {_compute(c, rid) for rid in run_ids}
    registry, store = c.app.state.registry, c.app.state.store
    assert registry.set_study_status(study_id, "completed", result={"ok": True})
    report = c.app.state.settings.studies_dir / study_id
    report.mkdir(parents=True)
    (report / "report.html").write_text("<html></html>")

    r = c.delete(f"/api/studies/{study_id}", params={"purge": "true"})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["purged"] is True and sorted(out["runs"]) == sorted(run_ids) and sorted(out["store_freed"]) == sorted(keys)
    assert out["bytes_freed"] > 0
    assert c.get(f"/api/studies/{study_id}").status_code == 404
    assert all(c.get(f"/api/runs/{rid}").status_code == 404 for rid in run_ids)
    assert not report.exists() and not any(store.has(k) for k in keys)


# ---------------------------------------------------------------- wavetank gc

def test_gc_removes_old_results_but_not_those_of_active_runs(tmp_path, capsys):
    data = tmp_path / "data"
    store = Store(data / "store")
    specs = [CaseSpec.model_validate({"scene": "still_water", "tank": {"length": 1.0}, "resolution": {"dx": 0.05},
                                      "duration": d}) for d in (0.05, 0.06, 0.07)]
    keys = [store.run(s)[0] for s in specs]
    old = time.time() - 10 * 86400
    for k in keys[:2]:  # two finished ten days ago, one now
        os.utime(store.summary_path(k), (old, old))
    stale = store.tmp_root / f"{'f' * 16}-deadbeef"  # a crashed run's work directory, ten days old
    stale.mkdir(parents=True)
    os.utime(stale, (old, old))
    registry = Registry(data / "registry.sqlite")  # an active run holds keys[1]
    registry.create_run(NewRun(case_name="calm", spec=specs[1].model_dump(mode="json"), store_key=keys[1],
                               duration=0.06))

    assert main(["gc", "--older-than", "7", "--data", str(data), "--dry-run"]) == 0
    assert "would remove 1 run(s) and 1 temporary item(s)" in capsys.readouterr().out
    assert all(store.has(k) for k in keys) and stale.exists()

    assert main(["gc", "--older-than", "7", "--data", str(data)]) == 0
    out = capsys.readouterr().out
    assert "removed 1 run(s) and 1 temporary item(s) older than 7 day(s)" in out and "kept 1 active" in out
    assert [store.has(k) for k in keys] == [False, True, True] and not stale.exists()


@pytest.mark.parametrize("argv", [["gc", "--older-than", "-1"], ["gc", "--older-than", "soon"],
                                  ["gc", "--older-than", "nan"], ["gc"]])
def test_gc_bad_input_is_exit_2_with_one_line(tmp_path, capsys, argv):
    with pytest.raises(SystemExit) as e:
        main([*argv, "--data", str(tmp_path)])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("wavetank: ") and "\n" not in err


def test_gc_without_a_store_is_exit_2(tmp_path, capsys):
    assert main(["gc", "--older-than", "1", "--data", str(tmp_path / "none")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


# ---------------------------------------------------------------- temporary files of runs that end

def _leftovers(store: Store, key: str) -> list:
    (store.tmp_root / f"{key}-0123abcd").mkdir(parents=True)  # a killed attempt's work directory
    (store.tmp_root / f"{key}-0123abcd" / "gauges.nc").write_bytes(b"x" * 100)
    (store.tmp_root / f"{key}.checkpoint").mkdir()
    (store.tmp_root / f"{key}.checkpoint" / "checkpoint.npz").write_bytes(b"x" * 100)
    (store.tmp_root / f"{key}.progress.json").write_text("{}")
    other = store.tmp_root / "0000000000000000.checkpoint"  # another run's: kept
    other.mkdir(exist_ok=True)
    return [p for p in store.tmp_root.iterdir() if p.name.startswith(key)]


@pytest.mark.parametrize("status", ["cancelled", "failed", "completed"])
def test_a_run_that_ends_leaves_no_temporary_files(tmp_path, status):
    settings = Settings(data_dir=tmp_path)
    registry, store = Registry(settings.registry_path), Store(settings.store_root)
    runner = JobRunner(settings, registry, store)
    rec = registry.create_run(NewRun(case_name="calm", spec={}, store_key="a" * 16, duration=1.0))
    twin = registry.create_run(NewRun(case_name="calm", spec={}, store_key="a" * 16, duration=1.0))
    files = _leftovers(store, "a" * 16)
    assert len(files) == 3

    # ended, but its twin (same key) is still queued and owns the files: nothing goes
    assert runner._end(rec.id, status, summary={"status": status} if status == "completed" else None)
    runner._clean_tmp()
    assert all(p.exists() for p in files)
    assert registry.finish(twin.id, "cancelled")
    runner._cleanup["a" * 16] = time.time() + 60
    runner._clean_tmp()
    assert all(p.exists() for p in files)  # the progress file is fresh: a worker may still be stopping
    old = time.time() - 2 * TMP_BUSY_S
    os.utime(store.progress_path("a" * 16), (old, old))
    runner._clean_tmp()
    assert not any(p.exists() for p in files)
    assert (store.tmp_root / "0000000000000000.checkpoint").exists()
    assert not runner._cleanup
