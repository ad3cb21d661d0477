"""Read a bench report from Python: typed records of its episodes, charts, events and faults.

    from agents.report_api import load

    rep = load("tscbench-report")            # the folder or its report.json
    print(rep.summary.compliance, rep.summary.ci95)
    for ep in rep.violated():
        rule = ep.charts["zipper_rule"]
        print(ep.episode, ep.cell_params, rule.when, rule.why)
    df = rep.to_pandas("charts")             # one row per (episode, chart); needs pandas

:func:`load` accepts schema ``tscbench-report/1``, ``/2``, ``/3`` and ``/4`` (version 1 has no explanations and
no sweep cells: those fields are None; before version 4 ``Episode.returns`` is empty). Every record keeps its JSON dict as ``raw`` for anything
not lifted into a field. ``to_pandas`` imports pandas only when called (it is not a dependency
of tscbench) and raises an ImportError that says so when it is missing. Standard library only.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

__all__ = ["ChartResult", "Episode", "Event", "Fault", "Report", "ReportError", "Returns", "Summary", "load"]

SCHEMAS = ("tscbench-report/1", "tscbench-report/2", "tscbench-report/3", "tscbench-report/4")


class ReportError(ValueError):
    """A file that is not a readable tscbench report (names the file and what is wrong)."""


def _f(x: Any) -> float | None:
    """JSON number or "inf"/"-inf"/"nan" string -> float; None stays None."""
    if x is None:
        return None
    if isinstance(x, str):
        return {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}.get(x, math.nan)
    return float(x)


@dataclass(frozen=True)
class ChartResult:
    """One chart's verdict in one episode."""

    episode: int
    chart: str
    rule: bool
    verdict: str  # satisfied | violated | vacuous
    robustness: float
    first_violation: float | None  # [s] violated for good from here on
    when: float | None  # [s] first violation, or the last sample when still pending at the end
    failed_nodes: list[str]
    why: str | None  # the explanation's one line (schema 2), else the monitor's cause
    cause: str | None
    raw: dict = field(repr=False, default_factory=dict)


@dataclass(frozen=True)
class Event:
    episode: int
    t: float  # [s]
    kind: str  # collision | offroad | blocked_area | ...
    entities: list[str]
    x: float | None
    y: float | None
    raw: dict = field(repr=False, default_factory=dict)


@dataclass(frozen=True)
class Fault:
    episode: int
    t: float | None  # [s]
    kind: str
    message: str
    raw: dict = field(repr=False, default_factory=dict)


@dataclass(frozen=True)
class Episode:
    episode: int
    seed: int
    outcome: str  # compliant | violated | faulted (| invalid in later schemas)
    compliant: bool
    terminated_reason: str
    duration: float  # [s]
    cell: int | None  # sweep cell (schema 2), else None
    cell_params: dict | None
    charts: dict[str, ChartResult]
    events: list[Event]
    faults: list[Fault]
    min_gaps: dict[str, float]
    raw: dict = field(repr=False, default_factory=dict)
    # schema 4: role -> Returns (the episode's sums of the core's reward terms); empty before
    returns: dict[str, Returns] = field(default_factory=dict)


@dataclass(frozen=True)
class Returns:
    """One role's return in one episode and its reward terms' sums (schema 4, ``episodes[i].returns``)."""

    episode: int
    role: str
    total: float
    terms: dict[str, float]


@dataclass(frozen=True)
class Summary:
    episodes: int
    compliant: int
    compliance: float | None  # rate k/n
    ci95: tuple[float, float]  # Wilson interval
    exit_status: int
    cells: list[dict]  # sweep: one row per cell (params, episodes, compliant, rate, ci95)
    raw: dict = field(repr=False, default_factory=dict)


@dataclass(frozen=True)
class Report:
    path: Path
    schema: str
    created: str
    meta: dict
    summary: Summary
    episodes: list[Episode]

    def violated(self) -> list[Episode]:
        return [e for e in self.episodes if e.outcome == "violated"]

    def charts(self) -> list[ChartResult]:
        return [c for e in self.episodes for c in e.charts.values()]

    def events(self) -> list[Event]:
        return [v for e in self.episodes for v in e.events]

    def faults(self) -> list[Fault]:
        return [f for e in self.episodes for f in e.faults]

    def returns(self, role: str | None = None) -> list[Returns]:
        """Every episode's returns (schema 4), of ``role`` only when given."""
        return [r for e in self.episodes for k, r in e.returns.items() if role is None or k == role]

    def rows(self, table: str = "episodes") -> list[dict]:
        """Flat rows (no ``raw``) of ``episodes`` | ``charts`` | ``events`` | ``faults`` | ``cells`` |
        ``returns`` (one row per episode and role: ``episode``, ``role``, ``return``, ``term.<name>``...)."""
        if table == "cells":
            return [dict(r) for r in self.summary.cells]
        if table == "returns":
            return [{"episode": r.episode, "role": r.role, "return": r.total,
                     **{f"term.{k}": v for k, v in r.terms.items()}} for r in self.returns()]
        items: Sequence[Any] = {"episodes": self.episodes, "charts": self.charts(), "events": self.events(),
                                "faults": self.faults()}.get(table)  # type: ignore[assignment]
        if items is None:
            raise ValueError(f"unknown table {table!r}: episodes, charts, events, faults, cells or returns")
        out = []
        for it in items:
            row = {}
            for f in fields(it):
                if f.name in ("raw", "charts", "events", "faults", "returns"):
                    continue
                row[f.name] = getattr(it, f.name)
            if table == "episodes":
                for c, r in it.charts.items():
                    row[f"{c}.verdict"] = r.verdict
                row["n_events"], row["n_faults"] = len(it.events), len(it.faults)
            out.append(row)
        return out

    def to_pandas(self, table: str = "episodes"):
        """The table as a pandas DataFrame (pandas must be installed; tscbench does not require it)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Report.to_pandas needs pandas (pip install pandas); Report.rows() gives the same "
                              "rows as dicts") from None
        return pd.DataFrame(self.rows(table))


def _chart(ep: int, name: str, d: Mapping) -> ChartResult:
    ex = d.get("explanation") or {}
    va = d.get("violation_at") or {}
    tv = _f(d.get("first_violation"))
    when = tv if tv is not None else (_f(va.get("t")) if d.get("verdict") == "violated" else None)
    why = ex.get("summary") if ex.get("kind") else None
    return ChartResult(ep, name, bool(d.get("rule")), str(d.get("verdict")), _f(d.get("robustness")), tv, when,
                       list(d.get("failed_nodes") or []), why or d.get("cause"), d.get("cause"), dict(d))


def _episode(d: Mapping) -> Episode:
    ep = int(d["episode"])
    return Episode(
        ep, int(d["seed"]), str(d["outcome"]), bool(d["compliant"]), str(d.get("terminated_reason", "")),
        float(d.get("duration", 0.0)), d.get("cell"), d.get("cell_params"),
        {c: _chart(ep, c, r) for c, r in d["charts"].items()},
        [Event(ep, float(v["t"]), str(v.get("kind")), list(v.get("entities", [])), _f(v.get("x")), _f(v.get("y")),
               dict(v)) for v in d.get("events", [])],
        [Fault(ep, _f(f.get("t")), str(f.get("kind")), str(f.get("message", "")), dict(f)) for f in d.get("faults", [])],
        {k: _f(v) for k, v in d.get("min_gaps", {}).items()},
        dict(d),
        {r: Returns(ep, r, _f(v["return"]), {k: _f(x) for k, x in v["terms"].items()})
         for r, v in (d.get("returns") or {}).items()},
    )


def load(path: str | os.PathLike[str]) -> Report:
    """Read ``report.json`` (or the folder that holds it) into a :class:`Report`."""
    p = Path(path)
    if p.is_dir():
        p = p / "report.json"
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ReportError(f"{p}: cannot read the report: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ReportError(f"{p}: not a JSON report: {exc}") from None
    if not isinstance(doc, dict) or doc.get("schema") not in SCHEMAS:
        got = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise ReportError(f"{p}: schema {got!r} is not one this reader knows ({', '.join(SCHEMAS)})")
    try:
        s = doc["summary"]
        comp = s["compliance"]
        summary = Summary(int(s["episodes"]), int(s["compliant"]), _f(comp.get("rate")),
                          (float(comp["ci95"][0]), float(comp["ci95"][1])), int(s["exit_status"]),
                          list(s.get("cells", [])), dict(s))
        episodes = [_episode(e) for e in doc["episodes"]]
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise ReportError(f"{p}: malformed report ({type(exc).__name__}: {exc})") from None
    return Report(p, str(doc["schema"]), str(doc.get("created", "")), dict(doc.get("meta", {})), summary, episodes)
