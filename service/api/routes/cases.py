"""GET /api/cases and /api/cases/{name}: the built-in cases, each as its full resolved spec."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException

from engine.case import estimate_particles
from engine.cases import BUILTIN, DESCRIPTIONS, builtin_spec
from service.api.deps import PageDep

router = APIRouter(prefix="/api/cases", tags=["cases"])


def _brief(name: str) -> dict:
    spec = builtin_spec(name)
    return {"name": name, "description": DESCRIPTIONS.get(name, ""), "scene": spec.scene,
            "duration": spec.duration, "dx": spec.resolution.dx, "particles_est": estimate_particles(spec),
            "gauges": [g.name for g in spec.gauges]}


@router.get("")
def list_cases(page: PageDep) -> dict:
    """The built-in cases, by name (paginated like every list)."""
    names = sorted(BUILTIN)
    items = [_brief(n) for n in names[page.offset: page.offset + page.limit]]
    return {"items": items, "total": len(names), "limit": page.limit, "offset": page.offset}


@router.get("/{name}", responses={404: {"description": "no built-in case of that name"}})
def get_case(name: str) -> dict:
    """One built-in case as the full spec (every default filled in) that POST /api/runs accepts."""
    if name not in BUILTIN:
        raise HTTPException(status_code=404, detail=f"no built-in case named {name[:64]!r}")
    return builtin_spec(name).model_dump(mode="json")
