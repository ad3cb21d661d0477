"""Strict JSON out: no ``NaN``, ``Infinity`` or ``-Infinity`` ever reaches a file or a line.

Python's ``json.dumps`` writes non-finite floats as the tokens ``NaN`` / ``Infinity``, which no
strict JSON parser reads. Every JSON file and line tscbench writes goes through
:func:`dumps_strict`: a document with only finite numbers is written exactly as ``json.dumps``
writes it (same bytes); a non-finite number becomes ``null``, with the reason alongside:

- a mapping's value ``{"x": inf}`` becomes ``{"x": null, "x_nonfinite": "inf"}``;
- a list element ``{"xs": [1, nan]}`` becomes ``{"xs": [1, null], "xs_nonfinite": {"1": "nan"}}``
  (list index -> what it was); nested lists give dotted indices (``"2.0"``);
- where there is no enclosing mapping (a bare number or list at the top), just ``null``.

Standard library only (the lowest layer).
"""

from __future__ import annotations

import json
import math
from typing import Any

__all__ = ["dumps_strict", "loads_strict", "sanitize"]


def _word(x: float) -> str:
    return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")


def _bad(x: Any) -> bool:
    return isinstance(x, float) and not math.isfinite(x)


def _list(xs: list | tuple, notes: dict[str, str], prefix: str) -> list:
    out = []
    for i, v in enumerate(xs):
        if _bad(v):
            notes[f"{prefix}{i}"] = _word(v)
            out.append(None)
        elif isinstance(v, (list, tuple)):
            out.append(_list(v, notes, f"{prefix}{i}."))
        else:
            out.append(sanitize(v))
    return out


def sanitize(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced as the module docstring says (a copy where needed)."""
    if _bad(obj):
        return None
    if isinstance(obj, dict):
        out: dict = {}
        for k, v in obj.items():
            if _bad(v):
                out[k] = None
                out[f"{k}_nonfinite"] = _word(v)
            elif isinstance(v, (list, tuple)):
                notes: dict[str, str] = {}
                out[k] = _list(v, notes, "")
                if notes:
                    out[f"{k}_nonfinite"] = notes
            else:
                out[k] = sanitize(v)
        return out
    if isinstance(obj, (list, tuple)):
        return _list(obj, {}, "")
    return obj


def dumps_strict(obj: Any, **kw: Any) -> str:
    """``json.dumps(obj, **kw)`` with no non-finite number in the text (see the module docstring)."""
    kw.pop("allow_nan", None)
    try:
        return json.dumps(obj, allow_nan=False, **kw)
    except ValueError:
        return json.dumps(sanitize(obj), allow_nan=False, **kw)


def _refuse(token: str) -> Any:
    raise ValueError(f"not strict JSON: {token}")


def loads_strict(text: str | bytes) -> Any:
    """``json.loads`` that refuses ``NaN``, ``Infinity`` and ``-Infinity`` (ValueError)."""
    return json.loads(text, parse_constant=_refuse)
