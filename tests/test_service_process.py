"""`wavetank serve` as a real process: its log, its data's permissions, and SIGTERM.

Given the service started as `wavetank serve` (embedded cluster, one worker), when it runs a short case,
answers a read with a query string and is sent SIGTERM while a long case keeps its worker busy, then its
log has its own INFO lines (start, data directory, each run's start and end with its wall time), the
access log has the path without the query, every file it wrote is owner-only, and it exits within 5 s.
Given an external scheduler that accepts connections and never answers, SIGTERM still ends the service
within 5 s. A plain tcp:// scheduler off loopback is refused at start-up unless allowed.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from service.cli import main
from service.core.config import Settings
from tests.helpers import wait_run

ROOT = Path(__file__).resolve().parents[1]
STOP_WITHIN_S = 5.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Serve:
    def __init__(self, tmp: Path, **env_extra: str):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.data = tmp / "data"
        self.log_path = tmp / "service.log"
        env = {**os.environ, "WAVETANK_DATA": str(self.data), "WAVETANK_WORKERS": "1",
               "WAVETANK_POLL_INTERVAL_S": "0.25", "PYTHONPATH": str(ROOT), **env_extra}
        env.pop("WAVETANK_TOKEN", None)
        if "WAVETANK_SCHEDULER" not in env_extra:
            env.pop("WAVETANK_SCHEDULER", None)
        self.log = open(self.log_path, "ab")
        self.proc = subprocess.Popen([sys.executable, "-m", "service.cli", "serve", "--port", str(self.port)],
                                     cwd=ROOT, env=env, stdout=self.log, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        self.http = httpx.Client(base_url=self.url, timeout=10)

    def wait_up(self, workers: int = 1, timeout: float = 120) -> dict:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, self.text()
            try:
                h = self.http.get("/api/health").json()
                if h["workers"] >= workers:
                    return h
            except httpx.HTTPError:
                pass
            time.sleep(0.25)
        raise AssertionError(f"the service did not come up: {self.text()[-2000:]}")

    def sigterm_seconds(self) -> float:
        t0 = time.monotonic()
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(30)
        except subprocess.TimeoutExpired:
            pass
        return time.monotonic() - t0

    def text(self) -> str:
        self.log.flush()
        return self.log_path.read_text(errors="replace")

    def cleanup(self) -> None:
        self.http.close()
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.log.close()


@pytest.fixture
def serve(tmp_path):
    started = []

    def start(**env) -> Serve:
        s = Serve(tmp_path, **env)
        started.append(s)
        return s

    yield start
    for s in started:
        s.cleanup()


def test_logs_permissions_and_sigterm_with_a_busy_worker(serve):
    svc = serve()
    svc.wait_up()
    r = svc.http.post("/api/runs", json={"case": "still-water", "set": {"duration": 0.2, "resolution.dx": 0.05}})
    assert r.status_code == 202
    short = wait_run(svc.http, r.json()["id"], until=("completed",), timeout=180)
    long_id = svc.http.post("/api/runs", json={"case": "still-water",
                                               "set": {"duration": 60.0, "resolution.dx": 0.05}}).json()["id"]
    wait_run(svc.http, long_id, until=("running",), timeout=180)
    assert svc.http.get("/api/runs", params={"limit": 1, "secret": "hunter2"}).status_code == 200

    # every directory the service and its worker made is the owner's only, and so is every file, but the
    # running run's checkpoint (written 0644 by the checkpoint writer, inside its 0700 directory)
    assert (svc.data.stat().st_mode & 0o777) == 0o700
    for p in [svc.data, *svc.data.rglob("*")]:
        try:
            mode = p.lstat().st_mode & 0o777
        except FileNotFoundError:  # a temporary file replaced meanwhile
            continue
        if p.is_dir():
            assert mode == 0o700, (p, oct(mode))
        elif not p.parent.name.endswith(".checkpoint"):
            assert mode == 0o600, (p, oct(mode))

    took = svc.sigterm_seconds()
    assert svc.proc.poll() is not None and took < STOP_WITHIN_S, f"SIGTERM took {took:.1f} s"
    log = svc.text()
    assert re.search(r"INFO wavetank\.service: wavetank \S+ starting: data in " + re.escape(str(svc.data.resolve())),
                     log), log[-3000:]
    assert re.search(rf"INFO wavetank\.jobs: run {short['id']} \(still-water\) started", log), log[-3000:]
    assert re.search(rf"INFO wavetank\.jobs: run {short['id']} \(still-water\) completed after \d+\.\d s wall", log)
    assert re.search(rf"INFO wavetank\.jobs: run {long_id} \(still-water\) started", log)
    assert '"GET /api/runs HTTP/1.1" 200' in log  # the access line, without its query string
    assert "hunter2" not in log and "limit=1" not in log


def _silent_listener() -> socket.socket:
    """A socket that accepts connections and never says a word (a hung scheduler)."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(16)
    return s


def test_sigterm_returns_while_the_scheduler_hangs(serve):
    hung = _silent_listener()
    try:
        svc = serve(WAVETANK_SCHEDULER=f"tcp://127.0.0.1:{hung.getsockname()[1]}")
        h = svc.wait_up(workers=0)
        assert h["dask"] == "connecting" and h["workers"] == 0  # the API answers; the runner waits on Dask
        time.sleep(1.0)  # let the runner get well into its connection attempt
        assert svc.http.get("/api/health").json()["dask"] == "connecting"
        took = svc.sigterm_seconds()
        assert svc.proc.poll() is not None and took < STOP_WITHIN_S, f"SIGTERM took {took:.1f} s"
    finally:
        hung.close()


def test_a_plain_tcp_scheduler_off_loopback_is_refused(tmp_path, capsys, monkeypatch):
    from pydantic import ValidationError

    monkeypatch.delenv("WAVETANK_ALLOW_INSECURE_SCHEDULER", raising=False)
    for addr in ("tcp://10.1.2.3:8786", "10.1.2.3:8786", "tcp://scheduler.example:8786", "ws://10.1.2.3:8786"):
        with pytest.raises(ValidationError, match="WAVETANK_ALLOW_INSECURE_SCHEDULER"):
            Settings(data_dir=tmp_path, scheduler=addr)
    for addr in ("tcp://127.0.0.1:8786", "tcp://localhost:8786", "tcp://[::1]:8786", "tls://10.1.2.3:8786"):
        assert Settings(data_dir=tmp_path, scheduler=addr).scheduler == addr
    assert Settings(data_dir=tmp_path, scheduler="tcp://10.1.2.3:8786", allow_insecure_scheduler=True).scheduler
    assert main(["serve", "--port", "1", "--scheduler", "tcp://10.1.2.3:8786"]) == 2
    err = capsys.readouterr().err
    assert "tls://" in err and err.count("\n") == 1
    # a scheduler file is read for its address
    f = tmp_path / "scheduler.json"
    f.write_text('{"address": "tcp://10.1.2.3:8786"}')
    from workflows.cluster import insecure_scheduler_reason

    assert insecure_scheduler_reason(str(f)) and insecure_scheduler_reason("tls://10.1.2.3:1") is None
