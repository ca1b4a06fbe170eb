"""Checkpoint and resume: a resumed run gives the gauges of an uninterrupted one, to round-off.

Given a short case run without interruption, when the same case is checkpointed at mid-time, the state
saved to .npz and loaded into a fresh Simulation that finishes the run, then every sampled series equals
the uninterrupted one (np.allclose, rtol 1e-9, atol 1e-12; in practice they are bitwise equal).
Still water at dx0 = 0.05 m (2 s, checkpoint at 1 s) and the paper's Stokes case at dx0 = 0.04 m (2 s,
checkpoint at 1 s); and the file path: a real SIGKILL of a run_case process (at a simulated time, by
workflows.fault_injection), then run_case resumes.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from engine.cases import builtin_spec
from engine.checkpoint import check_compatible, load_state, state_dict
from engine.simulation import Simulation
from workflows import checkpoints, fault_injection
from workflows.runner import run_case

ROOT = Path(__file__).resolve().parents[1]
SERIES = ("times", "eta", "pressure", "mass", "n_particles", "max_speed")
TOL = dict(rtol=1e-9, atol=1e-12)


def _checkpointed_run(spec, at_s: float):
    """Run spec with a checkpointer that keeps the state at the first step end past at_s."""
    saved: dict = {}
    sim = Simulation(spec)
    sim.add_checkpointer(at_s, lambda s: saved.setdefault("state", state_dict(s)))
    return sim.run(), saved["state"]


def _resume(spec, state, tmp_path):
    """Through the file format: write the state atomically, read it back, load it into a fresh Simulation."""
    path = tmp_path / "checkpoint.npz"
    checkpoints.write_checkpoint(path, state)
    loaded = checkpoints.read_checkpoint(path)
    sim = Simulation(spec)
    load_state(sim, loaded)
    return sim, sim.run()


def _assert_same_series(a, b):
    for name in SERIES:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        assert np.allclose(x, y, equal_nan=True, **TOL), (name, np.nanmax(np.abs(x - y)))
    assert a.steps == b.steps and a.status == b.status
    assert a.dt_mean == pytest.approx(b.dt_mean, rel=1e-12)
    assert a.particles == b.particles


def test_still_water_resumes_to_the_uninterrupted_gauges(tmp_path):
    spec = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 2.0})
    plain = Simulation(spec).run()
    with_ckpt, state = _checkpointed_run(spec, 1.0)
    assert 1.0 <= state["t"] < 1.01
    # a checkpointer never shortens a step: the checkpointed run IS the uninterrupted run, bit for bit
    for name in SERIES:
        assert np.array_equal(getattr(plain, name), getattr(with_ckpt, name), equal_nan=True), name
    sim, resumed = _resume(spec, state, tmp_path)
    assert resumed.status == "completed" and resumed.t_end == pytest.approx(2.0)
    _assert_same_series(plain, resumed)
    assert sim.steps == plain.steps


@pytest.mark.parametrize("control", [None, 0.5])
def test_paper_stokes_resumes_to_the_uninterrupted_gauges(tmp_path, control):
    """Open boundary with creation/deletion of particles: counters and samples survive the checkpoint;
    with the mean-level controller on (0.5 periods: active from 1.2 s) its state survives too."""
    spec = builtin_spec("paper-stokes", {"resolution.dx": 0.04, "duration": 2.0,
                                         "numerics.experimental.level_control_periods": control})
    full, state = _checkpointed_run(spec, 1.5 if control else 1.0)  # uninterrupted (a checkpointer changes nothing)
    assert full.status == "completed", full.reason
    sim, resumed = _resume(spec, state, tmp_path)
    _assert_same_series(full, resumed)
    for counter in ("created", "deleted", "layers_added", "layers_removed", "node_fallbacks"):
        assert resumed.extra[counter] == full.extra[counter], counter
    assert np.nanmax(np.abs(full.eta)) > 0.0  # the wave has reached the gauge
    if control:
        assert full.extra["level_control_current_m_s"] != 0.0
        assert resumed.extra["level_control_current_m_s"] == full.extra["level_control_current_m_s"]


def test_load_state_refuses_another_case_or_a_missing_observer():
    spec = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 0.1})
    sim = Simulation(spec)
    sim.add_observer("probe", 0.05, lambda s: None)
    state = state_dict(sim)
    other = Simulation(builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 0.2}))
    with pytest.raises(ValueError, match="another case"):
        check_compatible(other, state)
    same_case = Simulation(spec)
    with pytest.raises(ValueError, match="observer"):
        load_state(same_case, state)
    assert same_case.t == 0.0  # refused before anything changed
    truncated = {k: v for k, v in state.items() if k != "nlist.nbr"}
    with pytest.raises(ValueError, match="lacks nlist.nbr"):
        check_compatible(sim, truncated)


def test_a_run_is_resumable_only_when_every_observer_keeps_its_data_in_a_record():
    spec = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 0.1})
    sim = Simulation(spec)
    assert sim.resumable  # nothing is collected outside the engine
    sim.add_observer("series", 0.05, lambda s: None, record="series")
    assert not sim.resumable  # its record is not registered
    sim.add_record("series", lambda: {}, lambda d: None)
    assert sim.resumable
    sim.add_observer("files", 0.05, lambda s: None)  # writes files no checkpoint holds
    assert not sim.resumable


def test_checkpoint_write_is_atomic_and_a_failed_write_keeps_the_previous(tmp_path, monkeypatch):
    path = tmp_path / "checkpoint.npz"
    checkpoints.write_checkpoint(path, {"t": 1.0, "a": np.arange(5)})
    before = path.read_bytes()

    def disk_full(f, **arrays):
        f.write(b"PK\x03\x04 half a zip")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "savez_compressed", disk_full)
    with pytest.raises(OSError) as info:
        checkpoints.write_checkpoint(path, {"t": 2.0, "a": np.arange(6)})
    assert info.value.errno == errno.ENOSPC and str(path) in str(info.value)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.npz"]  # no temp file left
    monkeypatch.undo()
    assert float(checkpoints.read_checkpoint(path)["t"]) == 1.0


def test_a_torn_checkpoint_is_ignored(tmp_path):
    (tmp_path / "checkpoint.npz").write_bytes(b"PK\x03\x04 torn")
    sim = Simulation(builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 0.1}))
    assert checkpoints.resume(sim, tmp_path) is None
    assert sim.t == 0.0


def test_a_failing_checkpoint_write_does_not_stop_the_run(tmp_path, monkeypatch):
    def disk_full(path, state):
        raise OSError(errno.ENOSPC, f"cannot write checkpoint {path}: No space left on device", str(path))

    monkeypatch.setattr(checkpoints, "write_checkpoint", disk_full)
    spec = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 0.3})
    summary = run_case(spec, tmp_path / "run", checkpoint_every_s=0.1)
    assert summary["status"] == "completed"
    ck = summary["checkpoints"]
    assert ck["written"] == 0 and ck["n_errors"] >= 2 and "No space left" in ck["errors"][0]


_CHILD = """
import sys
from engine.cases import builtin_spec
from workflows.runner import run_case
spec = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 3.0})
run_case(spec, sys.argv[1], checkpoint_every_s=0.5)
"""


def test_run_case_resumes_after_sigkill(tmp_path):
    """A real run_case process kills itself with SIGKILL at t = 1.2 s, after its checkpoints at 0.5 and 1 s;
    run_case on the same dir resumes from the one at 1 s."""
    spec = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 3.0})
    killed = tmp_path / "killed"
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "PYTHONPATH": str(ROOT), fault_injection.KILL_ENV: "1.2"}
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(killed)], cwd=ROOT, env=env,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=300)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()[-2000:]
    kill = json.loads((killed / fault_injection.KILL_RECORD).read_text())
    assert 1.2 - 1e-6 <= kill["t"] < 1.21
    assert not (killed / "summary.json").exists()
    ckpt = checkpoints.checkpoint_path(killed)
    t_saved = float(checkpoints.read_checkpoint(ckpt)["t"])
    assert 1.0 - 1e-6 <= t_saved < 1.2

    resumed = run_case(spec, killed, checkpoint_every_s=0.5)
    assert resumed["checkpoints"]["resumed_from_t"] == pytest.approx(t_saved)
    assert resumed["status"] == "completed" and resumed["steps"] > 0
    assert not ckpt.exists() and not list(killed.glob(".checkpoint.npz.*"))  # removed once the run is written
    plain = run_case(spec, tmp_path / "plain")
    assert "checkpoints" not in plain
    with (xr.open_dataset(killed / "gauges.nc", decode_times=False) as a,
          xr.open_dataset(tmp_path / "plain" / "gauges.nc", decode_times=False) as b):
        assert np.allclose(a["time"].values, b["time"].values, **TOL)
        assert np.allclose(a["eta"].values, b["eta"].values, equal_nan=True, **TOL)
        assert np.allclose(a["pressure"].values, b["pressure"].values, equal_nan=True, **TOL)
    for key in ("steps", "particles", "dt_mean", "water_level_drift_m"):
        assert resumed[key] == pytest.approx(plain[key], rel=1e-9, abs=1e-12), key
    json.loads((killed / "summary.json").read_text())


def test_fault_injection_reads_its_time_and_case_and_spares_a_resumed_run(tmp_path, monkeypatch):
    env = fault_injection.KILL_ENV
    monkeypatch.setenv(env, "1.5")
    assert fault_injection.stop_time(env, "any") == 1.5
    monkeypatch.setenv(env, "kill-long:2")
    assert fault_injection.stop_time(env, "kill-long") == 2.0 and fault_injection.stop_time(env, "other") is None
    for bad in ("soon", "kill-long:", "0", "-1"):
        monkeypatch.setenv(env, bad)
        with pytest.raises(ValueError, match=env):
            fault_injection.stop_time(env, "kill-long")
    monkeypatch.setenv(env, "1.5")
    monkeypatch.setenv(fault_injection.HOLD_ENV, "0.5")
    spec = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 2.0})
    fresh = Simulation(spec)
    fault_injection.attach(fresh, spec.name, tmp_path)
    assert {"test_kill", "test_hold"} <= set(fresh.checkpointers)
    resumed = Simulation(spec)
    resumed.t = 0.4  # as load_state leaves a run resumed from a checkpoint
    fault_injection.attach(resumed, spec.name, tmp_path)
    assert not {"test_kill", "test_hold"} & set(resumed.checkpointers)


def _slope_tank_with_beach_observers(spec):
    from workflows.beach_observers import attach_beach_observers

    sim = Simulation(spec)
    rec = attach_beach_observers(sim, spec, snapshots=False)
    return sim, rec


def test_beach_records_travel_in_the_checkpoint(tmp_path):
    """A beach run's run-up series and noise samples (outside the engine) resume with the particles: the
    resumed run's records equal the uninterrupted run's, and a once-only observer does not act twice."""
    from validation.beach import noise_times

    spec = builtin_spec("still-water", {"beach": {"slope": 1 / 6, "toe_distance": 0.5}, "duration": 1.0,
                                        "resolution": {"dx": 0.025}, "gauges": [{"name": "flat", "x": 0.25}],
                                        "probes": []})
    assert noise_times(spec) == pytest.approx([0.75, 1.0])
    sim, rec = _slope_tank_with_beach_observers(spec)
    saved: dict = {}
    sim.add_checkpointer(0.8, lambda s: saved.setdefault("state", state_dict(s)))
    full = sim.run()
    assert full.status == "completed", full.reason
    state = saved["state"]
    assert len(rec.noise) == 2
    assert len(json.loads(str(state["record.beach.noise_json"]))) == 1  # the first sample was taken before 0.8 s
    path = tmp_path / "checkpoint.npz"
    checkpoints.write_checkpoint(path, state)
    sim2, rec2 = _slope_tank_with_beach_observers(spec)
    load_state(sim2, checkpoints.read_checkpoint(path))
    assert 0.8 <= sim2.t < 0.81 and len(rec2.runup_t) > 40 and rec2.done == {"beach_noise_0"}
    resumed = sim2.run()
    _assert_same_series(full, resumed)
    a, b = rec.arrays(), rec2.arrays()
    for k in a:
        assert np.allclose(a[k], b[k], equal_nan=True, **TOL), k
    assert rec2.noise == rec.noise  # restored, and not taken a second time
    # a simulation with the beach record refuses a checkpoint taken without it
    bare = Simulation(spec)
    plain_state = state_dict(bare)
    sim3, _ = _slope_tank_with_beach_observers(spec)
    for name, (sched, _) in sim3.observers.items():
        plain_state[f"observer.{name}.next_time"] = sched.next_time
    with pytest.raises(ValueError, match="record"):
        check_compatible(sim3, plain_state)


def test_a_run_with_snapshots_resumes_with_its_files(tmp_path):
    """With snapshots (VTK every duration/10, three picture instants) the record carries the names of the
    files written: a run resumed from a checkpoint taken after the first picture instant goes on numbering
    the VTK files, reads the earlier picture snapshot back from its file, and ends with the uninterrupted
    run's VTK series (names and times), VTK particles and picture snapshots."""
    from workflows.beach_observers import attach_beach_observers, figure_times, write_beach_outputs
    import meshio

    spec = builtin_spec("still-water", {"beach": {"slope": 1 / 6, "toe_distance": 0.5}, "duration": 1.0,
                                        "resolution": {"dx": 0.025}, "gauges": [{"name": "flat", "x": 0.25}],
                                        "probes": []})
    assert figure_times(spec) == pytest.approx([0.72, 0.83, 0.94])
    snaps = tmp_path / "snapshots"
    sim = Simulation(spec)
    rec = attach_beach_observers(sim, spec, snapshots=True, out_dir=snaps)
    assert sim.resumable
    saved: dict = {}
    sim.add_checkpointer(0.78, lambda s: saved.setdefault("state", state_dict(s)))
    full = sim.run()
    assert full.status == "completed", full.reason
    write_beach_outputs(rec, spec, tmp_path)
    series = list(rec.vtk_series)
    assert len(series) == 14  # t = 0, 0.1, ..., 1.0 and the three picture instants
    vtk_full = {name: meshio.read(snaps / name) for name, _ in series}
    fig_full = list(rec.figure_snapshots)
    (tmp_path / "snapshots" / "pressure.png").unlink()

    path = tmp_path / "checkpoint.npz"
    checkpoints.write_checkpoint(path, saved["state"])
    state = checkpoints.read_checkpoint(path)
    # the files the uninterrupted run wrote after the checkpoint stand in for a killed session's
    sim2 = Simulation(spec)
    rec2 = attach_beach_observers(sim2, spec, snapshots=True, out_dir=snaps)
    load_state(sim2, state)
    assert 0.78 <= sim2.t < 0.79
    assert rec2.figure_snapshots == [] and [Path(p).name for p in rec2.figure_files] == ["figure_0.npz"]
    assert "beach_figure_0" in rec2.done and len(rec2.vtk_series) == 9  # 0 .. 0.7 and the picture at 0.72
    resumed = sim2.run()
    assert resumed.status == "completed", resumed.reason
    written = write_beach_outputs(rec2, spec, tmp_path)
    assert str(tmp_path / "snapshots" / "pressure.png") in written
    assert [n for n, _ in rec2.vtk_series] == [n for n, _ in series]
    assert np.allclose([t for _, t in rec2.vtk_series], [t for _, t in series], rtol=0, atol=1e-9)
    series_file = json.loads((snaps / "particles.vtu.series").read_text())["files"]
    assert [f["name"] for f in series_file] == [n for n, _ in series]
    for name, _ in series:
        a, b = vtk_full[name], meshio.read(snaps / name)
        assert np.allclose(a.points, b.points, rtol=1e-6, atol=1e-7), name
        assert np.allclose(a.point_data["pressure"], b.point_data["pressure"], rtol=1e-6, atol=1e-3), name
    assert [s.t for s in rec2.figure_snapshots] == pytest.approx([s.t for s in fig_full], abs=1e-9)
    for a, b in zip(fig_full, rec2.figure_snapshots):
        assert a.n == b.n and np.allclose(a.x, b.x, rtol=1e-6, atol=1e-7) and np.allclose(a.p, b.p, atol=1e-3)
    # a simulation without the snapshot observers refuses the checkpoint
    sim3 = Simulation(spec)
    attach_beach_observers(sim3, spec, snapshots=False)
    with pytest.raises(ValueError, match="observer"):
        check_compatible(sim3, state)


def test_a_run_with_snapshots_resumes_from_another_working_directory(tmp_path, monkeypatch):
    """The record keeps the snapshot paths as the writing run named them (here relative to its working
    directory); a run resumed elsewhere, with the output directory given as an absolute path, still
    rewrites the VTK series, reads the earlier picture snapshot and lists every file under out/snapshots."""
    from workflows.beach_observers import attach_beach_observers, write_beach_outputs

    spec = builtin_spec("still-water", {"beach": {"slope": 1 / 6, "toe_distance": 0.5}, "duration": 1.0,
                                        "resolution": {"dx": 0.025}, "gauges": [{"name": "flat", "x": 0.25}],
                                        "probes": []})
    monkeypatch.chdir(tmp_path)
    sim = Simulation(spec)
    attach_beach_observers(sim, spec, snapshots=True, out_dir=Path("snapshots"))
    saved: dict = {}
    sim.add_checkpointer(0.78, lambda s: saved.setdefault("state", state_dict(s)))
    assert sim.run().status == "completed"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    sim2 = Simulation(spec)
    rec2 = attach_beach_observers(sim2, spec, snapshots=True, out_dir=tmp_path / "snapshots")
    load_state(sim2, saved["state"])
    assert rec2.files and not Path(rec2.files[0]).is_absolute()  # as the first run named them
    assert sim2.run().status == "completed"
    written = write_beach_outputs(rec2, spec, tmp_path)
    snaps = [Path(f) for f in written if f.endswith((".vtu", ".npz"))]
    assert len(snaps) == 14 + 3 and all(p.parent == tmp_path / "snapshots" and p.is_file() for p in snaps)
    assert (tmp_path / "snapshots" / "pressure.png").is_file() and len(rec2.figure_snapshots) == 3
    assert not (elsewhere / "snapshots").exists()


def test_a_diverged_run_keeps_its_last_checkpoint(tmp_path):
    """Only a completed run removes its checkpoint: a diverged one keeps the last state before the divergence."""
    # CFL 1.9: the acoustic step is about 10x too long, the density leaves [0.8, 1.2] rho0 within ~0.05 s
    spec = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 0.3, "numerics.cfl": 1.9})
    out = tmp_path / "div"
    summary = run_case(spec, out, checkpoint_every_s=0.005)
    assert summary["status"] == "diverged"
    state = checkpoints.read_checkpoint(checkpoints.checkpoint_path(out))
    assert state is not None, "the diverged run's checkpoint was removed"
    assert 0.0 < float(state["t"]) <= summary["t_end"]
    # resumed as it is, the same case diverges again from that state, at the same time
    again = run_case(spec, out, checkpoint_every_s=0.005)
    assert again["status"] == "diverged" and again["checkpoints"]["resumed_from_t"] == pytest.approx(float(state["t"]))
    assert again["t_end"] == pytest.approx(summary["t_end"], rel=1e-9)


def test_a_restart_that_only_lengthens_the_run_continues_it_exactly(tmp_path):
    """A 1 s run's final state, restarted with duration 2 s, is the uninterrupted 2 s run bit for bit (the
    1 s run's last step lands on a sample time, so the 2 s run takes the same steps to there)."""
    short = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 1.0})
    long_ = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 2.0})
    sim = Simulation(short)
    assert sim.run().status == "completed"
    path = tmp_path / "short.npz"
    checkpoints.write_checkpoint(path, state_dict(sim))
    plain = Simulation(long_).run()
    again = Simulation(long_)
    with pytest.raises(ValueError, match="another case"):
        load_state(again, checkpoints.read_checkpoint(path))  # a plain resume refuses a changed case
    assert checkpoints.restart(again, path) == pytest.approx(1.0)
    assert again.restarts == [{"t": pytest.approx(1.0), "steps": sim.steps, "changes": {"duration": [1.0, 2.0]},
                               "from": str(path)}]
    _assert_same_series(plain, again.run())


def test_a_run_restarts_with_another_time_step_and_says_so(tmp_path):
    """run_case(restart_from=...): the case may change its time stepping and duration, nothing else; the
    restart is reported, travels in the restarted run's own checkpoints, and a killed restarted run
    resumes from its own checkpoint rather than restarting again."""
    fixed = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 0.6})
    sim = Simulation(fixed)
    sim.run()
    src = tmp_path / "src.npz"
    checkpoints.write_checkpoint(src, state_dict(sim))
    cfl = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 1.2, "numerics.cfl": 0.1})
    # refused: another physics, a duration before the state, no file
    for bad, match in ((builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 1.2, "numerics.alpha": 0.01}),
                        "numerics.alpha"),
                       (builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 0.5}), "does not lie after")):
        with pytest.raises(checkpoints.RestartError, match=match):
            run_case(bad, tmp_path / "bad", restart_from=src)
    with pytest.raises(checkpoints.RestartError, match="no checkpoint"):
        run_case(cfl, tmp_path / "bad", restart_from=tmp_path / "none.npz")
    assert not (tmp_path / "bad" / "summary.json").exists()
    # a restarted run killed at 0.85 s (its checkpoints every 0.1 s on disk), then the same call again: it
    # resumes from its own checkpoint, it does not restart from the source again
    out = tmp_path / "cfl"
    killed = Simulation(cfl)
    checkpoints.restart(killed, src)
    checkpoints.attach(killed, out, 0.1)

    def kill(s):
        raise KeyboardInterrupt

    killed.add_checkpointer(0.85, kill, name="kill")
    with pytest.raises(KeyboardInterrupt):
        killed.run()
    kept = checkpoints.read_checkpoint(checkpoints.checkpoint_path(out))
    assert 0.8 <= float(kept["t"]) < 0.85
    done = run_case(cfl, out, checkpoint_every_s=0.1, restart_from=src)
    assert done["status"] == "completed" and done["t_end"] == pytest.approx(1.2)
    assert done["checkpoints"]["resumed_from_t"] == pytest.approx(float(kept["t"]))
    (r,) = done["checkpoints"]["restarts"]
    assert r["t"] == pytest.approx(0.6) and r["changes"] == {"duration": [0.6, 1.2], "numerics.cfl": [0.2, 0.1]}
    assert r["from"] == str(src)
    # the samples before the restart are the source run's; the steps after it are the CFL 0.1 ones, half as long
    src_samples = np.asarray(checkpoints.read_checkpoint(src)["samples.eta"])
    with xr.open_dataset(out / "gauges.nc", decode_times=False) as ds:
        t = ds["time"].values
        eta = ds["eta"].values
    assert t[-1] == pytest.approx(1.2)
    k = src_samples.shape[0]
    assert np.array_equal(eta[:k], src_samples, equal_nan=True)
    steps_after = done["steps"] - sim.steps
    assert steps_after == pytest.approx(2 * sim.steps, rel=0.1)
    assert not checkpoints.checkpoint_path(out).exists()  # completed: removed


def test_a_completed_run_that_kept_its_end_state_goes_on_to_a_longer_duration(tmp_path):
    """run_case(keep_final=True) keeps a completed run's end state as final.npz; run_case of the same case with
    a longer duration and restart_from=<that directory> goes on from it, taking the steps of the uninterrupted
    longer run, whose gauges it gives to round-off (the short run's end time is the duration itself, the longer
    run's a sum of steps that differs from it in the last bit)."""
    short = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 0.6})
    long_ = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 1.2})
    out = tmp_path / "run"
    first = run_case(short, out, keep_final=True)
    final = checkpoints.final_path(out)
    assert first["status"] == "completed" and first["checkpoints"]["final"] == str(final)
    assert float(checkpoints.read_checkpoint(final)["t"]) == pytest.approx(0.6)
    assert not checkpoints.checkpoint_path(out).exists()
    # without keep_final a completed run leaves no state behind, as before
    assert "checkpoints" not in run_case(short, tmp_path / "plain_short")
    assert not checkpoints.final_path(tmp_path / "plain_short").exists()
    longer = run_case(long_, out, restart_from=out, keep_final=True)
    assert longer["status"] == "completed" and longer["t_end"] == pytest.approx(1.2)
    (r,) = longer["checkpoints"]["restarts"]
    assert r["t"] == pytest.approx(0.6) and r["changes"] == {"duration": [0.6, 1.2]} and r["from"] == str(final)
    assert float(checkpoints.read_checkpoint(final)["t"]) == pytest.approx(1.2)
    plain = run_case(long_, tmp_path / "plain")
    assert longer["steps"] == plain["steps"]
    with xr.open_dataset(out / "gauges.nc", decode_times=False) as a, \
            xr.open_dataset(tmp_path / "plain" / "gauges.nc", decode_times=False) as b:
        for name in ("time", "eta", "pressure", "fluid_mass"):
            assert np.allclose(a[name].values, b[name].values, equal_nan=True, **TOL), name


def test_an_end_state_that_cannot_be_written_loses_none_of_the_run(tmp_path, monkeypatch, capsys):
    """When final.npz cannot be written (here a full disk, simulated), the completed run's files are written all
    the same, the summary says why the end state is missing, the last periodic checkpoint is kept (so the run can
    still be lengthened from it), and `wavetank run` exits 1 with one line on stderr."""
    from service.cli import main as cli_main

    def full_disk(sim, directory):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(checkpoints, "write_final", full_disk)
    out = tmp_path / "run"
    rc = cli_main(["run", "still-water", "--set", "resolution.dx=0.05", "--set", "duration=0.6", "--out", str(out),
                   "--checkpoint-every", "0.2", "--keep-final", "--progress", "1000"])
    assert rc == 1
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "--keep-final" in err[0] and "No space left" in err[0], err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["t_end"] == pytest.approx(0.6)
    assert "final" not in summary["checkpoints"]
    assert "No space left" in summary["checkpoints"]["final_error"]
    assert str(checkpoints.final_path(out)) in summary["checkpoints"]["final_error"]
    assert (out / "gauges.nc").is_file() and (out / "case.yaml").is_file()
    kept = checkpoints.read_checkpoint(checkpoints.checkpoint_path(out))
    assert 0.3 < float(kept["t"]) < 0.6
    assert not checkpoints.final_path(out).exists()


def test_run_refuses_a_restart_that_does_not_fit_with_exit_2(tmp_path):
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "service.cli", "run", "still-water", "--set", "resolution.dx=0.05",
                           "--out", str(tmp_path / "o"), "--restart-from", str(tmp_path / "missing.npz")],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "--restart-from" in lines[0] and "missing.npz" in lines[0], proc.stderr
    assert not (tmp_path / "o" / "summary.json").exists()


def test_a_state_saved_before_an_option_was_added_still_loads():
    """The saved case is read by this engine's spec model: a field it lacks takes its default (an option added
    since, whose default is the old behaviour), while a field the model no longer knows is refused."""
    spec = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 0.1})
    state = state_dict(Simulation(spec))
    case = json.loads(str(state["case"]))
    assert case["numerics"].pop("wall_slip") == "free_slip"  # as if saved before numerics.wall_slip existed
    older = {**state, "case": json.dumps(case)}
    check_compatible(Simulation(spec), older)
    load_state(Simulation(spec), older)
    case["numerics"]["wall_slip"] = "no_slip"  # but a field at another value than the default is a change
    with pytest.raises(ValueError, match="another case"):
        check_compatible(Simulation(spec), {**state, "case": json.dumps(case)})
    case["numerics"].pop("wall_slip")
    case["numerics"]["retired_option"] = 1.0
    with pytest.raises(ValueError, match="cannot be read"):
        check_compatible(Simulation(spec), {**state, "case": json.dumps(case)})


def test_density_excursions_travel_in_the_checkpoint(tmp_path):
    """The record of density spells outside [0.8, 1.2] rho0, and one still open, resume with the run, so a
    resumed run keeps counting the same spell towards numerics.density_excursion_acoustic h/c0."""
    spec = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 1.0})
    sim = Simulation(spec)
    sim.step()
    sim.density_excursions = {"count": 2, "longest_s": 6.5e-4, "rho_min": 0.93, "rho_max": 1.256,
                              "list": [{"t": 0.1, "duration_s": 6.5e-4, "steps": 9, "rho_min": 0.95,
                                        "rho_max": 1.256, "x": 0.4, "z": -0.1}]}
    sim._excursion = {"t": sim.t, "duration_s": 0.0, "steps": 1, "rho_min": 1.0, "rho_max": 1.21, "x": 0.5, "z": -0.2}
    path = tmp_path / "checkpoint.npz"
    checkpoints.write_checkpoint(path, state_dict(sim))
    fresh = Simulation(spec)
    load_state(fresh, checkpoints.read_checkpoint(path))
    assert fresh.density_excursions == sim.density_excursions
    assert fresh._excursion == sim._excursion
    assert fresh.density_excursion_report()["open"]["rho_max"] == 1.21


def test_run_progress_lines_give_the_pace_and_the_time_left(monkeypatch):
    """wavetank run --progress S: one line per S seconds of wall time, with the pace measured since the last line."""
    import io
    import time

    from service.cli import progress_lines

    clock = iter([0.0, 5.0, 10.0, 20.0])
    monkeypatch.setattr(time, "perf_counter", lambda: next(clock))
    buf = io.StringIO()
    report = progress_lines(10.0, file=buf)
    info = dict(duration=40.0, particles=50_000)
    report({**info, "t": 1.0, "steps": 100})    # wall 0: the reference
    report({**info, "t": 1.5, "steps": 150})    # wall 5: too soon
    report({**info, "t": 2.0, "steps": 200})    # wall 10: 0.1 s a second, 10 steps/s
    report({**info, "t": 3.0, "steps": 400})    # wall 20: 0.1 s a second, 20 steps/s
    lines = buf.getvalue().splitlines()
    assert len(lines) == 2
    assert "t = 2.000 of 40 s" in lines[0] and "0.50 M particle-steps/s" in lines[0]
    assert "6.3 min left" in lines[0]           # 38 s at 0.1 s per second of wall
    assert "1.00 M particle-steps/s" in lines[1] and "6.2 min left" in lines[1]
