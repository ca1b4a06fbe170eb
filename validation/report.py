"""Campaign reports: a JSON document and a self-contained HTML page.

The HTML carries its figures inline (base64 data URIs) and its style in the
page: it opens with no network and references no external resource.
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path
from typing import Any

import jinja2

from validation.convergence import OUTCOME_HELP, number, outcome

RUN_COLUMNS = (
    ("status", "status", None), ("outcome", "outcome", None), ("particles", "particles", "{:.0f}"),
    ("steps", "steps", "{:.0f}"), ("t_end", "t end (s)", "{:.3g}"), ("wall_time_s", "wall (s)", "{:.3g}"),
    ("particle_steps_per_s", "particle-steps/s", "{:.3g}"), ("mae_a", "MAE_a (%)", "pct"),
    ("mae_p", "MAE_p (%)", "pct"), ("wave_height_m", "H (m)", "{:.4g}"),
    ("water_level_drift_m", "drift (m)", "{:.2g}"), ("mass_change_rel", "mass change", "{:.2g}"),
)
RUN_METRICS = tuple(c[0] for c in RUN_COLUMNS if c[0] not in ("status", "outcome"))


def jsonable(value: Any) -> Any:
    """Plain JSON types, NaN and infinities as None."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, int):
        return value
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    return v if math.isfinite(v) else None


def report_data(title: str, campaign: dict, rows: list[dict], analysis: dict | None = None,
                figures: dict[str, dict[str, str]] | None = None, thresholds: dict | None = None,
                extra: dict | None = None) -> dict:
    """The JSON report: the campaign, one entry per run (label, key, status, outcome, metrics), the analysis."""
    thresholds = thresholds or {}
    runs, counts = [], {}
    for r in rows:
        s = r.get("summary") or {}
        oc = outcome(r, **thresholds)
        counts[oc] = counts.get(oc, 0) + 1
        runs.append({
            "label": r.get("label", {}), "key": r.get("key"), "dx": number(r.get("dx")), "method": r.get("method"),
            "status": r.get("status"), "outcome": oc, "reason": r.get("reason") or s.get("reason"),
            "computed": bool(r.get("computed", False)), "metrics": {k: number(s.get(k)) for k in RUN_METRICS},
        })
    data = {"title": title, "campaign": campaign, "outcomes": counts, "outcome_help": OUTCOME_HELP,
            "thresholds": thresholds, "runs": runs, "analysis": analysis or {}, "figures": figures or {},
            **(extra or {})}
    return jsonable(data)


def to_json(data: dict) -> str:
    return json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n"


# ------------------------------------------------------------------- HTML

TEMPLATES = Path(__file__).with_name("templates")
WAVE_COLUMNS = (("gauges", "gauges", "{:.0f}"), ("worst_mae_a", "worst MAE_a (%)", "pct"),
                ("worst_mae_p", "worst MAE_p (%)", "pct"),
                ("height_decay_per_wavelength", "height decay per L (%)", "pct"),
                ("reflection_coefficient", "K_r (%)", "pct"), ("drift_over_height", "drift / H", "{:.3g}"),
                ("mass_change_rel", "mass change", "{:.2g}"))


def _cell(value: Any, fmt: str | None) -> str:
    """A table cell's text: a number in fmt ("pct": a fraction as per cent), a dash for a missing one."""
    v = number(value) if fmt else value
    if fmt is None:
        return "" if v is None else str(v)
    if isinstance(v, float) and math.isnan(v):
        return "\u2013"
    if fmt == "pct":
        return f"{100.0 * v:.3g}"
    return fmt.format(v)


def _label_text(label: dict) -> str:
    return ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in label.items())


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=True, trim_blocks=True,
                             lstrip_blocks=True, undefined=jinja2.StrictUndefined)
    env.filters["cell"] = _cell
    env.filters["label"] = _label_text
    env.filters["join_fmt"] = lambda values, fmt: ", ".join(fmt.format(v) for v in values or [] if v is not None)
    return env


def render_html(data: dict, images: dict[str, bytes] | None = None, captions: dict[str, str] | None = None) -> str:
    """The report page (templates/report.html.j2, Jinja2 with autoescaping); images are SVG bytes by figure name,
    inlined as data URIs, and the style is in the page, so it opens with no network."""
    images, captions = images or {}, captions or {}
    analysis = data.get("analysis") or {}
    thr = data.get("thresholds") or {}
    page = _environment().get_template("report.html.j2").render(
        data={k: data.get(k) for k in ("created", "engine_version", "store")},
        title=data.get("title"), style=(TEMPLATES / "report.css").read_text(), campaign=data.get("campaign", {}),
        runs=data.get("runs", []), counts=", ".join(f"{n} {k}" for k, n in (data.get("outcomes") or {}).items()),
        run_columns=RUN_COLUMNS, wave_columns=WAVE_COLUMNS, conv=analysis.get("gci"),
        waves=analysis.get("waves"), seeds=analysis.get("seeds"), fit=analysis.get("error_fit"),
        figures=[(name, base64.b64encode(svg).decode("ascii"), captions.get(name, name)) for name, svg in images.items()],
        thresholds=thr, thresholds_text=", ".join(f"{k} = {v:g}" for k, v in thr.items()),
        help_text="; ".join(f"{k}: {v}" for k, v in (data.get("outcome_help") or {}).items()),
        campaign_json=json.dumps(data.get("campaign", {}), indent=2))
    return page.rstrip("\n") + "\n"
