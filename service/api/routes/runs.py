"""/api/runs: submit a case, follow it, download its gauges and summary, cancel it.

Schemas: `RunCreate` (what a client posts, for the docs; the body is parsed by
`deps.json_body`), `service.registry.RunRecord` (what is stored), `RunPublic`
(what is returned).
"""

from __future__ import annotations

import asyncio
import datetime as dt
import math
import re
from functools import lru_cache
from typing import Any

from fastapi import APIRouter, HTTPException, Query
from fastapi.responses import FileResponse, JSONResponse
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from service.api.deps import (
    AuthDep,
    ClientIdDep,
    JsonBody,
    Page,
    PageDep,
    RegistryDep,
    RunnerDep,
    SettingsDep,
    StoreDep,
    spec_from_body,
    too_many_queued,
)
from service.api.responses import FiniteJSONResponse
from service.registry import ACTIVE, FINISHED, RUN_STATUSES, NewRun, Registry, RunRecord
from workflows.store import Store

router = APIRouter(prefix="/api/runs", tags=["runs"])

ID_RE = re.compile(r"^[0-9a-f]{32}$")
MAX_SERIES_POINTS = 2000


class RunCreate(BaseModel):
    """A built-in case with dotted overrides; a whole case spec object is accepted too (GET /api/cases/{name})."""

    case: str | dict = Field(description="a built-in case name (GET /api/cases) or a case spec object",
                             examples=["paper-stokes"])
    set: dict[str, Any] = Field(default_factory=dict, description="dotted overrides",
                                examples=[{"resolution.dx": 0.04}])


class RunAccepted(BaseModel):
    id: str
    status: str
    url: str
    warnings: list[str] = Field(default_factory=list, description="accepted but doubtful settings")


class RunPublic(BaseModel):
    id: str
    status: str = Field(description="|".join(RUN_STATUSES))
    case: str
    key: str = Field(description="content address of the result in the store")
    created_at: str
    updated_at: str
    started_at: str | None
    finished_at: str | None
    progress: float = Field(description="simulated time / duration, 0 to 1")
    sim_time: float = Field(description="simulated time reached (s)")
    duration: float
    dx: float | None = Field(description="the run's dx0 (m)")
    particles_est: int = Field(description="fluid particles estimated before the run (ghosts not counted)")
    attempts: int = Field(description="times the run was executed on a worker, Dask's own retries and reschedules "
                                      "included (at least the times it was handed to Dask)")
    failures: int
    cancel_requested: bool
    reason: str | None
    study_id: str | None
    summary: dict | None = Field(description="the run's summary.json once it is completed or diverged")
    spec: dict | None = None


class Purged(BaseModel):
    id: str
    purged: bool = Field(description="the row is deleted: GET on the id is 404 from now on")
    store_key: str
    store_freed: bool = Field(description="the results were removed from the store (false: other runs on record "
                                          "share them, or they were gone already)")
    bytes_freed: int


class RunList(BaseModel):
    items: list[RunPublic]
    total: int
    limit: int
    offset: int


@lru_cache(maxsize=4096)  # a listing formats the same few timestamps on every poll
def iso(t: float | None) -> str | None:
    if t is None:
        return None
    return dt.datetime.fromtimestamp(t, dt.timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def _float(x: float | None) -> float | None:
    return None if x is None else float(x)


def run_json(r: dict, with_spec: bool = False) -> dict:
    """What RunPublic answers for a run, built without the model: r is a RunRecord's fields (vars(record)) or
    an item of Registry.run_page (its `dx` given instead of the `spec`). The keys are the model's, in its
    order, and the values its JSON values; a NaN or infinity is left for FiniteJSONResponse to write as null."""
    spec = r.get("spec")
    dx = r["dx"] if "dx" in r else (spec.get("resolution") or {}).get("dx")
    return {"id": r["id"], "status": r["status"], "case": r["case_name"], "key": r["store_key"],
            "created_at": iso(r["created_at"]), "updated_at": iso(r["updated_at"]),
            "started_at": iso(r["started_at"]), "finished_at": iso(r["finished_at"]),
            "progress": round(float(r["progress"]), 4), "sim_time": float(r["sim_time"]),
            "duration": float(r["duration"]), "dx": _float(dx), "particles_est": r["particles_est"],
            "attempts": max(r["submissions"], r["executions"]), "failures": r["failures"],
            "cancel_requested": bool(r["cancel_requested"]), "reason": r["reason"], "study_id": r["study_id"],
            "summary": r["summary"] if r["status"] in FINISHED else None,
            "spec": spec if with_spec else None}


def run_public(r: RunRecord, with_spec: bool = False) -> RunPublic:
    return RunPublic.model_validate(run_json(vars(r), with_spec))


def spec_warnings(spec) -> list[str]:
    try:
        from engine.case import case_warnings
    except ImportError:  # an engine without warnings
        return []
    try:
        return [str(w) for w in case_warnings(spec)]
    except (ValueError, ArithmeticError):
        return []


def find_run(registry: Registry, run_id: str) -> RunRecord:
    run = registry.get_run(run_id) if ID_RE.match(run_id) else None
    if run is None:
        raise HTTPException(status_code=404, detail="no run with this id")
    return run


def _not_ready(run: RunRecord) -> HTTPException:
    return HTTPException(status_code=409, detail=f"run {run.id} is {run.status}: it has no results"
                         + (" yet" if run.status in ACTIVE else ""))


_RUN_BODY = {"requestBody": {"required": True, "content": {"application/json": {
    "schema": {"type": "object", "additionalProperties": True,
               "description": "{\"case\": NAME, \"set\": {DOTTED.KEY: VALUE}} or a whole case spec"},
    "examples": {"builtin": {"summary": "paper-stokes at dx0 = 0.04 m",
                             "value": {"case": "paper-stokes", "set": {"resolution.dx": 0.04}}},
                 "spec": {"summary": "a whole case spec",
                          "value": {"name": "calm", "scene": "still_water", "water_depth": 0.5,
                                    "tank": {"length": 1.0}, "resolution": {"dx": 0.05}, "duration": 0.5}}}}}}}


@router.post("", status_code=202, response_model=RunAccepted, dependencies=[AuthDep], openapi_extra=_RUN_BODY,
             responses={401: {"description": "missing or invalid bearer token"}, 413: {"description": "body too large"},
                        403: {"description": "cross-origin write"}, 415: {"description": "not application/json"},
                        422: {"description": "invalid case (the detail names the field)"},
                        429: {"description": "too many queued runs for this client"}})
def create_run(body: JsonBody, settings: SettingsDep, registry: RegistryDep, store: StoreDep, runner: RunnerDep,
               client: ClientIdDep) -> dict:
    """Queue one run: 202 with its id; nothing is computed in this process (a Dask worker runs it)."""
    spec, n_est = spec_from_body(body, settings)
    new = NewRun(case_name=spec.name, spec=spec.model_dump(mode="json"), store_key=store.key(spec),
                 duration=spec.duration, particles_est=n_est)
    rec = registry.create_run(new, client=client, max_active=settings.max_queued_per_client)
    if rec is None:
        raise too_many_queued(settings)
    runner.kick()
    return {"id": rec.id, "status": rec.status, "url": f"/api/runs/{rec.id}", "warnings": spec_warnings(spec)}


# The two reads that clients poll are answered on the event loop and build their model's JSON directly
# (run_json): a run is one indexed read on a pooled connection (WAL: readers never wait for the writer),
# cheaper than the thread hand-offs of a sync endpoint and of validating the answer against the model.
INLINE_PAGE = 50  # a longer page is built in the threadpool, so that other requests are answered meanwhile


def _run_list(registry: Registry, page: Page, status: str | None, study_id: str | None) -> FiniteJSONResponse:
    rows, total = registry.run_page(page.limit, page.offset, status=status, study_id=study_id)
    return FiniteJSONResponse({"items": [run_json(r) for r in rows], "total": total, "limit": page.limit,
                               "offset": page.offset})


@router.get("", response_model=RunList)
async def list_runs(page: PageDep, registry: RegistryDep,
                    status: str | None = Query(None, pattern="^(" + "|".join(RUN_STATUSES) + ")$"),
                    study_id: str | None = Query(None, pattern="^[0-9a-f]{32}$")) -> FiniteJSONResponse:
    """Runs, newest first (filter by status or study)."""
    if page.limit <= INLINE_PAGE:
        return _run_list(registry, page, status, study_id)
    return await run_in_threadpool(_run_list, registry, page, status, study_id)


@router.get("/{run_id}", response_model=RunPublic, responses={404: {"description": "no such run"}})
async def get_run(run_id: str, registry: RegistryDep) -> FiniteJSONResponse:
    """Status, progress (simulated time / duration), and the summary once done; with the resolved spec."""
    return FiniteJSONResponse(run_json(vars(find_run(registry, run_id)), with_spec=True))


@router.get("/{run_id}/gauges.nc", response_class=FileResponse,
            responses={200: {"content": {"application/x-netcdf": {}}, "description": "CF-1.8 NetCDF time series"},
                       404: {"description": "no such run"}, 409: {"description": "no results yet"}})
def get_gauges(run_id: str, registry: RegistryDep, store: StoreDep):
    """The run's gauges as NetCDF (eta and eta_ref per gauge, pressure per probe)."""
    run = find_run(registry, run_id)
    path = store.gauges_path(run.store_key)
    if run.status not in FINISHED or not path.is_file():
        raise _not_ready(run)
    return FileResponse(path, media_type="application/x-netcdf", filename=f"{run.case_name}-{run.id[:8]}-gauges.nc")


@router.get("/{run_id}/summary.json", responses={404: {"description": "no such run"},
                                                 409: {"description": "no results yet"}})
def get_summary(run_id: str, registry: RegistryDep, store: StoreDep):
    """The run's summary.json as stored (status, metrics, timings, versions)."""
    run = find_run(registry, run_id)
    path = store.summary_path(run.store_key)
    if run.status not in FINISHED or not path.is_file():
        raise _not_ready(run)
    return FileResponse(path, media_type="application/json", filename=f"{run.case_name}-{run.id[:8]}-summary.json")


def _series(path, max_points: int) -> dict:
    import numpy as np
    import xarray as xr

    with xr.open_dataset(path, engine="netcdf4", decode_times=False) as ds:
        t = np.asarray(ds["time"].values, dtype=float)
        step = max(1, math.ceil(t.size / max_points))
        sl = slice(None, None, step)
        clean = lambda a: [None if not math.isfinite(v) else round(float(v), 7) for v in np.asarray(a)[sl]]  # noqa: E731
        gauges = []
        for i, name in enumerate(ds["gauge"].values.tolist()):
            gauges.append({"name": str(name), "x": float(ds["x"].values[i]),
                           "eta": clean(ds["eta"].values[:, i]), "eta_ref": clean(ds["eta_ref"].values[:, i])})
        return {"time": clean(t), "gauges": gauges}


@router.get("/{run_id}/series.json", responses={404: {"description": "no such run"},
                                                409: {"description": "no results yet"}})
async def get_series(run_id: str, registry: RegistryDep, store: StoreDep) -> JSONResponse:
    """eta(t) and the theory's eta_ref(t) per gauge, thinned to at most 2000 points (for the dashboard)."""
    run = find_run(registry, run_id)
    path = store.gauges_path(run.store_key)
    if run.status not in FINISHED or not path.is_file():
        raise _not_ready(run)
    data = await asyncio.to_thread(_series, path, MAX_SERIES_POINTS)
    return JSONResponse({"id": run.id, "case": run.case_name, **data})


def purge_keys(registry: Registry, store: Store, keys: set[str], runner=None) -> tuple[set[str], int]:
    """Remove from the store each key no run on record refers to any more; (keys removed, bytes freed)."""
    from service.api.routes.health import forget_usage

    forget_usage()
    freed_keys, freed = set(), 0
    for key in keys:
        if registry.key_in_use(key):
            continue
        n = store.purge(key)
        if n or not store.has(key):
            freed_keys.add(key)
        freed += n
    return freed_keys, freed


@router.delete("/{run_id}", status_code=202, response_model=RunPublic, dependencies=[AuthDep],
               responses={200: {"model": Purged, "description": "purged (purge=true)"},
                          403: {"description": "cross-origin write"},
                          401: {"description": "missing or invalid bearer token"}, 404: {"description": "no such run"},
                          409: {"description": "already finished (cancel), or still active (purge)"}})
def cancel_run(run_id: str, registry: RegistryDep, runner: RunnerDep, store: StoreDep,
               purge: bool = Query(False, description="delete a finished run and free its results in the store")):
    """Cancel a queued run (at once) or a running one (its worker stops within about a second).

    With `purge=true`, a finished run (completed, diverged, failed or cancelled) is deleted instead: its
    row, and its results in the store unless another run on record shares them (200)."""
    run = find_run(registry, run_id)
    if purge:
        if run.status in ACTIVE:
            raise HTTPException(status_code=409, detail=f"run {run.id} is {run.status}: cancel it first, then purge")
        gone = registry.delete_run(run.id)
        if gone is None:  # it became active again meanwhile? (it cannot; or it was purged by another request)
            raise HTTPException(status_code=404, detail="no run with this id")
        freed_keys, freed = purge_keys(registry, store, {gone.store_key})
        return JSONResponse(Purged(id=gone.id, purged=True, store_key=gone.store_key,
                                   store_freed=gone.store_key in freed_keys, bytes_freed=freed).model_dump(),
                            status_code=200)
    if run.status not in ACTIVE:
        raise HTTPException(status_code=409, detail=f"run {run.id} is already {run.status}")
    rec = registry.request_cancel(run.id)
    runner.kick()
    return run_public(rec)
