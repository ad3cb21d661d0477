"""Charts as immutable values, and a small DSL to build them.

Basic charts are the least set containing invariant nodes and ``true`` and closed under
sequence, choice, concurrency and negation (seed paper sec. 2.2). A premise-consequence chart
(history, future, consequence) is built from three basic charts; it is a top-level form and
does not nest.

DSL::

    from tsc_core.syntax.charts import node, seq, choice, concurrent, neg, TRUE, premise_consequence
    a = node("A", "other.x - ego.x > 50")
    chart = seq(a, choice(node("B", "..."), neg(node("C", "..."))), TRUE)
    same = a >> (node("B", "...") | ~node("C", "...")) >> TRUE      # >> seq, | choice, & concurrent, ~ not

Node views are text here; they are parsed and checked against a bulletin board when the chart
is placed in a :class:`tsc_core.syntax.chartfile.ChartFile` (or compiled).

Durations: ``min_duration`` / ``max_duration`` [s] bound how long the node's segment lasts. A
segment ``[b, e)`` of a trace sampled every ``dt`` seconds lasts ``(e - b) * dt``: each sample
stands for the time step that starts at it, so a one-sample segment lasts ``dt``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Union


class ChartError(ValueError):
    """A chart is malformed (e.g. two different views under one node name)."""


class _Ops:
    def __rshift__(self, other: BasicChart) -> Seq:
        return seq(self, other)

    def __or__(self, other: BasicChart) -> Choice:
        return choice(self, other)

    def __and__(self, other: BasicChart) -> Concurrent:
        return concurrent(self, other)

    def __invert__(self) -> Not:
        return Not(self)


@dataclass(frozen=True)
class Node(_Ops):
    """Invariant node: ``view`` holds at every sample of a nonempty segment."""

    name: str
    view: str
    min_duration: float | None = None
    max_duration: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ChartError("a node needs a non-empty name")
        for label in ("min_duration", "max_duration"):
            d = getattr(self, label)
            if d is not None and (isinstance(d, bool) or not isinstance(d, (int, float)) or not d >= 0 or math.isnan(d)):
                raise ChartError(f"node {self.name!r}: {label} must be a number >= 0 [s], got {d!r}")
        if self.min_duration is not None and self.max_duration is not None and self.min_duration > self.max_duration:
            raise ChartError(f"node {self.name!r}: min_duration exceeds max_duration")


@dataclass(frozen=True)
class TrueChart(_Ops):
    """Holds on every (nonempty) interval."""


@dataclass(frozen=True)
class Seq(_Ops):
    parts: tuple[BasicChart, ...]


@dataclass(frozen=True)
class Choice(_Ops):
    parts: tuple[BasicChart, ...]


@dataclass(frozen=True)
class Concurrent(_Ops):
    parts: tuple[BasicChart, ...]


@dataclass(frozen=True)
class Not(_Ops):
    part: BasicChart


BasicChart = Union[Node, TrueChart, Seq, Choice, Concurrent, Not]


@dataclass(frozen=True)
class PremiseConsequence:
    """Whenever ``history -> future`` holds, ``consequence`` holds alongside ``future``."""

    history: BasicChart
    future: BasicChart
    consequence: BasicChart


Chart = Union[BasicChart, PremiseConsequence]

TRUE = TrueChart()


def node(name: str, view: str, min_duration: float | None = None, max_duration: float | None = None) -> Node:
    return Node(name, view, min_duration, max_duration)


def _parts(kind: str, parts: tuple) -> tuple:
    flat = []
    for p in parts:
        if not isinstance(p, (Node, TrueChart, Seq, Choice, Concurrent, Not)):
            raise ChartError(f"{kind}: {p!r} is not a basic chart")
        flat.append(p)
    if not flat:
        raise ChartError(f"{kind} needs at least one part")
    return tuple(flat)


def seq(*parts: BasicChart) -> Seq:
    flat: list = []
    for p in _parts("seq", parts):
        flat.extend(p.parts if isinstance(p, Seq) else (p,))
    return Seq(tuple(flat))


def choice(*parts: BasicChart) -> Choice:
    return Choice(_parts("choice", parts))


def concurrent(*parts: BasicChart) -> Concurrent:
    return Concurrent(_parts("concurrent", parts))


def neg(part: BasicChart) -> Not:
    return Not(_parts("not", (part,))[0])


def premise_consequence(history: BasicChart, future: BasicChart, consequence: BasicChart) -> PremiseConsequence:
    h, f, c = _parts("premise-consequence", (history, future, consequence))
    return PremiseConsequence(h, f, c)


def children(chart: Chart) -> tuple[Chart, ...]:
    if isinstance(chart, (Seq, Choice, Concurrent)):
        return chart.parts
    if isinstance(chart, Not):
        return (chart.part,)
    if isinstance(chart, PremiseConsequence):
        return (chart.history, chart.future, chart.consequence)
    return ()


def iter_nodes(chart: Chart) -> Iterator[Node]:
    """Every node occurrence, depth first, left to right."""
    if isinstance(chart, Node):
        yield chart
    for c in children(chart):
        yield from iter_nodes(c)


def node_views(chart: Chart) -> dict[str, str]:
    """Node name -> view text; raises ChartError if one name has two different views."""
    views: dict[str, str] = {}
    for n in iter_nodes(chart):
        if views.setdefault(n.name, n.view) != n.view:
            raise ChartError(f"node {n.name!r} appears with two different views")
    return views


def has_durations(chart: Chart) -> bool:
    return any(n.min_duration is not None or n.max_duration is not None for n in iter_nodes(chart))


def label(chart: Chart) -> str:
    """Compact text form, e.g. ``A -> (B | not C) -> true``."""
    if isinstance(chart, Node):
        return chart.name
    if isinstance(chart, TrueChart):
        return "true"
    if isinstance(chart, Not):
        return f"not {label(chart.part)}"
    if isinstance(chart, PremiseConsequence):
        return f"[{label(chart.history)} => {label(chart.future)}] ==> {label(chart.consequence)}"
    sep = {Seq: " -> ", Choice: " | ", Concurrent: " & "}[type(chart)]
    inner = sep.join(label(p) for p in chart.parts)
    return f"({inner})" if len(chart.parts) > 1 else inner


def duration_samples(n: Node, dt: float | None) -> tuple[int, int | None]:
    """The node's segment length bounds in samples: (lo >= 1, hi or None for unbounded)."""
    lo, hi = 1, None
    if n.min_duration is None and n.max_duration is None:
        return lo, hi
    if dt is None or not dt > 0:
        raise ChartError(f"node {n.name!r} has a duration bound: the sample period dt must be known")
    eps = 1e-9
    if n.min_duration is not None:
        lo = max(1, math.ceil(n.min_duration / dt - eps))
    if n.max_duration is not None:
        hi = math.floor(n.max_duration / dt + eps)
    return lo, hi


def node_polarities(chart: Chart, pol: int = 1, out: dict[str, set[int]] | None = None) -> dict[str, set[int]]:
    """Node name -> the signs (+1, -1) with which its margin enters the chart's robustness: negated
    under ``not`` and in a premise (history, future), kept in a consequence and everywhere else."""
    out = {} if out is None else out
    if isinstance(chart, Node):
        out.setdefault(chart.name, set()).add(pol)
    elif isinstance(chart, Not):
        node_polarities(chart.part, -pol, out)
    elif isinstance(chart, PremiseConsequence):
        node_polarities(chart.history, -pol, out)
        node_polarities(chart.future, -pol, out)
        node_polarities(chart.consequence, pol, out)
    else:
        for p in children(chart):
            node_polarities(p, pol, out)
    return out
