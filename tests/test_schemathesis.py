"""schemathesis against the service's own OpenAPI schema, in process: no 500, ever.

The schema is read from the ASGI app (`/openapi.json`), and every operation in it gets generated requests,
valid and invalid, sent to the same app in process (no server, no Dask: the job runner is off, so accepted
runs and studies stay queued). Requests on a run or a study are sent again with the ids of a completed run
(computed here through the app's store), a queued run and a queued study, and GET /api/cases/{name} with
two built-in names. Every request carries the bearer token, so the write endpoints are reached
past the auth check. Checks: no 5xx (`not_a_server_error`), and the answer conforms to the schema (its
status code is documented, its content type is the documented one, its JSON body validates against the
documented model). The number of examples per operation is bounded (`MAX_EXAMPLES`) to keep the test under
a minute on a loaded 2-core machine.
"""

from __future__ import annotations

import atexit
import collections
import os
import shutil
import tempfile
from pathlib import Path

import pytest
import schemathesis  # in the test extras (pyproject.toml): CI installs it
from hypothesis import HealthCheck, settings

from service.core.config import Settings
from service.main import create_app

TOKEN = "schemathesis-token-" + "z" * 24
AUTH = {"Authorization": f"Bearer {TOKEN}"}
# per operation (18 in the schema); $WAVETANK_SCHEMATHESIS_EXAMPLES for a longer hunt
MAX_EXAMPLES = int(os.environ.get("WAVETANK_SCHEMATHESIS_EXAMPLES", "25"))

DATA = Path(tempfile.mkdtemp(prefix="wavetank-schemathesis-"))
atexit.register(shutil.rmtree, DATA, True)  # also when the module's tests are deselected
# schemathesis's in-process client sends `Host: testserver`: the name is allowed like a proxy's would be
APP = create_app(Settings(data_dir=DATA, token=TOKEN, max_particles=20_000, max_duration_s=30,
                          max_queued_per_client=100_000, allowed_hosts="testserver"), start_runner=False)
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)

CHECKS = [schemathesis.checks.not_a_server_error, schemathesis.checks.status_code_conformance,
          schemathesis.checks.content_type_conformance, schemathesis.checks.response_schema_conformance]


SEEN: collections.Counter = collections.Counter()  # (operation, status) -> requests sent


@pytest.fixture(scope="module", autouse=True)
def _app_data():
    yield
    by_status = collections.Counter()
    for (_, status), n in SEEN.items():
        by_status[status] += n
    print(f"\nschemathesis: {sum(SEEN.values())} requests over {len({op for op, _ in SEEN})} operations; "
          f"status codes {dict(sorted(by_status.items()))}")
    for op in sorted({op for op, _ in SEEN}):
        print(f"  {op}: {dict(sorted((st, n) for (o, st), n in SEEN.items() if o == op))}")
    from schemathesis.python import asgi

    shutdown = getattr(asgi, "shutdown_lifespans", None)  # stop the app's lifespan schemathesis started
    if shutdown is not None:
        shutdown()
    shutil.rmtree(DATA, ignore_errors=True)


@schema.parametrize()
@settings(max_examples=MAX_EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck))
def test_no_500_and_responses_conform(case):
    label = case.operation.label
    response = case.call_and_validate(headers=AUTH, checks=CHECKS)
    SEEN[(label, response.status_code)] += 1
    # the generated ids and names name nothing (404): send the same request for what exists, too
    params = case.path_parameters or {}
    known = _known_ids() if "run_id" in params or "study_id" in params else ()
    if case.method.upper() == "DELETE" and "purge" in (case.query or {}):
        known = ()  # a purge would delete the completed run the other operations are replayed on
    if case.operation.path == "/api/cases/{name}":
        known = [{"name": name} for name in ("still-water", "paper-stokes")]
    for real in known:
        ids = {k: v for k, v in real.items() if k in params}
        if ids:
            case.path_parameters = {**params, **ids}
            response = case.call_and_validate(headers=AUTH, checks=CHECKS)
            SEEN[(label, response.status_code)] += 1


_IDS: list[dict[str, str]] = []


def _known_ids() -> list[dict[str, str]]:
    """{run_id, study_id} of what exists: a completed run, a queued run and a queued study.

    Submitted through the schema's own operations (the runner is off, so they stay queued); the first run is
    then computed here, through the app's store, and finished in the app's registry as the runner would."""
    if not _IDS:
        from engine.case import CaseSpec

        ids = []
        for duration in (0.1, 0.2):
            run = schema["/api/runs"]["POST"].Case(body={"case": "still-water",
                                                         "set": {"duration": duration, "resolution.dx": 0.05}})
            r = run.call(headers=AUTH)
            assert r.status_code == 202, r.text
            ids.append(r.json()["id"])
        study = schema["/api/studies"]["POST"].Case(body={"case": "still-water", "dx": [0.05, 0.045],
                                                          "set": {"duration": 0.1}})
        s = study.call(headers=AUTH)
        assert s.status_code == 202, s.text
        registry, store = APP.state.registry, APP.state.store  # the lifespan schemathesis started
        done = registry.get_run(ids[0])
        _, summary = store.run(CaseSpec.model_validate(done.spec))
        assert summary["status"] == "completed" and registry.finish(done.id, "completed", summary=summary)
        _IDS.extend([{"run_id": ids[0], "study_id": s.json()["id"]}, {"run_id": ids[1]}])
    return _IDS


WRITES = schema.include(method=["POST", "DELETE"]).exclude(path="/api/plan")  # the endpoints behind the token


@WRITES.parametrize()
@settings(max_examples=MAX_EXAMPLES // 5 or 1, deadline=None, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck))
def test_writes_without_the_token_get_401_never_500(case):
    """Without a token, or with a wrong one, a write is refused with 401 (documented), whatever the body."""
    for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": f"Basic {TOKEN}"}):
        response = case.call_and_validate(headers=headers, checks=CHECKS[:2])
        SEEN[(f"{case.operation.label} (no token)", response.status_code)] += 1
        assert response.status_code in (401, 405), (headers, response.status_code, response.text[:200])
