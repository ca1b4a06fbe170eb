"""Campaign figures (matplotlib, Agg): the speed-accuracy chart, the stability map, MAE against dx.

Each function takes rows (see validation.convergence) and returns a Figure;
`save_figure` writes it as PNG and SVG, `svg_bytes`/`png_bytes` give it in
memory for the self-contained HTML report. Errors are plotted in percent.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import FuncFormatter, NullFormatter  # noqa: E402

from validation.convergence import (  # noqa: E402
    OUTCOME_HELP,
    OUTCOMES,
    divergence_time,
    fit_power_law,
    mae_table,
    outcome,
    pareto_front,
    worst_mae,
)

METHOD_MARKERS = {"open_relaxation": "o", "relaxation_only": "s", "open_only": "^"}
EXTRA_MARKERS = ("D", "v", "P", "X", "*", "<", ">")
OUTCOME_COLOURS = {
    "accurate": "#2ca02c", "inaccurate": "#f2c12e", "stable": "#9ecae1", "drifting": "#ff7f0e",
    "diverged": "#d62728", "cancelled": "#bdbdbd", "failed": "#525252",
}
# No date or creator in the SVG: the same data gives the same file.
SVG_METADATA = {"Date": None, "Creator": None}


def _marker(method: str | None, seen: dict) -> str:
    if method in METHOD_MARKERS:
        return METHOD_MARKERS[method]
    if method not in seen:
        seen[method] = EXTRA_MARKERS[len(seen) % len(EXTRA_MARKERS)]
    return seen[method]


def _log_axes(ax, x_plain: bool = False) -> None:
    """Log-log axes; x labelled at decades only (minor labels crowd it); x_plain writes 0.04, not 4e-2."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.xaxis.set_minor_formatter(NullFormatter())
    if x_plain:
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.grid(True, which="both", alpha=0.3)


def _no_data(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=10, color="0.4", wrap=True)
    ax.set_xticks([])
    ax.set_yticks([])


def speed_accuracy(rows: list[dict], title: str = "") -> Figure:
    """MAE_a and MAE_p (%) against wall time (s) and particle-steps, log axes, with each Pareto front.

    One marker per run: shape by method, colour by dx.
    """
    table = mae_table(rows)
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), squeeze=False)
    dxs = sorted({t["dx"] for t in table if not math.isnan(t["dx"])})
    cmap = plt.get_cmap("viridis")
    colour = {dx: cmap(i / max(len(dxs) - 1, 1)) for i, dx in enumerate(dxs)}
    extra: dict = {}
    for r, (err_key, err_name) in enumerate((("mae_a", "MAE$_a$"), ("mae_p", "MAE$_p$"))):
        for c, (cost_key, cost_name) in enumerate((("wall_time_s", "wall time (s)"), ("particle_steps", "particle-steps"))):
            ax = axes[r][c]
            cost = [t[cost_key] for t in table]
            err = [100.0 * t[err_key] for t in table]
            ok = [i for i in range(len(table)) if cost[i] > 0 and err[i] > 0]
            if not ok:
                _no_data(ax, f"no {err_key} on record\n(a still-water case has none)")
                ax.set_title(f"{err_name} against {cost_name}")
                continue
            for i in ok:
                t = table[i]
                ax.scatter(cost[i], err[i], marker=_marker(t["method"], extra), s=60,
                           color=colour.get(t["dx"], "0.5"), edgecolor="black", linewidth=0.6, zorder=3)
            front = pareto_front(cost, err)
            if len(front) >= 1:
                fx = [cost[i] for i in front]
                fy = [err[i] for i in front]
                ax.step(fx, fy, where="post", color="crimson", linewidth=1.2, linestyle="--", zorder=2,
                        label="Pareto front")
            _log_axes(ax)
            ax.set_xlabel(cost_name)
            ax.set_ylabel(f"{err_name} (%)")
            ax.set_title(f"{err_name} against {cost_name}")
    handles = [plt.Line2D([], [], linestyle="", marker=_marker(m, extra), color="0.3", label=m)
               for m in sorted({t["method"] for t in table if t["method"]})]
    handles += [plt.Line2D([], [], linestyle="", marker="o", color=colour[dx], label=f"dx = {dx:g} m") for dx in dxs]
    handles.append(plt.Line2D([], [], color="crimson", linestyle="--", label="Pareto front"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 5), fontsize=8, frameon=False)
    fig.suptitle(title or "speed against accuracy")
    fig.tight_layout(rect=(0, 0.07, 1, 0.96))
    return fig


def _axis_values(rows: list[dict], key: str) -> list:
    vals = []
    for r in rows:
        v = r["label"][key]
        if v not in vals:
            vals.append(v)
    try:
        return sorted(vals)
    except TypeError:
        return vals


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)


def stability_map(rows: list[dict], x_key: str, y_key: str, title: str = "",
                  mae_threshold: float | None = None, drift_threshold_m: float | None = None) -> Figure:
    """The grid coloured by outcome; diverged cells carry their time of divergence."""
    kw = {}
    if mae_threshold is not None:
        kw["mae_threshold"] = mae_threshold
    if drift_threshold_m is not None:
        kw["drift_threshold_m"] = drift_threshold_m
    xs, ys = _axis_values(rows, x_key), _axis_values(rows, y_key)
    fig, ax = plt.subplots(figsize=(max(5.0, 1.3 * len(xs) + 2.5), max(3.5, 0.9 * len(ys) + 2.2)))
    seen = []
    for r in rows:
        i, j = xs.index(r["label"][x_key]), ys.index(r["label"][y_key])
        oc = outcome(r, **kw)
        if oc not in seen:
            seen.append(oc)
        ax.add_patch(plt.Rectangle((i - 0.5, j - 0.5), 1, 1, facecolor=OUTCOME_COLOURS[oc], edgecolor="white", lw=2))
        lines = [oc]
        t_div = divergence_time(r)
        if not math.isnan(t_div):
            lines.append(f"t = {t_div:.3g} s")
        else:
            err = 100.0 * worst_mae(r.get("summary"))
            if not math.isnan(err):
                lines.append(f"MAE {err:.2g} %")
        ax.text(i, j, "\n".join(lines), ha="center", va="center", fontsize=8,
                color="white" if oc in ("diverged", "failed") else "black")
    ax.set_xlim(-0.5, len(xs) - 0.5)
    ax.set_ylim(-0.5, len(ys) - 0.5)
    ax.set_xticks(range(len(xs)), [_fmt(v) for v in xs])
    ax.set_yticks(range(len(ys)), [_fmt(v) for v in ys])
    ax.set_xlabel(x_key)
    ax.set_ylabel(y_key)
    ax.set_aspect("auto")
    handles = [Patch(facecolor=OUTCOME_COLOURS[o], label=f"{o}: {OUTCOME_HELP[o]}") for o in OUTCOMES if o in seen]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.18), fontsize=7, frameon=False, ncol=1)
    ax.set_title(title or "stability map")
    fig.tight_layout()
    return fig


def mae_vs_dx(rows: list[dict], title: str = "") -> Figure:
    """MAE_a and MAE_p (%) against dx (m), log-log, per method, with the fitted order."""
    table = mae_table(rows)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    methods = sorted({t["method"] or "" for t in table})
    extra: dict = {}
    plotted = False
    for n, m in enumerate(methods):
        colour = f"C{n % 10}"
        pts = sorted((t["dx"], t["mae_a"], t["mae_p"]) for t in table if (t["method"] or "") == m)
        dx = np.array([p[0] for p in pts])
        for k, (name, style) in enumerate((("MAE$_a$", "-"), ("MAE$_p$", ":"))):
            err = np.array([100.0 * p[1 + k] for p in pts])
            ok = (dx > 0) & (err > 0)
            if not ok.any():
                continue
            fit = fit_power_law(dx[ok], err[ok])
            order = f", p = {fit['p']:.2f}" if fit else ""
            ax.plot(dx[ok], err[ok], linestyle=style, marker=_marker(m or None, extra), color=colour,
                    markerfacecolor=colour if k == 0 else "white", label=f"{name} {m}{order}".strip())
            plotted = True
    if not plotted:
        _no_data(ax, "no MAE on record\n(a still-water case has none)")
    else:
        _log_axes(ax, x_plain=True)
        ax.set_xticks(sorted({t["dx"] for t in table if t["dx"] > 0}))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.invert_xaxis()
        ax.legend(fontsize=8)
        ax.set_xlabel("dx0 (m), finer to the right")
        ax.set_ylabel("error (%)")
    ax.set_title(title or "MAE against resolution")
    fig.tight_layout()
    return fig


def svg_bytes(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="svg", metadata=SVG_METADATA)
    return buf.getvalue()


def png_bytes(fig: Figure, dpi: int = 110) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def save_figure(fig: Figure, base: str | Path, write=None) -> dict[str, bytes]:
    """Write base.png and base.svg (with `write(path, bytes)`, default a plain write); returns the bytes by suffix."""
    base = Path(base)
    data = {"png": png_bytes(fig), "svg": svg_bytes(fig)}
    for suffix, content in data.items():
        path = base.with_suffix(f".{suffix}")
        if write is None:
            path.write_bytes(content)
        else:
            write(path, content)
    plt.close(fig)
    return data
