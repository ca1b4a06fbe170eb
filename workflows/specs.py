"""Reading case specs from files or built-in names, and `--set KEY=VALUE` overrides (YAML values)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml

from engine.case import CaseSpec, resolve_case
from engine.cases import BUILTIN, builtin_case


class SpecError(ValueError):
    """A case that cannot be read or validated; the message is one line naming the field."""


def parse_sets(items: list[str] | None) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise SpecError(f"--set {item!r}: expected KEY=VALUE, e.g. resolution.dx=0.01")
        key, raw = item.split("=", 1)
        key = key.strip()
        try:
            out[key] = yaml.safe_load(raw) if raw.strip() else None
        except yaml.YAMLError as e:
            raise SpecError(f"--set {key}: value is not valid YAML ({str(e).splitlines()[0]})") from None
    return out


def read_mapping_file(path: Path, what: str, expected: str) -> dict:
    """A YAML or JSON file (by suffix) holding a mapping; SpecError with one line otherwise."""
    try:
        text = path.read_text(encoding="utf-8")
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (UnicodeDecodeError, json.JSONDecodeError, yaml.YAMLError) as e:
        raise SpecError(f"{what} file {path}: cannot be parsed ({str(e).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise SpecError(f"{what} file {path}: must hold a mapping {expected}")
    return data


def load_case_data(case: str) -> dict:
    """A built-in name, or a YAML/JSON file."""
    if case in BUILTIN:
        return builtin_case(case)
    path = Path(case)
    if not path.is_file():
        raise SpecError(f"case '{case}': neither a built-in case ({', '.join(sorted(BUILTIN))}) nor a file")
    return read_mapping_file(path, "case", "of case fields")


def resolve(case: str | dict | CaseSpec, overrides: dict[str, Any] | None = None) -> CaseSpec:
    data = load_case_data(case) if isinstance(case, str) else case
    try:
        return resolve_case(data, overrides)
    except ValueError as e:
        raise SpecError(str(e)) from None


def to_yaml(spec: CaseSpec) -> str:
    return yaml.safe_dump(spec.model_dump(mode="json"), sort_keys=False)
