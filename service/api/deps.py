"""Dependencies shared by the routers: settings, registry, store, job runner, auth, the JSON body, pagination.

Request bodies are read here, not by FastAPI's own parser, so that hostile input
is refused the same way everywhere before anything is written: over
`max_body_bytes` -> 413; not UTF-8, not JSON, NaN or +-Infinity, numbers that
overflow, nesting deeper than `max_json_depth` -> 422 naming what is wrong.
"""

from __future__ import annotations

import copy
import hmac
import json
import math
import re
import types
import typing
from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Query, Request
from pydantic import BaseModel, ValidationError

from engine.case import CaseSpec, estimate_particles
from engine.cases import BUILTIN, builtin_case
from service.core.config import Settings
from service.jobs import JobRunner
from service.registry import Registry
from workflows.store import Store

MAX_OVERRIDES = 64
_KEY_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}(\.[A-Za-z_][A-Za-z0-9_]{0,63}){0,7}")  # fullmatch only
_LEADING_FIELD = re.compile(r"^([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*): ")
_UNKNOWN_KEY = re.compile(r"^unknown key '([^']{1,64})'")


# ------------------------------------------------------------------ app state
# The dependencies that only look something up are `async def`: FastAPI runs a plain `def` dependency in its
# threadpool, one thread hand-off per dependency and request, which costs far more than the lookup.

async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_registry(request: Request) -> Registry:
    return request.app.state.registry


async def get_store(request: Request) -> Store:
    return request.app.state.store


async def get_runner(request: Request) -> JobRunner:
    return request.app.state.runner


SettingsDep = Annotated[Settings, Depends(get_settings)]
RegistryDep = Annotated[Registry, Depends(get_registry)]
StoreDep = Annotated[Store, Depends(get_store)]
RunnerDep = Annotated[JobRunner, Depends(get_runner)]


# ------------------------------------------------------------------ auth

async def require_token(request: Request, settings: SettingsDep) -> None:
    """Write endpoints: `Authorization: Bearer <token>` when a token is configured (constant-time compare)."""
    expected = settings.token_value()
    if expected is None:
        return
    header = request.headers.get("authorization", "")
    scheme, _, given = header.partition(" ")
    ok = scheme.lower() == "bearer" and hmac.compare_digest(given.strip().encode("utf-8"), expected.encode("utf-8"))
    if not ok:
        raise HTTPException(status_code=401, detail="missing or invalid bearer token (Authorization: Bearer <token>)",
                            headers={"WWW-Authenticate": "Bearer"})


AuthDep = Depends(require_token)


async def client_id(request: Request) -> str:
    """Who a request counts against for the per-client queue limit: its peer address."""
    return request.client.host if request.client is not None else "unknown"


ClientIdDep = Annotated[str, Depends(client_id)]


# ------------------------------------------------------------------ errors

def unprocessable(loc: list, msg: str, kind: str = "value_error") -> HTTPException:
    return HTTPException(status_code=422, detail=[{"loc": ["body", *loc], "msg": msg, "type": kind}])


def validation_detail(e: ValidationError, prefix: tuple = ("body",)) -> list[dict]:
    """pydantic errors as FastAPI-style detail items; a model-level error names its field from its message."""
    out = []
    for err in e.errors(include_url=False, include_context=False, include_input=False)[:10]:
        loc = [p if isinstance(p, int) else str(p) for p in err["loc"]]
        msg = str(err["msg"]).removeprefix("Value error, ")
        if not loc:
            m = _LEADING_FIELD.match(msg)
            if m:
                loc = m.group(1).split(".")
        m = _UNKNOWN_KEY.match(msg)
        if m:
            loc = [*loc, m.group(1)]
        out.append({"loc": [*prefix, *loc], "msg": msg, "type": str(err.get("type", "value_error"))})
    return out


# ------------------------------------------------------------------ the JSON body

def _reject_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows here")


def _finite_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise ValueError(f"number {text[:40]} overflows a double")
    return v


def _check_depth(data: Any, max_depth: int) -> None:
    stack = [(data, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, (dict, list)):
            if depth > max_depth:
                raise ValueError(f"nested deeper than {max_depth} levels")
            children = node.values() if isinstance(node, dict) else node
            stack.extend((c, depth + 1) for c in children if isinstance(c, (dict, list)))


def _is_json_media_type(value: str | None) -> bool:
    media = (value or "").split(";", 1)[0].strip().lower()
    return media == "application/json" or (media.startswith("application/") and media.endswith("+json"))


def _not_unicode(s: str) -> bool:
    try:
        s.encode("utf-8")
        return False
    except UnicodeEncodeError:
        return True


def _lone_surrogate_at(data: Any) -> list | None:
    """Where the parsed body holds a string that is not Unicode text (a lone surrogate such as "\\ud800",
    which JSON's escapes allow): the path to it, or None."""
    stack: list[tuple[Any, list]] = [(data, [])]
    while stack:
        node, path = stack.pop()
        if isinstance(node, str):
            if _not_unicode(node):
                return path
        elif isinstance(node, dict):
            for k, v in node.items():
                if _not_unicode(k):
                    return [*path, k]
                stack.append((v, [*path, k]))
        elif isinstance(node, list):
            stack.extend((v, [*path, i]) for i, v in enumerate(node))
    return None


async def json_body(request: Request, settings: SettingsDep) -> Any:
    """The request body as JSON, within the service's limits (415 / 413 / 422 otherwise).

    Content-Type must be application/json: a browser form or a `text/plain` fetch from another site
    (a "simple" request, sent without a CORS preflight) is refused before the body is read.
    """
    if not _is_json_media_type(request.headers.get("content-type")):
        raise HTTPException(status_code=415, detail="Content-Type must be application/json")
    limit = settings.max_body_bytes
    declared = request.headers.get("content-length")
    if declared is not None:
        try:
            if int(declared) > limit:
                raise HTTPException(status_code=413, detail=f"request body over {limit} bytes")
        except ValueError:
            raise HTTPException(status_code=400, detail="invalid Content-Length header") from None
    chunks, total = [], 0
    async for chunk in request.stream():
        total += len(chunk)
        if total > limit:
            raise HTTPException(status_code=413, detail=f"request body over {limit} bytes")
        chunks.append(chunk)
    raw = b"".join(chunks)
    if not raw.strip():
        raise unprocessable([], "a JSON object is required", "missing")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise unprocessable([], f"the body is not valid UTF-8 (byte {e.start})", "json_invalid") from None
    try:
        data = json.loads(text, parse_constant=_reject_constant, parse_float=_finite_float)
    except RecursionError:
        raise unprocessable([], f"JSON nested deeper than {settings.max_json_depth} levels", "json_invalid") from None
    except json.JSONDecodeError as e:
        raise unprocessable([], f"not valid JSON: {e.msg} at line {e.lineno} column {e.colno}", "json_invalid") from None
    except ValueError as e:  # NaN / Infinity / overflow / an integer with too many digits
        raise unprocessable([], f"not valid JSON: {str(e)[:200]}", "json_invalid") from None
    try:
        _check_depth(data, settings.max_json_depth)
    except ValueError as e:
        raise unprocessable([], f"JSON {e}", "json_invalid") from None
    bad = _lone_surrogate_at(data)
    if bad is not None:  # the answer names it with the surrogate escaped (service.api.responses.clean)
        loc = [str(p)[:64] if isinstance(p, str) else p for p in bad[:8]]
        raise unprocessable(loc, "a string with a lone surrogate (\\ud800-\\udfff) is not Unicode text",
                            "string_unicode")
    return data


JsonBody = Annotated[Any, Depends(json_body)]


# ------------------------------------------------------------------ pagination

@dataclass(frozen=True)
class Page:
    limit: int
    offset: int


async def pagination(limit: Annotated[int, Query(ge=1, le=500, description="items per page")] = 50,
                     offset: Annotated[int, Query(ge=0, le=1_000_000_000, description="items to skip")] = 0) -> Page:
    return Page(limit, offset)


PageDep = Annotated[Page, Depends(pagination)]


# ------------------------------------------------------------------ case specs from a body

def _set_dotted(data: dict, key: str, value: Any, loc: list) -> None:
    parts = key.split(".")
    cur = data
    for p in parts[:-1]:
        nxt = cur.get(p)
        if nxt is None:
            nxt = cur[p] = {}
        elif not isinstance(nxt, dict):
            raise unprocessable(loc, f"'{p}' is not a section of the case, cannot set '{key}'")
        cur = nxt
    cur[parts[-1]] = value


def case_data(body: Any, allowed_extra: tuple[str, ...] = ()) -> tuple[dict, list]:
    """The case dict a body describes: {"case": name-or-spec, "set": {...}} or a whole spec; and the loc prefix.

    A name must be a built-in case: the service never opens a file a client names.
    """
    if not isinstance(body, dict):
        raise unprocessable([], f"must be a JSON object, got {type(body).__name__ if body is not None else 'null'}",
                            "dict_type")
    if "case" not in body:
        extra = [k for k in allowed_extra if k in body]
        if extra:
            raise unprocessable([extra[0]], "given without 'case'")
        if "set" in body:
            raise unprocessable(["set"], "overrides need a 'case' to apply to")
        return copy.deepcopy(body), []
    unknown = [k for k in body if k not in ("case", "set", *allowed_extra)]
    if unknown:
        raise unprocessable([str(unknown[0])[:64]],
                            f"unknown key; with 'case' the body takes {', '.join(('case', 'set', *allowed_extra))}",
                            "extra_forbidden")
    case = body["case"]
    if isinstance(case, str):
        if case not in BUILTIN:
            raise unprocessable(["case"], f"no built-in case named {case[:64]!r}; built-in: {', '.join(sorted(BUILTIN))}")
        data = builtin_case(case)
    elif isinstance(case, dict):
        data = copy.deepcopy(case)
    else:
        raise unprocessable(["case"], "must be a built-in case name or a case spec object")
    overrides = body.get("set") or {}
    if not isinstance(overrides, dict):
        raise unprocessable(["set"], "must be an object of dotted keys, e.g. {\"resolution.dx\": 0.02}", "dict_type")
    if len(overrides) > MAX_OVERRIDES:
        raise unprocessable(["set"], f"at most {MAX_OVERRIDES} overrides")
    for key, value in overrides.items():
        if not isinstance(key, str) or not _KEY_RE.fullmatch(key):
            raise unprocessable(["set", key[:64]], "not a dotted case key such as resolution.dx")
        _set_dotted(data, key, value, ["set", key])
    return data, []


# ------------------------------------------------------------------ strict types

def _check_value(ann: Any, value: Any, loc: list) -> list[dict]:
    """Type errors of value against a field annotation: a number field takes neither a boolean nor a
    string ("duration": true is not 1 s, "1e3" is not 1000), a boolean field only true or false.
    Everything else is left to pydantic."""
    origin = typing.get_origin(ann)
    if origin is Annotated:
        return _check_value(typing.get_args(ann)[0], value, loc)
    if origin in (typing.Union, types.UnionType):
        if value is None:
            return []
        args = [a for a in typing.get_args(ann) if a is not type(None)]
        return _check_value(args[0], value, loc) if len(args) == 1 else []
    if ann in (float, int):
        if isinstance(value, bool):
            return [{"loc": loc, "msg": f"must be a number, not a boolean ({str(value).lower()})", "type": "float_type"}]
        if isinstance(value, str):
            return [{"loc": loc, "msg": f"must be a number, not a string ({value[:40]!r})", "type": "float_type"}]
        return []
    if ann is bool:
        if not isinstance(value, bool):
            return [{"loc": loc, "msg": "must be true or false", "type": "bool_type"}]
        return []
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return strict_type_errors(ann, value, loc) if isinstance(value, dict) else []
    if origin in (list, tuple) and isinstance(value, list):
        args = typing.get_args(ann)
        out = []
        for i, item in enumerate(value[:1000]):
            if origin is tuple and (not args or (len(args) == 2 and args[1] is Ellipsis)):
                item_ann = args[0] if args else Any
            elif origin is tuple:
                if i >= len(args):
                    break
                item_ann = args[i]
            else:
                item_ann = args[0] if args else Any
            out.extend(_check_value(item_ann, item, [*loc, i]))
        return out
    return []


def strict_type_errors(model: type[BaseModel], data: Any, loc: list | None = None) -> list[dict]:
    """Every strict-type error in a dict meant for `model` (see _check_value), as 422 detail items."""
    if not isinstance(data, dict):
        return []
    out = []
    for key, value in data.items():
        field = model.model_fields.get(key) if isinstance(key, str) else None
        if field is not None:
            out.extend(_check_value(field.annotation, value, [*(loc or []), key]))
    return out


def annotation_at(model: type[BaseModel], dotted: str) -> Any:
    """The annotation of a dotted field of model ('numerics.cfl' -> float), or None if there is no such field."""
    ann: Any = model
    for part in dotted.split("."):
        while typing.get_origin(ann) in (typing.Union, types.UnionType, Annotated):
            args = [a for a in typing.get_args(ann) if a is not type(None)]
            ann = args[0] if typing.get_origin(ann) is Annotated or len(args) == 1 else None
        if not (isinstance(ann, type) and issubclass(ann, BaseModel)) or part not in ann.model_fields:
            return None
        ann = ann.model_fields[part].annotation
    return ann


def raise_type_errors(errors: list[dict], prefix: tuple = ("body",)) -> None:
    if errors:
        raise HTTPException(status_code=422, detail=[{**e, "loc": [*prefix, *e["loc"]]} for e in errors[:10]])


def validate_case(data: dict, loc_prefix: list | None = None) -> CaseSpec:
    """CaseSpec.model_validate with its errors as 422 details; any other failure is a 422 too, never a 500.

    Types are strict first (strict_type_errors): a boolean or a string is not a number."""
    prefix = ("body", *(loc_prefix or []))
    raise_type_errors(strict_type_errors(CaseSpec, data), prefix)
    try:
        return CaseSpec.model_validate(data)
    except ValidationError as e:
        raise HTTPException(status_code=422, detail=validation_detail(e, prefix)) from None
    except (ValueError, TypeError, ArithmeticError, RecursionError) as e:
        raise HTTPException(status_code=422, detail=[{"loc": list(prefix), "msg": f"invalid case: {str(e)[:300]}",
                                                      "type": "value_error"}]) from None


def run_cost(spec: CaseSpec) -> dict:
    """What a run will cost, estimated before it runs: particles, time steps, particle-steps, output samples.

    steps = duration / dt, dt the case's fixed numerics.dt or cfl h / c0 (workflows.planner.step_estimate);
    output samples = (gauges + probes) x (gauge_rate_hz x duration + 1).
    """
    from workflows.planner import step_estimate

    n = estimate_particles(spec)
    _, steps = step_estimate(spec)
    times = math.floor(spec.output.gauge_rate_hz * spec.duration) + 1
    return {"particles": n, "steps": steps, "particle_steps": float(n) * float(steps),
            "output_samples": (len(spec.gauges) + len(spec.probes)) * times}


def check_limits(spec: CaseSpec, settings: Settings, loc_prefix: list | None = None) -> int:
    """The service's per-run limits (422 beyond them): particles, duration, particle-steps, output samples.

    Returns the particle estimate."""
    prefix = list(loc_prefix or [])
    try:
        n = estimate_particles(spec)
    except (ValueError, ArithmeticError) as e:
        raise unprocessable([*prefix, "resolution", "dx"], f"cannot estimate the particle count: {e}") from None
    if n > settings.max_particles:
        raise unprocessable([*prefix, "resolution", "dx"],
                            f"about {n:,} particles exceeds this service's limit of {settings.max_particles:,}; "
                            "use a coarser dx or a shorter tank", "limit_exceeded")
    if spec.duration > settings.max_duration_s:
        raise unprocessable([*prefix, "duration"],
                            f"{spec.duration:g} s of simulated time exceeds this service's limit of "
                            f"{settings.max_duration_s:g} s", "limit_exceeded")
    try:
        cost = run_cost(spec)
    except (ValueError, ArithmeticError) as e:
        raise unprocessable([*prefix, "resolution", "dx"], f"cannot estimate the run's cost: {e}") from None
    if cost["particle_steps"] > settings.max_particle_steps:
        field = ["numerics", "dt"] if spec.numerics.dt is not None else ["resolution", "dx"]
        raise unprocessable([*prefix, *field],
                            f"estimated {cost['particle_steps']:.3g} particle-steps ({cost['particles']:,} particles x "
                            f"{cost['steps']:,} time steps) exceeds this service's limit of "
                            f"{settings.max_particle_steps:.3g}; use a coarser dx, a shorter duration"
                            + (" or a larger numerics.dt" if spec.numerics.dt is not None else ""), "limit_exceeded")
    if cost["output_samples"] > settings.max_output_samples:
        raise unprocessable([*prefix, "output", "gauge_rate_hz"],
                            f"estimated {cost['output_samples']:,} output samples ({len(spec.gauges)} gauges + "
                            f"{len(spec.probes)} probes x {spec.output.gauge_rate_hz:g} Hz x {spec.duration:g} s) "
                            f"exceeds this service's limit of {settings.max_output_samples:,}; use fewer gauges or "
                            "probes, a lower output.gauge_rate_hz or a shorter duration", "limit_exceeded")
    return n


def spec_from_body(body: Any, settings: Settings, allowed_extra: tuple[str, ...] = ()) -> tuple[CaseSpec, int]:
    data, prefix = case_data(body, allowed_extra)
    spec = validate_case(data, prefix)
    return spec, check_limits(spec, settings, prefix)


def too_many_queued(settings: Settings) -> HTTPException:
    return HTTPException(status_code=429, detail=f"this client already has {settings.max_queued_per_client} runs "
                                                 "queued or running; wait for some to finish or cancel them",
                         headers={"Retry-After": "30"})
