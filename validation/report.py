"""Campaign reports: a JSON document and a self-contained HTML page.

The HTML carries its figures inline (base64 data URIs) and its style in the
page: it opens with no network and references no external resource.
"""

from __future__ import annotations

import base64
import html
import json
import math
from typing import Any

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

STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2rem auto; max-width: 72rem;
       color: #222; padding: 0 1rem; }
h1 { font-size: 1.5rem; } h2 { font-size: 1.15rem; margin-top: 2rem; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; font-size: 0.85rem; margin: 0.5rem 0; }
th, td { border: 1px solid #ddd; padding: 0.25rem 0.5rem; text-align: right; }
th { background: #f4f4f4; } td.t { text-align: left; }
.accurate { background: #d9f2d9; } .inaccurate { background: #fff3c4; } .stable { background: #deebf7; }
.drifting { background: #ffe0c2; } .diverged { background: #f8c9c9; } .failed, .cancelled { background: #e0e0e0; }
figure { margin: 1rem 0; } figure img { max-width: 100%; border: 1px solid #eee; }
.note { color: #555; font-size: 0.85rem; } code { background: #f4f4f4; padding: 0 0.2rem; }
"""


def _e(value: Any) -> str:
    return html.escape("" if value is None else str(value))


def _cell(value: Any, fmt: str | None) -> str:
    v = number(value) if fmt else value
    if fmt is None:
        return _e(v)
    if isinstance(v, float) and math.isnan(v):
        return "&ndash;"
    if fmt == "pct":
        return f"{100.0 * v:.3g}"
    return _e(fmt.format(v))


def _label_text(label: dict) -> str:
    return ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in label.items())


def _runs_table(runs: list[dict]) -> str:
    head = "".join(f"<th>{_e(name)}</th>" for _, name, _ in RUN_COLUMNS)
    lines = [f"<table><tr><th>run</th><th>key</th>{head}<th>note</th></tr>"]
    for run in runs:
        cells = []
        for key, _, fmt in RUN_COLUMNS:
            if key in ("status", "outcome"):
                cells.append(f'<td class="t">{_e(run.get(key))}</td>')
            else:
                cells.append(f"<td>{_cell(run['metrics'].get(key), fmt)}</td>")
        note = run.get("reason") or ("" if run.get("computed") else "from the store")
        lines.append(f'<tr class="{_e(run.get("outcome"))}"><td class="t">{_e(_label_text(run["label"]))}</td>'
                     f'<td class="t"><code>{_e(run.get("key"))}</code></td>{"".join(cells)}'
                     f'<td class="t">{_e(note)}</td></tr>')
    lines.append("</table>")
    return "\n".join(lines)


def _gci_table(conv: dict) -> str:
    gauges = conv.get("gauges") or {}
    if not gauges:
        return f'<p class="note">{_e(conv.get("note") or "no grid convergence analysis")}</p>'
    lines = ["<table><tr><th>gauge</th><th>dx (m), fine to coarse</th><th>values</th><th>order p</th>"
             "<th>extrapolated</th><th>GCI fine (%)</th><th>GCI coarse (%)</th><th>asymptotic ratio</th>"
             "<th>note</th></tr>"]
    for name, g in gauges.items():
        dx = ", ".join(f"{v:g}" for v in g.get("dx") or [])
        vals = ", ".join(f"{v:.5g}" for v in g.get("values") or [] if v is not None)
        lines.append(
            f'<tr><td class="t">{_e(name)}</td><td class="t">{_e(dx)}</td><td class="t">{_e(vals)}</td>'
            f'<td>{_cell(g.get("order"), "{:.3g}")}</td><td>{_cell(g.get("f_extrapolated"), "{:.5g}")}</td>'
            f'<td>{_cell(g.get("gci_fine"), "pct")}</td><td>{_cell(g.get("gci_coarse"), "pct")}</td>'
            f'<td>{_cell(g.get("asymptotic_ratio"), "{:.3g}")}</td><td class="t">{_e(g.get("note"))}</td></tr>')
    lines.append("</table>")
    return "\n".join(lines)


WAVE_COLUMNS = (("gauges", "gauges", "{:.0f}"), ("worst_mae_a", "worst MAE_a (%)", "pct"),
                ("worst_mae_p", "worst MAE_p (%)", "pct"),
                ("height_decay_per_wavelength", "height decay per L (%)", "pct"),
                ("reflection_coefficient", "K_r (%)", "pct"), ("drift_over_height", "drift / H", "{:.3g}"),
                ("mass_change_rel", "mass change", "{:.2g}"))


def _waves_table(waves: list[dict]) -> str:
    head = "".join(f"<th>{_e(name)}</th>" for _, name, _ in WAVE_COLUMNS)
    lines = [f"<table><tr><th>wave</th><th>status</th><th>theory</th>{head}</tr>"]
    for w in waves:
        cells = "".join(f"<td>{_cell(w.get(key), fmt)}</td>" for key, _, fmt in WAVE_COLUMNS)
        lines.append(f'<tr><td class="t">{_e(_label_text(w["label"]))}</td><td class="t">{_e(w.get("status"))}</td>'
                     f'<td class="t">{_e(w.get("theory"))}</td>{cells}</tr>')
    lines.append("</table>")
    return "\n".join(lines)


def _figure(name: str, svg: bytes, caption: str) -> str:
    b64 = base64.b64encode(svg).decode("ascii")
    return (f'<figure><img alt="{_e(name)}" src="data:image/svg+xml;base64,{b64}">'
            f"<figcaption>{_e(caption)}</figcaption></figure>")


def render_html(data: dict, images: dict[str, bytes] | None = None, captions: dict[str, str] | None = None) -> str:
    """The report page; images are SVG bytes by figure name, inlined as data URIs."""
    images, captions = images or {}, captions or {}
    camp = data.get("campaign", {})
    counts = ", ".join(f"{n} {k}" for k, n in (data.get("outcomes") or {}).items())
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{_e(data.get('title'))}</title><style>{STYLE}</style></head><body>",
        f"<h1>{_e(data.get('title'))}</h1>",
        f'<p>Campaign <code>{_e(camp.get("name"))}</code>, kind <code>{_e(camp.get("kind"))}</code>: '
        f"{len(data.get('runs', []))} runs ({_e(counts)}).</p>",
    ]
    for key in ("created", "engine_version", "store"):
        if data.get(key):
            parts.append(f'<p class="note">{_e(key)}: <code>{_e(data[key])}</code></p>')
    parts.append("<h2>Runs</h2>")
    parts.append(_runs_table(data.get("runs", [])))
    conv = (data.get("analysis") or {}).get("gci")
    if conv is not None:
        parts.append(f"<h2>Grid convergence of {_e(conv.get('quantity'))} per gauge (Roache's GCI, F<sub>s</sub> = 1.25)</h2>")
        parts.append(_gci_table(conv))
    waves = (data.get("analysis") or {}).get("waves")
    if waves:
        parts.append("<h2>Waves: worst gauge, height decay, reflection, drift</h2>")
        parts.append(_waves_table(waves))
    fit = (data.get("analysis") or {}).get("error_fit")
    if fit:
        parts.append(f'<p>Fitted error &prop; dx<sup>p</sup>: p = {fit["p"]:.3g} from {fit["n"]} runs '
                     f'(r&sup2; = {fit["r2"]:.3g}).</p>')
    if images:
        parts.append("<h2>Figures</h2>")
        for name, svg in images.items():
            parts.append(_figure(name, svg, captions.get(name, name)))
    thr = data.get("thresholds") or {}
    if thr:
        parts.append('<p class="note">Outcome thresholds: ' + _e(", ".join(f"{k} = {v:g}" for k, v in thr.items()))
                     + ". " + _e("; ".join(f"{k}: {v}" for k, v in (data.get("outcome_help") or {}).items())) + "</p>")
    parts.append(f'<h2>Campaign spec</h2><pre>{_e(json.dumps(camp, indent=2))}</pre>')
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
