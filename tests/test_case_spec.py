"""The case spec says what runs: scene defaults resolved as the case is read, experimental options warned.

Given a built-in case or a case file, when it is validated, then the numerics fields that pick by scene
hold the scene's value (and an explicit value is kept), a case given with those values explicitly is the
same case (same store key), options under numerics.experimental at another value than their default are
warned by name, and a case file in the older flat form is read into the new places.
"""

from __future__ import annotations

import json

import pytest
import yaml
from fastapi.testclient import TestClient

from engine.case import (BEACH_WALLS, METHOD_WALLS, CaseSpec, case_warnings, experimental_warnings, resolve_case,
                         scene_defaults)
from engine.cases import builtin_case, builtin_spec
from service.cli import main as cli_main
from workflows.runner import run_case
from workflows.store import Store

RESOLVED = tuple(scene_defaults("beach", "open_relaxation"))
TINY = {"resolution.dx": 0.05, "duration": 0.02, "gauges": [], "probes": []}


@pytest.mark.parametrize("case,expected", [
    ("paper-stokes", {**METHOD_WALLS, "refill_balance": True, "return_current": False,
                      "lost_particles_fraction": 0.0}),
    ("paper-beach", {**BEACH_WALLS, "refill_balance": False, "return_current": True,
                     "lost_particles_fraction": 0.001}),
    ("still-water", {**METHOD_WALLS, "refill_balance": False, "return_current": False,
                     "lost_particles_fraction": 0.0}),
])
def test_a_built_spec_holds_the_scene_defaults(case, expected):
    assert set(expected) == set(RESOLVED)
    assert all(builtin_case(case).get("numerics", {}).get(k) is None for k in RESOLVED)  # the case gives none
    num = builtin_spec(case).numerics
    assert {k: getattr(num, k) for k in RESOLVED} == expected


def test_the_open_zones_decide_the_balance_and_the_return_current():
    assert scene_defaults("wave_tank", "relaxation_only")["refill_balance"] is False  # no open zone
    assert scene_defaults("wave_tank", "open_only")["refill_balance"] is True
    assert scene_defaults("beach", "open_only")["return_current"] is True


def test_an_explicit_value_is_kept():
    beach = builtin_spec("paper-beach", {"numerics.wall_slip": "free_slip", "numerics.ghost_dry_taper": 0.0,
                                         "numerics.return_current": False})
    assert (beach.numerics.wall_slip, beach.numerics.ghost_dry_taper, beach.numerics.return_current) == (
        "free_slip", 0.0, False)
    assert beach.numerics.no_penetration is True  # the others still resolve by scene
    stokes = builtin_spec("paper-stokes", {"numerics.ghost_dry_taper": 0.3, "numerics.refill_balance": False})
    assert (stokes.numerics.ghost_dry_taper, stokes.numerics.refill_balance) == (0.3, False)


@pytest.mark.parametrize("case", ["paper-stokes", "paper-beach", "still-water"])
def test_nulls_and_the_explicit_defaults_are_the_same_case(case):
    given_null = builtin_spec(case)
    explicit = {f"numerics.{k}": getattr(given_null.numerics, k) for k in RESOLVED}
    given_explicit = builtin_spec(case, explicit)
    assert given_explicit == given_null
    assert Store.key(given_explicit) == Store.key(given_null)
    assert Store.key(builtin_spec(case, {"numerics.wall_slip": "no_slip" if case != "paper-beach" else "free_slip"})) \
        != Store.key(given_null)
    # the resolved spec read back from its dump is itself
    assert resolve_case(given_null.model_dump(mode="json")) == given_null


@pytest.mark.parametrize("case", ["paper-stokes", "paper-beach", "still-water"])
def test_a_run_writes_the_resolved_values_into_case_yaml(case, tmp_path):
    spec = builtin_spec(case, {**TINY, "resolution.dx": 0.04 if case == "paper-beach" else 0.05})
    summary = run_case(spec, tmp_path)
    assert summary["status"] == "completed", summary["reason"]
    written = yaml.safe_load((tmp_path / "case.yaml").read_text())["numerics"]
    assert all(written[k] is not None for k in RESOLVED), written
    assert {k: written[k] for k in RESOLVED} == {k: getattr(spec.numerics, k) for k in RESOLVED}
    ran = summary["boundary"]
    assert (ran["wall_slip"], ran["ghost_continuity"], ran["ghost_dry_taper"]) == (
        written["wall_slip"], written["ghost_continuity"], written["ghost_dry_taper"])


def test_an_experimental_value_is_warned_by_name(tmp_path):
    assert experimental_warnings(builtin_spec("paper-stokes")) == []
    spec = builtin_spec("paper-stokes", {"numerics.experimental.open_creation": "clone",
                                         "numerics.experimental.ghost_tension": False})
    warned = experimental_warnings(spec)
    assert len(warned) == 2 and all(w in case_warnings(spec) for w in warned)
    assert warned[0].startswith('numerics.experimental.open_creation: "clone" is an experimental setting')
    assert warned[1].startswith("numerics.experimental.ghost_tension: false is an experimental setting")
    summary = run_case(builtin_spec("paper-stokes", {**TINY, "numerics.experimental.open_creation": "clone"}),
                       tmp_path)
    assert any(w.startswith("numerics.experimental.open_creation") for w in summary["warnings"])


def test_the_cli_warns_an_experimental_value_and_refuses_a_retired_key(tmp_path, capsys):
    assert cli_main(["run", "still-water", "--set", "resolution.dx=0.05", "--set", "duration=0.02",
                     "--set", "numerics.experimental.ghost_tension=false", "--out", str(tmp_path / "r")]) == 0
    assert "wavetank: warning: numerics.experimental.ghost_tension: false" in capsys.readouterr().err
    assert cli_main(["run", "still-water", "--set", "numerics.lost_particles_allowed=3",
                     "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    assert "numerics.lost_particles_allowed" in err and "numerics.lost_particles_fraction" in err
    assert not (tmp_path / "bad").exists()


@pytest.fixture(scope="module")
def offline(tmp_path_factory):
    """The service with its job runner off: submissions are validated and stay queued."""
    from service.core.config import Settings
    from service.main import create_app

    s = Settings(data_dir=tmp_path_factory.mktemp("offline"), max_queued_per_client=1000)
    with TestClient(create_app(s, start_runner=False), raise_server_exceptions=False,
                    base_url="http://127.0.0.1") as c:
        yield c


def test_the_api_returns_the_warning_and_names_the_field_of_a_bad_one(offline):
    r = offline.post("/api/runs", json={"case": "paper-stokes", "set": {
        "resolution.dx": 0.04, "numerics.experimental.level_control_periods": 3}})
    assert r.status_code == 202, r.text
    assert any(w.startswith("numerics.experimental.level_control_periods: 3") for w in r.json()["warnings"])
    assert offline.get(r.json()["url"]).json()["spec"]["numerics"]["refill_balance"] is True  # resolved
    r = offline.post("/api/runs", json={"case": "paper-stokes", "set": {
        "numerics.open_pressure": "orlanski", "numerics.experimental.open_pressure": "theory"}})
    assert r.status_code == 422, r.text
    item = r.json()["detail"][0]
    assert item["loc"][:2] == ["body", "numerics"] and "numerics.experimental.open_pressure" in item["msg"]
    # the spec's JSON schema offers the supported values alone, the others under experimental
    schema = CaseSpec.model_json_schema()["$defs"]
    assert set(schema["NumericsSpec"]["properties"]["open_pressure"]["enum"]) == {"theory_inflow", "orlanski"}
    assert "open_creation" not in schema["NumericsSpec"]["properties"]
    assert schema["ExperimentalSpec"]["properties"]["open_creation"]["description"]


# the numerics of a case.yaml written before numerics.experimental, at the defaults of the time
OLD_NUMERICS = {"kernel": "gaussian", "delta": 0.1, "alpha": 0.001, "cfl": 0.2, "sound_speed_factor": 10.0,
                "dt": None, "open_pressure": "theory_inflow", "open_creation": "refill", "refill_balance": None,
                "no_penetration": None, "lost_particles_allowed": None, "density_excursion_acoustic": 10.0,
                "return_current": None, "relaxation_steps_per_period": 300.0,
                "relaxation_outflow_steps_per_period": None, "level_control_periods": None, "wall_slip": None,
                "ghost_tension": True, "ghost_continuity": None, "ghost_dry_taper": None}


def test_an_older_case_file_is_read_into_the_new_places():
    old = {**builtin_case("paper-stokes"), "numerics": dict(OLD_NUMERICS)}
    assert Store.key(CaseSpec.model_validate(old)) == Store.key(builtin_spec("paper-stokes"))
    old["numerics"].update({"open_creation": "clone", "open_pressure": "extrapolate", "level_control_periods": 3.0})
    read = CaseSpec.model_validate(old)
    assert read == builtin_spec("paper-stokes", {"numerics.experimental.open_creation": "clone",
                                                 "numerics.experimental.open_pressure": "extrapolate",
                                                 "numerics.experimental.level_control_periods": 3.0})
    assert read.numerics.open_pressure == "theory_inflow" and read.numerics.open_pressure_rule == "extrapolate"
    assert len(experimental_warnings(read)) == 3


@pytest.mark.parametrize("numerics,message", [
    ({"lost_particles_allowed": 5}, "numerics.lost_particles_allowed: replaced by numerics.lost_particles_fraction"),
    ({"ghost_tension": False, "experimental": {"ghost_tension": True}},
     "numerics.ghost_tension: given twice, here and as numerics.experimental.ghost_tension"),
    ({"open_pressure": "orlanski", "experimental": {"open_pressure": "theory"}},
     "numerics.experimental.open_pressure: replaces numerics.open_pressure, which is orlanski"),
    ({"experimental": {"open_creaton": "clone"}}, "did you mean 'open_creation'"),
])
def test_a_case_that_cannot_be_read_says_where_the_field_is(numerics, message):
    with pytest.raises(ValueError, match="^.*" + message.replace("(", r"\(").replace(")", r"\)")):
        resolve_case({**builtin_case("paper-stokes"), "numerics": numerics})


def test_a_checkpoint_of_the_older_form_still_fits_its_case():
    from engine.checkpoint import check_compatible, state_dict
    from engine.simulation import Simulation

    spec = builtin_spec("still-water", {"resolution.dx": 0.05, "duration": 0.1})
    state = state_dict(Simulation(spec))
    case = json.loads(str(state["case"]))
    case["numerics"] = dict(OLD_NUMERICS)
    check_compatible(Simulation(spec), {**state, "case": json.dumps(case)})


def test_a_campaign_warns_each_run_that_sets_an_experimental_option(capsys):
    from service.cli_campaigns import _warn_runs
    from workflows.campaigns import expand, load_campaign

    campaign = load_campaign({"name": "creation", "kind": "stability", "case": "paper-stokes",
                              "set": {"resolution.dx": 0.04, "duration": 12.0},
                              "grid": {"numerics.experimental.open_creation": ["refill", "clone"],
                                       "numerics.cfl": [0.2]}})
    _warn_runs(expand(campaign))
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln]
    assert len(err) == 1 and "numerics.experimental.open_creation=clone" in err[0], err
    assert 'numerics.experimental.open_creation: "clone" is an experimental setting' in err[0]
