"""The negation normal form the single pass reads (tsc_core.robust_nnf) against the reference.

- the rewrite alone: on generated charts (tests/test_monitor_reference.py's generator, up to 16
  leaves) the rewritten chart's reference value equals the chart's on every trace, and what the
  rewrite must remove is gone;
- charts the pass covers as written are read as written (the same chart object: values and cost
  unchanged);
- charts it covers only after the rewrite (negated choices and concurrencies with both ends free,
  ``not not`` inside a concurrency), nested in choices and under a premise-consequence: the pass
  alone (no fallback) against the reference and the bisection, and the online value.

Equality is ``==`` on floats, as in test_robust_pass.py (the sign of a zero result is open).
A rewrite to the wrong operator (``not choice`` to a choice, ``not concurrent`` to a concurrency)
fails the first test on some trace and the last one (a wrong value, or the plan refused).
"""

from __future__ import annotations

import reference as ref
from abstract_trace import NAMES, anode
from hypothesis import given, settings
from hypothesis import strategies as st
from test_robust_pass import MARGIN, SCALE, SETTINGS, big_charts, pass_and_online_equal_reference, timed_node

from tsc_core import robust as R
from tsc_core.robust_nnf import is_window, nnf, normal
from tsc_core.syntax.charts import TRUE, Choice, Concurrent, Not, PremiseConsequence, Seq, iter_nodes


def _left_negations(x) -> bool:
    """Only the negations the rewrite keeps: of a window or of a sequence."""
    if isinstance(x, PremiseConsequence):
        return all(_left_negations(p) for p in (x.history, x.future, x.consequence))
    if isinstance(x, Not):
        return (is_window(x.part) or isinstance(x.part, Seq)) and _left_negations(x.part)
    return all(_left_negations(p) for p in getattr(x, "parts", ()))


@settings(max_examples=120 * SCALE, **SETTINGS)
@given(big_charts(), st.integers(1, 7), st.sampled_from([0.5, 1.0]), st.data())
def test_rewrite_keeps_the_value(chart, n, dt, data):
    names = sorted({nd.name for nd in iter_nodes(chart)})
    margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in names}
    out = nnf(chart)
    assert _left_negations(out)
    assert ref.robustness(out, margins, n, dt) == ref.robustness(chart, margins, n, dt)


def as_written(chart):
    """The pass's plan without the rewrite (tsc_core.robust's reading, from its public checks)."""
    if isinstance(chart, PremiseConsequence):
        ok = R.supported(chart.history) and all(R.supported(R.reverse(p)) for p in (chart.future, chart.consequence))
        return "pc" if ok else None
    return "forward" if R.supported(chart) else "backward" if R.supported(R.reverse(chart)) else None


@settings(max_examples=60 * SCALE, **SETTINGS)
@given(big_charts())
def test_covered_charts_are_read_as_written(chart):
    how, read = R.plan_chart(chart)
    if as_written(chart) is not None:
        assert read is chart and how == as_written(chart)
    else:
        assert read == normal(chart) and how == as_written(read)


@st.composite
def rewritten_charts(draw):
    """Sequences whose later part is refused as written and read after the rewrite, nested in a
    choice, sometimes the consequence of a premise-consequence chart."""
    names = NAMES[: draw(st.sampled_from([1, 2, 3]))]
    free = st.sampled_from([anode(k) for k in names])  # no duration bound: an automaton factor
    auto = free | st.just(TRUE) | st.builds(lambda a, b: Seq((a, b)), free, free) | st.builds(
        lambda a, b: Choice((a, b)), free, free)
    node = timed_node(names)
    window = node | st.builds(lambda a, b: Concurrent((a, b)), node, node)
    weighted = window | st.builds(Not, window) | st.builds(lambda a, b: Seq((a, b)), node, node)
    negpart = st.one_of(
        st.builds(lambda a, b: Not(Choice((Not(a), Not(b)))), auto, auto),  # concurrent(a, b)
        st.builds(lambda a, b: Not(Concurrent((Not(a), Not(b)))), weighted, weighted),  # choice(a, b)
        st.builds(lambda s, w: Not(Concurrent((Not(s), w))), weighted, window),  # choice(s, not w)
        st.builds(lambda s, a: Concurrent((Not(Not(s)), a)), auto, auto),  # concurrent(s, a)
        st.builds(lambda a, b, c: Not(Choice((Not(a), Not(Not(Not(b))), Not(c)))), auto, auto, free),
    )
    part = node | st.just(TRUE) | st.builds(lambda a, b: Choice((a, b)), node, negpart)
    neg = draw(negpart)
    if draw(st.booleans()):
        neg = Choice((draw(node), neg))
    chart = Seq((draw(part), neg, *draw(st.lists(part, min_size=1, max_size=2))))
    return PremiseConsequence(draw(part), TRUE, chart) if draw(st.booleans()) else chart


@settings(max_examples=60 * SCALE, **SETTINGS)
@given(rewritten_charts(), st.sampled_from([0.1, 0.5, 1.0]), st.integers(1, 7), st.data())
def test_rewritten_charts_in_the_pass(chart, dt, n, data):
    assert as_written(chart) is None  # refused as written (the bisection before) ...
    assert R.plan(chart) is not None  # ... read by the pass after the rewrite
    pass_and_online_equal_reference(chart, dt, n, data, normal(chart))


def test_what_the_rewrite_leaves():
    a, b, q = anode("p0"), anode("p1"), anode("p2", 0.2)
    assert R.plan(Seq((a, Not(Choice((Not(a), Not(b)))), q))) == "forward"
    # concurrent(not a, not b): each not an automaton factor (stop 35; before, the bisection's)
    assert R.plan(Seq((a, Not(Choice((a, b))), q))) == "forward"
    assert R.plan(Seq((a, Not(Choice((a, anode("p1", 0.2)))), q))) is None  # not of a bounded node inside
    assert R.plan(Seq((a, Not(Seq((a, b))), q))) == "forward"  # not seq(A, B) of unbounded windows (stop 36)
    assert R.plan(Seq((a, Not(Seq((a, b, a))), q))) is None  # three parts: still the bisection
    x = Not(Concurrent((Seq((a, b)), b)))
    assert nnf(x) == Choice((Not(Seq((a, b))), Not(b)))
    assert nnf(Not(Choice((a, q)))) == Concurrent((Not(a), Not(q)))
    w = Not(Concurrent((a, q)))
    assert nnf(w) is w  # a window's negation stays (the pass reads it directly)
