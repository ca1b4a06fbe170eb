"""/api/studies: a resolution study ({"case", "dx": [...]}) or any campaign spec, as a set of runs with a report.

A study is a `workflows.campaigns.CampaignSpec`; its runs are ordinary runs of the
registry (each one Dask task, visible in /api/runs). When all are done the job
runner has a worker write the campaign outputs (campaign.nc, report.json,
report.html, figures) under <data>/studies/<id>/. GET /api/studies/{id} gives
the metrics table, the observed order and the GCI from the runs' summaries at
any time, and the report once it is written.
"""

from __future__ import annotations

import math
import re
import shutil
from typing import Any

from fastapi import APIRouter, HTTPException, Query
from fastapi.responses import FileResponse, JSONResponse
from pydantic import BaseModel, Field, ValidationError

from engine.case import NAME_PATTERN, CaseSpec
from engine.cases import BUILTIN
from service.api.deps import (
    AuthDep,
    ClientIdDep,
    JsonBody,
    PageDep,
    RegistryDep,
    RunnerDep,
    SettingsDep,
    StoreDep,
    annotation_at,
    check_limits,
    raise_type_errors,
    strict_type_errors,
    too_many_queued,
    unprocessable,
    validation_detail,
)
from service.api.routes.runs import ID_RE, iso, purge_keys, run_public
from service.jobs import json_safe, report_dir
from service.registry import ACTIVE, RUN_STATUSES, NewRun, Registry, RunRecord, StudyRecord
from workflows.store import disk_usage

router = APIRouter(prefix="/api/studies", tags=["studies"])

NAME_RE = re.compile(NAME_PATTERN)
FIGURE_RE = re.compile(r"^[a-z][a-z0-9_]{0,39}$")
# Study reports are static HTML with inline styles and embedded SVG, and no script at all.
REPORT_CSP = ("default-src 'none'; style-src 'unsafe-inline'; img-src 'self' data:; base-uri 'none'; "
              "form-action 'none'; frame-ancestors 'self'")
SVG_CSP = "default-src 'none'; style-src 'unsafe-inline'; frame-ancestors 'self'"
SCALAR_METRICS = ("mae_a", "mae_p", "water_level_drift_m", "reflection_coefficient")


def _campaign_from_body(body: Any):
    """The CampaignSpec a body describes ({"case", "dx", "set", "name"} is a resolution campaign); 422 otherwise."""
    from workflows.campaigns import CampaignSpec

    if not isinstance(body, dict):
        raise unprocessable([], "must be a JSON object such as {\"case\": \"paper-stokes\", \"dx\": [0.04, 0.02, 0.01]}",
                            "dict_type")
    if "case" not in body:
        raise unprocessable(["case"], "a study needs a case: a built-in name or a case spec object", "missing")
    if isinstance(body["case"], str) and body["case"] not in BUILTIN:  # never a file path on the server
        raise unprocessable(["case"], f"no built-in case named {body['case'][:64]!r}; built-in: "
                                      f"{', '.join(sorted(BUILTIN))}")
    if "name" not in body:  # as `wavetank study` names it
        base = body["case"] if isinstance(body["case"], str) else str(body["case"].get("name", "case")) \
            if isinstance(body["case"], dict) else "case"
        name = f"{base}-study"
        body = {**body, "name": name if NAME_RE.fullmatch(name) else "study"}
    raise_type_errors(_study_type_errors(body))
    try:
        return CampaignSpec.model_validate(body)
    except ValidationError as e:
        raise HTTPException(status_code=422, detail=validation_detail(e)) from None
    except (ValueError, TypeError, ArithmeticError, RecursionError) as e:
        raise unprocessable([], f"invalid study: {str(e)[:300]}") from None


def _study_type_errors(body: dict) -> list[dict]:
    """Strict types of a study body (as deps.validate_case for a run): the case spec, each `set`
    override and `grid` value against its case field, and every dx, are numbers only where numbers go."""
    from service.api.deps import _check_value

    errors = []
    if isinstance(body.get("case"), dict):
        errors += strict_type_errors(CaseSpec, body["case"], ["case"])
    if isinstance(body.get("set"), dict):
        for key, value in body["set"].items():
            ann = annotation_at(CaseSpec, key) if isinstance(key, str) else None
            if ann is not None:
                errors += _check_value(ann, value, ["set", key])
    if isinstance(body.get("grid"), dict):
        for key, values in body["grid"].items():
            ann = annotation_at(CaseSpec, key) if isinstance(key, str) else None
            if ann is not None and isinstance(values, list):
                for i, value in enumerate(values[:1000]):
                    errors += _check_value(ann, value, ["grid", key, i])
    if isinstance(body.get("dx"), list):
        for i, value in enumerate(body["dx"][:1000]):
            errors += _check_value(float, value, ["dx", i])
    return errors


def _expand(campaign, settings) -> list[tuple[dict, Any, int]]:
    from workflows.campaigns import expand

    try:
        points = expand(campaign)
    except (ValueError, TypeError, ArithmeticError, RecursionError) as e:
        varied = {"resolution": ["dx"], "methods": ["methods"], "stability": ["grid"]}[campaign.kind]
        raise unprocessable(varied, str(e)[:400]) from None
    if len(points) > settings.max_study_runs:
        raise unprocessable([], f"the study expands to {len(points)} runs; this service takes at most "
                                f"{settings.max_study_runs} per study", "limit_exceeded")
    out = []
    for label, spec in points:
        try:
            n = check_limits(spec, settings)
        except HTTPException as e:
            item = dict(e.detail[0])
            item["msg"] = f"run {', '.join(f'{k}={v}' for k, v in label.items())}: {item['msg']}"
            raise HTTPException(status_code=422, detail=[item]) from None
        out.append((label, spec, n))
    return out


def _rows(runs: list[RunRecord], labels: list) -> list[dict]:
    """Campaign rows (validation.convergence's input) from the registry's runs."""
    rows = []
    for r in runs:
        label = labels[r.study_index] if r.study_index is not None and r.study_index < len(labels) else {}
        rows.append({"run": r.id, "label": label, "dx": (r.spec.get("resolution") or {}).get("dx"),
                     "method": r.spec.get("boundary"), "status": r.status, "reason": r.reason,
                     "summary": r.summary})
    return rows


def _analysis(study: StudyRecord, runs: list[RunRecord]) -> dict:
    from validation import convergence

    campaign = study.spec.get("campaign", {})
    rows = _rows(runs, study.spec.get("labels", []))
    thresholds = campaign.get("thresholds") or {}
    metrics = []
    for row, table in zip(rows, convergence.mae_table(rows)):
        s = row["summary"] or {}
        metrics.append({**table, "run": row["run"], "reason": row["reason"],
                        "reflection_coefficient": s.get("reflection_coefficient"),
                        "wave_height_m": s.get("wave_height_m"), "water_level_drift_m": s.get("water_level_drift_m"),
                        "particle_steps_per_s": s.get("particle_steps_per_s"),
                        "outcome": convergence.outcome(row, **thresholds) if row["status"] not in ACTIVE else None})
    conv: dict[str, Any] = {}
    dxs = {row["dx"] for row in rows}
    if len(dxs) >= 3:
        for m in SCALAR_METRICS:
            res = convergence.gci_scalar(rows, m)
            if res.get("order") is not None or any(v is not None and math.isfinite(v) for v in res["values"]):
                conv[m] = res
        conv["wave_height_per_gauge"] = convergence.gci_per_gauge(rows, "wave_height_m")
        good = [r for r in rows if r["status"] == "completed"]
        fit = convergence.fit_power_law([r["dx"] for r in good], [convergence.worst_mae(r["summary"]) for r in good])
        if fit:
            conv["error_fit"] = fit
    primary = next((conv[m] for m in SCALAR_METRICS if m in conv and conv[m].get("order") is not None), None)
    if primary is None:
        per_gauge = conv.get("wave_height_per_gauge", {}).get("gauges", {})
        primary = next((g for g in per_gauge.values() if g.get("order") is not None), None)
    return {"metrics": metrics, "convergence": conv,
            "order": primary.get("order") if primary else None,
            "gci": primary.get("gci_fine") if primary else None,
            "gci_quantity": next((m for m in SCALAR_METRICS if conv.get(m) is primary), "wave_height_m")
            if primary else None}


def _study_public(study: StudyRecord, registry: Registry, settings, detail: bool) -> dict:
    runs, _ = registry.list_runs(limit=10_000, study_id=study.id)
    counts = {s: 0 for s in RUN_STATUSES}
    for r in runs:
        counts[r.status] += 1
    progress = sum(1.0 if r.status not in ACTIVE else r.progress for r in runs) / len(runs) if runs else 0.0
    out = {"id": study.id, "name": study.name, "kind": study.kind, "status": study.status,
           "created_at": iso(study.created_at), "updated_at": iso(study.updated_at),
           "finished_at": iso(study.finished_at), "reason": study.reason, "n_runs": study.n_runs,
           "counts": counts, "progress": round(progress, 4)}
    if not detail:
        return out
    out["campaign"] = study.spec.get("campaign")
    labels = study.spec.get("labels") or []
    out["runs"] = [{**run_public(r).model_dump(),
                    "label": labels[r.study_index] if r.study_index is not None and r.study_index < len(labels) else {}}
                   for r in runs]
    out.update(_analysis(study, runs))
    d = report_dir(settings, study.id)
    out["figures"] = sorted(p.stem for p in d.glob("*.svg") if FIGURE_RE.match(p.stem)) if d.is_dir() else []
    out["report"] = study.result
    out["links"] = {"report": f"/api/studies/{study.id}/report" if (d / "report.html").is_file() else None,
                    "campaign_nc": f"/api/studies/{study.id}/campaign.nc" if (d / "campaign.nc").is_file() else None}
    return json_safe(out)


def find_study(registry: Registry, study_id: str) -> StudyRecord:
    study = registry.get_study(study_id) if ID_RE.match(study_id) else None
    if study is None:
        raise HTTPException(status_code=404, detail="no study with this id")
    return study


_STUDY_BODY = {"requestBody": {"required": True, "content": {"application/json": {
    "schema": {"type": "object", "additionalProperties": True,
               "description": "{\"case\": NAME or spec, \"dx\": [m, ...], \"set\": {...}} or a campaign spec "
                              "(name, kind: resolution|methods|stability, case, set, dx, methods, grid, thresholds)"},
    "examples": {"resolution": {"summary": "paper-stokes at three dx0",
                                "value": {"case": "paper-stokes", "dx": [0.04, 0.02, 0.01]}},
                 "stability": {"summary": "a stability map",
                               "value": {"kind": "stability", "case": "paper-stokes", "set": {"resolution.dx": 0.04},
                                         "grid": {"numerics.cfl": [0.2, 0.4], "numerics.delta": [0.0, 0.1]}}}}}}}}


@router.post("", status_code=202, dependencies=[AuthDep], openapi_extra=_STUDY_BODY,
             responses={401: {"description": "missing or invalid bearer token"}, 413: {"description": "body too large"},
                        403: {"description": "cross-origin write"}, 415: {"description": "not application/json"},
                        422: {"description": "invalid study (the detail names the field)"},
                        429: {"description": "too many queued runs for this client"}})
def create_study(body: JsonBody, settings: SettingsDep, registry: RegistryDep, store: StoreDep, runner: RunnerDep,
                 client: ClientIdDep) -> dict:
    """Queue every run of the study at once: 202 with the study id and its run ids."""
    campaign = _campaign_from_body(body)
    points = _expand(campaign, settings)
    runs = [NewRun(case_name=spec.name, spec=spec.model_dump(mode="json"), store_key=store.key(spec),
                   duration=spec.duration, particles_est=n) for _, spec, n in points]
    spec = json_safe({"campaign": campaign.model_dump(mode="json"), "labels": [label for label, _, _ in points]})
    study = registry.create_study(campaign.name, campaign.kind, spec, runs, client=client,
                                  max_active=settings.max_queued_per_client)
    if study is None:
        raise too_many_queued(settings)
    runner.kick()
    return {"id": study.id, "status": study.status, "runs": study.run_ids, "url": f"/api/studies/{study.id}"}


@router.get("")
def list_studies(page: PageDep, registry: RegistryDep, settings: SettingsDep) -> dict:
    """Studies, newest first, with their run counts by status and overall progress."""
    studies, total = registry.list_studies(page.limit, page.offset)
    return {"items": [_study_public(s, registry, settings, detail=False) for s in studies], "total": total,
            "limit": page.limit, "offset": page.offset}


@router.get("/{study_id}", responses={404: {"description": "no such study"}})
def get_study(study_id: str, registry: RegistryDep, settings: SettingsDep) -> dict:
    """Runs, the metrics table, observed order and GCI (live from the runs' summaries), and the report."""
    return _study_public(find_study(registry, study_id), registry, settings, detail=True)


def _study_file(settings, study: StudyRecord, name: str):
    path = report_dir(settings, study.id) / name
    if not path.is_file():
        raise HTTPException(status_code=409, detail=f"study {study.id} is {study.status}: "
                                                    f"no {name} " + ("yet" if study.status in ACTIVE else "was written"))
    return path


@router.get("/{study_id}/report", response_class=FileResponse,
            responses={200: {"content": {"text/html": {}}}, 404: {"description": "no such study"},
                       409: {"description": "no report yet"}})
def get_report(study_id: str, registry: RegistryDep, settings: SettingsDep):
    """The study's HTML report (self-contained: inline SVG figures, no script)."""
    study = find_study(registry, study_id)
    path = _study_file(settings, study, "report.html")
    return FileResponse(path, media_type="text/html; charset=utf-8", headers={"Content-Security-Policy": REPORT_CSP})


@router.get("/{study_id}/campaign.nc", response_class=FileResponse,
            responses={200: {"content": {"application/x-netcdf": {}}}, 404: {"description": "no such study"},
                       409: {"description": "not written yet"}})
def get_campaign_nc(study_id: str, registry: RegistryDep, settings: SettingsDep):
    """Every run's metrics as one NetCDF dataset over the varied keys."""
    study = find_study(registry, study_id)
    path = _study_file(settings, study, "campaign.nc")
    return FileResponse(path, media_type="application/x-netcdf", filename=f"{study.name}-{study.id[:8]}-campaign.nc")


@router.get("/{study_id}/figures/{name}.svg", response_class=FileResponse,
            responses={200: {"content": {"image/svg+xml": {}}}, 404: {"description": "no such study or figure"}})
def get_figure(study_id: str, name: str, registry: RegistryDep, settings: SettingsDep):
    """A figure of the report (mae_vs_dx, speed_accuracy, stability_map) as SVG."""
    study = find_study(registry, study_id)
    path = report_dir(settings, study.id) / f"{name}.svg"
    if not FIGURE_RE.match(name) or not path.is_file():
        raise HTTPException(status_code=404, detail="no such figure")
    return FileResponse(path, media_type="image/svg+xml", headers={"Content-Security-Policy": SVG_CSP})


class StudyPurged(BaseModel):
    id: str
    purged: bool
    runs: list[str] = Field(description="the study's runs, deleted with it")
    store_freed: list[str] = Field(description="store keys whose results were removed (others are shared)")
    bytes_freed: int


@router.delete("/{study_id}", status_code=202, dependencies=[AuthDep],
               responses={200: {"model": StudyPurged, "description": "purged (purge=true)"},
                          403: {"description": "cross-origin write"},
                          401: {"description": "missing or invalid bearer token"}, 404: {"description": "no such study"},
                          409: {"description": "already finished (cancel), or still active (purge)"}})
def cancel_study(study_id: str, registry: RegistryDep, runner: RunnerDep, settings: SettingsDep, store: StoreDep,
                 purge: bool = Query(False, description="delete a finished study, its runs, report and results")):
    """Cancel a study and its queued and running runs.

    With `purge=true`, a finished study is deleted instead: its row, its runs, its report directory, and
    their results in the store unless other runs on record share them (200)."""
    study = find_study(registry, study_id)
    if purge:
        runs = registry.delete_study(study.id)
        if runs is None:
            raise HTTPException(status_code=409, detail=f"study {study.id} is {study.status} or has active runs: "
                                                        "cancel it first, then purge")
        d = report_dir(settings, study.id)
        freed = disk_usage(d)
        shutil.rmtree(d, ignore_errors=True)
        freed_keys, n = purge_keys(registry, store, {r.store_key for r in runs})
        return JSONResponse(StudyPurged(id=study.id, purged=True, runs=[r.id for r in runs],
                                        store_freed=sorted(freed_keys), bytes_freed=freed + n).model_dump())
    if study.status not in ACTIVE:
        raise HTTPException(status_code=409, detail=f"study {study.id} is already {study.status}")
    registry.cancel_study(study.id)
    runner.kick()
    return _study_public(registry.get_study(study.id), registry, settings, detail=False)
