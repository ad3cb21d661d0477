"""Counts: how many generated charts the single-pass robustness leaves to the bisection, and why.

Draws charts from the test generator ``big_charts`` (tests/test_robust_pass.py; hypothesis,
derandomized, so the same code gives the same charts and counts) and reports

- ``as written``: charts whose chart as written the pass refuses (:func:`tsc_core.robust.supported`
  forward or backward, or a premise-consequence chart's three parts);
- ``refused``: charts :func:`tsc_core.robust.plan` leaves to the bisection (after the rewrite
  :func:`tsc_core.robust_nnf.normal`);
- per refused chart, the classes of the parts with both ends free that block it, read on the
  chart the pass reads (the direction with fewer such parts for a basic chart): ``conc:bound`` a
  concurrency with a duration-bounded node inside, ``conc:not`` one with a ``not`` inside,
  ``conc:bound+not`` both, ``conc:big`` one over the automaton's state cap, ``not-seq`` a ``not``
  of a sequence (``not-choice`` / ``not-concurrent`` where the rewrite leaves one), and the most
  frequent shapes (``N`` an unbounded node, ``B`` a bounded one, ``T`` true, ``~`` not).

Last, of the premise-consequence charts among them, how many the offline pass reads and how many
:class:`tsc_core.robust_online.OnlineRobustness` streams (``online_pc_supported`` of the chart as
written or of the chart :func:`tsc_core.robust.plan_chart` reads).

    .venv/bin/python scripts/count_robust_refused.py [--charts 3000] [--shapes 15]
"""

from __future__ import annotations

import argparse
import collections

from hypothesis import HealthCheck, given, settings
from test_robust_pass import big_charts

from tsc_core import robust as R
from tsc_core.robust_nfa import nfa_ok, unbounded
from tsc_core.robust_nnf import is_window
from tsc_core.robust_online import online_pc_supported
from tsc_core.syntax import charts as C


def draw_charts(k: int) -> list:
    out: list = []

    @settings(max_examples=k, derandomize=True, database=None, deadline=None, suppress_health_check=list(HealthCheck))
    @given(big_charts())
    def collect(chart):
        out.append(chart)

    collect()
    return out


def as_written(chart) -> bool:
    if isinstance(chart, C.PremiseConsequence):
        return R.supported(chart.history) and all(R.supported(R.reverse(p)) for p in (chart.future, chart.consequence))
    return R.supported(chart) or R.supported(R.reverse(chart))


def _auto(x) -> bool:
    try:
        return nfa_ok(x, True)
    except TypeError:  # the tree before stop 35 (no not W factor), for the before-and-after count
        return nfa_ok(x)


def blocking(x, point: bool, out: list) -> None:
    """The parts of ``x`` the pass does not read (:func:`tsc_core.robust.supported`'s recursion)."""
    if isinstance(x, (C.Node, C.TrueChart)):
        return
    if isinstance(x, C.Choice):
        for p in x.parts:
            blocking(p, point, out)
    elif isinstance(x, C.Concurrent):
        if point:
            for p in x.parts:
                blocking(p, True, out)
        elif not (is_window(x) or _auto(x)):
            out.append(x)
    elif isinstance(x, C.Not) and isinstance(x.part, C.Not):
        blocking(x.part.part, point, out)
    elif isinstance(x, C.Not):
        if point:
            blocking(x.part, True, out)
        elif not is_window(x.part):
            out.append(x)
    else:
        blocking(x.parts[0], point, out)
        for p in x.parts[1:]:
            blocking(p, False, out)


def _has(x, pred) -> bool:
    return pred(x) or any(_has(p, pred) for p in getattr(x, "parts", ()) + ((x.part,) if isinstance(x, C.Not) else ()))


def kind(x) -> str:
    if isinstance(x, C.Not):
        return "not-" + type(x.part).__name__.lower()
    b = _has(x, lambda y: isinstance(y, C.Node) and not unbounded(y))
    n = _has(x, lambda y: isinstance(y, C.Not))
    return "conc:" + ("+".join(s for s, f in (("bound", b), ("not", n)) if f) or "big")


def shape(x) -> str:
    if isinstance(x, C.Node):
        return "N" if unbounded(x) else "B"
    if isinstance(x, C.TrueChart):
        return "T"
    if isinstance(x, C.Not):
        return "~" + shape(x.part)
    return {C.Seq: "seq", C.Choice: "or", C.Concurrent: "and"}[type(x)] + "(" + ",".join(map(shape, x.parts)) + ")"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--charts", type=int, default=3000)
    ap.add_argument("--shapes", type=int, default=15)
    a = ap.parse_args()
    charts = draw_charts(a.charts)
    written = sum(not as_written(c) for c in charts)
    classes, kinds, shapes, refused = collections.Counter(), collections.Counter(), collections.Counter(), 0
    for c in charts:
        how, x = R.plan_chart(c)
        if how is not None:
            continue
        refused += 1
        if isinstance(x, C.PremiseConsequence):
            out: list = []
            blocking(x.history, True, out)
            blocking(R.reverse(x.future), True, out)
            blocking(R.reverse(x.consequence), True, out)
        else:
            one: list = []
            two: list = []
            blocking(x, True, one)
            blocking(R.reverse(x), True, two)
            out = min(one, two, key=len)
        classes[" & ".join(sorted({kind(o) for o in out}))] += 1
        for o in out:
            kinds[kind(o)] += 1
            shapes[shape(o)] += 1
    print(f"charts {len(charts)}: refused as written {written}, refused by plan (after the rewrite) {refused}")
    print("refused charts by the classes of their blocking parts:")
    for k, v in classes.most_common():
        print(f"  {v:5d}  {k}")
    print("blocking parts by class (a chart may have several):")
    for k, v in kinds.most_common():
        print(f"  {v:5d}  {k}")
    print(f"the {a.shapes} most frequent blocking shapes:")
    for k, v in shapes.most_common(a.shapes):
        print(f"  {v:5d}  {k}")
    pcs = [c for c in charts if isinstance(c, C.PremiseConsequence)]
    online = sum(any(online_pc_supported(x) for x in (c, R.plan_chart(c)[1])) for c in pcs)
    print(f"premise-consequence charts {len(pcs)}: read by the pass {sum(R.plan(c) is not None for c in pcs)},"
          f" streamed online {online}")


if __name__ == "__main__":
    main()
