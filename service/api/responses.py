"""JSON responses that render whatever a client sent: `SafeJSONResponse` and `clean_text`;
`FiniteJSONResponse` for answers built without their response model.

An error answer echoes the client's keys and values (`loc`, `msg`). JSON parsed from
`"\\ud800"` holds a lone surrogate, which UTF-8 cannot encode; rendering it raised
UnicodeEncodeError and turned a 422 into a 500. Every string of an answer goes
through `clean_text` when the plain rendering fails.
"""

from __future__ import annotations

import json
import math
from typing import Any

from fastapi.responses import JSONResponse


def clean_text(s: str) -> str:
    """s with every code point UTF-8 cannot encode (lone surrogates) written as its `\\udXXX` escape."""
    try:
        s.encode("utf-8")
        return s
    except UnicodeEncodeError:
        return s.encode("utf-8", "backslashreplace").decode("utf-8")


def clean(value: Any) -> Any:
    """value with clean_text applied to every string in it, dict keys included."""
    if isinstance(value, str):
        return clean_text(value)
    if isinstance(value, dict):
        return {clean(k) if isinstance(k, str) else k: clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    return value


class SafeJSONResponse(JSONResponse):
    """JSONResponse that never fails on text UTF-8 cannot encode, and never writes NaN."""

    def render(self, content: Any) -> bytes:
        try:
            text = json.dumps(content, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
            return text.encode("utf-8")
        except UnicodeEncodeError:
            return json.dumps(clean(content), ensure_ascii=False, allow_nan=False,
                              separators=(",", ":")).encode("utf-8")


def finite(value: Any) -> Any:
    """value with every NaN and +-Infinity in it as None, as a response model writes them in JSON."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    return value


class FiniteJSONResponse(SafeJSONResponse):
    """SafeJSONResponse for content that did not go through a response model: a non-finite float is written
    as null, as the model would, instead of failing (the content is walked only when one is there)."""

    def render(self, content: Any) -> bytes:
        try:
            return super().render(content)
        except ValueError:  # allow_nan=False refused a NaN or an infinity
            return super().render(finite(content))
