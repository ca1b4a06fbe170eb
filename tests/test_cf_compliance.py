"""gauges.nc and campaign.nc pass the IOOS compliance checker's CF-1.8 suite with no error (no failed
high-priority check)."""

from __future__ import annotations

import json

import pytest

from workflows.campaigns import load_campaign, write_outputs
from workflows.runner import run_case
from workflows.specs import resolve


def cf_errors(path, tmp_path) -> list[tuple[str, list]]:
    """The failed high-priority CF-1.8 checks of a file: (check, messages)."""
    from compliance_checker.runner import CheckSuite, ComplianceChecker

    CheckSuite.load_all_available_checkers()
    report = tmp_path / f"{path.stem}-cf.json"
    ComplianceChecker.run_checker(str(path), ["cf:1.8"], 0, "normal", output_filename=str(report),
                                  output_format="json")
    checks = json.loads(report.read_text())["cf:1.8"]["high_priorities"]
    assert checks, "the checker ran no high-priority check"
    return [(c["name"], c["msgs"]) for c in checks if c["value"][0] < c["value"][1]]


@pytest.fixture(scope="module")
def coarse_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    summary = run_case(resolve("paper-stokes", {"resolution.dx": 0.05, "duration": 0.3}), out)
    return out, summary


def test_gauges_file_is_cf_compliant(coarse_run, tmp_path):
    out, _ = coarse_run
    assert cf_errors(out / "gauges.nc", tmp_path) == []


def test_campaign_file_is_cf_compliant(coarse_run, tmp_path):
    out, summary = coarse_run
    campaign = load_campaign({"name": "cf", "kind": "resolution", "case": "paper-stokes", "dx": [0.05],
                              "set": {"duration": 0.3}})
    from workflows.campaigns import expand
    (label, spec), = expand(campaign)
    rows = [{"label": label, "key": "k", "spec": spec, "dx": 0.05, "method": spec.boundary, "status": "completed",
             "reason": None, "summary": summary, "computed": True}]
    res = write_outputs(campaign, rows, tmp_path / "campaign")
    assert cf_errors(tmp_path / "campaign" / "campaign.nc", tmp_path) == []
    assert res.dataset.attrs["history"]
