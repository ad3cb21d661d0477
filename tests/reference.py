"""A plain, slow, obviously-correct reference of the chart semantics (docs/design.md sec. 2).

It enumerates switching points. It works on *abstract* traces: per node name a boolean truth
tuple and (for robustness) a float margin tuple, so tests control them directly. Nothing here
uses automata; only the chart dataclasses are imported from tsc_core.

- node p on [b, e): p is true at every sample b <= i < e, and the segment's duration
  (e - b) * dt lies within [min_duration, max_duration] (1e-9 relative tolerance in samples);
- true: every interval;
- seq(C1..Ck) on [b, e): some b = m0 < m1 < ... < mk = e with Ci on [m(i-1), m(i));
- choice / concurrent / not: or / and / not over the same interval;
- premise-consequence (H, F, C) on [0, n): the switching points are
  S = {m : H on [0, m) and F on [m, n)}; vacuous iff S is empty, violated iff some m in S has
  C failing on [m, n), satisfied otherwise.

Robustness: node = min of its margins (-inf if the duration bound fails), true = +inf,
seq = max over switching points of the min of the parts, choice = max, concurrent = min,
not = minus, premise-consequence = -max_m min(rob(H,[0,m)), rob(F,[m,n)), -rob(C,[m,n))).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import lru_cache
from itertools import combinations

from tsc_core.syntax.charts import Choice, Concurrent, Node, Not, PremiseConsequence, Seq, TrueChart

INF = math.inf


def duration_ok(node: Node, k: int, dt: float | None) -> bool:
    """Does a segment of ``k`` samples (lasting k * dt seconds) meet the node's bounds?"""
    if node.min_duration is None and node.max_duration is None:
        return True
    assert dt is not None and dt > 0
    if node.min_duration is not None and not k >= node.min_duration / dt - 1e-9:
        return False
    if node.max_duration is not None and not k <= node.max_duration / dt + 1e-9:
        return False
    return True


def splits(b: int, e: int, k: int):
    """Every b = m0 < m1 < ... < mk = e (all segments nonempty)."""
    for inner in combinations(range(b + 1, e), k - 1):
        yield (b, *inner, e)


def truth_key(truth: Mapping[str, Sequence]) -> tuple:
    return tuple(sorted((name, tuple(v)) for name, v in truth.items()))


@lru_cache(maxsize=1 << 18)
def _holds(chart, truth: tuple, b: int, e: int, dt: float | None) -> bool:
    assert 0 <= b < e
    if isinstance(chart, Node):
        values = dict(truth)[chart.name]
        return all(values[i] for i in range(b, e)) and duration_ok(chart, e - b, dt)
    if isinstance(chart, TrueChart):
        return True
    if isinstance(chart, Not):
        return not _holds(chart.part, truth, b, e, dt)
    if isinstance(chart, Choice):
        return any(_holds(p, truth, b, e, dt) for p in chart.parts)
    if isinstance(chart, Concurrent):
        return all(_holds(p, truth, b, e, dt) for p in chart.parts)
    assert isinstance(chart, Seq)
    k = len(chart.parts)
    for ms in splits(b, e, k):
        if all(_holds(p, truth, ms[i], ms[i + 1], dt) for i, p in enumerate(chart.parts)):
            return True
    return False


def holds(chart, views_truth: Mapping[str, Sequence[bool]], b: int, e: int, dt: float | None = None) -> bool:
    """Does the basic chart hold on [b, e) of the abstract trace?"""
    return _holds(chart, truth_key({k: [bool(x) for x in v] for k, v in views_truth.items()}), b, e, dt)


def switching_points(chart: PremiseConsequence, views_truth, n: int, dt: float | None = None) -> list[int]:
    """{m : H on [0, m) and F on [m, n)}, ascending."""
    return [
        m for m in range(1, n) if holds(chart.history, views_truth, 0, m, dt) and holds(chart.future, views_truth, m, n, dt)
    ]


def verdict(chart, views_truth, n: int, dt: float | None = None) -> str:
    """Whole-trace verdict on [0, n): satisfied / violated (basic), or also vacuous (PC)."""
    if isinstance(chart, PremiseConsequence):
        ms = switching_points(chart, views_truth, n, dt)
        if not ms:
            return "vacuous"
        if any(not holds(chart.consequence, views_truth, m, n, dt) for m in ms):
            return "violated"
        return "satisfied"
    return "satisfied" if holds(chart, views_truth, 0, n, dt) else "violated"


@lru_cache(maxsize=1 << 18)
def robustness_on(chart, margins: tuple, b: int, e: int, dt: float | None) -> float:
    assert 0 <= b < e
    if isinstance(chart, Node):
        if not duration_ok(chart, e - b, dt):
            return -INF
        values = dict(margins)[chart.name]
        return min(values[i] for i in range(b, e))
    if isinstance(chart, TrueChart):
        return INF
    if isinstance(chart, Not):
        return -robustness_on(chart.part, margins, b, e, dt)
    if isinstance(chart, Choice):
        return max(robustness_on(p, margins, b, e, dt) for p in chart.parts)
    if isinstance(chart, Concurrent):
        return min(robustness_on(p, margins, b, e, dt) for p in chart.parts)
    assert isinstance(chart, Seq)
    best = -INF
    for ms in splits(b, e, len(chart.parts)):
        best = max(best, min(robustness_on(p, margins, ms[i], ms[i + 1], dt) for i, p in enumerate(chart.parts)))
    return best


def robustness(chart, views_margin: Mapping[str, Sequence[float]], n: int, dt: float | None = None) -> float:
    """Reference robustness of the whole trace [0, n)."""
    key = truth_key({k: [float(x) for x in v] for k, v in views_margin.items()})
    if isinstance(chart, PremiseConsequence):
        worst = -INF
        for m in range(1, n):
            worst = max(
                worst,
                min(
                    robustness_on(chart.history, key, 0, m, dt),
                    robustness_on(chart.future, key, m, n, dt),
                    -robustness_on(chart.consequence, key, m, n, dt),
                ),
            )
        return -worst
    return robustness_on(chart, key, 0, n, dt)


def clear_caches() -> None:
    _holds.cache_clear()
    robustness_on.cache_clear()
