"""The reference pages under docs/reference/ say what the code does.

Given the committed pages, when the reference is regenerated from the code (the case spec) or the
code is read (the CLI's parser, the guard's reason codes), then the pages agree with it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from engine.case import CaseSpec
from engine.diagnostics.guard import REASONS
from service.cli import build_parser
from workflows import docs_reference

REFERENCE = Path(__file__).resolve().parents[1] / "docs" / "reference"


def test_case_spec_page_is_current():
    committed = (REFERENCE / "case-spec.md").read_text(encoding="utf-8")
    assert committed == docs_reference.case_spec_markdown(), (
        "docs/reference/case-spec.md is stale: run python -m workflows.docs_reference")


def test_case_spec_page_goes_stale_when_a_description_changes(monkeypatch, tmp_path):
    page = tmp_path / "case-spec.md"
    assert docs_reference.main(["--out", str(page)]) == 0
    assert docs_reference.main(["--check", "--out", str(page)]) == 0
    info = CaseSpec.model_fields["duration"]
    monkeypatch.setattr(info, "description", "Simulated time in fortnights.")
    assert "Simulated time in fortnights." in docs_reference.case_spec_markdown()
    assert docs_reference.main(["--check", "--out", str(page)]) == 1


def test_case_spec_page_lists_every_field_with_a_description():
    text = docs_reference.case_spec_markdown()

    def walk(model, prefix):
        for name, info in model.model_fields.items():
            key = f"{prefix}{name}"
            assert info.description, f"{key} has no description"
            assert f"| `{key}` |" in text, f"{key} is missing from the page"
            inner = info.annotation
            for arg in getattr(inner, "__args__", ()) or ():
                if isinstance(arg, type) and hasattr(arg, "model_fields"):
                    walk(arg, f"{key}[]." if getattr(inner, "__origin__", None) is list else f"{key}.")
            if isinstance(inner, type) and hasattr(inner, "model_fields"):
                walk(inner, f"{key}.")

    walk(CaseSpec, "")


def _subcommands():
    parser = build_parser()
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return action.choices


@pytest.mark.parametrize("name", sorted(_subcommands()))
def test_cli_page_documents_every_subcommand_and_flag(name):
    text = (REFERENCE / "cli.md").read_text(encoding="utf-8")
    assert f"## wavetank {name}" in text, f"docs/reference/cli.md has no section for wavetank {name}"
    section = text.split(f"## wavetank {name}", 1)[1].split("\n## ", 1)[0]
    for action in _subcommands()[name]._actions:
        for flag in action.option_strings:
            if flag in ("-h", "--help"):
                continue
            assert f"`{flag}" in section, f"wavetank {name} {flag} is not documented"
        if not action.option_strings and action.dest != "help":
            assert f"{action.metavar or action.dest}".upper() in section.upper(), (
                f"wavetank {name}'s argument {action.dest} is not documented")


def test_exit_codes_page_lists_every_reason_code():
    text = (REFERENCE / "exit-codes.md").read_text(encoding="utf-8")
    for code in REASONS:
        assert f"`{code}`" in text, f"reason code {code} is not documented"
