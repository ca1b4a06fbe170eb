"""The service's input guards, without Dask: every answer renders, writes need JSON from this origin on a
loopback Host, numbers are numbers, and every run stays within the cost budget.

Given the app with its job runner off (runs stay queued) served by uvicorn on a loopback socket, when a
client sends arbitrary unicode (lone surrogates included) in keys, values, query strings and path
segments to every endpoint, then every answer is a rendered 4xx or 2xx, never a 5xx and never a dropped
connection. Given a cross-origin, text/plain or foreign-Host request, it is refused before anything is
written. Given a case over the particle-step or output-sample budget, the 422 names the estimate and the
limit.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from pathlib import Path
from urllib.parse import quote

import httpx
import pytest
from fastapi.routing import APIRoute
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings as hsettings, strategies as st

from service.core.config import Settings
from service.main import create_app

JSON = {"Content-Type": "application/json"}
LOCAL = "http://127.0.0.1"
TOKEN = "guard-token-" + "q" * 24
AUTH = {"Authorization": f"Bearer {TOKEN}"}


class Served:
    """create_app(settings, start_runner=False) on uvicorn in a thread, on a free loopback port."""

    def __init__(self, settings: Settings):
        import uvicorn

        self.app = create_app(settings, start_runner=False)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.bind(("127.0.0.1", 0))
        self.url = f"http://127.0.0.1:{self.sock.getsockname()[1]}"
        self.server = uvicorn.Server(uvicorn.Config(self.app, log_level="critical", lifespan="on"))
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True)
        self.thread.start()
        deadline = time.monotonic() + 60
        while not self.server.started:
            assert self.thread.is_alive() and time.monotonic() < deadline, "the server did not start"
            time.sleep(0.05)
        self.http = httpx.Client(base_url=self.url, timeout=30)

    def close(self) -> None:
        self.http.close()
        self.server.should_exit = True
        self.thread.join(30)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    s = Settings(data_dir=tmp_path_factory.mktemp("guards"), max_queued_per_client=100_000)
    srv = Served(s)
    yield srv
    srv.close()


@pytest.fixture
def client(tmp_path):
    with TestClient(create_app(Settings(data_dir=tmp_path), start_runner=False), base_url=LOCAL,
                    raise_server_exceptions=False) as c:
        yield c


def _total(c) -> int:
    return c.get("/api/runs?limit=1").json()["total"]


# ---------------------------------------------------------------- every answer renders, for any input

_surrogate = st.characters(min_codepoint=0xD800, max_codepoint=0xDFFF, categories=["Cs"])
_char = st.one_of(st.characters(), _surrogate)
_text = st.text(_char, max_size=12)
_keys = st.one_of(_text, st.sampled_from(["case", "set", "name", "duration", "resolution.dx", "target_mae", "dx",
                                          "grid", "kind", "gauges", "\ud800", "a\udfffb"]))
_leaf = st.one_of(st.none(), st.booleans(), st.integers(-(10**6), 10**6), st.floats(allow_nan=False), _text,
                  st.sampled_from(["still-water", "paper-stokes", "\ud800"]))
_json = st.recursive(_leaf, lambda kids: st.one_of(st.lists(kids, max_size=3),
                                                   st.dictionaries(_keys, kids, max_size=4)), max_leaves=12)


def _escape(s: str) -> str:
    """Any text in a URL: its UTF-8 bytes (lone surrogates as the bytes Python would give them) percent-escaped."""
    return quote(s.encode("utf-8", "surrogatepass"), safe="")


def _endpoints(app) -> list[tuple[str, str]]:
    out = []
    for r in app.routes:
        if isinstance(r, APIRoute):
            out.extend((m, r.path) for m in sorted(r.methods) if m != "HEAD")
    return out


@hsettings(max_examples=300, deadline=None, derandomize=True, database=None,
           suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data(), body=_json, query=st.dictionaries(_text, _text, max_size=3), segment=_text)
def test_any_unicode_on_any_endpoint_gets_a_rendered_answer(served, data, body, query, segment):
    method, path = data.draw(st.sampled_from(_endpoints(served.app)))
    if body is not None and isinstance(body, dict) and data.draw(st.booleans()):
        body = {"case": "still-water", "set": body}  # reach the override parsing too
    url = path
    for name in ("run_id", "study_id", "name"):
        url = url.replace("{" + name + "}", _escape(segment) or "x")
    if query:
        url += "?" + "&".join(f"{_escape(k)}={_escape(v)}" for k, v in query.items())
    raw = json.dumps(body).encode()  # ensure_ascii: a lone surrogate travels as its \\udXXX escape
    r = served.http.request(method, url, content=raw if method == "POST" else None,
                            headers={**JSON, **AUTH} if method == "POST" else AUTH)
    assert r.status_code < 500, (method, url, raw[:200], r.status_code, r.text[:300])
    if r.headers.get("content-type", "").startswith("application/json"):
        answer = r.json()
        if r.status_code == 422:
            assert answer["detail"][0]["loc"][0] in ("body", "query", "path"), answer


@pytest.mark.parametrize("path", ["/api/runs", "/api/plan", "/api/studies"])
@pytest.mark.parametrize("body, loc", [
    ({"case": "still-water", "set": {"\ud800": 1}}, ["body", "set", "\\ud800"]),
    ({"case": "still-water", "\ud800": 1}, ["body", "\\ud800"]),
    ({"case": "still-water", "set": {"name": "x\udfff"}}, ["body", "set", "name"]),
    ({"scene": "still_water", "a\ud800b": 1}, ["body", "a\\ud800b"]),
])
def test_a_lone_surrogate_is_a_422_that_names_where_it_is(client, path, body, loc):
    before = _total(client)
    r = client.post(path, content=json.dumps(body).encode(), headers=JSON)
    assert r.status_code == 422, r.text
    item = r.json()["detail"][0]
    assert item["type"] == "string_unicode" and "surrogate" in item["msg"]
    assert item["loc"] == loc  # the key escaped: readable, and renderable as UTF-8
    assert _total(client) == before


def test_error_answers_render_lone_surrogates_wherever_they_come_from():
    from service.api.responses import SafeJSONResponse

    r = SafeJSONResponse({"detail": [{"loc": ["body", "\ud800"], "msg": "bad key \udfff"}]}, status_code=422)
    assert json.loads(r.body) == {"detail": [{"loc": ["body", "\\ud800"], "msg": "bad key \\udfff"}]}


# ---------------------------------------------------------------- writes: JSON, this origin, a loopback Host

def test_writes_need_json(client):
    before = _total(client)
    body = b'{"case": "still-water", "set": {"duration": 0.1, "resolution.dx": 0.05}}'
    for ctype in ("text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=x", None):
        r = client.post("/api/runs", content=body, headers={"Content-Type": ctype} if ctype else {})
        assert r.status_code == 415, (ctype, r.status_code)
        assert "application/json" in r.json()["detail"]
    assert client.post("/api/studies", content=body, headers={"Content-Type": "text/plain"}).status_code == 415
    assert client.post("/api/plan", content=body, headers={"Content-Type": "text/plain"}).status_code == 415
    assert _total(client) == before
    assert client.post("/api/runs", content=body, headers={"Content-Type": "application/json; charset=utf-8"}
                       ).status_code == 202


def test_the_text_plain_cross_origin_post_is_refused(client):
    """A form or fetch on another site posting text/plain: a "simple" request, which no preflight stops."""
    before = _total(client)
    r = client.post("/api/runs", content=b'{"case": "still-water"}',
                    headers={"Content-Type": "text/plain", "Origin": "http://evil.example"})
    assert r.status_code == 403
    r = client.post("/api/runs", content=b'{"case": "still-water", "set": {"duration": 0.1}}',
                    headers={**JSON, "Origin": "http://evil.example"})
    assert r.status_code == 403 and "cross-origin" in r.json()["detail"]
    r = client.request("DELETE", f"/api/runs/{'0' * 32}", headers={"Origin": "null"})
    assert r.status_code == 403
    r = client.post("/api/runs", content=b'{"case": "still-water"}', headers={**JSON, "Sec-Fetch-Site": "cross-site"})
    assert r.status_code == 403
    assert _total(client) == before
    # the service's own page (same scheme, host and port) may write
    ok = client.post("/api/runs", content=b'{"case": "still-water", "set": {"duration": 0.1}}',
                     headers={**JSON, "Origin": LOCAL})
    assert ok.status_code == 202
    # reads are not writes: a cross-origin GET gets its answer (without a CORS grant, the page cannot read it)
    got = client.get("/api/runs", headers={"Origin": "http://evil.example"})
    assert got.status_code == 200 and "access-control-allow-origin" not in got.headers


def test_listed_cors_origins_may_write(tmp_path):
    s = Settings(data_dir=tmp_path, cors_origins="https://lab.example")
    with TestClient(create_app(s, start_runner=False), base_url=LOCAL) as c:
        body = b'{"case": "still-water", "set": {"duration": 0.1}}'
        assert c.post("/api/runs", content=body, headers={**JSON, "Origin": "https://lab.example"}).status_code == 202
        assert c.post("/api/runs", content=body, headers={**JSON, "Origin": "https://evil.example"}).status_code == 403


@pytest.mark.parametrize("host, ok", [
    ("127.0.0.1:8000", True), ("localhost:8000", True), ("LOCALHOST", True), ("[::1]:8000", True),
    ("127.0.0.2", True), ("app.localhost:8000", True),
    ("evil.example", False), ("evil.example:8000", False), ("127.0.0.1.evil.example", False),
    ("", False), ("::1", False), ("localhost:80x", False), ("user@localhost", False),
])
def test_a_loopback_bind_answers_only_a_loopback_host(client, host, ok):
    r = client.get("/api/health", headers={"Host": host})
    assert (r.status_code == 200) == ok, (host, r.status_code)
    if not ok:
        assert r.status_code == 400 and "Host" in r.json()["detail"]


def test_allowed_hosts_are_accepted_besides_loopback(tmp_path):
    s = Settings(data_dir=tmp_path, allowed_hosts="wavetank.lab.example")
    with TestClient(create_app(s, start_runner=False), base_url=LOCAL) as c:
        assert c.get("/api/health", headers={"Host": "wavetank.lab.example"}).status_code == 200
        assert c.get("/api/health", headers={"Host": "other.example"}).status_code == 400


# ---------------------------------------------------------------- strict types and whole-string names

@pytest.mark.parametrize("overrides, loc", [
    ({"duration": True}, ["body", "duration"]),
    ({"duration": "3"}, ["body", "duration"]),
    ({"resolution.dx": False}, ["body", "resolution", "dx"]),
    ({"numerics.cfl": "0.2"}, ["body", "numerics", "cfl"]),
    ({"allow_outside_validity": 1}, ["body", "allow_outside_validity"]),
    ({"allow_outside_validity": "yes"}, ["body", "allow_outside_validity"]),
    ({"gauges": [{"name": "g", "x": True}]}, ["body", "gauges", 0, "x"]),
    ({"analysis.window": [0, "1"]}, ["body", "analysis", "window", 1]),
    ({"name": "calm\n"}, ["body", "name"]),
    ({"gauges": [{"name": "g\n", "x": 0.5}]}, ["body", "gauges", 0, "name"]),
])
def test_booleans_and_strings_are_not_numbers_and_names_match_whole(client, overrides, loc):
    before = _total(client)
    r = client.post("/api/runs", json={"case": "still-water", "set": overrides})
    assert r.status_code == 422, r.text
    assert r.json()["detail"][0]["loc"] == loc, r.json()
    assert _total(client) == before


def test_a_whole_spec_and_a_study_are_strict_too(client):
    r = client.post("/api/runs", json={"scene": "still_water", "duration": True, "resolution": {"dx": 0.05}})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "duration"]
    for body, loc in [
        ({"case": "still-water", "dx": [0.05, True]}, ["body", "dx", 1]),
        ({"case": "still-water", "dx": ["0.05"]}, ["body", "dx", 0]),
        ({"case": "still-water", "dx": [0.05], "set": {"duration": True}}, ["body", "set", "duration"]),
        ({"case": {"scene": "still_water", "duration": "1"}, "dx": [0.05]}, ["body", "case", "duration"]),
        ({"kind": "stability", "case": "still-water",
          "grid": {"numerics.cfl": [0.2, True], "numerics.delta": [0.0]}}, ["body", "grid", "numerics.cfl", 1]),
        ({"case": "still-water", "dx": [0.05], "name": "study\n"}, ["body", "name"]),
    ]:
        r = client.post("/api/studies", json=body)
        assert r.status_code == 422, (body, r.text)
        assert r.json()["detail"][0]["loc"] == loc, (body, r.json())
    assert client.get("/api/studies").json()["total"] == 0
    # integers are numbers
    assert client.post("/api/runs", json={"case": "still-water", "set": {"duration": 1}}).status_code == 202


def test_dotted_keys_match_whole(client):
    r = client.post("/api/runs", json={"case": "still-water", "set": {"duration\n": 1.0}})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "set", "duration\n"]


# ---------------------------------------------------------------- the cost budget

def test_the_default_budget_passes_the_papers_finest_run(client):
    r = client.post("/api/runs", json={"case": "paper-stokes", "set": {"resolution.dx": 0.01, "duration": 20}})
    assert r.status_code == 202, r.text
    r = client.post("/api/studies", json={"case": "paper-stokes", "dx": [0.04, 0.02, 0.01], "set": {"duration": 20}})
    assert r.status_code == 202, r.text


def test_a_tiny_fixed_dt_is_over_the_particle_step_budget(client):
    before = _total(client)
    r = client.post("/api/runs", json={"case": "paper-stokes", "set": {"numerics.dt": 1e-12, "duration": 120}})
    assert r.status_code == 422
    item = r.json()["detail"][0]
    assert item["loc"] == ["body", "numerics", "dt"] and item["type"] == "limit_exceeded"
    assert "particle-steps" in item["msg"] and "limit of 1e+10" in item["msg"]
    assert "1.2e+14" not in item["msg"] and "120,000,000,000,000 time steps" in item["msg"]  # the estimate, in full
    r = client.post("/api/runs", json={"case": "paper-stokes", "set": {"resolution.dx": 0.01, "duration": 120}})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "resolution", "dx"]
    assert _total(client) == before


def test_many_gauges_at_high_rate_are_over_the_output_budget(client):
    gauges = [{"name": f"g{i}", "x": 3.0 + 0.001 * i} for i in range(64)]
    probes = [{"name": f"p{i}", "x": 3.0 + 0.001 * i, "z": -0.2} for i in range(64)]
    body = {"case": "paper-stokes", "set": {"gauges": gauges, "probes": probes, "output.gauge_rate_hz": 10000,
                                            "duration": 120, "resolution.dx": 0.04}}  # within the step budget
    r = client.post("/api/runs", json=body)
    assert r.status_code == 422, r.text
    item = r.json()["detail"][0]
    assert item["loc"] == ["body", "output", "gauge_rate_hz"] and item["type"] == "limit_exceeded"
    assert "153,600,128 output samples" in item["msg"] and "10,000,000" in item["msg"], item["msg"]
    body["set"]["output.gauge_rate_hz"] = 50  # the same gauges at the default rate are within it
    assert client.post("/api/runs", json=body).status_code == 202


def test_the_budget_is_a_setting(tmp_path):
    body = {"case": "still-water", "set": {"duration": 3, "resolution.dx": 0.05}}
    s = Settings(data_dir=tmp_path / "a", max_particle_steps=1e6)
    with TestClient(create_app(s, start_runner=False), base_url=LOCAL) as c:
        r = c.post("/api/runs", json=body)
        assert r.status_code == 422 and "limit of 1e+06" in r.json()["detail"][0]["msg"]
    s = Settings(data_dir=tmp_path / "b", max_output_samples=100)  # 1 gauge + 1 probe x 151 times > 100
    with TestClient(create_app(s, start_runner=False), base_url=LOCAL) as c:
        r = c.post("/api/runs", json=body)
        assert r.status_code == 422 and "302 output samples" in r.json()["detail"][0]["msg"]
        assert "limit of 100" in r.json()["detail"][0]["msg"]
        assert r.json()["detail"][0]["loc"] == ["body", "output", "gauge_rate_hz"]


def test_data_is_owner_only(tmp_path):
    data = tmp_path / "data"
    data.mkdir(mode=0o755)
    (data / "old.txt").write_text("x")
    (data / "old.txt").chmod(0o644)
    with TestClient(create_app(Settings(data_dir=data), start_runner=False), base_url=LOCAL) as c:
        assert c.post("/api/runs", json={"case": "still-water", "set": {"duration": 0.1}}).status_code == 202
        assert (data.stat().st_mode & 0o777) == 0o700
        for p in [data, *data.rglob("*")]:
            mode = p.stat().st_mode & 0o777
            assert mode == (0o700 if p.is_dir() else 0o600), (p, oct(mode))


def test_health_reports_the_store_disk_use(client):
    disk = client.get("/api/health").json()["disk"]
    assert disk["store_bytes"] >= 0 and disk["runs"] == 0 and disk["free_bytes"] > 0


def test_docs_and_redoc_are_served_from_the_package(client):
    for path in ("/docs", "/redoc"):
        page = client.get(path)
        assert page.status_code == 200
        assert "cdn" not in page.text.lower() and "https://" not in page.text, path
    assert client.get("/static-docs/swagger-ui-bundle.js").status_code == 200
    assert client.get("/static-docs/swagger-ui.css").status_code == 200
    assert client.get("/static-docs/redoc.standalone.js").status_code == 200
    assert Path(__import__("fastapi_offline").__file__).with_name("static").is_dir()
