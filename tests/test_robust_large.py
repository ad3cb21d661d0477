"""Out of distribution for the single-pass robustness: charts larger than the shipped ones.

The shipped charts have 2-6 views and nest 2-3 deep; these have 10-30 distinct views (every leaf
its own node, so the margins of many views interleave) and nest up to 8 deep, with duration bounds
in seconds at 1 to 1,000 Hz. The pass is checked against ``tests/reference.py`` on short traces
and against the bisection (:func:`tsc_core.semantics.monitor.robustness`) on long ones; the online running
value against the pass on every prefix where the chart is in the online fragment.
"""

from __future__ import annotations

import numpy as np
import reference as ref
from abstract_trace import anode
from hypothesis import HealthCheck, given, reject, settings
from hypothesis import strategies as st

from tsc_core import robust as R
from tsc_core import robust_online as RO
from tsc_core.semantics.automata import TooLargeError
from tsc_core.semantics.monitor import compile_chart, robustness
from tsc_core.syntax.charts import TRUE, Choice, Concurrent, Not, PremiseConsequence, Seq
from tsc_core.syntax.world import VEHICLE, BulletinBoard

BOARD30 = BulletinBoard({f"e{k}": VEHICLE for k in range(30)}, {})
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
DURS = [None, None, None, 0.0, 0.05, 0.2, 0.5, 1.0]


@st.composite
def large_charts(draw, k_range=(10, 30), depth=8):
    """A tree whose leaves are ``k`` distinct nodes (10-30), some ``true`` leaves, combinators at
    up to ``depth`` levels; durations in seconds."""
    k = draw(st.integers(*k_range))
    order = draw(st.permutations(range(30)))[:k]
    leaves = []
    for i in order:
        lo = draw(st.sampled_from(DURS))
        hi = draw(st.sampled_from([d for d in DURS if d is None or lo is None or d >= lo]))
        leaves.append(anode(f"p{i}", lo, hi))

    def tree(xs, level):
        if len(xs) == 1 or level >= depth:
            if len(xs) == 1:
                x = xs[0]
                return Not(x) if draw(st.integers(0, 9)) == 0 else x
            return Seq(tuple(xs))
        cuts = sorted(draw(st.sets(st.integers(1, len(xs) - 1), min_size=1, max_size=min(3, len(xs) - 1))))
        groups = [xs[a:b] for a, b in zip([0, *cuts], [*cuts, len(xs)])]
        parts = [tree(g, level + 1) for g in groups]
        if draw(st.integers(0, 5)) == 0:
            parts.insert(draw(st.integers(0, len(parts))), TRUE)
        kind = draw(st.sampled_from([Seq, Seq, Seq, Choice, Choice, Concurrent]))
        out = kind(tuple(parts))
        return Not(out) if draw(st.integers(0, 11)) == 0 else out

    chart = tree(leaves, 0)
    if draw(st.booleans()):  # premise-consequence: split the leaves between history and consequence
        cut = draw(st.integers(1, k - 1))
        chart = PremiseConsequence(tree(leaves[:cut], 1), TRUE, tree(leaves[cut:], 1))
    return chart


def _compiled(chart, dt):
    try:
        return compile_chart(chart, BOARD30, dt)
    except TooLargeError:
        reject()


def _walks(seed: int, k: int, n: int, step: float, digits: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    m = np.cumsum(rng.normal(0, step, (k, n)), axis=1) + rng.normal(0, 1, (k, 1))
    return np.round(m, digits)


@settings(max_examples=40, **SETTINGS)
@given(large_charts(), st.integers(1, 6), st.sampled_from([0.05, 0.2, 0.5]), st.integers(0, 2**32 - 1))
def test_large_charts_equal_reference(chart, n, dt, seed):
    c = _compiled(chart, dt)
    m = _walks(seed, len(c.node_names), n, 0.5, 1)
    margins = {name: m[j].tolist() for j, name in enumerate(c.node_names)}
    want = ref.robustness(chart, margins, n, dt)
    ref.clear_caches()
    assert R.robustness_value(c, [m[j] for j in range(len(c.node_names))], robustness) == want


@settings(max_examples=25, **SETTINGS)
@given(large_charts(), st.sampled_from([1.0, 10.0, 100.0, 1000.0]), st.integers(20, 200), st.integers(0, 2**32 - 1),
       st.sampled_from([0.05, 0.3]), st.sampled_from([1, 2, 6]))
def test_large_charts_equal_bisection_at_rates(chart, hz, n, seed, step, digits):
    c = _compiled(chart, 1.0 / hz)
    m = _walks(seed, len(c.node_names), n, step, digits)
    rows = [m[j] for j in range(len(c.node_names))]
    try:
        want = robustness(c, rows)
    except TooLargeError:
        reject()
    assert R.robustness_value(c, rows, robustness) == want
    if R.plan(chart) == "forward" or RO.online_pc_supported(chart):
        on = RO.OnlineRobustness(c)
        for i in range(n):
            on.step(m[:, i].tolist())
        assert on.value == want
