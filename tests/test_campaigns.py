"""Campaigns: spec and expansion, a tiny study and a stability map on the embedded cluster,
GCI per gauge and the planner on synthetic summaries, the CLI contract."""

from __future__ import annotations

import json
import math
import re

import pytest
import xarray as xr
from pydantic import ValidationError

from service.cli import main as cli_main
from validation import convergence
from workflows.campaigns import (
    CampaignSpec,
    campaign_dataset,
    collect_rows,
    dimensions,
    expand,
    load_campaign,
    run_campaign,
    study_campaign,
    write_outputs,
)
from workflows.planner import DEFAULT_RATE, nice_floor, plan
from workflows.specs import SpecError, resolve
from workflows.store import Store, canonical_json

TINY_DX = [0.05, 0.045, 0.04]
TINY_SET = {"duration": 0.05}
EXTERNAL_URL = re.compile(r"https?://")


@pytest.fixture(scope="module")
def client():
    from workflows.cluster import close_client, get_client

    c = get_client(n_workers=2)
    yield c
    close_client(c)


# ------------------------------------------------------------ spec, expand

def test_campaign_spec_is_strict_and_frozen():
    c = load_campaign({"name": "s", "kind": "resolution", "case": "still-water"})
    assert c.dx_values() == [0.04, 0.02, 0.01]
    with pytest.raises(ValidationError):
        c.name = "other"
    with pytest.raises(SpecError, match="extra|unknown|Extra"):
        load_campaign({"name": "s", "kind": "resolution", "case": "still-water", "dxx": [0.1]})
    with pytest.raises(SpecError, match="exactly two"):
        load_campaign({"kind": "stability", "case": "still-water", "grid": {"numerics.cfl": [0.1]}})
    with pytest.raises(SpecError, match="grid"):
        load_campaign({"kind": "stability", "case": "still-water"})
    with pytest.raises(SpecError, match="distinct"):
        load_campaign({"kind": "resolution", "case": "still-water", "dx": [0.05, 0.05]})
    with pytest.raises(SpecError, match="methods"):
        load_campaign({"kind": "methods", "case": "still-water", "methods": ["piston"]})


def test_stability_campaign_expands_to_the_grid():
    c = load_campaign({"name": "g", "kind": "stability", "case": "still-water", "set": {"duration": 0.1},
                       "grid": {"numerics.cfl": [0.1, 0.2, 0.4], "numerics.delta": [0.0, 0.1]}})
    runs = expand(c)
    assert len(runs) == 6
    labels = [label for label, _ in runs]
    assert labels[0] == {"numerics.cfl": 0.1, "numerics.delta": 0.0}
    assert {(lb["numerics.cfl"], lb["numerics.delta"]) for lb in labels} == {
        (a, b) for a in (0.1, 0.2, 0.4) for b in (0.0, 0.1)}
    for label, spec in runs:
        assert spec.numerics.cfl == label["numerics.cfl"] and spec.numerics.delta == label["numerics.delta"]
        assert spec.duration == 0.1
    assert [k for k, _ in dimensions(c)] == ["numerics.cfl", "numerics.delta"]


def test_methods_and_resolution_expansion():
    m = load_campaign({"kind": "methods", "case": "still-water", "dx": [0.05]})
    assert [(lb, s.boundary, s.resolution.dx) for lb, s in expand(m)] == [
        ({"method": b}, b, 0.05) for b in ("open_relaxation", "relaxation_only", "open_only")]
    r = study_campaign("still-water", TINY_DX, TINY_SET)
    assert [s.resolution.dx for _, s in expand(r)] == TINY_DX
    with pytest.raises(SpecError, match=r"run dx=0.5: resolution.dx"):
        expand(study_campaign("still-water", [0.05, 0.5]))


# ------------------------------------------------------------- embedded runs

def test_resolution_study_on_the_embedded_cluster(tmp_path, client):
    store_root, out = tmp_path / "store", tmp_path / "out"
    campaign = study_campaign("still-water", TINY_DX, TINY_SET)
    seen = []
    result = run_campaign(campaign, store_root, client=client, progress=seen.append, out_dir=out)
    assert result.n_computed == 3 and result.n_failed == 0, [(r["label"], r["status"], r["reason"]) for r in result.rows]
    assert seen[-1]["done"] == seen[-1]["total"] == 3
    store = Store(store_root)
    assert len(store.keys()) == 3
    with xr.open_dataset(out / "campaign.nc") as ds:
        assert ds.sizes["dx"] == 3
        assert sorted(ds["dx"].values.tolist()) == sorted(TINY_DX)
        assert ds["dx"].attrs["units"] == "m"
        assert list(ds["status"].values) == ["completed"] * 3
        assert "wall_time_s" in ds and "particles" in ds and "mae_a" in ds
        assert all(math.isnan(v) for v in ds["mae_a"].values)  # still water: no MAE, carried as NaN
    html = (out / "report.html").read_text()
    assert "<img" in html and "data:image/svg+xml;base64," in html
    assert not EXTERNAL_URL.search(html), "the report must not reference anything on the network"
    report = json.loads((out / "report.json").read_text())
    assert len(report["runs"]) == 3 and "gci" in report["analysis"]
    for name in ("speed_accuracy", "mae_vs_dx"):
        assert (out / f"{name}.png").stat().st_size > 0 and (out / f"{name}.svg").stat().st_size > 0
    mtimes = {k: store.summary_path(k).stat().st_mtime_ns for k in store.keys()}
    again = run_campaign(campaign, store_root, client=client, out_dir=tmp_path / "again")
    assert again.n_computed == 0
    assert {k: store.summary_path(k).stat().st_mtime_ns for k in store.keys()} == mtimes
    # The CLI on the same store: everything from the store, no cluster needed.
    assert cli_main(["study", "still-water", "--dx", *map(str, TINY_DX), "--set", "duration=0.05",
                     "--store", str(store_root), "--out", str(tmp_path / "cli")]) == 0
    assert (tmp_path / "cli" / "campaign.nc").is_file()


def test_stability_map_shows_a_diverging_point(tmp_path, client):
    campaign = load_campaign({
        "name": "cfl-map", "kind": "stability", "case": "still-water",
        "set": {"resolution.dx": 0.05, "duration": 0.15},
        "grid": {"numerics.cfl": [0.2, 2.0], "numerics.delta": [0.1]}})
    result = run_campaign(campaign, tmp_path / "store", client=client, out_dir=tmp_path / "out")
    ds = result.dataset
    assert dict(ds.sizes) == {"numerics_cfl": 2, "numerics_delta": 1}
    assert ds["numerics_cfl"].attrs["dotted_key"] == "numerics.cfl"
    assert ds["status"].sel(numerics_cfl=2.0).item() == "diverged"
    assert ds["outcome"].sel(numerics_cfl=2.0).item() == "diverged"
    assert ds["status"].sel(numerics_cfl=0.2).item() == "completed"
    assert 0 < ds["t_end"].sel(numerics_cfl=2.0).item() < 0.15
    assert (tmp_path / "out" / "stability_map.png").is_file() and (tmp_path / "out" / "stability_map.svg").is_file()
    runs = {r["label"]["numerics.cfl"]: r for r in result.report["runs"]}
    assert runs[2.0]["outcome"] == "diverged" and "density" in runs[2.0]["reason"]
    svg = (tmp_path / "out" / "stability_map.svg").read_text()
    assert "diverged" in svg  # the cell is labelled, with its time of divergence


# -------------------------------------------------- failures, synthetic rows

class _FailedFuture:
    status = "error"

    def exception(self):
        return ModuleNotFoundError("No module named 'engine.boundary'")


def test_a_failed_task_marks_its_row_and_the_campaign_completes(tmp_path):
    from workflows.campaigns import _finish, _row

    campaign = study_campaign("still-water", TINY_DX, TINY_SET)
    store = Store(tmp_path / "store")
    rows = [_row(label, spec, store.key(spec)) for label, spec in expand(campaign)]
    _finish(_FailedFuture(), rows[0]["key"], [rows[0]], store)
    for r in rows[1:]:
        r.update(status="completed", summary={"status": "completed", "wall_time_s": 1.0, "particles": 400,
                                              "steps": 100, "mae_a": None})
    assert rows[0]["status"] == "failed" and "engine.boundary" in rows[0]["reason"]
    result = write_outputs(campaign, rows, tmp_path / "out", store)
    with xr.open_dataset(tmp_path / "out" / "campaign.nc") as ds:
        assert ds["status"].values.tolist() == ["failed", "completed", "completed"]
        assert "engine.boundary" in ds["reason"].values[0]
        assert math.isnan(ds["wall_time_s"].values[0])
    assert result.n_failed == 1
    assert collect_rows(campaign, store, {rows[0]["key"]: "boom"})[0]["reason"] == "boom"


def _synthetic_rows(gauge_fn, dxs=(0.04, 0.02, 0.01)):
    rows = []
    for dx in dxs:
        gauges = {name: {"wave_height_m": fn(dx)} for name, fn in gauge_fn.items()}
        rows.append({"dx": dx, "status": "completed", "label": {"dx": dx},
                     "summary": {"status": "completed", "gauges": gauges, "mae_a": 0.3 * dx, "mae_p": 0.1 * dx}})
    return rows


def test_gci_per_gauge_on_synthetic_summaries():
    rows = _synthetic_rows({"G1": lambda dx: 0.1 - 2.0 * dx ** 2, "G2": lambda dx: 0.09 + 0.5 * dx})
    res = convergence.gci_per_gauge(rows)
    g1, g2 = res["gauges"]["G1"], res["gauges"]["G2"]
    assert g1["order"] == pytest.approx(2.0, rel=1e-9)
    assert g1["f_extrapolated"] == pytest.approx(0.1, rel=1e-9)
    f1, f2 = 0.1 - 2e-4, 0.1 - 8e-4
    assert g1["gci_fine"] == pytest.approx(1.25 * abs((f2 - f1) / f1) / 3.0, rel=1e-9)
    assert g2["order"] == pytest.approx(1.0, rel=1e-9)
    assert g2["f_extrapolated"] == pytest.approx(0.09, rel=1e-9)
    assert g1["dx"] == [0.01, 0.02, 0.04]
    # A run without a value at a gauge: carried as NaN, so too few resolutions there.
    rows[0]["summary"]["gauges"]["G2"]["wave_height_m"] = None
    assert convergence.gci_per_gauge(rows)["gauges"]["G2"]["order"] is None
    assert "three" in convergence.gci_per_gauge(rows)["gauges"]["G2"]["note"]
    # Four resolutions: the three finest are used; a failed run does not count.
    rows4 = _synthetic_rows({"G1": lambda dx: 0.1 - 2.0 * dx ** 2}, dxs=(0.08, 0.04, 0.02, 0.01))
    rows4.append({"dx": 0.005, "status": "failed", "summary": None, "label": {"dx": 0.005}})
    res4 = convergence.gci_per_gauge(rows4)["gauges"]["G1"]
    assert res4["dx"] == [0.01, 0.02, 0.04] and "three finest" in res4["note"]
    assert convergence.gci_per_gauge([{"dx": 0.1, "status": "completed", "summary": {}}])["gauges"] == {}


def test_campaign_nc_carries_the_gci_per_gauge(tmp_path):
    rows = _synthetic_rows({"G1": lambda dx: 0.1 - 2.0 * dx ** 2, "G2": lambda dx: 0.09 + 0.5 * dx})
    campaign = study_campaign("paper-stokes", [0.04, 0.02, 0.01])
    for r, (_, spec) in zip(rows, expand(campaign)):
        r.update(spec=spec, key="k", method=spec.boundary, reason=None)
    write_outputs(campaign, rows, tmp_path)
    with xr.open_dataset(tmp_path / "campaign.nc") as ds:
        assert ds["gci_order"].sel(gauge="G1") == pytest.approx(2.0, rel=1e-9)
        assert ds["gci_order"].sel(gauge="G2") == pytest.approx(1.0, rel=1e-9)
        assert ds["gci_extrapolated_wave_height"].sel(gauge="G1") == pytest.approx(0.1, rel=1e-9)
        assert ds["gci_fine"].attrs["units"] == "1" and float(ds["gci_fine"].sel(gauge="G1")) > 0


def test_outcome_classes_and_pareto_front():
    def row(status="completed", **s):
        return {"status": status, "summary": {"status": status, **s}}

    assert convergence.outcome(row(mae_a=0.01, mae_p=0.02)) == "accurate"
    assert convergence.outcome(row(mae_a=0.01, mae_p=0.2)) == "inaccurate"
    assert convergence.outcome(row(mae_a=None)) == "stable"
    assert convergence.outcome(row(mae_a=0.01, water_level_drift_m=0.05)) == "drifting"
    assert convergence.outcome(row("diverged", t_end=0.3)) == "diverged"
    assert convergence.outcome({"status": "failed", "summary": None}) == "failed"
    assert convergence.pareto_front([1, 2, 3, 4], [0.5, 0.6, 0.2, float("nan")]) == [0, 2]


def test_campaign_dataset_with_gauge_metrics():
    campaign = study_campaign("still-water", [0.04, 0.02, 0.01])
    rows = _synthetic_rows({"G1": lambda dx: 0.1 - dx, "G2": lambda dx: 0.1})
    for r in rows:
        r["key"], r["reason"] = "k", None
        r["summary"]["timings_s"] = {"forces": 1.0}
    ds = campaign_dataset(campaign, rows)
    assert ds["gauge_wave_height_m"].dims == ("dx", "gauge")
    assert ds["gauge_wave_height_m"].sel(dx=0.02, gauge="G1").item() == pytest.approx(0.08)
    assert ds["timings_s_forces"].values.tolist() == [1.0, 1.0, 1.0]


# ------------------------------------------------------------------ planner

def _store_synthetic(store: Store, case: str, dx: float, error: float, status="completed", rate=2.0e5,
                     **overrides):
    spec = resolve(case, {"resolution.dx": dx, **overrides})
    summary = {"status": status, "mae_a": error, "mae_p": 0.5 * error, "particles": 1000, "steps": 500,
               "wall_time_s": 2.5, "particle_steps_per_s": rate}
    store.ingest(store.key(spec), {"spec.json": canonical_json(spec).encode(),
                                   "summary.json": json.dumps(summary).encode()})
    return spec


def test_planner_fits_error_against_dx(tmp_path):
    store = Store(tmp_path)
    c, p = 4.0, 1.5
    for dx in (0.025, 0.0125, 0.00625):
        _store_synthetic(store, "paper-stokes", dx, c * dx ** p)
    _store_synthetic(store, "paper-stokes", 0.02, 0.5, **{"wave.height": 0.08})  # another case: ignored
    spec = resolve("paper-stokes", {"resolution.dx": 0.01, "duration": 5.0})
    target = 0.01
    res = plan(spec, target, store)
    assert res["basis"] == "fit"
    assert res["fit"]["p"] == pytest.approx(p, rel=1e-6) and res["fit"]["n"] == 3
    assert len(res["records"]) == 3
    expected = nice_floor((target / c) ** (1 / p))
    assert res["recommended_dx"] == pytest.approx(expected)
    assert res["predicted_error"] <= target
    est = res["estimate"]
    assert est["valid"] and est["particles"] > 0 and est["steps"] > 0
    factor = res["rate"]["particle_factor"]  # synthetic runs stepped 1000 particles
    assert est["particles_stepped"] == pytest.approx(est["particles"] * factor, abs=1)
    assert est["wall_time_s"] == pytest.approx(est["particles"] * factor * est["steps"] / 2.0e5)
    assert res["rate"]["particle_steps_per_s"] == 2.0e5
    assert len(res["estimates_vs_record"]) == 3
    json.dumps(res, allow_nan=False)


def test_planner_from_records_and_from_nothing(tmp_path):
    store = Store(tmp_path)
    spec = resolve("paper-stokes", {"resolution.dx": 0.01})
    empty = plan(spec, 0.02, store)
    assert empty["basis"] == "none" and empty["recommended_dx"] is None
    assert "nothing on record" in empty["note"]
    assert [e["dx"] for e in empty["estimates"]] == [0.04, 0.02, 0.01]
    assert empty["rate"]["particle_steps_per_s"] == DEFAULT_RATE
    _store_synthetic(store, "paper-stokes", 0.02, 0.015)
    _store_synthetic(store, "paper-stokes", 0.0125, 0.008)
    two = plan(spec, 0.02, store)
    assert two["basis"] == "record" and two["recommended_dx"] == 0.02 and two["fit"] is None
    none_met = plan(spec, 0.001, store)
    assert none_met["recommended_dx"] is None and "finest" in none_met["note"]
    with pytest.raises(ValueError):
        plan(spec, -1.0, store)


def test_planner_predicts_a_new_wave_from_the_dimensionless_fit(tmp_path):
    """Synthetic wave runs whose error is exactly 0.5 (H/dx0)^-1.5 e^(0.1 kd) (H/L)^0.4: the fit recovers
    the law, and a wave not on record gets the dx0 the law gives for the target."""
    from workflows.planner import dimensionless_fit, wave_numbers

    def law(spec):
        r, kd, steep = wave_numbers(spec)
        return 0.5 * r ** -1.5 * math.exp(0.1 * kd) * steep ** 0.4

    store = Store(tmp_path)
    for depth, height, period in ((0.5, 0.1, 1.2), (0.45, 0.06, 1.6), (0.55, 0.08, 0.9)):
        for dx in (0.02, 0.0125, 0.01):
            over = {"water_depth": depth, "wave.height": height, "wave.period": period, "probes": []}
            spec = resolve("paper-stokes", {"resolution.dx": dx, **over})
            _store_synthetic(store, "paper-stokes", dx, law(spec), **over)
    fit = dimensionless_fit(store)
    assert fit["n"] == 9 and fit["rms_log_error"] < 1e-9
    assert fit["coefficients"][1:] == pytest.approx([-1.5, 0.1, 0.4], abs=1e-6)
    new = resolve("paper-stokes", {"water_depth": 0.47, "wave.height": 0.07, "wave.period": 1.3, "probes": []})
    res = plan(new, 0.02, store)
    assert res["basis"] == "dimensionless" and "wave runs" in res["note"]
    ratio = (0.02 / (0.5 * math.exp(0.1 * wave_numbers(new)[1]) * wave_numbers(new)[2] ** 0.4)) ** (1 / -1.5)
    assert res["recommended_dx"] == pytest.approx(nice_floor(0.07 / ratio))
    assert res["predicted_error"] <= 0.02
    assert dimensionless_fit(Store(tmp_path / "empty")) is None


# ---------------------------------------------------------------- the CLI

def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys):
    cases = [
        ["study", "no-such-case", "--dx", "0.05"],
        ["study", "still-water", "--dx", "0.5"],
        ["campaign", str(tmp_path / "missing.yaml")],
        ["plan", "still-water", "--target-mae", "2"],
    ]
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nkind: stability\ncase: still-water\ngrid: {numerics.cfl: [0.1]}\n")
    cases.append(["campaign", str(bad)])
    for argv in cases:
        capsys.readouterr()
        assert cli_main(argv + ["--store", str(tmp_path / "s")] if argv[0] != "campaign" else argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.startswith("wavetank:") and len(err.splitlines()) == 1, (argv, err)


def test_cli_plan_prints_costs(tmp_path, capsys):
    assert cli_main(["plan", "still-water", "--target-mae", "0.02", "--store", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["basis"] == "none" and len(out["estimates"]) == 3
