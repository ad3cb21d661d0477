"""Issue 26 stop 36: ``not seq(A, B)`` with both ends free (``A``, ``B`` windows without duration
bounds) in the single pass (``tsc_core.robust_notseq``).

- The transfer alone, offline (:func:`not_seq_transfer` through :class:`tsc_core.robust.RobustPass`)
  and online (:class:`NotSeqStream`), against the max over every start of ``tests/reference.py``'s
  value (weights with ties and infinities).
- Charts with such a part between other parts (bounds in seconds on them), in a choice and under a
  premise-consequence chart: against the reference (short traces), the bisection (1 Hz to 1 kHz),
  irregular sample times (``check_trace``), and online after the last sample.

Equality is ``==`` on floats (the sign of a zero result is open: tsc_core.robust's module doc).
"""

from __future__ import annotations

import numpy as np
import pytest
from abstract_trace import NAMES, anode
from hypothesis import given, reject, settings
from hypothesis import strategies as st
from test_robust_negauto import (
    check_against_reference,
    check_at_rates,
    check_bench_chart,
    in_sequence,
    placed,
)
from test_robust_nfa import reference_transfer, timed
from test_robust_pass import MARGIN, SCALE, SETTINGS

from tsc_core import robust as R
from tsc_core.robust_notseq import NotSeqStream, not_seq_ok
from tsc_core.syntax.charts import TRUE, Concurrent, Not, Seq, iter_nodes

#: derandomized: the same examples every run, so the file's cost does not depend on the draw (a random
#: draw once compiled a verdict table for 20+ min)
FIXED = dict(SETTINGS, derandomize=True)


def windows(names):
    """Windows without duration bounds: a node, true, or a concurrency of those."""
    node = st.sampled_from([anode(k) for k in names])
    return node | st.just(TRUE) | st.builds(lambda a, b: Concurrent((a, b)), node, node | st.just(TRUE))


def not_seqs(names):
    return st.builds(lambda a, b: Not(Seq((a, b))), windows(names), windows(names))


@settings(max_examples=100 * SCALE, **FIXED)
@given(st.data())
def test_transfer_against_every_start(data):
    names = NAMES[: data.draw(st.sampled_from([1, 2, 3]))]
    x = data.draw(not_seqs(names))
    assert not_seq_ok(x.part) and R.supported(x, False)
    n = data.draw(st.integers(1, 8))
    margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in names}
    w = np.array(data.draw(st.lists(MARGIN, min_size=n, max_size=n)))
    want = reference_transfer(x, margins, w, n)
    arrays = {k: np.asarray(v, dtype=float) for k, v in margins.items()}
    assert np.array_equal(R.RobustPass(arrays, 0.1, n).run(x, w), want), x
    index = {k: j for j, k in enumerate(names)}
    js = [[index[nd.name] for nd in iter_nodes(p)] for p in x.part.parts]
    s = NotSeqStream(*js)
    got = [s.step(w[i], [arrays[k][i] for k in names]) for i in range(n)]
    assert got == list(want[1:]), x


@st.composite
def notseq_charts(draw):
    """seq(X, not seq(A, B), Y..) with X / Y bounded nodes, true or windows; the negated part
    sometimes in a choice; the whole sometimes the consequence, history or future of a
    premise-consequence chart."""
    names = NAMES[: draw(st.sampled_from([1, 2, 3]))]
    outer = timed(names) | st.just(TRUE) | windows(names) | not_seqs(names)
    part = draw(not_seqs(names))
    chart = in_sequence(draw, names, outer, part)
    if not any(True for _ in iter_nodes(chart)):
        reject()  # no views: nothing to read
    return placed(draw, names, chart)


@settings(max_examples=80 * SCALE, **FIXED)
@given(notseq_charts(), st.integers(1, 8), st.sampled_from([0.1, 0.5, 1.0]), st.data())
def test_notseq_charts_against_the_reference(chart, n, dt, data):
    check_against_reference(chart, n, dt, data)


@settings(max_examples=40 * SCALE, **FIXED)
@given(notseq_charts(), st.sampled_from([1.0, 10.0, 50.0, 200.0, 1000.0]), st.sampled_from([0.5, 1.0, 3.0]), st.data())
def test_notseq_charts_at_rates(chart, hz, seconds, data):
    check_at_rates(chart, hz, seconds, data)


def test_cases():
    a, b, c = anode("p0"), anode("p1"), anode("p2")
    both = Seq((a, Not(Seq((b, c))), a))  # free in both directions: the bisection's before stop 36
    assert R.plan(both) == "forward" and R.plan(Seq((a, Not(Seq((b, TRUE))), a))) == "forward"
    assert R.plan(Seq((a, Not(Seq((b, c, a))), a))) is None  # three parts: not covered
    assert R.plan(Seq((a, Not(Seq((anode("p1", 0.2), c))), a))) is None  # a bounded part: not covered


@pytest.mark.parametrize("hz", [10.0, 1000.0])
def test_bench_chart_takes_the_pass(hz):
    """The benchmark's ``not-seq`` chart: read by the pass, equal to the bisection."""
    chart = Seq((anode("p0", 1.0, 4.0), Not(Seq((anode("p1"), anode("p2")))), anode("p3", 1.0, 3.0)))
    check_bench_chart(chart, hz)
