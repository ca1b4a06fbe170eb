"""A disk-full or unwritable store gives a clear error on the run, never a corrupt or half file.

Given a run through the content-addressed store, when the disk fills up while one of its files is being
written (ENOSPC raised by the real writers: fsync of summary.json or case.yaml, the NetCDF library half-way
through gauges.nc), or the store is unwritable, or its work directory vanishes mid-run, then:
- store.run raises OSError with the errno kept and a message naming the path;
- no summary.json exists anywhere under the store (a run is whole or absent), no temporary file is left;
  what stays in tmp/ is at most the run's last whole checkpoint (tmp/<key>.checkpoint/checkpoint.npz);
- the store works again once the fault is gone (the same run then completes, resuming from that checkpoint
  when there is one, and is stored; the checkpoint is then removed).
"""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import pytest
import xarray as xr

from workflows import checkpoints
from workflows.specs import resolve
from workflows.store import Store

TINY = {"resolution.dx": 0.05, "duration": 0.05}


def _spec():
    return resolve("still-water", TINY)


def _assert_nothing_half_written(store: Store, key: str) -> None:
    root = store.root
    assert not store.has(key) and store.keys() == []
    assert list(root.rglob("summary.json")) == []
    assert [p for p in root.rglob("*") if p.name.endswith(".tmp")] == []
    assert not store.run_dir(key).exists()
    if store.tmp_root.exists():  # work directory and progress file removed; a whole checkpoint may stay
        left = list(store.tmp_root.iterdir())
        assert left in ([], [store.checkpoint_dir(key)]), left
        if left:
            assert [p.name for p in left[0].iterdir()] == [checkpoints.CHECKPOINT_NAME]
            assert checkpoints.read_checkpoint(checkpoints.checkpoint_path(left[0])) is not None


def _fd_path(fd: int) -> str:
    try:
        return os.readlink(f"/proc/self/fd/{fd}")
    except OSError:
        return ""


@pytest.mark.parametrize("victim", ["gauges.nc", "case.yaml", "summary.json"])
def test_disk_full_while_writing_leaves_no_summary(tmp_path, monkeypatch, victim):
    store = Store(tmp_path / "store")
    spec = _spec()
    key = store.key(spec)
    if victim == "gauges.nc":
        real = xr.Dataset.to_netcdf

        def to_netcdf_disk_full(self, path=None, *args, **kwargs):
            with open(path, "wb") as f:
                f.write(b"\x89HDF\r\n\x1a\n" + b"\0" * 512)  # the first half of a NetCDF-4 file
            raise OSError(errno.ENOSPC, "No space left on device")

        monkeypatch.setattr(xr.Dataset, "to_netcdf", to_netcdf_disk_full)
    else:
        real_fsync = os.fsync

        def fsync_disk_full(fd):
            if Path(_fd_path(fd)).name.startswith(f".{victim}."):
                raise OSError(errno.ENOSPC, "No space left on device")
            return real_fsync(fd)

        monkeypatch.setattr(os, "fsync", fsync_disk_full)
    with pytest.raises(OSError) as info:
        store.run(spec)
    assert info.value.errno == errno.ENOSPC
    msg = str(info.value)
    assert "No space left on device" in msg and str(store.tmp_root) in msg and key in msg
    _assert_nothing_half_written(store, key)
    monkeypatch.undo()
    if victim == "gauges.nc":
        assert xr.Dataset.to_netcdf is real
    resumable = store.checkpoint_dir(key).exists()
    key2, summary = store.run(spec)  # the disk has room again
    assert key2 == key and summary["status"] == "completed" and store.has(key)
    if resumable:  # the writes fail after the run computed: its checkpoint is kept, and the rerun resumes
        assert summary["checkpoints"]["resumed_from_t"] > 0
    assert list(store.tmp_root.iterdir()) == []


def test_a_file_where_the_store_should_be(tmp_path):
    blocker = tmp_path / "store"
    blocker.write_text("not a directory")
    store = Store(blocker)
    with pytest.raises(OSError) as info:
        store.run(_spec())
    assert info.value.errno in (errno.ENOTDIR, errno.EEXIST)
    assert str(blocker) in str(info.value)
    assert blocker.read_text() == "not a directory"


def test_runs_dir_is_a_file(tmp_path):
    store = Store(tmp_path / "store")
    store.root.mkdir()
    (store.root / "runs").write_text("in the way")
    with pytest.raises(OSError) as info:
        store.run(_spec())
    assert str(store.root / "runs") in str(info.value)
    assert list(store.root.rglob("summary.json")) == []


READ_ONLY_CHECK = """
import errno, json, sys
from pathlib import Path
from workflows.specs import resolve
from workflows.store import Store
store = Store(Path(sys.argv[1]))
try:
    store.run(resolve("still-water", {"resolution.dx": 0.05, "duration": 0.05}))
    out = {"raised": None}
except OSError as e:
    out = {"raised": e.errno, "message": str(e)}
out["summaries"] = len(list(store.root.rglob("summary.json")))
print(json.dumps(out))
"""
# root writes through directory permissions: without the capabilities that let it, it is held to them
AS_A_USER = ["setpriv", "--bounding-set=-dac_override,-dac_read_search"] if os.geteuid() == 0 else []


def test_read_only_store_directory(tmp_path):
    """A store whose root its user cannot write: EACCES naming the root, nothing written (as root, the store
    runs in a child process without the capabilities that let root write anywhere)."""
    import json
    import subprocess
    import sys

    root = tmp_path / "store"
    root.mkdir()
    root.chmod(0o555)
    try:
        repo = Path(__file__).resolve().parents[1]
        res = subprocess.run([*AS_A_USER, sys.executable, "-c", READ_ONLY_CHECK, str(root)], capture_output=True,
                             text=True, cwd=repo, env={**os.environ, "PYTHONPATH": str(repo)}, timeout=300)
        assert res.returncode == 0, res.stderr
        out = json.loads(res.stdout.strip().splitlines()[-1])
        assert out["raised"] == errno.EACCES
        assert str(root) in out["message"]
        assert out["summaries"] == 0
    finally:
        root.chmod(0o755)


def test_permission_denied_on_the_work_directory(tmp_path, monkeypatch):
    """What a read-only tmp/ gives a non-root user (EACCES), simulated so that it also holds as root."""
    store = Store(tmp_path / "store")
    spec = _spec()
    key = store.key(spec)
    real_mkdir = Path.mkdir

    def mkdir(self, *args, **kwargs):
        if self.parent == store.tmp_root and self.name.startswith(key):
            raise PermissionError(errno.EACCES, "Permission denied", str(self))
        return real_mkdir(self, *args, **kwargs)

    monkeypatch.setattr(Path, "mkdir", mkdir)
    with pytest.raises(OSError) as info:
        store.run(spec)
    assert info.value.errno == errno.EACCES and str(store.tmp_root) in str(info.value)
    _assert_nothing_half_written(store, key)


def test_work_directory_removed_mid_run(tmp_path):
    """Another process sweeps tmp/ while the run computes: the run fails naming the path, nothing is stored."""
    store = Store(tmp_path / "store")
    spec = resolve("still-water", {"resolution.dx": 0.05, "duration": 2.0})
    key = store.key(spec)

    def sweep(info):
        for p in store.tmp_root.glob(f"{key}-*"):
            shutil.rmtree(p, ignore_errors=True)

    with pytest.raises(OSError) as info:
        store.run(spec, progress=sweep)
    assert str(store.tmp_root) in str(info.value)
    _assert_nothing_half_written(store, key)
