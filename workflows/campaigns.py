"""Validation campaigns: a base case plus what varies, each run one Dask task, results as one NetCDF dataset.

Three kinds (`CampaignSpec.kind`):

- ``resolution``: the base case at each dx in ``dx`` (default 0.04, 0.02, 0.01 m);
- ``methods``: each boundary variant in ``methods`` at one dx (the base case's, or ``dx: [one]``;
  several dx give a method x dx campaign);
- ``stability``: the grid over exactly two dotted keys, ``grid: {numerics.cfl: [...], wave.height: [...]}``;
- ``waves``: named cases, ``waves: {name: {dotted overrides}}`` on the base case, optionally each in a tank
  whose fluid zone is ``fluid_wavelengths`` of its own wavelengths long, with gauges
  ``gauges_per_wavelength`` to a wavelength across it (a wave matrix);
- ``seeds``: an irregular sea (wave.theory irregular) at each random-phase seed in ``seeds``
  (wave.seed), the report giving each spectral figure's mean and spread over them.

`run_campaign` submits every run not yet in the store, waits (reporting progress),
and writes campaign.nc, report.json, report.html and the figures into the
campaign's out dir. A failed task marks its row failed with the reason; the
campaign still completes.
"""

from __future__ import annotations

import copy
import datetime as _dt
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal

import numpy as np
import xarray as xr
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

import engine
import validation
from engine.case import NAME_PATTERN, SPECTRUM_FIELDS, CaseSpec, format_validation_error, layout
from validation import charts, convergence, report
from workflows.netcdf import write_atomic_bytes, write_netcdf_atomic
from workflows.specs import SpecError, load_case_data, read_mapping_file, resolve
from workflows.store import Store

BOUNDARY_VARIANTS = ("open_relaxation", "relaxation_only", "open_only")
DEFAULT_DX = (0.04, 0.02, 0.01)
# Label keys that have a short dimension name in campaign.nc; other dotted keys use '.' -> '_'.
DIM_NAMES = {"resolution.dx": "dx", "boundary": "method", "dx": "dx", "method": "method", "wave.seed": "seed",
             "seed": "seed"}
UNITS = {"dx": "m", "h": "m", "c0": "m s-1", "nu": "m2 s-1", "t_end": "s", "dt_mean": "s",
         "particle_steps_per_s": "s-1", "mae_a": "1", "mae_p": "1", "mass_change_rel": "1",
         "reflection_coefficient": "1"}
LONG_NAMES = {"mae_a": "amplitude error MAE_a at the first gauge", "mae_p": "phase error MAE_p at the first gauge",
              "reflection_coefficient": "reflection coefficient K_r", "status": "run status",
              "reason": "why the run stopped or failed", "key": "store key of the run",
              "outcome": "outcome class of the run (stability map)",
              "height_decay_per_wavelength": "incident wave height lost per wavelength (fraction)"}
SKIP_METRICS = {"versions", "started_at", "case", "status", "reason", "reason_code"}


class Thresholds(BaseModel):
    """Outcome thresholds of the stability map (fractions and m)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    mae_threshold: float = Field(convergence.DEFAULT_MAE_THRESHOLD, gt=0)
    drift_threshold_m: float = Field(convergence.DEFAULT_DRIFT_THRESHOLD_M, gt=0)
    mass_threshold: float = Field(convergence.DEFAULT_MASS_THRESHOLD, gt=0)


class CampaignSpec(BaseModel):
    """A campaign: a base case (built-in name or case dict) with `set` overrides, and what varies."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = Field("campaign", pattern=NAME_PATTERN)
    kind: Literal["resolution", "methods", "stability", "waves", "seeds"] = "resolution"
    case: str | dict[str, Any]
    set: dict[str, Any] = Field(default_factory=dict)
    dx: list[float] | None = None
    methods: list[Literal["open_relaxation", "relaxation_only", "open_only"]] = Field(
        default_factory=lambda: list(BOUNDARY_VARIANTS))
    grid: dict[str, list[Any]] | None = None
    waves: dict[str, dict[str, Any]] | None = Field(
        None, description="a waves campaign's cases: name -> dotted overrides applied after `set`")
    fluid_wavelengths: float | None = Field(
        None, ge=0.5, le=20, description="waves: tank.length makes the fluid zone this many wavelengths long")
    gauges_per_wavelength: int | None = Field(
        None, ge=2, le=16, description="waves: gauges L/n apart across the fluid zone (they replace the case's)")
    seeds: list[int] | None = Field(
        None, description="seeds: the random-phase seeds (wave.seed) of an irregular sea, one run each")
    thresholds: Thresholds = Thresholds()

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v):
        if v is None:
            return v
        if len(v) < 2:
            raise ValueError("give at least two seeds: the spread needs them")
        if any(isinstance(x, bool) or x < 0 for x in v):
            raise ValueError("every seed must be a non-negative integer")
        if len(set(v)) != len(v):
            raise ValueError("seeds must be distinct")
        return v

    @field_validator("dx")
    @classmethod
    def _dx(cls, v):
        if v is None:
            return v
        if not v:
            raise ValueError("give at least one dx (m)")
        if any(not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0) for x in v):
            raise ValueError("every dx must be a positive number of metres")
        if len(set(v)) != len(v):
            raise ValueError("dx values must be distinct")
        return [float(x) for x in v]

    @field_validator("methods")
    @classmethod
    def _methods(cls, v):
        if not v:
            raise ValueError("give at least one boundary variant")
        if len(set(v)) != len(v):
            raise ValueError("methods must be distinct")
        return v

    @field_validator("grid")
    @classmethod
    def _grid(cls, v):
        if v is None:
            return v
        if len(v) != 2:
            raise ValueError(f"a stability grid needs exactly two dotted keys, got {len(v)}")
        for key, values in v.items():
            if not key or any(not p for p in key.split(".")):
                raise ValueError(f"'{key}' is not a dotted key such as numerics.cfl")
            if not values:
                raise ValueError(f"{key}: give at least one value")
            if len({json.dumps(x, sort_keys=True) for x in values}) != len(values):
                raise ValueError(f"{key}: values must be distinct")
        return v

    @model_validator(mode="after")
    def _kind(self):
        if self.kind == "stability" and not self.grid:
            raise ValueError("grid: a stability campaign needs a grid over two dotted keys")
        if self.kind != "stability" and self.grid:
            raise ValueError(f"grid: only a stability campaign takes a grid, this one is '{self.kind}'")
        if self.kind == "stability" and self.dx:
            raise ValueError("dx: a stability campaign varies only its grid; put resolution.dx in set or grid")
        if self.kind == "waves":
            if not self.waves:
                raise ValueError("waves: a waves campaign needs at least one named wave")
            for name in self.waves:
                if not re.fullmatch(NAME_PATTERN.strip("^$"), name):
                    raise ValueError(f"waves: '{name}' is not a name (letters, digits, '_', '.', '-')")
            if self.dx:
                raise ValueError("dx: a waves campaign takes each wave's resolution.dx from its overrides or set")
        else:
            for key in ("waves", "fluid_wavelengths", "gauges_per_wavelength"):
                if getattr(self, key) is not None:
                    raise ValueError(f"{key}: only a waves campaign takes it, this one is '{self.kind}'")
        if (self.kind == "seeds") != (self.seeds is not None):
            raise ValueError("seeds: a seeds campaign needs its seeds" if self.kind == "seeds"
                             else f"seeds: only a seeds campaign takes them, this one is '{self.kind}'")
        if self.kind == "seeds" and self.dx and len(self.dx) > 1:
            raise ValueError("dx: a seeds campaign runs at one dx")
        return self

    def dx_values(self) -> list[float] | None:
        """The dx list the campaign varies (None: the base case's dx)."""
        if self.dx is not None:
            return list(self.dx)
        return list(DEFAULT_DX) if self.kind == "resolution" else None


def dim_name(key: str) -> str:
    return DIM_NAMES.get(key, key.replace(".", "_"))


BUILTIN_CAMPAIGNS = Path(validation.__file__).with_name("campaigns")
"""The campaign files that ship with wavetank (`wavetank campaign NAME` runs NAME.yaml from here)."""


def builtin_campaigns() -> list[str]:
    return sorted(p.stem for p in BUILTIN_CAMPAIGNS.glob("*.yaml"))


def load_campaign(data_or_path: dict | str | Path) -> CampaignSpec:
    """A campaign from a dict, a YAML/JSON file or a built-in campaign's name; SpecError with one line
    naming the field."""
    data = data_or_path
    if not isinstance(data, dict):
        path = Path(data_or_path)
        if not path.is_file() and str(data_or_path) in builtin_campaigns():
            path = BUILTIN_CAMPAIGNS / f"{data_or_path}.yaml"
        if not path.is_file():
            raise SpecError(f"campaign file {path}: not found (built-in campaigns: {', '.join(builtin_campaigns())})")
        data = read_mapping_file(path, "campaign", "(name, kind, case, ...)")
    try:
        return CampaignSpec.model_validate(data)
    except ValidationError as e:
        raise SpecError(f"campaign: {format_validation_error(e)}") from None


def study_campaign(case: str | dict, dx: list[float] | None = None, overrides: dict | None = None,
                   name: str | None = None) -> CampaignSpec:
    """The resolution campaign `wavetank study CASE --dx ...` runs."""
    if name is None:
        base = case if isinstance(case, str) else str(case.get("name", "case"))
        name = f"{Path(base).stem}-study"
    return load_campaign({"name": name, "kind": "resolution", "case": case, "set": overrides or {},
                          "dx": list(dx) if dx else None})


# ------------------------------------------------------------------ expand

def _base_data(campaign: CampaignSpec) -> dict:
    return load_case_data(campaign.case) if isinstance(campaign.case, str) else copy.deepcopy(campaign.case)


def _points(campaign: CampaignSpec) -> list[tuple[dict, dict]]:
    """(label, overrides) for every run of the campaign, in order."""
    dxs = campaign.dx_values()
    if campaign.kind == "resolution":
        return [({"dx": dx}, {"resolution.dx": dx}) for dx in dxs]
    if campaign.kind == "methods":
        if dxs is None or len(dxs) == 1:
            extra = {} if dxs is None else {"resolution.dx": dxs[0]}
            return [({"method": m}, {"boundary": m, **extra}) for m in campaign.methods]
        return [({"method": m, "dx": dx}, {"boundary": m, "resolution.dx": dx})
                for m in campaign.methods for dx in dxs]
    if campaign.kind == "waves":
        return [({"wave": name}, {"name": name, **over}) for name, over in campaign.waves.items()]
    if campaign.kind == "seeds":
        extra = {} if dxs is None else {"resolution.dx": dxs[0]}
        return [({"seed": seed}, {"wave.seed": seed, **extra}) for seed in campaign.seeds]
    keys = list(campaign.grid)
    return [(dict(zip(keys, combo)), dict(zip(keys, combo)))
            for combo in itertools.product(*(campaign.grid[k] for k in keys))]


def _wave_tank(campaign: CampaignSpec, base: dict, overrides: dict) -> CaseSpec:
    """A waves campaign's case in its own tank: the fluid zone fluid_wavelengths long (tank.length), and
    gauges L / gauges_per_wavelength apart from the fluid zone's start to its end (g00, g01, ...)."""
    extra = {}
    if campaign.fluid_wavelengths is not None:
        # the geometry first, with the automatic length (a fluid zone of one wavelength) and no gauges,
        # which fits any wave
        lay = layout(resolve(copy.deepcopy(base), {**overrides, "tank.length": None, "gauges": []}))
        length = 2 * lay.relaxation_length + campaign.fluid_wavelengths * lay.wavelength
        extra["tank.length"] = math.ceil(length * 1e6) / 1e6  # to the micrometre, never shorter
    if campaign.gauges_per_wavelength is not None:
        lay = layout(resolve(copy.deepcopy(base), {**overrides, **extra, "gauges": []}))
        step = lay.wavelength / campaign.gauges_per_wavelength
        n = int(math.floor((lay.fluid_x1 - lay.fluid_x0) / step + 1e-6)) + 1
        extra["gauges"] = [{"name": f"g{j:02d}", "x": min(lay.fluid_x0 + j * step, lay.fluid_x1)} for j in range(n)]
    return resolve(copy.deepcopy(base), {**overrides, **extra})


def _label_text(label: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in label.items())


def expand(campaign: CampaignSpec) -> list[tuple[dict, CaseSpec]]:
    """Every (label, resolved case) of the campaign; SpecError naming the point that does not validate."""
    base = _base_data(campaign)
    out = []
    for label, overrides in _points(campaign):
        try:
            if campaign.kind == "waves":
                spec = _wave_tank(campaign, base, {**campaign.set, **overrides})
            else:
                spec = resolve(copy.deepcopy(base), {**campaign.set, **overrides})
        except SpecError as e:
            raise SpecError(f"run {_label_text(label)}: {e}") from None
        if campaign.kind == "seeds" and not (spec.wave.irregular and "seed" in SPECTRUM_FIELDS[spec.wave.spectrum]):
            raise SpecError(f"run {_label_text(label)}: wave.seed: a seeds campaign needs a random-phase sea "
                            "(wave.theory irregular, spectrum jonswap or pierson_moskowitz)")
        out.append((label, spec))
    return out


def dimensions(campaign: CampaignSpec) -> list[tuple[str, list]]:
    """(label key, values) of each dimension of campaign.nc, in order."""
    if campaign.kind == "resolution":
        return [("dx", campaign.dx_values())]
    if campaign.kind == "methods":
        dxs = campaign.dx_values()
        dims = [("method", list(campaign.methods))]
        return dims + [("dx", dxs)] if dxs is not None and len(dxs) > 1 else dims
    if campaign.kind == "waves":
        return [("wave", list(campaign.waves))]
    if campaign.kind == "seeds":
        return [("seed", list(campaign.seeds))]
    return [(k, list(v)) for k, v in campaign.grid.items()]


# --------------------------------------------------------------------- run

@dataclass
class CampaignResult:
    campaign: CampaignSpec
    out_dir: Path
    rows: list[dict]
    dataset: xr.Dataset
    report: dict
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def n_computed(self) -> int:
        """Runs this submission computed (0 when everything came from the store)."""
        return sum(1 for r in self.rows if r.get("computed"))

    @property
    def n_failed(self) -> int:
        return sum(1 for r in self.rows if r["status"] == "failed")


def _row(label: dict, spec: CaseSpec, key: str) -> dict:
    return {"label": label, "key": key, "spec": spec, "dx": spec.resolution.dx, "method": spec.boundary,
            "status": "queued", "reason": None, "summary": None, "computed": False}


def _progress_info(rows: list[dict], running: list[dict]) -> dict:
    done = sum(1 for r in rows if r["status"] not in ("queued", "running"))
    failed = sum(1 for r in rows if r["status"] == "failed")
    return {"done": done, "total": len(rows), "failed": failed, "running": running}


def _running(pending_keys, feed, store: Store, rows_by_key: dict) -> list[dict]:
    out = []
    for key in pending_keys:
        info = (feed.get(key) if feed is not None else None) or store.progress(key)
        if info:
            out.append({"key": key, "label": rows_by_key[key][0]["label"], "t": float(info.get("t", 0.0)),
                        "duration": float(info.get("duration", 0.0))})
    return out


def _finish(future, key: str, rows: list[dict], store: Store) -> None:
    """Fill the rows of one finished task (result, error or cancellation)."""
    summary, reason, status = None, None, "failed"
    if future.status == "finished":
        try:
            res = future.result()
            if res.get("files") and not store.has(key):
                store.ingest(key, res["files"])
            summary = res["summary"]
            status = summary.get("status", "failed")
            reason = summary.get("reason")
        except Exception as e:  # ingest failed: the result is not in this store
            reason = f"{type(e).__name__}: {e}"
    elif future.status == "cancelled":
        reason = "task cancelled"
    else:
        try:
            exc = future.exception()
            reason = f"{type(exc).__name__}: {exc}"
        except Exception as e:
            reason = f"{type(e).__name__}: {e}"
    for row in rows:
        row.update(status=status, reason=reason, summary=summary, computed=summary is not None)


def execute(runs: list[tuple[dict, CaseSpec]], store: Store, client, progress: Callable[[dict], None] | None = None,
            poll_s: float = 0.5, retries: int = 2) -> list[dict]:
    """Submit the runs not in the store (one task per distinct key), wait, and return one row per run."""
    import distributed

    from workflows.cluster import is_embedded
    from workflows.tasks import progress_feed, submit_run

    rows = [_row(label, spec, store.key(spec)) for label, spec in runs]
    by_key: dict[str, list[dict]] = {}
    for row in rows:
        by_key.setdefault(row["key"], []).append(row)
    futures = {}
    for key, group in by_key.items():
        stored = store.summary(key) if store.has(key) else None
        if stored is not None:
            for row in group:
                row.update(status=stored.get("status", "completed"), reason=stored.get("reason"), summary=stored)
        else:
            futures[key] = None
    if futures:
        if client is None:
            raise ValueError("runs to compute but no Dask client")
        feed = progress_feed(client)
        remote = not is_embedded(client)
        for key in futures:
            futures[key] = submit_run(client, by_key[key][0]["spec"], store.root.resolve(), retries=retries,
                                      return_files=remote)
    else:
        feed = None
    if progress is not None:
        progress(_progress_info(rows, []))
    pending = dict(futures)
    while pending:
        try:
            distributed.wait(list(pending.values()), timeout=poll_s, return_when="FIRST_COMPLETED")
        except TimeoutError:
            pass
        for key in [k for k, f in pending.items() if f.done()]:
            future = pending.pop(key)
            _finish(future, key, by_key[key], store)
            future.release()
            if feed is not None:
                feed.forget(key)
        if progress is not None:
            progress(_progress_info(rows, _running(pending, feed, store, by_key)))
    futures.clear()
    return rows


def run_campaign(campaign: CampaignSpec, store_root: str | Path, client=None,
                 progress: Callable[[dict], None] | None = None, out_dir: str | Path | None = None,
                 scheduler: str | None = None) -> CampaignResult:
    """Run a campaign and write its outputs; see the module docstring.

    client: a distributed.Client (else one from workflows.cluster.get_client(scheduler), closed at the end,
    started only when a run is missing from the store). out_dir defaults to <store_root>/campaigns/<name>.
    progress(info) gets {"done", "total", "failed", "running": [{"key", "label", "t", "duration"}]}.
    """
    from workflows.cluster import close_client, get_client

    runs = expand(campaign)
    store = Store(store_root)
    own = None
    if client is None and any(not store.has(store.key(spec)) for _, spec in runs):
        client = own = get_client(scheduler)
    try:
        rows = execute(runs, store, client, progress)
    finally:
        close_client(own)
    out = Path(out_dir) if out_dir is not None else store.root / "campaigns" / campaign.name
    return write_outputs(campaign, rows, out, store)


def collect_rows(campaign: CampaignSpec, store: Store, failures: dict[str, str] | None = None) -> list[dict]:
    """Rows of a campaign from what the store holds (for a caller that ran the tasks itself).

    failures: store key -> reason for runs whose task failed; a run neither stored nor failed is 'missing'.
    """
    rows = []
    for label, spec in expand(campaign):
        row = _row(label, spec, store.key(spec))
        summary = store.summary(row["key"])
        if summary is not None:
            row.update(status=summary.get("status", "completed"), reason=summary.get("reason"), summary=summary)
        else:
            row.update(status="failed", reason=(failures or {}).get(row["key"], "not in the store"))
        rows.append(row)
    return rows


# ----------------------------------------------------------------- outputs

def _flat_metrics(summary: dict | None) -> dict[str, float]:
    """Numeric scalars of a summary; nested dicts (timings_s, boundary) flattened as parent_child."""
    out: dict[str, float] = {}

    def walk(prefix: str, d: dict) -> None:
        for k, v in d.items():
            name = f"{prefix}{k}"
            if k in SKIP_METRICS or k == "gauges":
                continue
            if isinstance(v, dict):
                walk(f"{name}_", v)
            elif isinstance(v, bool):
                out[name] = float(v)
            elif isinstance(v, (int, float)) or v is None:
                out[name] = convergence.number(v)

    walk("", summary or {})
    return out


def _gauge_metrics(summary: dict | None) -> dict[tuple[str, str], float]:
    out = {}
    for gname, entry in ((summary or {}).get("gauges") or {}).items():
        if isinstance(entry, dict):
            for k, v in entry.items():
                if isinstance(v, (int, float)) or v is None:
                    out[(k, gname)] = convergence.number(v)
    return out


def _coord(values: list) -> np.ndarray:
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=np.float64)
    return np.array([str(v) for v in values], dtype=object)


def _units(name: str) -> str | None:
    if name in UNITS:
        return UNITS[name]
    if name.endswith("_s") and not name.endswith("per_s"):
        return "s"
    if name.endswith("_m"):
        return "m"
    return None


def campaign_dataset(campaign: CampaignSpec, rows: list[dict]) -> xr.Dataset:
    """The varied keys as dimensions, every numeric summary metric as a variable, status/reason/key as strings."""
    dims = dimensions(campaign)
    names = [dim_name(k) for k, _ in dims]
    shape = tuple(len(v) for _, v in dims)

    def index(label: dict) -> tuple[int, ...]:
        return tuple(values.index(label[k]) for k, values in dims)

    flat = [_flat_metrics(r["summary"]) for r in rows]
    per_gauge = [_gauge_metrics(r["summary"]) for r in rows]
    metric_names = sorted({k for f in flat for k in f} - set(names))  # a metric equal to a dimension is its coordinate
    gauges = []
    for g in per_gauge:
        for _, gname in g:
            if gname not in gauges:
                gauges.append(gname)
    gauge_metric_names = sorted({m for g in per_gauge for m, _ in g})
    data_vars: dict[str, Any] = {}
    for m in metric_names:
        arr = np.full(shape, np.nan)
        for r, f in zip(rows, flat):
            arr[index(r["label"])] = f.get(m, np.nan)
        attrs = {"long_name": LONG_NAMES.get(m, m.replace("_", " ")), **({"units": _units(m)} if _units(m) else {})}
        data_vars[m] = (names, arr, attrs)
    for m in gauge_metric_names:
        arr = np.full(shape + (len(gauges),), np.nan)
        for r, g in zip(rows, per_gauge):
            for j, gname in enumerate(gauges):
                arr[index(r["label"]) + (j,)] = g.get((m, gname), np.nan)
        attrs = {"long_name": f"{m} at each gauge"}
        if _units(m):
            attrs["units"] = _units(m)
        data_vars[f"gauge_{m}"] = (names + ["gauge"], arr, attrs)
    for var, getter in (("status", lambda r: r["status"]), ("reason", lambda r: r["reason"] or ""),
                        ("key", lambda r: r["key"]),
                        ("outcome", lambda r: convergence.outcome(r, **campaign.thresholds.model_dump()))):
        arr = np.full(shape, "", dtype=object)
        for r in rows:
            arr[index(r["label"])] = str(getter(r))
        data_vars[var] = (names, arr, {"long_name": LONG_NAMES[var]})
    coords = {}
    for (key, values), name in zip(dims, names):
        attrs = {"dotted_key": {"dx": "resolution.dx", "method": "boundary"}.get(key, key)}
        if name == "dx":
            attrs.update(units="m", long_name="initial particle spacing dx0")
        coords[name] = (name, _coord(values), attrs)
    if gauges:
        coords["gauge"] = ("gauge", np.array(gauges, dtype=object), {"long_name": "wave gauge name"})
    created = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()
    ds = xr.Dataset(data_vars, coords=coords, attrs={
        "Conventions": "CF-1.8",
        "title": f"wavetank campaign {campaign.name} ({campaign.kind})",
        "campaign": json.dumps(campaign.model_dump(mode="json")),
        "kind": campaign.kind, "engine_version": engine.__version__, "created": created,
        "history": f"{created} wavetank {engine.__version__}: campaign {campaign.name} from {len(rows)} runs",
    })
    return ds


GCI_VARIABLES = {"order": ("gci_order", "observed order of convergence of the wave height", "1"),
                 "f_extrapolated": ("gci_extrapolated_wave_height", "Richardson-extrapolated wave height", "m"),
                 "gci_fine": ("gci_fine", "grid convergence index of the finest grid (F_s = 1.25)", "1"),
                 "gci_coarse": ("gci_coarse", "grid convergence index of the next grid (F_s = 1.25)", "1")}


def with_convergence(ds: xr.Dataset, analysis: dict) -> xr.Dataset:
    """The GCI analysis of the wave height per gauge (a resolution study) as variables over `gauge`: observed
    order, extrapolated value, fine and coarse GCI (NaN where the gauge's series does not converge)."""
    gauges = ((analysis.get("gci") or {}).get("gauges")) or {}
    if not gauges or "gauge" not in ds.coords:
        return ds
    names = [str(g) for g in ds["gauge"].values]
    for key, (var, long_name, units) in GCI_VARIABLES.items():
        vals = np.array([convergence.number((gauges.get(n) or {}).get(key)) for n in names], dtype=np.float64)
        ds[var] = ("gauge", vals, {"long_name": long_name, "units": units})
    return ds


def _analysis(campaign: CampaignSpec, rows: list[dict]) -> dict:
    several_dx = len(campaign.dx_values() or []) > 1
    if campaign.kind == "resolution" or (campaign.kind == "methods" and several_dx):
        out = {"gci": convergence.gci_per_gauge(rows, "wave_height_m")}
        good = [r for r in rows if r["status"] == "completed"]
        fit = convergence.fit_power_law([r["dx"] for r in good], [convergence.worst_mae(r["summary"]) for r in good])
        if fit:
            out["error_fit"] = fit
        out["mae"] = convergence.mae_table(rows)
        return out
    if campaign.kind == "waves":
        return {"mae": convergence.mae_table(rows), "waves": convergence.wave_table(rows)}
    if campaign.kind == "seeds":
        return {"seeds": convergence.seed_table(rows)}
    return {"mae": convergence.mae_table(rows)}


def _figures(campaign: CampaignSpec, rows: list[dict]) -> dict[str, tuple[Any, str]]:
    figs = {"speed_accuracy": (charts.speed_accuracy(rows, f"{campaign.name}: speed against accuracy"),
                               "MAE_a and MAE_p against wall time and particle-steps (log axes), Pareto front dashed")}
    if campaign.kind == "resolution" or (campaign.kind == "methods" and len(campaign.dx_values() or []) > 1):
        figs["mae_vs_dx"] = (charts.mae_vs_dx(rows, f"{campaign.name}: MAE against dx0"),
                             "MAE_a and MAE_p against dx0 with the fitted order p")
    if campaign.kind == "stability":
        x_key, y_key = list(campaign.grid)
        thr = campaign.thresholds
        figs["stability_map"] = (charts.stability_map(rows, x_key, y_key, f"{campaign.name}: stability map",
                                                      thr.mae_threshold, thr.drift_threshold_m),
                                 "outcome of each run of the grid; diverged cells give the time of divergence")
    return figs


def write_outputs(campaign: CampaignSpec, rows: list[dict], out_dir: str | Path, store: Store | None = None) -> CampaignResult:
    """campaign.nc, campaign.json, report.json, report.html and figures (PNG + SVG) into out_dir."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OSError(e.errno, f"cannot write campaign outputs to {out}: {e.strerror}", str(out)) from e
    files: dict[str, Path] = {}
    analysis = _analysis(campaign, rows)
    ds = with_convergence(campaign_dataset(campaign, rows), analysis)
    write_netcdf_atomic(ds, out / "campaign.nc")
    files["campaign.nc"] = out / "campaign.nc"
    write_atomic_bytes(out / "campaign.json", (json.dumps(campaign.model_dump(mode="json"), indent=2) + "\n").encode())
    files["campaign.json"] = out / "campaign.json"
    images, captions, fig_files = {}, {}, {}
    for name, (fig, caption) in _figures(campaign, rows).items():
        data = charts.save_figure(fig, out / name, write=write_atomic_bytes)
        images[name], captions[name] = data["svg"], caption
        fig_files[name] = {"png": f"{name}.png", "svg": f"{name}.svg"}
        files[f"{name}.png"], files[f"{name}.svg"] = out / f"{name}.png", out / f"{name}.svg"
    data = report.report_data(
        f"wavetank campaign: {campaign.name}", campaign.model_dump(mode="json"), rows, analysis, fig_files,
        campaign.thresholds.model_dump(),
        extra={"created": ds.attrs["created"], "engine_version": engine.__version__,
               "store": str(store.root) if store is not None else None,
               "dimensions": {dim_name(k): v for k, v in dimensions(campaign)}})
    write_atomic_bytes(out / "report.json", report.to_json(data).encode())
    write_atomic_bytes(out / "report.html", report.render_html(data, images, captions).encode())
    files["report.json"], files["report.html"] = out / "report.json", out / "report.html"
    return CampaignResult(campaign, out, rows, ds, data, files)

