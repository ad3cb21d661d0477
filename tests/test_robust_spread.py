"""Issue 26 stop 36: a concurrency with a duration-bounded node inside, spread over its parts
(``tsc_core.robust_nnf.distribute``) so that the single pass reads it.

- The rewrite alone: on generated concurrencies of bounded nodes, windows without bounds,
  sequences and choices, the rewritten chart's reference value equals the chart's on every
  interval of short traces.
- Charts with such a concurrency between other parts (bounds in seconds), that the pass now reads:
  against the reference (short traces), the bisection (1 Hz to 1 kHz), and online after the last
  sample where ``OnlineRobustness`` streams them.

Equality is ``==`` on floats (the sign of a zero result is open: tsc_core.robust's module doc).
"""

from __future__ import annotations

import reference as ref
from abstract_trace import NAMES, anode
from hypothesis import given, reject, settings
from hypothesis import strategies as st
from test_robust_negauto import check_against_reference, check_at_rates
from test_robust_nfa import timed
from test_robust_pass import MARGIN, SCALE, SETTINGS

from tsc_core import robust as R
from tsc_core.robust_nnf import distribute, normal
from tsc_core.syntax.charts import TRUE, Choice, Concurrent, Seq

#: derandomized: the same examples every run, so the file's cost does not depend on the draw (a random
#: draw once compiled a verdict table for 20+ min)
FIXED = dict(SETTINGS, derandomize=True)


def bounded_concs(names):
    """A concurrency of a bounded node or a window, and a sequence or choice of nodes (bounded or not) and true."""
    node = st.sampled_from([anode(k) for k in names])
    leaf = node | timed(names) | st.just(TRUE)
    two = st.lists(leaf, min_size=2, max_size=3)
    inner = st.builds(lambda xs: Seq(tuple(xs)), two) | st.builds(lambda xs: Choice(tuple(xs)), two)
    return st.builds(lambda a, b, c: Concurrent((a, b, *c)), inner, node | timed(names),
                     st.lists(leaf | inner, min_size=0, max_size=1))


@settings(max_examples=120 * SCALE, **FIXED)
@given(st.data())
def test_spread_keeps_the_value_on_every_interval(data):
    names = NAMES[: data.draw(st.sampled_from([1, 2, 3]))]
    x = data.draw(bounded_concs(names))
    y = distribute(x)
    n = data.draw(st.integers(1, 6))
    dt = data.draw(st.sampled_from([0.1, 0.2, 0.5]))
    margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in names}
    key = ref.truth_key(margins)
    for b in range(n):
        for e in range(b + 1, n + 1):
            assert ref.robustness_on(y, key, b, e, dt) == ref.robustness_on(x, key, b, e, dt), (x, y, b, e)


@st.composite
def spread_charts(draw):
    """seq(X, conc, Y..) with ``conc`` from :func:`bounded_concs`, kept where the pass reads it only
    after the rewrite."""
    names = NAMES[: draw(st.sampled_from([1, 2, 3]))]
    outer = timed(names) | st.just(TRUE) | st.sampled_from([anode(k) for k in names])
    chart = Seq((draw(outer), draw(bounded_concs(names)), *draw(st.lists(outer, min_size=1, max_size=2))))
    if R.supported(chart) or R.supported(R.reverse(chart)) or R.plan(chart) is None:
        reject()
    assert normal(chart) is not chart
    return chart


@settings(max_examples=60 * SCALE, **FIXED)
@given(spread_charts(), st.integers(1, 8), st.sampled_from([0.1, 0.5, 1.0]), st.data())
def test_spread_charts_against_the_reference(chart, n, dt, data):
    check_against_reference(chart, n, dt, data, plain_only=False, bisection=False)


@settings(max_examples=30 * SCALE, **FIXED)
@given(spread_charts(), st.sampled_from([1.0, 10.0, 50.0, 200.0, 1000.0]), st.sampled_from([0.5, 1.0, 3.0]), st.data())
def test_spread_charts_at_rates(chart, hz, seconds, data):
    check_at_rates(chart, hz, seconds, data, irregular=False)


def test_spread_cases():
    a, b, q = anode("p0"), anode("p1", 0.2, 0.5), anode("p2")
    assert distribute(Concurrent((Seq((b, TRUE)), a))) == Seq((Concurrent((b, a)), a))
    assert distribute(Concurrent((Choice((b, a)), q))) == Choice((Concurrent((b, q)), Concurrent((a, q))))
    x = Concurrent((Seq((a, q)), b))  # b is bounded: it does not spread over the cuts
    assert distribute(x) is x
    assert R.plan(Seq((a, Concurrent((Seq((b, TRUE)), a)), q))) == "forward"
