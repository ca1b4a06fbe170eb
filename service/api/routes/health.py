"""GET /api/health: is the service up, how many Dask workers it has, which version it runs."""

from __future__ import annotations

from fastapi import APIRouter

import engine
from service.api.deps import RunnerDep

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health")
def health(runner: RunnerDep) -> dict:
    """`{"status": "ok", "workers": N, "version": ...}`; `dask` says whether the cluster is connected."""
    return {"status": "ok", "workers": runner.workers, "version": engine.__version__, "dask": runner.dask_state}
