"""The read endpoints that clients poll: their answers are their response models' JSON, and the registry's
pooled read connections see every commit.

Given the app with its job runner off and runs queued, running, cancelled, failed and finished (one with
NaN and infinities in its summary), when a client reads a run or a page of runs, then each answer is what
RunPublic / RunList write for it: the model's keys in its order, floats as floats, every non-finite number
as null; a list item is the run's own answer without its spec, whatever the page size. Given a registry
whose reads reuse connections, when another connection commits, then the next read sees it.
"""

from __future__ import annotations

import json
import math
import sqlite3

import pytest
from fastapi.testclient import TestClient

from service.api.routes.runs import INLINE_PAGE, RunList, RunPublic, run_json
from service.core.config import Settings
from service.main import create_app
from service.registry import NewRun, Registry

LOCAL = "http://127.0.0.1"
SUMMARY = {"status": "completed", "particles": 414, "mae_a": float("nan"), "wall_time_s": 0.7,
           "band": [float("inf"), -float("inf"), 1], "nested": {"x": float("nan"), "n": 3}, "text": "gr\u00fc\u00dfe"}


def _as_model(model, answer: dict) -> str:
    """The JSON text the response model writes for answer (json.dumps: 1 and 1.0 differ, key order counts)."""
    return json.dumps(model.model_validate(answer).model_dump(mode="json"))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """(client, {state: run id}) for an app with runs in every state."""
    data = tmp_path_factory.mktemp("reads")
    with TestClient(create_app(Settings(data_dir=data, max_queued_per_client=1000), start_runner=False),
                    base_url=LOCAL) as c:
        def submit(**overrides) -> str:
            r = c.post("/api/runs", json={"case": "still-water", "set": {"duration": 0.1, "resolution.dx": 0.05,
                                                                          **overrides}})
            assert r.status_code == 202, r.text
            return r.json()["id"]

        reg = c.app.state.registry
        ids = {"queued": submit(), "running": submit(duration=1), "completed": submit(duration=0.2),
               "diverged": submit(**{"resolution.dx": 0.04}), "failed": submit(duration=0.3),
               "cancelled": submit(duration=0.4)}
        for state in ("running", "completed", "diverged", "failed"):
            assert reg.mark_running(ids[state], sim_time=0.05, progress=0.123456)
        assert reg.finish(ids["completed"], "completed", summary={**SUMMARY, "mae_a": 0.25})
        assert reg.finish(ids["diverged"], "diverged", summary=SUMMARY, reason="density out of band")
        assert reg.finish(ids["failed"], "failed", reason="worker lost")
        assert reg.request_cancel(ids["cancelled"]).status == "cancelled"
        yield c, ids


def test_a_run_answers_its_models_json(runs):
    c, ids = runs
    for state, rid in ids.items():
        r = c.get(f"/api/runs/{rid}")
        assert r.status_code == 200 and r.headers["content-type"] == "application/json"
        answer = r.json()
        assert answer["status"] == state and list(answer) == list(RunPublic.model_fields)
        assert json.dumps(answer) == _as_model(RunPublic, answer)
        assert answer["spec"]["resolution"]["dx"] == answer["dx"] and isinstance(answer["duration"], float)
        assert (answer["summary"] is not None) == (state in ("completed", "diverged"))
    summary = c.get(f"/api/runs/{ids['diverged']}").json()["summary"]
    assert summary["mae_a"] is None and summary["band"] == [None, None, 1] and summary["nested"] == {"x": None, "n": 3}
    assert summary["text"] == SUMMARY["text"]
    assert c.get(f"/api/runs/{ids['completed']}").json()["summary"]["mae_a"] == 0.25


@pytest.mark.parametrize("query", ["", "?limit=2&offset=1", "?status=diverged", f"?limit={INLINE_PAGE + 1}",
                                   "?limit=500"])
def test_a_list_item_is_the_runs_answer_without_its_spec(runs, query):
    c, ids = runs
    page = c.get(f"/api/runs{query}").json()
    assert list(page) == list(RunList.model_fields) and json.dumps(page) == _as_model(RunList, page)
    assert page["items"], query
    for item in page["items"]:
        assert list(item) == list(RunPublic.model_fields)
        assert item == {**c.get(f"/api/runs/{item['id']}").json(), "spec": None}
    if query in ("", "?limit=500"):
        assert page["total"] == len(ids) and {i["id"] for i in page["items"]} == set(ids.values())


def test_run_page_agrees_with_list_runs(runs):
    c, ids = runs
    reg = c.app.state.registry
    for kwargs in ({}, {"limit": 3, "offset": 2}, {"status": "completed"}, {"status": "queued", "limit": 1}):
        records, total = reg.list_runs(**kwargs)
        rows, total_page = reg.run_page(**kwargs)
        assert total_page == total and [r["id"] for r in rows] == [r.id for r in records]
        for row, rec in zip(rows, records):
            assert json.dumps(run_json(row)) == json.dumps(run_json(vars(rec))), rec.status


def _new_run(name: str) -> NewRun:
    return NewRun(case_name=name, spec={"name": name, "resolution": {"dx": 0.05}}, store_key="k-" + name,
                  duration=1.0)


def test_pooled_reads_see_every_commit_and_survive_close(tmp_path):
    reg = Registry(tmp_path / "r.sqlite")
    other = Registry(tmp_path / "r.sqlite")  # another writer on the same file
    rid = reg.create_run(_new_run("a")).id
    assert reg.get_run(rid).status == "queued"
    with reg.read() as c1:
        pass
    with reg.read() as c2:
        assert c2 is c1  # the connection was kept
    assert other.mark_running(rid, sim_time=0.5, progress=0.5)
    run = reg.get_run(rid)
    assert run.status == "running" and math.isclose(run.progress, 0.5)
    assert other.finish(rid, "failed", reason="x") and reg.get_run(rid).status == "failed"
    assert reg.run_page()[0][0]["status"] == "failed"
    reg.close()
    assert other.delete_run(rid) is not None
    assert reg.get_run(rid) is None and reg.run_page() == ([], 0)


def test_a_read_that_fails_does_not_return_its_connection(tmp_path):
    reg = Registry(tmp_path / "r.sqlite")
    with pytest.raises(RuntimeError):
        with reg.read() as broken:
            raise RuntimeError("the read failed")
    with pytest.raises(sqlite3.ProgrammingError):  # closed
        broken.execute("SELECT 1")
    with reg.read() as c:
        assert c is not broken and c.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 0
