"""Chart files: YAML or JSON, loaded with ``yaml.safe_load`` / ``json``, round-tripped losslessly.

Schema (version 1)::

    name: overtaking                   # required, a string
    description: ...                   # optional, a string
    entities: {ego: vehicle, other: vehicle}            # name -> world-model type
    regions:                                            # name -> region (see tsc_core.syntax.world)
      right_lane: {y_min: -4.0, y_max: 0.0}
      works: {x_min: 100.0, x_max: 160.0, y_min: 0.0, y_max: 4.0}
    chart: CHART                       # a basic chart, or a premise-consequence chart:
                                       #   {premise: {history: CHART, future: CHART}, consequence: CHART}

    CHART := {node: NAME, view: "TEXT"[, min_duration: SECONDS][, max_duration: SECONDS]}
           | {true: {}}
           | {seq: [CHART, ...]} | {choice: [CHART, ...]} | {concurrent: [CHART, ...]}
           | {not: CHART}

No other keys are accepted. A wrong file raises :class:`ChartFileError`, whose message names
the file, the line and column where the YAML parser can tell them, the place in the document
(``chart.seq[2].view``) and the problem.

Limits (:mod:`tsc_core.syntax.inputs`): a chart file is a regular file of at most 4 MiB
(``TSCBENCH_MAX_CHART_BYTES``), nested at most 100 levels, at most 200,000 nodes once YAML aliases
are expanded (checked before expansion), with no duplicate key (an error naming both lines); a
view is at most :data:`~tsc_core.syntax.view_syntax.MAX_VIEW_CHARS` characters and nested at most
:data:`~tsc_core.syntax.view_syntax.MAX_VIEW_DEPTH` levels; durations are at most :data:`MAX_DURATION_S`.
``1e3`` is a number (YAML 1.2 and JSON read it so; YAML 1.1 would read a string).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .charts import (
    TRUE,
    Chart,
    ChartError,
    Choice,
    Concurrent,
    Node,
    Not,
    PremiseConsequence,
    Seq,
    TrueChart,
    iter_nodes,
)
from .inputs import InputError, chart_byte_limit, load_json, load_yaml, read_bounded
from .view_syntax import ViewError
from .views import View, parse_view
from .world import ENTITY_TYPES, BulletinBoard, Region, RegionError

SCHEMA_VERSION = 1
MAX_DURATION_S = 1e6
MAX_DURATION_SAMPLES = 5_000
"""The most samples (``bound / dt``) a ``min_duration`` / ``max_duration`` may span at the sample
period it is monitored with (:meth:`ChartFile.compile`): the monitor's and the explanation's work
grows with that count (quadratically for the explanation's tables; 5,000 samples took about 6 s
here), so a longer bound is refused up front with the reason instead of running for minutes."""


def check_duration_samples(chart: Any, dt: float | None, name: str = "chart") -> None:
    """Refuse a duration bound of more than :data:`MAX_DURATION_SAMPLES` samples at ``dt``."""
    from ..semantics.automata import TooLargeError
    from .charts import iter_nodes

    if not dt or not math.isfinite(dt) or dt <= 0:
        return
    for n in iter_nodes(chart):
        for key in ("min_duration", "max_duration"):
            d = getattr(n, key, None)
            if d is not None and d / dt > MAX_DURATION_SAMPLES:
                raise TooLargeError(
                    f"node {n.name!r}: {key} {d:g} s is {d / dt:,.0f} samples at the trace's dt {dt:g} s; at most"
                    f" {MAX_DURATION_SAMPLES:,} samples are monitored (the work grows with them): shorten the bound"
                    f" or sample the trace more coarsely"
                )
"""The longest ``min_duration`` / ``max_duration`` accepted [s] (about 11.6 days)."""


class ChartFileError(ValueError):
    """Bad chart file: ``path``, ``place`` (e.g. ``chart.seq[2].view``), ``line``/``col`` (1-based)."""

    def __init__(self, path: str, place: str, message: str, line: int | None = None, col: int | None = None):
        self.path, self.place, self.message, self.line, self.col = path, place, message, line, col
        where = path
        if line is not None:
            where += f":{line}" + (f":{col}" if col is not None else "")
        super().__init__(f"{where}: {place or '<document>'}: {message}")


@dataclass(frozen=True, eq=False)
class ChartFile:
    """A loaded chart with its bulletin board; ``views`` maps node name to its parsed view."""

    name: str
    entities: Mapping[str, str]
    regions: Mapping[str, Mapping[str, Any]]
    chart: Chart
    board: BulletinBoard
    views: Mapping[str, View]
    description: str | None = None
    path: str | None = field(default=None)

    def to_dict(self) -> dict:
        out: dict[str, Any] = {"name": self.name}
        if self.description is not None:
            out["description"] = self.description
        out["entities"] = dict(self.entities)
        out["regions"] = {k: dict(v) for k, v in self.regions.items()}
        out["chart"] = chart_to_dict(self.chart)
        return out

    def dumps(self, fmt: str = "yaml") -> str:
        data = self.to_dict()
        if fmt == "json":  # strict JSON (a chart file's numbers are finite: the loader and from_chart check)
            return json.dumps(data, indent=2, allow_nan=False) + "\n"
        return yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=100)

    def dump(self, path: str | Path) -> None:
        p = Path(path)
        p.write_text(self.dumps("json" if p.suffix == ".json" else "yaml"), encoding="utf-8")

    def compile(self, dt: float | None = None):
        """Compile for monitoring with sample period ``dt`` [s] (needed for duration bounds).

        A duration bound of more than :data:`MAX_DURATION_SAMPLES` samples at ``dt`` is refused
        here (:class:`~tsc_core.semantics.automata.TooLargeError` naming the node), before any work: the
        explanation's tables grow with the bound's samples, not with the trace."""
        from ..semantics.monitor import compile_chart

        check_duration_samples(self.chart, dt, self.name)
        return compile_chart(self.chart, self.board, dt, self.name, self.views)


def chart_to_dict(c: Chart) -> dict:
    if isinstance(c, Node):
        d: dict[str, Any] = {"node": c.name, "view": c.view}
        if c.min_duration is not None:
            d["min_duration"] = c.min_duration
        if c.max_duration is not None:
            d["max_duration"] = c.max_duration
        return d
    if isinstance(c, TrueChart):
        return {"true": {}}
    if isinstance(c, Not):
        return {"not": chart_to_dict(c.part)}
    if isinstance(c, PremiseConsequence):
        return {
            "premise": {"history": chart_to_dict(c.history), "future": chart_to_dict(c.future)},
            "consequence": chart_to_dict(c.consequence),
        }
    key = {Seq: "seq", Choice: "choice", Concurrent: "concurrent"}[type(c)]
    return {key: [chart_to_dict(p) for p in c.parts]}


class _Locator:
    """Maps document places to (line, col) using the YAML node tree (safe composer)."""

    def __init__(self, root: Any) -> None:
        self.root = root

    def find(self, path: tuple) -> tuple[int | None, int | None, Any]:
        node = self.root
        for step in path:
            if node is None:
                return None, None, None
            if isinstance(node, yaml.MappingNode):
                nxt = None
                for k, v in node.value:
                    if k.value == step or (step == "true" and k.value in ("true", "True")):
                        nxt = v
                node = nxt
            elif isinstance(node, yaml.SequenceNode) and isinstance(step, int) and step < len(node.value):
                node = node.value[step]
            else:
                return None, None, None
        if node is None:
            return None, None, None
        return node.start_mark.line + 1, node.start_mark.column + 1, node


def _place(path: tuple) -> str:
    out = ""
    for step in path:
        out += f"[{step}]" if isinstance(step, int) else (f".{step}" if out else str(step))
    return out


class _Loader:
    def __init__(self, path: str, root: Any = None) -> None:
        self.path = path
        self.loc = _Locator(root) if root is not None else None

    def fail(self, path: tuple, message: str, view_col: int | None = None) -> ChartFileError:
        line = col = None
        if self.loc is not None:
            line, col, node = self.loc.find(path)
            if view_col is not None and node is not None and isinstance(node, yaml.ScalarNode):
                if node.start_mark.line == node.end_mark.line and col is not None:
                    col += view_col - 1 + (1 if node.style in ("'", '"') else 0)
                else:
                    col = None
        place = _place(path)
        if view_col is not None:
            message = f"column {view_col} of the view: {message}"
        return ChartFileError(self.path, place, message, line, col)

    def mapping(self, value: Any, path: tuple, what: str) -> Mapping:
        if not isinstance(value, Mapping):
            raise self.fail(path, f"expected {what} (a mapping), got {_kind(value)}")
        return value

    def keys(self, value: Mapping, path: tuple, allowed: set, required: set) -> None:
        for k in value:
            if k not in allowed:
                raise self.fail(path, f"unknown key {k!r} (allowed: {', '.join(sorted(allowed))})")
        for k in sorted(required):
            if k not in value:
                raise self.fail(path, f"missing key {k!r}")

    def chart(self, value: Any, path: tuple, board: BulletinBoard, views: dict, top: bool) -> Chart:
        value = self.mapping(value, path, "a chart")
        value = {("true" if k is True else k): v for k, v in value.items()}
        forms = [k for k in ("node", "true", "seq", "choice", "concurrent", "not", "premise") if k in value]
        if len(forms) != 1:
            what = "no chart key" if not forms else f"several chart keys {forms}"
            raise self.fail(
                path, f"{what}: a chart is one of node, true, seq, choice, concurrent, not, or premise/consequence"
            )
        form = forms[0]
        if form == "node":
            self.keys(value, path, {"node", "view", "min_duration", "max_duration"}, {"node", "view"})
            name, text = value["node"], value["view"]
            if not isinstance(name, str) or not name:
                raise self.fail(path + ("node",), f"a node name must be a non-empty string, got {_kind(name)}")
            if not isinstance(text, str):
                raise self.fail(path + ("view",), f"a view must be a string, got {_kind(text)}")
            durations = {}
            for key in ("min_duration", "max_duration"):
                d = value.get(key)
                if d is not None and (isinstance(d, bool) or not isinstance(d, (int, float)) or not d >= 0 or math.isinf(d)):
                    raise self.fail(path + (key,), f"{key} must be a finite number of seconds >= 0, got {d!r}")
                if d is not None and d > MAX_DURATION_S:
                    raise self.fail(path + (key,), f"{key} {d:g} s is more than the limit of {MAX_DURATION_S:g} s")
                durations[key] = None if d is None else float(d)
            try:
                view = parse_view(text, board)
            except ViewError as exc:
                raise self.fail(path + ("view",), exc.message, view_col=exc.col) from None
            if name in views and views[name].text != text:
                raise self.fail(path + ("node",), f"node {name!r} is defined twice with different views")
            views[name] = view
            try:
                return Node(name, text, durations["min_duration"], durations["max_duration"])
            except ChartError as exc:
                raise self.fail(path, str(exc)) from None
        if form == "true":
            self.keys(value, path, {"true"}, set())
            if value["true"] not in (None, {}):
                raise self.fail(path + ("true",), "true takes no arguments: write {true: {}}")
            return TRUE
        if form == "not":
            self.keys(value, path, {"not"}, set())
            return Not(self.chart(value["not"], path + ("not",), board, views, False))
        if form == "premise":
            if not top:
                raise self.fail(path, "a premise-consequence chart can only be the top-level chart")
            self.keys(value, path, {"premise", "consequence"}, {"premise", "consequence"})
            prem = self.mapping(value["premise"], path + ("premise",), "a premise {history, future}")
            self.keys(prem, path + ("premise",), {"history", "future"}, {"history", "future"})
            h = self.chart(prem["history"], path + ("premise", "history"), board, views, False)
            f = self.chart(prem["future"], path + ("premise", "future"), board, views, False)
            c = self.chart(value["consequence"], path + ("consequence",), board, views, False)
            return PremiseConsequence(h, f, c)
        self.keys(value, path, {form}, set())
        items = value[form]
        if not isinstance(items, list) or not items:
            raise self.fail(path + (form,), f"{form} needs a non-empty list of charts, got {_kind(items)}")
        parts = tuple(self.chart(p, path + (form, i), board, views, False) for i, p in enumerate(items))
        cls = {"seq": Seq, "choice": Choice, "concurrent": Concurrent}[form]
        return cls(parts)

    def document(self, data: Any) -> ChartFile:
        data = self.mapping(data, (), "a chart file")
        self.keys(data, (), {"name", "description", "entities", "regions", "chart"}, {"name", "entities", "chart"})
        name = data["name"]
        if not isinstance(name, str) or not name:
            raise self.fail(("name",), f"name must be a non-empty string, got {_kind(name)}")
        desc = data.get("description")
        if desc is not None and not isinstance(desc, str):
            raise self.fail(("description",), "description must be a string")
        ents = self.mapping(data["entities"], ("entities",), "the entities {name: type}")
        for ename, etype in ents.items():
            if not isinstance(ename, str) or not ename.isidentifier():
                raise self.fail(("entities",), f"entity name {ename!r} must be an identifier")
            if not isinstance(etype, str) or etype not in ENTITY_TYPES:
                raise self.fail(
                    ("entities", ename), f"unknown entity type {etype!r} (known: {', '.join(ENTITY_TYPES)})"
                )
        regs = self.mapping(data.get("regions") or {}, ("regions",), "the regions {name: geometry}")
        regions = {}
        for rname, spec in regs.items():
            if not isinstance(rname, str) or not rname.isidentifier():
                raise self.fail(("regions",), f"region name {rname!r} must be an identifier")
            if rname in ents:
                raise self.fail(("regions", rname), f"{rname!r} is both an entity and a region")
            if isinstance(spec, Mapping) and not all(isinstance(k, str) for k in spec):
                bad = next(k for k in spec if not isinstance(k, str))
                raise self.fail(("regions", rname), f"region keys must be names such as y_min, got {bad!r}")
            try:
                regions[rname] = Region.from_spec(rname, spec)
            except RegionError as exc:
                raise self.fail(("regions", rname), str(exc)) from None
        board = BulletinBoard(dict((k, ENTITY_TYPES[v]) for k, v in ents.items()), regions)
        views: dict[str, View] = {}
        chart = self.chart(data["chart"], ("chart",), board, views, True)
        used = {n.name for n in iter_nodes(chart)}
        assert used == set(views)
        return ChartFile(
            name, dict(ents), {k: dict(v) for k, v in regs.items()}, chart, board, views, desc, self.path
        )


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    return f"{type(value).__name__} {value!r}" if not isinstance(value, (dict, list)) else type(value).__name__


def loads(text: str, path: str = "<string>", fmt: str | None = None) -> ChartFile:
    """Parse chart-file text (YAML unless ``fmt='json'`` or the path ends in .json)."""
    is_json = fmt == "json" or (fmt is None and str(path).endswith(".json"))
    root = None
    try:
        if is_json:
            data = load_json(text)
        else:
            data, root = load_yaml(text)
    except InputError as exc:
        raise ChartFileError(path, "", exc.message, exc.line, exc.col) from None
    except RecursionError:  # the nesting check comes first, so this is a defence in depth
        raise ChartFileError(path, "", "nested too deeply") from None
    except json.JSONDecodeError as exc:
        raise ChartFileError(path, "", f"invalid JSON: {exc.msg}", exc.lineno, exc.colno) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark else None
        col = mark.column + 1 if mark else None
        problem = getattr(exc, "problem", None) or str(exc)
        raise ChartFileError(path, "", f"invalid YAML: {problem}", line, col) from None
    return _Loader(path, root).document(data)


def load(path: str | Path, max_bytes: int | None = None) -> ChartFile:
    """Load a chart file; raises :class:`ChartFileError` (also for unreadable files).

    The file must be a regular file of at most ``max_bytes`` (default
    :func:`tsc_core.syntax.inputs.chart_byte_limit`); a UTF-8 byte-order mark is allowed."""
    p = str(path)
    try:
        data = read_bounded(p, chart_byte_limit() if max_bytes is None else max_bytes)
        text = data.decode("utf-8-sig")
    except InputError as exc:
        raise ChartFileError(p, "", exc.message) from None
    except UnicodeDecodeError as exc:
        raise ChartFileError(p, "", f"not UTF-8 text: {exc.reason}") from None
    return loads(text, p)


def from_chart(
    name: str,
    entities: Mapping[str, str],
    regions: Mapping[str, Mapping[str, Any]],
    chart: Chart,
    description: str | None = None,
) -> ChartFile:
    """Build (and validate) a ChartFile from a chart made with the DSL."""
    data = {"name": name, "entities": dict(entities), "regions": {k: dict(v) for k, v in regions.items()}}
    if description is not None:
        data["description"] = description
    data["chart"] = chart_to_dict(chart)
    return _Loader("<dsl>").document(data)
