"""Dask cluster setup: an embedded LocalCluster, or an existing scheduler.

`get_client()` connects to `scheduler` (or `$WAVETANK_SCHEDULER`) when given,
else starts a LocalCluster with one single-threaded worker process per core.
Workers run with NUMBA_NUM_THREADS=1 so the simulations' Numba thread pools do
not fight each other for cores (tasks also pin Numba to one thread, see
workflows.tasks, for external workers started without that variable).
"""

from __future__ import annotations

import os

import distributed

SCHEDULER_ENV = "WAVETANK_SCHEDULER"
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "OPENBLAS_NUM_THREADS": "1"}


def scheduler_address(scheduler: str | None = None) -> str | None:
    """The scheduler to use: the argument, else $WAVETANK_SCHEDULER, else None (embedded)."""
    addr = scheduler if scheduler is not None else os.environ.get(SCHEDULER_ENV)
    addr = (addr or "").strip()
    return addr or None


def _python_path() -> str:
    """PYTHONPATH for embedded workers: the repository root first, so they import this checkout."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    rest = os.environ.get("PYTHONPATH", "")
    return root + (os.pathsep + rest if rest else "")


def get_client(scheduler: str | None = None, n_workers: int | None = None, timeout_s: float = 30.0,
               **cluster_kwargs) -> distributed.Client:
    """A Dask client: connected to `scheduler` / $WAVETANK_SCHEDULER, or to a new embedded LocalCluster.

    n_workers (embedded only) defaults to os.cpu_count(); each worker is a process with one thread.
    """
    addr = scheduler_address(scheduler)
    if addr is not None:
        if addr.endswith(".json") and os.path.isfile(addr):
            return distributed.Client(scheduler_file=addr, timeout=timeout_s)
        return distributed.Client(addr, timeout=timeout_s)
    env = {**WORKER_ENV, "PYTHONPATH": _python_path()}
    cluster = distributed.LocalCluster(
        n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
        env=env, dashboard_address=cluster_kwargs.pop("dashboard_address", "127.0.0.1:0"),  # loopback, any free port
        **cluster_kwargs,
    )
    try:
        return distributed.Client(cluster, timeout=timeout_s)
    except BaseException:
        cluster.close()
        raise


def is_embedded(client: distributed.Client) -> bool:
    """True when the client owns its cluster (an embedded LocalCluster)."""
    return isinstance(getattr(client, "cluster", None), distributed.LocalCluster)


def n_workers(client: distributed.Client) -> int:
    try:
        return len(client.scheduler_info(n_workers=-1)["workers"])
    except TypeError:  # older distributed without n_workers
        return len(client.scheduler_info()["workers"])


def close_client(client: distributed.Client | None) -> None:
    """Close the client and, for an embedded cluster, the cluster too (never an external one)."""
    if client is None:
        return
    cluster = getattr(client, "cluster", None) if is_embedded(client) else None
    try:
        client.close()
    finally:
        if cluster is not None:
            cluster.close()
