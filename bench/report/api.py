"""Read a bench report from Python: typed records of its episodes, charts, events and faults.

    from bench.report.api import load

    rep = load("tscbench-report")            # the folder or its report.json
    print(rep.summary.compliance, rep.summary.ci95)
    for ep in rep.violated():
        rule = ep.charts["zipper_rule"]
        print(ep.episode, ep.cell_params, rule.when, rule.why)
    df = rep.to_pandas("charts")             # one row per (episode, chart); needs pandas

:func:`load` accepts schema ``tscbench-report/1`` to ``/5`` (version 1 has no explanations and
no sweep cells: those fields are None; before version 4 ``Episode.returns`` is empty; version 5
writes a non-finite number as ``null`` + ``KEY_nonfinite`` + ``KEY_note``, the earlier ones as the
strings ``"inf"``, ``"-inf"``, ``"nan"``: either is read back as the float). Every record keeps its JSON dict as ``raw`` for anything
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

SCHEMAS = ("tscbench-report/1", "tscbench-report/2", "tscbench-report/3", "tscbench-report/4", "tscbench-report/5")
_MARKS = ("_nonfinite", "_note")  # the strict writer's keys beside a null that stands for inf / -inf / nan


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


MAX_NESTING = 64
"""The deepest nesting of lists and objects a report may have (the reports tscbench writes have about 8)."""


class _Bad(Exception):
    """A field that is not what the schema says: (where, what)."""

    def __init__(self, where: str, what: str) -> None:
        super().__init__(where, what)
        self.where, self.what = where, what


def _type_name(x: Any) -> str:
    return "null" if x is None else {dict: "an object", list: "a list", str: "a string", bool: "a boolean",
                                     int: "a number", float: "a number"}.get(type(x), type(x).__name__)


def _get(d: Mapping, key: str, where: str, kind: type | tuple, default: Any = ..., none: bool = False) -> Any:
    """``d[key]`` of the JSON type(s) ``kind`` (None allowed with ``none``); ``default`` when missing."""
    if key not in d:
        if default is ...:
            raise _Bad(f"{where}.{key}", "is missing")
        return default
    v = d[key]
    if v is None and none:
        return None
    kinds = kind if isinstance(kind, tuple) else (kind,)
    ok = isinstance(v, kinds) and not (isinstance(v, bool) and bool not in kinds)
    if not ok:
        want = " or ".join(dict.fromkeys(_type_name(k()) for k in kinds))
        raise _Bad(f"{where}.{key}", f"must be {want}{' or null' if none else ''}, got {_type_name(v)}")
    return v


def _values(d: Mapping) -> list[str]:
    """The keys of ``d`` but the strict writer's marks (``KEY_nonfinite``, ``KEY_note`` beside ``KEY``)."""
    return [k for k in d if not any(k.endswith(m) and k[: -len(m)] in d for m in _MARKS)]


def _num(d: Mapping, key: str, where: str, default: Any = ..., none: bool = True) -> float | None:
    """A number (``null`` + ``KEY_nonfinite`` for inf / -inf / nan, or the strings older reports
    use), None where allowed."""
    if isinstance(d, Mapping) and key in d and d[key] is None and f"{key}_nonfinite" in d:
        word = d[f"{key}_nonfinite"]
        if word not in ("inf", "-inf", "nan"):
            raise _Bad(f"{where}.{key}_nonfinite", f"must be 'inf', '-inf' or 'nan', got {str(word)[:40]!r}")
        return _f(word)
    v = _get(d, key, where, (int, float, str), default, none=none)
    if isinstance(v, str):
        if v not in ("inf", "-inf", "nan"):
            raise _Bad(f"{where}.{key}", f"must be a number, got the string {v[:40]!r}")
        return _f(v)
    return None if v is None else float(v)


def _int(d: Mapping, key: str, where: str, default: Any = ...) -> int:
    return int(_get(d, key, where, int, default))


def _chart(ep: int, name: str, d: Any, where: str) -> ChartResult:
    if not isinstance(d, dict):
        raise _Bad(where, f"must be an object, got {_type_name(d)}")
    ex = _get(d, "explanation", where, dict, {}, none=True) or {}
    va = _get(d, "violation_at", where, dict, {}, none=True) or {}
    tv = _num(d, "first_violation", where, None)
    verdict = _get(d, "verdict", where, str)
    when = tv if tv is not None else (_num(va, "t", f"{where}.violation_at", None) if verdict == "violated" else None)
    why = _get(ex, "summary", f"{where}.explanation", str, None, none=True) if ex.get("kind") else None
    nodes = _get(d, "failed_nodes", where, list, [], none=True) or []
    if not all(isinstance(n, str) for n in nodes):
        raise _Bad(f"{where}.failed_nodes", "must be a list of node names")
    cause = _get(d, "cause", where, str, None, none=True)
    return ChartResult(ep, name, bool(_get(d, "rule", where, bool, False)), verdict,
                       _num(d, "robustness", where, None), tv, when, list(nodes), why or cause, cause, dict(d))


def _items(d: Mapping, key: str, where: str) -> list[tuple[str, dict]]:
    """The records of a list of objects, each with its place."""
    out = []
    for j, v in enumerate(_get(d, key, where, list, [])):
        if not isinstance(v, dict):
            raise _Bad(f"{where}.{key}[{j}]", f"must be an object, got {_type_name(v)}")
        out.append((f"{where}.{key}[{j}]", v))
    return out


def _episode(d: Any, where: str) -> Episode:
    if not isinstance(d, dict):
        raise _Bad(where, f"must be an object, got {_type_name(d)}")
    ep = _int(d, "episode", where)
    charts = {}
    for c, r in _get(d, "charts", where, dict).items():
        charts[c] = _chart(ep, c, r, f"{where}.charts.{c}")
    events = []
    for w, v in _items(d, "events", where):
        ents = _get(v, "entities", w, list, [])
        events.append(Event(ep, _num(v, "t", w, none=False), str(_get(v, "kind", w, str, "")), list(ents),
                            _num(v, "x", w, None), _num(v, "y", w, None), dict(v)))
    faults = [Fault(ep, _num(f, "t", w, None), str(_get(f, "kind", w, str, "")), str(_get(f, "message", w, str, "")),
                    dict(f)) for w, f in _items(d, "faults", where)]
    gaps = {k: _num(g, k, f"{where}.min_gaps") for g in [_get(d, "min_gaps", where, dict, {})] for k in _values(g)}
    returns = {}
    for r, v in (_get(d, "returns", where, dict, {}, none=True) or {}).items():
        w = f"{where}.returns.{r}"
        if not isinstance(v, dict):
            raise _Bad(w, f"must be an object, got {_type_name(v)}")
        terms = _get(v, "terms", w, dict)
        returns[r] = Returns(ep, r, _num(v, "return", w, none=False),
                             {k: _num(terms, k, f"{w}.terms", none=False) for k in _values(terms)})
    cell = _get(d, "cell", where, int, None, none=True)
    cell_params = _get(d, "cell_params", where, dict, None, none=True)
    return Episode(
        ep, _int(d, "seed", where), _get(d, "outcome", where, str), _get(d, "compliant", where, bool),
        str(_get(d, "terminated_reason", where, str, "")), _num(d, "duration", where, 0.0, none=False),
        cell, cell_params, charts, events, faults, gaps, dict(d), returns,
    )


def _read_regular(p: Path) -> str:
    """The text of ``p`` if it is a regular file (a FIFO, a device or a folder is refused, not waited on)."""
    import stat

    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise ReportError(f"{p}: cannot read the report: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ReportError(f"{p}: not a regular file (a FIFO, a device or a socket is not read)")
        chunks = []
        while True:
            b = os.read(fd, 1 << 20)
            if not b:
                break
            chunks.append(b)
    except OSError as exc:
        raise ReportError(f"{p}: cannot read the report: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    try:
        return b"".join(chunks).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ReportError(f"{p}: not a JSON report: not UTF-8 text ({exc.reason} at byte {exc.start})") from None


def _check_nesting(p: Path, text: str) -> None:
    import re

    depth = 0
    for m in re.finditer(r'"(?:[^"\\]|\\.)*"|[\[\]{}]', text):
        tok = m.group()
        if tok in "[{":
            depth += 1
            if depth > MAX_NESTING:
                line = text.count("\n", 0, m.start()) + 1
                raise ReportError(f"{p}: not a report: nested more than {MAX_NESTING} levels deep (line {line})")
        elif tok in "]}":
            depth -= 1


def _refuse_constant(token: str) -> Any:
    raise ValueError(f"{token} is not JSON (a report has only finite numbers)")


def load(path: str | os.PathLike[str]) -> Report:
    """Read ``report.json`` (or the folder that holds it) into a :class:`Report`.

    Every fault is a :class:`ReportError` naming the file and the field (``episodes[3].charts.x.verdict:
    must be a string, got a number``); only a regular file is read; nesting is bounded
    (:data:`MAX_NESTING`)."""
    p = Path(path)
    if p.is_dir():
        p = p / "report.json"
    text = _read_regular(p)
    _check_nesting(p, text)
    try:
        doc = json.loads(text, parse_constant=_refuse_constant)
    except (json.JSONDecodeError, ValueError, RecursionError) as exc:
        raise ReportError(f"{p}: not a JSON report: {exc}") from None
    if not isinstance(doc, dict) or doc.get("schema") not in SCHEMAS:
        got = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise ReportError(f"{p}: schema {str(got)[:60]!r} is not one this reader knows ({', '.join(SCHEMAS)})")
    try:
        s = _get(doc, "summary", "report", dict)
        comp = _get(s, "compliance", "summary", dict)
        ci = _get(comp, "ci95", "summary.compliance", list)
        if len(ci) != 2:
            raise _Bad("summary.compliance.ci95", f"must be two numbers, got {len(ci)}")
        lo, hi = (_num({"v": x}, "v", f"summary.compliance.ci95[{i}]", none=False) for i, x in enumerate(ci))
        cells = [c for _, c in _items(s, "cells", "summary")]
        summary = Summary(_int(s, "episodes", "summary"), _int(s, "compliant", "summary"),
                          _num(comp, "rate", "summary.compliance", None), (lo, hi), _int(s, "exit_status", "summary"),
                          cells, dict(s))
        episodes = [_episode(e, f"episodes[{i}]") for i, e in enumerate(_get(doc, "episodes", "report", list))]
        meta = _get(doc, "meta", "report", dict, {})
        created = _get(doc, "created", "report", str, "")
    except _Bad as exc:
        where = exc.where.removeprefix("report.")
        raise ReportError(f"{p}: malformed report: {where}: {exc.what}") from None
    return Report(p, str(doc["schema"]), created, dict(meta), summary, episodes)
