"""The REST API against the real app: a live uvicorn server with a real embedded Dask cluster (2 workers).

Given the service with a token, when a client submits, polls, downloads,
cancels or sends bad input, then it gets the documented answers. Input tests
that need no worker use a second app whose job runner is off (runs stay queued).

One live service is shared by this module and test_dashboard_browser.py
(`live_service(config)` caches it on the pytest config).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import socket
import threading
import time
import uuid
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings as hsettings, strategies as st

from service.core.config import Settings
from service.main import create_app
from service.registry import Registry
from tests.helpers import wait_run
from workflows import fault_injection

TOKEN = "test-token-" + "x" * 24
TINY = {"duration": 0.2, "resolution.dx": 0.05}
AUTH = {"Authorization": f"Bearer {TOKEN}"}
JSON = {"Content-Type": "application/json"}
LOCAL = "http://127.0.0.1"  # in-process clients: a loopback Host header, as the service requires on loopback


# ---------------------------------------------------------------- the live service

class LiveService:
    """create_app(settings) on uvicorn in a thread, on a free loopback port, with its own embedded cluster."""

    def __init__(self, data_dir: Path, token: str | None = TOKEN, workers: int = 2):
        import uvicorn

        self.settings = Settings(data_dir=data_dir, token=token, workers=workers, poll_interval_s=0.25,
                                 max_queued_per_client=50)
        self.app = create_app(self.settings)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(("127.0.0.1", 0))
        self.url = f"http://127.0.0.1:{self.sock.getsockname()[1]}"
        self.server = uvicorn.Server(uvicorn.Config(self.app, log_level="warning", lifespan="on"))
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True)
        self.thread.start()
        deadline = time.monotonic() + 60
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise RuntimeError("the live service did not start")
            time.sleep(0.05)
        self.http = httpx.Client(base_url=self.url, timeout=30)
        self.wait_for_workers()

    def wait_for_workers(self, timeout: float = 120) -> int:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            h = self.http.get("/api/health").json()
            if h["workers"] >= 1:
                return h["workers"]
            time.sleep(0.25)
        raise RuntimeError(f"no Dask worker after {timeout} s: {h}")

    def submit(self, body: dict) -> str:
        r = self.http.post("/api/runs", json=body, headers=AUTH)
        assert r.status_code == 202, r.text
        return r.json()["id"]

    @contextlib.contextmanager
    def worker_env(self, **env: str):
        """env set in the embedded cluster's worker processes, where run_case reads it when a run starts
        (workflows.fault_injection), and removed again after the block."""
        client = self.app.state.runner._client
        client.run(lambda: os.environ.update(env))
        try:
            yield
        finally:
            client.run(lambda: [os.environ.pop(k, None) for k in env])

    def close(self) -> None:
        self.http.close()
        self.server.should_exit = True
        self.thread.join(60)


def live_service(config) -> LiveService:
    svc = getattr(config, "_wavetank_live_service", None)
    if svc is None:
        import tempfile

        data = Path(tempfile.mkdtemp(prefix="wavetank-api-"))
        # the token in the environment too, as `wavetank serve` reads it: the service must keep it from its workers
        os.environ["WAVETANK_TOKEN"] = TOKEN
        svc = LiveService(data)
        config._wavetank_live_service = svc
        config.add_cleanup(svc.close)
    return svc


@pytest.fixture(scope="module")
def live(request) -> LiveService:
    return live_service(request.config)


@pytest.fixture(scope="module")
def offline(tmp_path_factory):
    """The app with its job runner off: input handling only, runs stay queued; no token."""
    data = tmp_path_factory.mktemp("offline")
    s = Settings(data_dir=data, max_particles=200_000, max_duration_s=60, max_queued_per_client=1000)
    with TestClient(create_app(s, start_runner=False), raise_server_exceptions=False, base_url=LOCAL) as c:
        c.data_dir = data
        yield c


def runs_total(client) -> int:
    return client.get("/api/runs?limit=1").json()["total"]


def store_is_empty(data_dir: Path) -> bool:
    return not (data_dir / "store").exists() or not any((data_dir / "store").rglob("*"))


# ---------------------------------------------------------------- health and cases

def test_health_cases_and_dashboard(live):
    h = live.http.get("/api/health").json()
    assert h["status"] == "ok" and h["workers"] >= 1 and h["version"]

    cases = live.http.get("/api/cases").json()
    names = {c["name"] for c in cases["items"]}
    assert "still-water" in names and cases["total"] == len(names)
    spec = live.http.get("/api/cases/still-water").json()
    assert spec["scene"] == "still_water" and spec["resolution"]["dx"] > 0
    assert live.http.get("/api/cases/no-such-case").status_code == 404
    assert live.http.get("/api/cases/..%2F..%2Fetc%2Fpasswd").status_code == 404

    page = live.http.get("/")
    assert page.status_code == 200 and "text/html" in page.headers["content-type"]
    assert "'self'" in page.headers["content-security-policy"]
    assert "http://" not in page.text and "https://" not in page.text  # nothing loaded from elsewhere
    for asset in ("/static/app.js", "/static/svgchart.js", "/static/style.css"):
        assert live.http.get(asset).status_code == 200
    assert live.http.get("/openapi.json").json()["paths"]["/api/runs"]
    # CORS is off by default: no cross-origin grant, not even on a preflight
    pre = live.http.options("/api/runs", headers={"Origin": "https://evil.example",
                                                  "Access-Control-Request-Method": "POST"})
    assert "access-control-allow-origin" not in pre.headers
    assert "access-control-allow-origin" not in live.http.get("/api/health", headers={"Origin": "https://x"}).headers


# ---------------------------------------------------------------- a run end to end

def test_submit_poll_download_open_netcdf(live, tmp_path):
    import xarray as xr

    r = live.http.post("/api/runs", json={"case": "still-water", "set": TINY}, headers=AUTH)
    assert r.status_code == 202
    assert r.json()["status"] == "queued" and set(r.json()) >= {"id", "status"}
    run_id = r.json()["id"]

    seen = set()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        run = live.http.get(f"/api/runs/{run_id}").json()
        seen.add(run["status"])
        assert 0.0 <= run["progress"] <= 1.0
        if run["status"] not in ("queued", "running"):
            break
        time.sleep(0.1)
    assert run["status"] == "completed", run
    assert run["progress"] == 1.0 and run["summary"]["status"] == "completed"
    assert run["summary"]["particles"] > 0 and run["spec"]["duration"] == 0.2
    assert seen <= {"queued", "running", "completed"}

    nc = live.http.get(f"/api/runs/{run_id}/gauges.nc")
    assert nc.status_code == 200 and nc.headers["content-type"] == "application/x-netcdf"
    path = tmp_path / "gauges.nc"
    path.write_bytes(nc.content)
    with xr.open_dataset(path, decode_times=False) as ds:
        assert ds["eta"].dims == ("time", "gauge")
        assert list(ds["gauge"].values) == ["centre"]
        assert float(ds["time"].max()) == pytest.approx(0.2, abs=0.03)
        assert ds.attrs["Conventions"] == "CF-1.8"

    summary = live.http.get(f"/api/runs/{run_id}/summary.json")
    assert summary.status_code == 200 and summary.json()["status"] == "completed"
    series = live.http.get(f"/api/runs/{run_id}/series.json").json()
    assert series["gauges"][0]["name"] == "centre" and len(series["time"]) == len(series["gauges"][0]["eta"])

    listed = live.http.get("/api/runs", params={"limit": 1, "offset": 0}).json()
    assert listed["total"] >= 1 and len(listed["items"]) == 1 and listed["limit"] == 1
    assert live.http.get("/api/runs", params={"limit": 0}).status_code == 422
    assert live.http.get("/api/runs", params={"offset": -1}).status_code == 422
    assert live.http.get("/api/runs", params={"status": "nonsense"}).status_code == 422

    # the same case again is answered from the store, not recomputed
    again = wait_run(live.http, live.submit({"case": "still-water", "set": TINY}))
    assert again["status"] == "completed" and again["key"] == run["key"]
    assert again["summary"]["started_at"] == run["summary"]["started_at"]


def test_cancel_a_running_run_frees_its_worker(live):
    # the run stands at t = 1 s of its 30 (fault_injection's hold) until the cancel reaches it
    with live.worker_env(**{fault_injection.HOLD_ENV: "cancel-running:1.0"}):
        run_id = live.submit({"case": "still-water", "set": {"duration": 30.0, "resolution.dx": 0.05,
                                                             "name": "cancel-running"}})
        wait_run(live.http, run_id, until=("running",), min_progress=0.99 / 30.0)
        r = live.http.delete(f"/api/runs/{run_id}", headers=AUTH)
        assert r.status_code == 202 and r.json()["cancel_requested"] is True
        run = wait_run(live.http, run_id, timeout=30)
    assert run["status"] == "cancelled" and run["summary"] is None
    assert 0.99 <= run["progress"] * 30.0 < 1.1  # cancelled where it stood, at 1 s
    assert live.http.get(f"/api/runs/{run_id}/gauges.nc").status_code == 409
    assert live.http.delete(f"/api/runs/{run_id}", headers=AUTH).status_code == 409
    # the stopped simulation wrote nothing to the store, and the worker takes new work at once
    store = live.settings.store_root
    assert not (store / "runs" / run["key"]).exists()
    after = wait_run(live.http, live.submit({"case": "still-water", "set": {"duration": 0.15, "resolution.dx": 0.05}}))
    assert after["status"] == "completed"


def test_missing_ids_are_404(live):
    missing = uuid.uuid4().hex
    for path in (f"/api/runs/{missing}", f"/api/runs/{missing}/gauges.nc", f"/api/runs/{missing}/summary.json",
                 "/api/runs/not-an-id", "/api/runs/..%2F..%2Fetc", f"/api/studies/{missing}",
                 f"/api/studies/{missing}/report", f"/api/studies/{missing}/figures/mae_vs_dx.svg"):
        assert live.http.get(path).status_code == 404, path
    assert live.http.delete(f"/api/runs/{missing}", headers=AUTH).status_code == 404
    assert live.http.delete(f"/api/studies/{missing}", headers=AUTH).status_code == 404


def test_token_is_enforced_on_writes_only(live):
    body = {"case": "still-water", "set": TINY}
    assert live.http.post("/api/runs", json=body).status_code == 401
    assert live.http.post("/api/runs", json=body, headers={"Authorization": "Bearer wrong"}).status_code == 401
    assert live.http.post("/api/runs", json=body, headers={"Authorization": f"Basic {TOKEN}"}).status_code == 401
    assert live.http.post("/api/runs", json=body, headers={"Authorization": TOKEN}).status_code == 401
    r = live.http.post("/api/studies", json={"case": "still-water", "dx": [0.05]})
    assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
    assert live.http.delete(f"/api/runs/{uuid.uuid4().hex}").status_code == 401
    # an unauthenticated write is refused before its body is read: no 413/422 leak
    assert live.http.post("/api/runs", content=b"x" * 2_000_000).status_code == 401
    assert live.http.get("/api/runs").status_code == 200  # reads are open


def test_a_resolution_study_gives_metrics_order_and_report(live):
    r = live.http.post("/api/studies", headers=AUTH, json={
        "case": "still-water", "dx": [0.05, 0.045, 0.04], "set": {"duration": 0.1}})
    assert r.status_code == 202, r.text
    study_id = r.json()["id"]
    assert len(r.json()["runs"]) == 3
    deadline = time.monotonic() + 150
    while time.monotonic() < deadline:
        s = live.http.get(f"/api/studies/{study_id}").json()
        if s["status"] not in ("queued", "running"):
            break
        time.sleep(0.3)
    assert s["status"] == "completed", s
    assert [m["dx"] for m in s["metrics"]] == [0.05, 0.045, 0.04]
    assert all(m["status"] == "completed" for m in s["metrics"])
    assert "water_level_drift_m" in s["convergence"] and "order" in s and "gci" in s
    assert {run["id"] for run in s["runs"]} == set(r.json()["runs"])
    report = live.http.get(f"/api/studies/{study_id}/report")
    assert report.status_code == 200 and report.headers["content-type"].startswith("text/html")
    assert "script-src" not in report.headers["content-security-policy"]  # default-src 'none': no script
    for name in s["figures"]:
        fig = live.http.get(f"/api/studies/{study_id}/figures/{name}.svg")
        assert fig.status_code == 200 and fig.headers["content-type"].startswith("image/svg+xml")
    listed = live.http.get("/api/studies", params={"limit": 5}).json()
    assert study_id in {x["id"] for x in listed["items"]}


def test_plan_recommends_and_estimates(live):
    r = live.http.post("/api/plan", json={"case": "still-water", "target_mae": 0.05})
    assert r.status_code == 200, r.text
    assert r.json()["estimates"] and r.json()["target_mae"] == 0.05
    bad = live.http.post("/api/plan", json={"case": "still-water", "target_mae": -1})
    assert bad.status_code == 422 and bad.json()["detail"][0]["loc"] == ["body", "target_mae"]


# ---------------------------------------------------------------- bad input: 422 naming the field, 413, 429

def _loc(r) -> list:
    return r.json()["detail"][0]["loc"]


@pytest.mark.parametrize("body, loc", [
    ({"case": "still-water", "set": {"resolution.dx": 0.5}}, ["body", "resolution", "dx"]),
    ({"case": "still-water", "set": {"resolution.dx": "fine"}}, ["body", "resolution", "dx"]),
    ({"case": "still-water", "set": {"resolution.dx": -0.01}}, ["body", "resolution", "dx"]),
    ({"case": "still-water", "set": {"duration": 1e300}}, ["body", "duration"]),
    ({"case": "still-water", "set": {"water_depth": [1, 2]}}, ["body", "water_depth"]),
    ({"case": "still-water", "set": {"wave.heigth": 0.1}}, ["body", "wave", "heigth"]),
    ({"case": "still-water", "set": {"name": "../../etc"}}, ["body", "name"]),
    ({"case": "../../etc/passwd"}, ["body", "case"]),
    ({"case": "still-water", "set": {"../x": 1}}, ["body", "set", "../x"]),
    ({"case": "still-water", "set": [1]}, ["body", "set"]),
    ({"case": "still-water", "colour": "red"}, ["body", "colour"]),
    ({"case": 7}, ["body", "case"]),
    ({"scene": "still_water", "tank": {"length": "long"}}, ["body", "tank", "length"]),
    ({"scene": "still_water", "gauges": [{"name": "g", "x": 5.0}]}, ["body", "gauges"]),
    ([1, 2, 3], ["body"]),
])
def test_bad_specs_get_422_naming_the_field(offline, body, loc):
    before = runs_total(offline)
    r = offline.post("/api/runs", json=body)
    assert r.status_code == 422, r.text
    assert _loc(r) == loc, r.json()
    assert r.json()["detail"][0]["msg"]
    assert runs_total(offline) == before and store_is_empty(offline.data_dir)


@pytest.mark.parametrize("raw", [
    b'{"case": "still-water", "set": {"duration": NaN}}',
    b'{"case": "still-water", "set": {"duration": Infinity}}',
    b'{"case": "still-water", "set": {"duration": -Infinity}}',
    b'{"case": "still-water", "set": {"duration": 1e999}}',
    b'{"case": "still-water", "set": {"duration": 1' + b"0" * 5000 + b'}}',
    b'{"case": "still-water"',
    b'',
    b'\xff\xfe{"case": "still-water"}',
    '{"case": "still-water", "set": {"name": "caf\u00e9"}}'.encode("latin-1"),
    b'[' * 100 + b']' * 100,
    b'[' * 100_000 + b']' * 100_000,
    b'{"a":' * 50 + b'1' + b'}' * 50,
])
def test_hostile_bodies_get_422(offline, raw):
    before = runs_total(offline)
    r = offline.post("/api/runs", content=raw, headers={"Content-Type": "application/json"})
    assert r.status_code == 422, (raw[:60], r.status_code, r.text[:300])
    assert r.json()["detail"][0]["loc"][0] == "body"
    assert runs_total(offline) == before and store_is_empty(offline.data_dir)


def test_large_bodies_get_413(offline):
    big = json.dumps({"case": "still-water", "set": {"name": "a" * 1_100_000}}).encode()
    assert offline.post("/api/runs", content=big, headers=JSON).status_code == 413

    def chunks():  # no Content-Length: the limit holds while streaming
        for _ in range(300):
            yield b" " * 4096

    assert offline.post("/api/runs", content=chunks(), headers=JSON).status_code == 413
    assert offline.post("/api/studies", content=big, headers=JSON).status_code == 413


def test_limits_give_422_and_429(tmp_path):
    s = Settings(data_dir=tmp_path, max_particles=2000, max_duration_s=5, max_queued_per_client=2)
    with TestClient(create_app(s, start_runner=False), base_url=LOCAL) as c:
        r = c.post("/api/runs", json={"case": "still-water", "set": {"resolution.dx": 0.01}})
        assert r.status_code == 422 and _loc(r) == ["body", "resolution", "dx"] and "limit" in r.json()["detail"][0]["msg"]
        r = c.post("/api/runs", json={"case": "still-water", "set": {"duration": 10}})
        assert r.status_code == 422 and _loc(r) == ["body", "duration"]
        assert c.post("/api/runs", json={"case": "still-water", "set": TINY}).status_code == 202
        assert c.post("/api/runs", json={"case": "still-water", "set": TINY}).status_code == 202
        r = c.post("/api/runs", json={"case": "still-water", "set": TINY})
        assert r.status_code == 429 and "Retry-After" in r.headers
        r = c.post("/api/studies", json={"case": "still-water", "dx": [0.05, 0.04]})
        assert r.status_code == 429
        # cancelling a queued run frees a slot at once
        first = c.get("/api/runs").json()["items"][0]["id"]
        r = c.delete(f"/api/runs/{first}")
        assert r.status_code == 202 and r.json()["status"] == "cancelled"
        assert c.post("/api/runs", json={"case": "still-water", "set": TINY}).status_code == 202


def test_bad_studies_get_422(offline):
    cases = [
        ({"case": "../../etc/passwd", "dx": [0.05]}, ["body", "case"]),
        ({"case": "still-water", "dx": [0.05, -1]}, ["body", "dx"]),
        ({"case": "still-water", "dx": [0.5]}, ["body", "dx"]),
        ({"case": "still-water", "kind": "stability"}, ["body"]),
        ({"dx": [0.05]}, ["body", "case"]),
        ({"case": "still-water", "dx": [0.05], "extra": 1}, ["body", "extra"]),
    ]
    for body, loc in cases:
        r = offline.post("/api/studies", json=body)
        assert r.status_code == 422, (body, r.text)
        assert _loc(r)[: len(loc)] == loc, (body, r.json())
    assert offline.get("/api/studies").json()["total"] == 0


def test_settings_refuse_unsafe_binds(tmp_path, capsys, monkeypatch):
    from pydantic import ValidationError

    from service.cli import main

    monkeypatch.delenv("WAVETANK_TOKEN", raising=False)
    with pytest.raises(ValidationError, match="WAVETANK_TOKEN"):
        Settings(data_dir=tmp_path, host="0.0.0.0")
    with pytest.raises(ValidationError):
        Settings(data_dir=tmp_path, host="0.0.0.0", token="short")
    assert Settings(data_dir=tmp_path, host="0.0.0.0", token="y" * 32).host == "0.0.0.0"
    assert Settings(data_dir=tmp_path, host="::1").token is None
    assert main(["serve", "--host", "0.0.0.0", "--port", "1"]) == 2
    assert "WAVETANK_TOKEN" in capsys.readouterr().err
    assert "y" * 32 not in repr(Settings(data_dir=tmp_path, token="y" * 32))  # the token is never printed


def test_registry_is_sqlite_in_wal_mode(live):
    reg = Registry(live.settings.registry_path)
    assert reg.journal_mode() == "wal"
    assert live.settings.registry_path.is_file()


# ---------------------------------------------------------------- property: junk never gives a 500

_leaf = st.one_of(st.none(), st.booleans(), st.integers(min_value=-(10**30), max_value=10**30),
                  st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=20),
                  st.sampled_from(["../../etc", "still-water", "paper-stokes", "wave_tank", "beach", "gaussian"]))
_keys = st.one_of(st.sampled_from(["case", "set", "name", "scene", "water_depth", "wave", "tank", "beach",
                                   "resolution", "numerics", "duration", "gauges", "probes", "boundary", "dx",
                                   "height", "period", "length", "x", "resolution.dx", "wave.height", "kind",
                                   "grid", "methods"]), st.text(max_size=12))
_json = st.recursive(_leaf, lambda kids: st.one_of(st.lists(kids, max_size=4),
                                                   st.dictionaries(_keys, kids, max_size=5)), max_leaves=20)


@hsettings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                   HealthCheck.too_slow])
@given(body=_json, path=st.sampled_from(["/api/runs", "/api/studies", "/api/plan"]))
def test_junk_bodies_never_give_500(offline, body, path):
    before = runs_total(offline)
    raw = json.dumps(body, allow_nan=True).encode()
    r = offline.post(path, content=raw, headers={"Content-Type": "application/json"})
    assert r.status_code in (200, 202, 413, 422, 429), (path, raw[:200], r.status_code, r.text[:300])
    if r.status_code not in (200, 202):
        assert runs_total(offline) == before
        detail = r.json()["detail"]
        assert detail and (isinstance(detail, str) or detail[0]["loc"][0] == "body")
    assert store_is_empty(offline.data_dir)


@hsettings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(raw=st.binary(max_size=200))
def test_junk_bytes_never_give_500(offline, raw):
    r = offline.post("/api/runs", content=raw, headers={"Content-Type": "application/json"})
    assert r.status_code in (202, 422), (raw, r.status_code, r.text[:200])


def test_floats_in_responses_are_plain_json(offline):
    """No NaN in any answer (strict JSON clients reject it): cases list as a sample."""
    body = offline.get("/api/cases").text
    assert "NaN" not in body and "Infinity" not in body
    assert all(math.isfinite(c["dx"]) for c in json.loads(body)["items"])


# ---------------------------------------------------------------- the embedded cluster: TLS, no token, attempts

def _connects(**kwargs) -> bool:
    import distributed

    try:
        c = distributed.Client(timeout=5, **kwargs)
    except Exception:  # refused: no credentials, wrong credentials or no TLS
        return False
    c.close()
    return True


def test_the_cluster_needs_its_credentials_and_workers_never_see_the_token(live):
    from distributed.security import Security

    client = live.app.state.runner._client
    addr = client.scheduler.address
    assert addr.startswith("tls://127.0.0.1:")
    # another process of the machine: plain TCP, TLS without credentials, TLS with credentials of its own
    assert not _connects(address=addr.replace("tls://", "tcp://"))
    assert not _connects(address=addr)
    assert not _connects(address=addr, security=Security.temporary())
    assert _connects(address=addr, security=client.security)  # the service's own credentials do connect
    # the scheduler's HTTP server answers /health only: no dashboard, no worker logs or call stacks
    port = client.scheduler_info()["services"]["dashboard"]
    assert httpx.get(f"http://127.0.0.1:{port}/health").status_code == 200
    for path in ("/status", "/info/main/workers.html", "/info/logs/x.html", "/json/counts.json", "/metrics"):
        assert httpx.get(f"http://127.0.0.1:{port}{path}").status_code == 404, path
    # the service took the token out of its environment before its workers started
    assert "WAVETANK_TOKEN" not in os.environ
    seen = client.run(lambda: sorted(k for k, v in os.environ.items() if k == "WAVETANK_TOKEN" or TOKEN in v))
    assert seen and all(v == [] for v in seen.values()), seen


def test_attempts_count_every_execution_a_killed_worker_included(live):
    """A worker SIGKILLed mid-run (it kills itself at t = 3 s, after its checkpoint at 2 s: fault_injection):
    Dask reschedules the task by itself (no exception reaches the runner), the retry resumes from that
    checkpoint, and the run's attempts count both executions."""
    with live.worker_env(**{fault_injection.KILL_ENV: "killed-worker:3.0"}):
        run_id = live.submit({"case": "still-water", "set": {"duration": 20.0, "resolution.dx": 0.05,
                                                             "name": "killed-worker"}})
        run = wait_run(live.http, run_id, timeout=240)
    assert run["status"] == "completed", run
    assert run["failures"] == 0 and run["attempts"] == 2, (run["attempts"], run["failures"])
    assert 2.0 - 1e-6 <= run["summary"]["checkpoints"]["resumed_from_t"] < 3.0
    live.wait_for_workers()


def test_a_cancelled_run_leaves_no_temporary_files(live):
    from workflows import checkpoints

    run_id = live.submit({"case": "still-water", "set": {"duration": 30.0, "resolution.dx": 0.05,
                                                         "name": "cancel-tmp"}})
    key = wait_run(live.http, run_id, until=("running",))["key"]
    store = live.app.state.store
    deadline = time.monotonic() + 120  # a checkpoint every 3 s of simulated time: wait for the first
    while not checkpoints.checkpoint_path(store.checkpoint_dir(key)).exists():
        assert time.monotonic() < deadline, "no checkpoint was written"
        assert live.http.get(f"/api/runs/{run_id}").json()["status"] == "running"
        time.sleep(0.1)
    assert live.http.delete(f"/api/runs/{run_id}", headers=AUTH).status_code == 202
    assert wait_run(live.http, run_id, timeout=60)["status"] == "cancelled"
    deadline = time.monotonic() + 60
    while any(p.name.startswith(key) or p.name.startswith(f".{key}") for p in store.tmp_root.iterdir()):
        assert time.monotonic() < deadline, sorted(p.name for p in store.tmp_root.iterdir())
        time.sleep(0.2)
    assert not store.has(key)


def test_every_answer_carries_the_security_headers(offline):
    """The dashboard and API answers forbid sniffing, framing and outside resources; the docs pages take
    their own policy (inline scripts of Swagger UI and ReDoc); an error answer carries them too."""
    from service.main import CSP, DOCS_CSP

    for path in ("/api/health", "/", "/api/runs/" + "0" * 32):
        r = offline.get(path)
        assert r.headers["x-content-type-options"] == "nosniff" and r.headers["referrer-policy"] == "no-referrer"
        assert r.headers["content-security-policy"] == CSP and r.headers["x-frame-options"] == "DENY"
    docs = offline.get("/docs")
    assert docs.headers["content-security-policy"] == DOCS_CSP and "x-frame-options" not in docs.headers
