"""The helpers the report's text and page share: numbers, cut causes, the first violation of an
episode, its explanation line, HTML escaping and verdict badges.

Each works on an episode as ``report.json`` stores it (a dict: :func:`bench.report.episode.episode_to_json`).
:mod:`bench.report.text` (the terminal), :mod:`bench.report.page` and :mod:`bench.report.html` (the
page) import them from here. Standard library only.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping
from typing import Any

__all__ = ["badge", "esc", "first_event_violation", "first_violation", "fnum", "short", "why_line"]


def fnum(x: Any, fmt: str = "{:.2f}") -> str:
    """A number as text: None "-", infinities "∞" / "-∞" (floats, or the strings of schemas 1-4)."""
    if isinstance(x, str):
        return {"inf": "∞", "-inf": "-∞"}.get(x, x)
    if isinstance(x, float) and math.isinf(x):
        return "∞" if x > 0 else "-∞"
    return "-" if x is None else fmt.format(x)


def short(cause: str, limit: int = 160) -> str:
    return cause if len(cause) <= limit else cause[: limit - 1] + "…"


def first_violation(e: Mapping) -> tuple[float, str, list[str]] | None:
    """(time, chart, failed nodes) of the earliest decided rule-chart violation: violated for good,
    or (schema 2) still pending when the trace ended, at its last sample."""
    best = None
    for c in e["rule_charts"]:
        r = e["charts"][c]
        tv = r["first_violation"]
        if tv is None and r["verdict"] == "violated" and r.get("violation_at"):
            tv = r["violation_at"].get("t")
        if tv is not None and (best is None or tv < best[0]):
            best = (tv, c, r["failed_nodes"])
    return best


def first_event_violation(e: Mapping) -> dict | None:
    evs = e.get("event_violations") or []
    return min(evs, key=lambda v: v["t"]) if evs else None


def why_line(e: Mapping, chart: str) -> str:
    """The explanation line of a rule chart's verdict (schema 2), else its cause."""
    r = e["charts"][chart]
    ex = r.get("explanation")
    if ex and ex.get("kind"):
        return str(ex.get("summary", ""))
    return str(r.get("cause") or "")


def esc(x: Any) -> str:
    return html.escape(str(x), quote=True)


def badge(verdict: str) -> str:
    return f'<span class="badge b-{esc(verdict)}">{esc(verdict)}</span>'
