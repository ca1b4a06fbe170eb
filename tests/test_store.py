"""The content-addressed run store: keys, atomic commits, no recomputation, clear write errors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import engine
import workflows.runner
from engine.cases import builtin_case
from workflows import fault_injection
from workflows.specs import resolve
from workflows.store import Store, canonical_json

ROOT = Path(__file__).resolve().parents[1]
TINY = {"resolution.dx": 0.05, "duration": 0.02}


def tiny_spec(**overrides):
    return resolve("still-water", {**TINY, **overrides})


# ------------------------------------------------------------------ keys

def test_key_is_stable_hex_and_ignores_dict_order():
    a = tiny_spec()
    data = builtin_case("still-water")
    reordered = dict(reversed(list(data.items())))
    b = resolve(reordered, TINY)
    assert Store.key(a) == Store.key(b)
    assert len(Store.key(a)) == 16 and int(Store.key(a), 16) >= 0
    assert Store.key(a) == Store.key(resolve(json.loads(canonical_json(a))))


def test_key_changes_with_the_case_and_the_engine_version(monkeypatch):
    a = tiny_spec()
    assert Store.key(a) != Store.key(tiny_spec(**{"resolution.dx": 0.04}))
    assert Store.key(a) != Store.key(tiny_spec(**{"numerics.delta": 0.05}))
    k = Store.key(a)
    monkeypatch.setattr(engine, "__version__", engine.__version__ + "+other")
    assert Store.key(a) != k


# ------------------------------------------------------------- commits

def _fake_runner(calls: list, fail_after_gauges: bool = False, status: str = "completed"):
    def run_case(spec, out_dir, progress=None, should_stop=None, **checkpoint_kwargs):
        calls.append(spec)
        out = Path(out_dir)
        (out / "gauges.nc").write_bytes(b"partial")
        if progress is not None:
            progress({"t": 0.01, "duration": spec.duration, "particles": 1, "steps": 1, "steps_per_s": 1.0})
        if fail_after_gauges:
            raise RuntimeError("simulated crash half-way")
        (out / "case.yaml").write_text("name: x\n")
        summary = {"status": status, "case": spec.name}
        (out / "summary.json").write_text(json.dumps(summary))
        return summary

    return run_case


def test_a_run_that_fails_half_way_leaves_no_run(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(workflows.runner, "run_case", _fake_runner(calls, fail_after_gauges=True))
    store = Store(tmp_path)
    spec = tiny_spec()
    with pytest.raises(RuntimeError, match="half-way"):
        store.run(spec)
    key = store.key(spec)
    assert not store.has(key) and store.summary(key) is None
    assert not store.run_dir(key).exists()
    assert list(store.tmp_root.iterdir()) == []  # work directory and progress file cleaned up
    assert store.keys() == []


def test_a_killed_process_leaves_no_summary(tmp_path):
    """Kill -9 a real run mid-way (it kills itself at t = 1 s of 20: workflows.fault_injection): nothing
    under runs/ looks whole."""
    store = Store(tmp_path)
    spec = tiny_spec(duration=20.0)
    key = store.key(spec)
    code = ("import sys; from workflows.store import Store; from workflows.specs import resolve; "
            f"Store(sys.argv[1]).run(resolve('still-water', {{'resolution.dx': 0.05, 'duration': 20.0}}))")
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "PYTHONPATH": str(ROOT), fault_injection.KILL_ENV: "1.0"}
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path)], cwd=ROOT, env=env,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=300)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()[-2000:]
    (record,) = store.tmp_root.glob(f"{key}-*/{fault_injection.KILL_RECORD}")
    assert 1.0 - 1e-6 <= json.loads(record.read_text())["t"] < 1.01
    assert not store.has(key)
    assert not store.run_dir(key).exists()
    assert store.keys() == []
    assert store.sweep_tmp(max_age_s=0) >= 1


def test_second_run_of_the_same_spec_recomputes_nothing(tmp_path, monkeypatch):
    real = workflows.runner.run_case
    calls = []

    def counting(spec, out_dir, progress=None, should_stop=None, **checkpoint_kwargs):
        calls.append(spec)
        return real(spec, out_dir, progress=progress, should_stop=should_stop, **checkpoint_kwargs)

    monkeypatch.setattr(workflows.runner, "run_case", counting)
    store = Store(tmp_path)
    spec = tiny_spec()
    key, first = store.run(spec)
    assert store.has(key) and first["status"] == "completed"
    assert sorted(p.name for p in store.run_dir(key).iterdir()) == ["case.yaml", "gauges.nc", "spec.json",
                                                                     "summary.json"]
    mtime = store.summary_path(key).stat().st_mtime_ns
    key2, second = store.run(resolve("still-water", TINY))
    assert key2 == key and second == first
    assert len(calls) == 1
    assert store.summary_path(key).stat().st_mtime_ns == mtime
    assert store.spec(key) == spec
    assert store.gauges_path(key).is_file()
    assert list(store.tmp_root.iterdir()) == []


def test_a_progress_write_cut_off_by_a_kill_is_cleared_when_the_run_ends(tmp_path, monkeypatch):
    """SIGKILL during write_atomic_bytes leaves .<key>.progress.json.<random>.tmp in tmp/ (the kill lands
    between mkstemp and the rename). The next attempt of that run clears it; another run's is left alone."""
    monkeypatch.setattr(workflows.runner, "run_case", _fake_runner([]))
    store = Store(tmp_path)
    spec = tiny_spec()
    key = store.key(spec)
    store.tmp_root.mkdir(parents=True)
    mine = store.tmp_root / f".{key}.progress.json.k1ll3d.tmp"
    other = store.tmp_root / ".0123456789abcdef.progress.json.k1ll3d.tmp"
    for p in (mine, other):
        p.write_bytes(b'{"key": "half')
    store.run(spec)
    assert store.has(key)
    assert sorted(p.name for p in store.tmp_root.iterdir()) == [other.name]


def test_cancelled_run_is_not_stored(tmp_path, monkeypatch):
    monkeypatch.setattr(workflows.runner, "run_case", _fake_runner([], status="cancelled"))
    store = Store(tmp_path)
    key, summary = store.run(tiny_spec())
    assert summary["status"] == "cancelled"
    assert not store.has(key)


def test_unwritable_store_raises_oserror_naming_the_path(tmp_path):
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("a file where the store should be")
    store = Store(blocker / "store")
    with pytest.raises(OSError) as info:
        store.run(tiny_spec())
    assert str(blocker) in str(info.value)


def test_a_lost_race_keeps_the_whole_run(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(workflows.runner, "run_case", _fake_runner(calls))
    store = Store(tmp_path)
    spec = tiny_spec()
    key, _ = store.run(spec)
    other = store.tmp_root / "other-work"
    other.mkdir()
    (other / "summary.json").write_text(json.dumps({"status": "completed", "case": "other"}))
    assert store._commit(key, other, {"status": "completed", "case": "other"})["case"] == "still-water"
    assert store.summary(key)["case"] == "still-water"


def test_ingest_copies_a_run_from_another_store(tmp_path, monkeypatch):
    monkeypatch.setattr(workflows.runner, "run_case", _fake_runner([]))
    a, b = Store(tmp_path / "a"), Store(tmp_path / "b")
    key, summary = a.run(tiny_spec())
    assert b.ingest(key, a.read_files(key)) is True
    assert b.has(key) and b.summary(key) == summary and b.spec(key) == tiny_spec()
    assert b.ingest(key, a.read_files(key)) is False
    with pytest.raises(ValueError):
        Store(tmp_path / "c").ingest(key, {"gauges.nc": b"x"})


# ---------------------------------------------------------- checkpoints

def test_checkpoint_interval_default_env_and_off(tmp_path, monkeypatch):
    spec = tiny_spec(duration=5.0)
    monkeypatch.delenv("WAVETANK_CHECKPOINT_EVERY_S", raising=False)
    assert Store(tmp_path).checkpoint_interval(spec) == pytest.approx(0.5)  # a tenth of the duration
    assert Store(tmp_path, checkpoint_every_s=2.0).checkpoint_interval(spec) == 2.0
    assert Store(tmp_path, checkpoint_every_s=0).checkpoint_interval(spec) is None
    monkeypatch.setenv("WAVETANK_CHECKPOINT_EVERY_S", "1.5")
    assert Store(tmp_path).checkpoint_interval(spec) == 1.5
    monkeypatch.setenv("WAVETANK_CHECKPOINT_EVERY_S", "0")
    assert Store(tmp_path).checkpoint_interval(spec) is None
    for bad in ("soon", "-1", "inf", "nan"):
        monkeypatch.setenv("WAVETANK_CHECKPOINT_EVERY_S", bad)
        with pytest.raises(ValueError, match="WAVETANK_CHECKPOINT_EVERY_S"):
            Store(tmp_path)


def test_every_attempt_checkpoints_in_one_directory_removed_once_stored(tmp_path, monkeypatch):
    seen = []

    def run_case(spec, out_dir, progress=None, should_stop=None, checkpoint_every_s=None, resume=False,
                 checkpoint_dir=None):
        seen.append((checkpoint_every_s, resume, Path(checkpoint_dir)))
        Path(checkpoint_dir).mkdir(parents=True, exist_ok=True)
        (Path(checkpoint_dir) / "checkpoint.npz").write_bytes(b"state")
        if len(seen) == 1:
            raise RuntimeError("attempt 1 dies")
        return _fake_runner([])(spec, out_dir)

    monkeypatch.setattr(workflows.runner, "run_case", run_case)
    store = Store(tmp_path, checkpoint_every_s=0.25)
    spec = tiny_spec()
    key = store.key(spec)
    with pytest.raises(RuntimeError):
        store.run(spec)
    assert (store.checkpoint_dir(key) / "checkpoint.npz").is_file()  # kept for the next attempt
    store.run(spec)
    assert seen == [(0.25, True, store.checkpoint_dir(key))] * 2
    assert store.has(key) and list(store.tmp_root.iterdir()) == []


def test_a_run_made_outside_the_store_is_adopted_under_the_key_a_study_asks_for(tmp_path, monkeypatch):
    # a wave case, so that the runner adds the reflection gauges to the case it writes (case.yaml)
    from service.cli import main as cli_main

    spec = resolve("paper-stokes", {"resolution.dx": 0.04, "duration": 0.02})
    out = tmp_path / "outside"
    summary = workflows.runner.run_case(spec, out)
    assert {"kr_a", "kr_b"} <= {g["name"] for g in __import__("yaml").safe_load((out / "case.yaml").read_text())["gauges"]}
    store = Store(tmp_path / "store")
    key, new = store.adopt(out)
    assert new and key == Store.key(spec) and store.has(key)
    assert store.spec(key) == spec and store.summary(key)["steps"] == summary["steps"]
    assert (store.run_dir(key) / "gauges.nc").read_bytes() == (out / "gauges.nc").read_bytes()
    # asking the store for the same case now computes nothing
    monkeypatch.setattr(workflows.runner, "run_case", lambda *a, **k: pytest.fail("recomputed an adopted run"))
    assert store.run(resolve("paper-stokes", {"resolution.dx": 0.04, "duration": 0.02}))[1]["steps"] == summary["steps"]
    assert store.adopt(out) == (key, False)
    # the CLI: a second adoption says so; a directory that is not a finished run is exit 2
    assert cli_main(["adopt", str(out), "--store", str(tmp_path / "store")]) == 0
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "case.yaml").write_text((out / "case.yaml").read_text())
    assert cli_main(["adopt", str(tmp_path / "half"), "--store", str(tmp_path / "store")]) == 2
    with pytest.raises(ValueError, match="missing gauges.nc, summary.json"):
        store.adopt(tmp_path / "half")
