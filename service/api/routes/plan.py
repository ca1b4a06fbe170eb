"""POST /api/plan: the planner's recommended dx0 for a target MAE and what the run will cost (nothing runs)."""

from __future__ import annotations

import math
from typing import Any

from fastapi import APIRouter, HTTPException
from starlette.concurrency import run_in_threadpool

from service.api.deps import JsonBody, SettingsDep, StoreDep, case_data, unprocessable, validate_case
from service.jobs import json_safe

router = APIRouter(prefix="/api/plan", tags=["plan"])

_PLAN_BODY = {"requestBody": {"required": True, "content": {"application/json": {
    "schema": {"type": "object", "required": ["case", "target_mae"], "additionalProperties": False,
               "properties": {"case": {"description": "a built-in case name or a case spec object"},
                              "set": {"type": "object", "description": "dotted overrides"},
                              "target_mae": {"type": "number", "exclusiveMinimum": 0,
                                             "description": "largest acceptable max(MAE_a, MAE_p), a fraction"}}},
    "example": {"case": "paper-stokes", "target_mae": 0.05}}}}}


@router.post("", openapi_extra=_PLAN_BODY, responses={422: {"description": "invalid case or target"},
                                                      403: {"description": "cross-origin request"},
                                                      415: {"description": "not application/json"}})
async def plan(body: JsonBody, settings: SettingsDep, store: StoreDep) -> Any:
    """The coarsest dx0 expected to meet target_mae (from the runs on record) with particles, steps and wall time.

    Read-only: it looks at the store and computes estimates, so it needs no token.
    """
    if not isinstance(body, dict):
        raise unprocessable([], "must be a JSON object such as {\"case\": \"paper-stokes\", \"target_mae\": 0.05}",
                            "dict_type")
    target = body.get("target_mae")
    if isinstance(target, bool) or not isinstance(target, (int, float)) or not math.isfinite(target) or target <= 0:
        raise unprocessable(["target_mae"], "must be a positive number (a fraction, e.g. 0.05 for 5 %)")
    data, prefix = case_data(body, allowed_extra=("target_mae",))
    spec = validate_case(data, prefix)
    from workflows.planner import plan as make_plan

    try:
        result = await run_in_threadpool(make_plan, spec, float(target), store)
    except ValueError as e:
        raise HTTPException(status_code=422, detail=[{"loc": ["body", "target_mae"], "msg": str(e)[:300],
                                                      "type": "value_error"}]) from None
    return json_safe(result)
