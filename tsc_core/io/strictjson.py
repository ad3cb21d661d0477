"""Strict JSON out: no ``NaN``, ``Infinity`` or ``-Infinity`` ever reaches a file or a line.

Python's ``json.dumps`` writes non-finite floats as the tokens ``NaN`` / ``Infinity``, which no
strict JSON parser reads. Every JSON file and line tscbench writes goes through
:func:`dumps_strict`: a document with only finite numbers is written exactly as ``json.dumps``
writes it (same bytes); a non-finite number becomes ``null``, with what it was and the reason
alongside (one convention for every output):

- a mapping's value ``{"x": inf}`` becomes
  ``{"x": null, "x_nonfinite": "inf", "x_note": "+inf: ..."}``;
- a list element ``{"xs": [1, nan]}`` becomes
  ``{"xs": [1, null], "xs_nonfinite": {"1": "nan"}, "xs_note": {"nan": "nan: ..."}}``
  (list index -> what it was, and what each kind means); nested lists give dotted indices (``"2.0"``);
- where there is no enclosing mapping (a bare number or list at the top), just ``null``.

The note is the caller's where it gives one (``notes``: key -> {"inf" | "-inf" | "nan": text},
e.g. what an infinite robustness means), else :data:`NOTES`; a note the document already has
(``KEY_note``) is kept. Readers turn ``null`` + ``KEY_nonfinite`` back into the number
(:func:`number`).

Standard library only (the lowest layer).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

__all__ = ["CHART_NOTES", "NOTES", "dumps_strict", "loads_strict", "number", "sanitize", "unstring"]

NOTES = {
    "inf": "+inf: the value is plus infinity, which JSON cannot write: null here, the sign in KEY_nonfinite",
    "-inf": "-inf: the value is minus infinity, which JSON cannot write: null here, the sign in KEY_nonfinite",
    "nan": "nan: the value is not a number (an undefined result such as 0/0 or inf - inf): null here",
}
"""The default reason written as ``KEY_note`` beside a non-finite value, by what it was."""

_WORDS = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}

CHART_NOTES = {
    "robustness": {"inf": "+inf: the chart holds at every robustness threshold: no margin of this episode bounds it",
                   "-inf": "-inf: the chart fails at every robustness threshold: no margin could make it hold (e.g. a"
                           " duration bound fails, or the episode ends first)"},
    "margin": {"inf": "+inf: the atom holds by an unbounded margin (e.g. a region test far from every boundary)",
               "-inf": "-inf: the atom fails by an unbounded margin"},
}
"""The reasons written beside a non-finite chart robustness or atom margin (``KEY_note``, next to
``null`` and ``KEY_nonfinite``), by key: ``tscbench check --json``, report.json and falsify's
explanation.json share them."""


def unstring(obj: Any) -> Any:
    """``obj`` with the ``"inf"`` / ``"-inf"`` / ``"nan"`` strings that the monitors' and the
    explanations' ``as_dict`` write for ``robustness`` and ``margin`` (the keys of
    :data:`CHART_NOTES`) as floats, for :func:`dumps_strict` to write as ``null`` with the reason."""
    if isinstance(obj, Mapping):
        return {k: (_WORDS[v] if k in CHART_NOTES and isinstance(v, str) and v in _WORDS else unstring(v))
                for k, v in obj.items()}
    if isinstance(obj, list):
        return [unstring(v) for v in obj]
    return obj


def _word(x: float) -> str:
    return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")


def _bad(x: Any) -> bool:
    return isinstance(x, float) and not math.isfinite(x)


def _note(key: str, word: str, notes: Mapping[str, Mapping[str, str]] | None) -> str:
    own = (notes or {}).get(key) or {}
    return own.get(word) or NOTES[word]


def _list(xs: list | tuple, marks: dict[str, str], prefix: str, notes: Any) -> list:
    out = []
    for i, v in enumerate(xs):
        if _bad(v):
            marks[f"{prefix}{i}"] = _word(v)
            out.append(None)
        elif isinstance(v, (list, tuple)):
            out.append(_list(v, marks, f"{prefix}{i}.", notes))
        else:
            out.append(sanitize(v, notes))
    return out


def sanitize(obj: Any, notes: Mapping[str, Mapping[str, str]] | None = None) -> Any:
    """``obj`` with every non-finite float replaced as the module docstring says (a copy where
    needed); ``notes``: key -> {"inf" | "-inf" | "nan": reason}, in place of :data:`NOTES` there."""
    if _bad(obj):
        return None
    if isinstance(obj, dict):
        out: dict = {}
        for k, v in obj.items():
            if _bad(v):
                out[k] = None
                out[f"{k}_nonfinite"] = _word(v)
                if f"{k}_note" not in obj:
                    out[f"{k}_note"] = _note(str(k), _word(v), notes)
            elif isinstance(v, (list, tuple)):
                marks: dict[str, str] = {}
                out[k] = _list(v, marks, "", notes)
                if marks:
                    out[f"{k}_nonfinite"] = marks
                    if f"{k}_note" not in obj:
                        out[f"{k}_note"] = {w: _note(str(k), w, notes) for w in dict.fromkeys(marks.values())}
            else:
                out[k] = sanitize(v, notes)
        return out
    if isinstance(obj, (list, tuple)):
        return _list(obj, {}, "", notes)
    return obj


def number(d: Mapping, key: str) -> Any:
    """``d[key]``, or the non-finite number that ``null`` + ``KEY_nonfinite`` stand for (the
    reader's side of :func:`sanitize`); None when the key is missing or null without a mark."""
    v = d.get(key)
    word = d.get(f"{key}_nonfinite") if v is None else None
    return _WORDS[word] if isinstance(word, str) and word in _WORDS else v


def dumps_strict(obj: Any, notes: Mapping[str, Mapping[str, str]] | None = None, **kw: Any) -> str:
    """``json.dumps(obj, **kw)`` with no non-finite number in the text (see the module docstring)."""
    kw.pop("allow_nan", None)
    try:
        return json.dumps(obj, allow_nan=False, **kw)
    except ValueError:
        return json.dumps(sanitize(obj, notes), allow_nan=False, **kw)


def _refuse(token: str) -> Any:
    raise ValueError(f"not strict JSON: {token}")


def loads_strict(text: str | bytes) -> Any:
    """``json.loads`` that refuses ``NaN``, ``Infinity`` and ``-Infinity`` (ValueError)."""
    return json.loads(text, parse_constant=_refuse)
