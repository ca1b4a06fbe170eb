"""Dask cluster setup: an embedded LocalCluster, or an existing scheduler.

`get_client()` connects to `scheduler` (or `$WAVETANK_SCHEDULER`) when given,
else starts a LocalCluster with one single-threaded worker process per core.
Workers run with NUMBA_NUM_THREADS=1 so the simulations' Numba thread pools do
not fight each other for cores (tasks also pin Numba to one thread, see
workflows.tasks, for external workers started without that variable).

The embedded cluster speaks TLS with credentials made for it alone
(`distributed.security.Security.temporary()`: a fresh CA and certificate held
in memory, never written to disk), and has no dashboard: another process of
the machine can neither connect to its scheduler nor run code on its workers.
An external scheduler's security comes from the Dask configuration
(`distributed.comm.tls.*`, see docs/service.md); `insecure_scheduler_reason`
says why a plain tcp:// address off loopback should be refused.
"""

from __future__ import annotations

import ipaddress
import json
import os
import threading

import dask
import distributed

SCHEDULER_ENV = "WAVETANK_SCHEDULER"
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "OPENBLAS_NUM_THREADS": "1"}


def scheduler_address(scheduler: str | None = None) -> str | None:
    """The scheduler to use: the argument, else $WAVETANK_SCHEDULER, else None (embedded)."""
    addr = scheduler if scheduler is not None else os.environ.get(SCHEDULER_ENV)
    addr = (addr or "").strip()
    return addr or None


LOOPBACK_NAMES = {"localhost", "localhost.localdomain", "ip6-localhost", "ip6-loopback"}
SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")
INSECURE_SCHEMES = ("tcp", "ws", "ucx")


def _is_loopback(host: str) -> bool:
    host = host.strip().strip("[]").lower()
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def insecure_scheduler_reason(address: str) -> str | None:
    """Why connecting to `address` would be unsafe (a plain tcp:// scheduler not on loopback), or None.

    An address without a scheme is tcp://, as Dask reads it. A scheduler file (.json) is read for its address.
    """
    addr = address.strip()
    if addr.endswith(".json") and os.path.isfile(addr):
        try:
            with open(addr, encoding="utf-8") as f:
                addr = str(json.load(f).get("address", ""))
        except (OSError, ValueError, AttributeError):
            return None  # unreadable: distributed reports it when connecting
    scheme, sep, rest = addr.partition("://")
    if not sep:
        scheme, rest = "tcp", addr
    scheme = scheme.lower()
    if scheme not in INSECURE_SCHEMES:
        return None
    host = rest.rsplit("]", 1)[0].lstrip("[") if rest.startswith("[") else rest.rsplit(":", 1)[0]
    if _is_loopback(host):
        return None
    return (f"scheduler {address}: plain {scheme}:// to a host that is not loopback has no authentication or "
            "encryption; use tls:// with the distributed.comm.tls settings (docs/service.md), or set "
            "WAVETANK_ALLOW_INSECURE_SCHEDULER=true on a trusted network")


def _python_path() -> str:
    """PYTHONPATH for embedded workers: the repository root first, so they import this checkout."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    rest = os.environ.get("PYTHONPATH", "")
    return root + (os.pathsep + rest if rest else "")


def embedded_security() -> "distributed.security.Security":
    """Fresh TLS credentials for one embedded cluster (scheduler, workers and client share them, in memory)."""
    from distributed.security import Security

    return Security.temporary()


def get_client(scheduler: str | None = None, n_workers: int | None = None, timeout_s: float = 30.0,
               **cluster_kwargs) -> distributed.Client:
    """A Dask client: connected to `scheduler` / $WAVETANK_SCHEDULER, or to a new embedded LocalCluster.

    n_workers (embedded only) defaults to os.cpu_count(); each worker is a process with one thread. The
    embedded cluster listens on loopback over TLS with temporary credentials and has no dashboard unless
    dashboard_address is given.
    """
    addr = scheduler_address(scheduler)
    if addr is not None:
        if addr.endswith(".json") and os.path.isfile(addr):
            return distributed.Client(scheduler_file=addr, timeout=timeout_s)
        return distributed.Client(addr, timeout=timeout_s)
    env = {**WORKER_ENV, "PYTHONPATH": _python_path()}
    security = cluster_kwargs.pop("security", None) or embedded_security()
    dashboard = cluster_kwargs.pop("dashboard_address", None)
    # Dask's scheduler and workers always run an HTTP server; without a dashboard it serves /health only
    # (the default routes include worker logs and call stacks, to anyone who can reach the port).
    http = {} if dashboard else {"distributed.scheduler.http.routes": ["distributed.http.health"],
                                 "distributed.worker.http.routes": ["distributed.http.health"]}
    with dask.config.set(http):
        cluster = distributed.LocalCluster(
            n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
            env=env, host="127.0.0.1", protocol="tls://", security=security,
            dashboard_address=dashboard or "127.0.0.1:0",  # the HTTP server: loopback, any free port
            scheduler_kwargs={"dashboard": bool(dashboard)}, **cluster_kwargs,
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


def close_client(client: distributed.Client | None, timeout_s: float | None = None) -> bool:
    """Close the client and, for an embedded cluster, the cluster too (never an external one).

    timeout_s: give up waiting after this long (the closing goes on in a daemon thread; the
    embedded workers end with this process in any case); returns False when it did not finish.
    """
    if client is None:
        return True
    cluster = getattr(client, "cluster", None) if is_embedded(client) else None

    def close() -> None:
        try:
            client.close(timeout=timeout_s) if timeout_s is not None else client.close()
        finally:
            if cluster is not None:
                cluster.close(timeout=timeout_s) if timeout_s is not None else cluster.close()

    if timeout_s is None:
        close()
        return True
    t = threading.Thread(target=close, name="wavetank-dask-close", daemon=True)
    t.start()
    t.join(timeout_s)
    return not t.is_alive()
