"""Issue 26 stop 37: a duration-bounded window beside ``seq(X, Y)`` of windows without bounds, both ends
free, in the single pass (``tsc_core.robust_bseq``).

- The transfer alone, offline (through :class:`tsc_core.robust.RobustPass`) and online
  (:class:`BSeqStream`), against the max over every start of ``tests/reference.py``'s value (weights
  with ties and infinities, bounds from one sample to longer than the trace).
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
from tsc_core.robust_bseq import BSeqStream, bseq_split, bseq_transfer, hit_transfer, lengths, notwin_split
from tsc_core.syntax.charts import TRUE, Concurrent, Not, Seq, iter_nodes

#: derandomized: the same examples every run, so the file's cost does not depend on the draw
FIXED = dict(SETTINGS, derandomize=True)

LOS = [None, 0.0, 0.01, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0]
HIS = [None, 0.01, 0.05, 0.2, 0.5, 1.0, 2.0, 3.0]
#: at dt = 0.1: bounds of 1 to 7 samples (lower) and 1 to 15 (upper), so that the windows of starts
#: and of the last lo - 1 samples both span several blocks on 12 samples
LOS_T = [None, 0.1, 0.3, 0.4, 0.5, 0.6, 0.7]
HIS_T = [None, 0.1, 0.2, 0.3, 0.4, 0.6, 0.9, 1.5]


def windows(names):
    """Windows without duration bounds: a node, true, or a concurrency of those."""
    node = st.sampled_from([anode(k) for k in names])
    return node | st.just(TRUE) | st.builds(lambda a, b: Concurrent((a, b)), node, node | st.just(TRUE))


@st.composite
def bounded(draw, names, los=tuple(LOS), his=tuple(HIS)):
    """A node with a duration bound (lower, upper or both, in seconds), sometimes beside a window."""
    lo = draw(st.sampled_from(los))
    hi = draw(st.sampled_from([h for h in his if lo is None or h is None or h >= lo]))
    if lo is None and hi is None or (lo == 0.0 and hi is None):
        hi = 0.2
    b = anode(draw(st.sampled_from(names)), lo, hi)
    return Concurrent((b, draw(windows(names)))) if draw(st.booleans()) else b


@st.composite
def bseqs(draw, names, **bounds):
    """concurrent(B, seq(X, Y)) in either order, sometimes with a second bounded node or a window beside."""
    parts = [draw(bounded(names, **bounds)), Seq((draw(windows(names)), draw(windows(names))))]
    if draw(st.booleans()):
        parts.append(draw(timed(names) | windows(names)))
    if draw(st.booleans()):
        parts.reverse()
    x = Concurrent(tuple(parts))
    if bseq_split(x) is None:
        reject()
    return x


@st.composite
def notwins(draw, names, **bounds):
    """concurrent(W, not V) in either order, W / V windows or bounded nodes (one bound at least), sometimes
    with another window beside."""
    one = bounded(names, **bounds) | windows(names)
    parts = [draw(one), Not(draw(one))]
    if draw(st.booleans()):
        parts.append(draw(timed(names) | windows(names)))
    if draw(st.booleans()):
        parts.reverse()
    x = Concurrent(tuple(parts))
    if notwin_split(x) is None:
        reject()
    return x


@settings(max_examples=150 * SCALE, **FIXED)
@given(st.data())
def test_transfer_against_every_start(data):
    names = NAMES[: data.draw(st.sampled_from([1, 3, 3, 4]))]  # X and Y apart from B and each other, mostly
    x = data.draw(bseqs(names, los=LOS_T, his=HIS_T) | notwins(names, los=LOS_T, his=HIS_T))
    assert R.supported(x, False)
    n = data.draw(st.integers(1, 12) | st.integers(8, 12))
    dt = 0.1
    if data.draw(st.booleans()):  # hypothesis' own draw (ties, zeros, infinities)
        margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in names}
        w = np.array(data.draw(st.lists(MARGIN, min_size=n, max_size=n)))
    else:  # a seeded draw of distinct values (derandomized hypothesis keeps its lists simple)
        rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
        margins = {k: list(np.round(rng.normal(0, 1, n), 1)) for k in names}
        w = np.where(rng.random(n) < 0.2, -np.inf, np.round(rng.normal(0, 1, n), 1))
    want = reference_transfer(x, margins, w, n, dt)
    arrays = {k: np.asarray(v, dtype=float) for k, v in margins.items()}
    rp = R.RobustPass(arrays, dt, n)
    assert np.array_equal(rp.run(x, w), want), x
    assert rp.final(x, w) == want[n], x
    if notwin_split(x) is not None:
        return  # online: the chart tests below (OnlineRobustness builds it from node streams and a hit stream)
    index = {k: j for j, k in enumerate(names)}
    wins, s = bseq_split(x)
    _, lo, hi = rp.window(Concurrent(wins))
    js = [[index[nd.name] for nd in iter_nodes(p)] for p in (Concurrent(wins), *s.parts)]
    st_ = BSeqStream(lo, hi, *js)
    got = [st_.step(w[i], [arrays[k][i] for k in names]) for i in range(n)]
    assert got == list(want[1:]), x


def _formula(w, x, y, lo, hi):
    """The module doc's value, by enumerating every start and cut."""
    n = len(w)
    out = np.full(n + 1, -np.inf)
    for e in range(1, n + 1):
        for b in range(max(0, e - hi) if hi is not None else 0, e - lo + 1):
            cuts = [min(x[b:m].min(), y[m:e].min()) for m in range(b + 1, e)]
            out[e] = max(out[e], min(w[b], max(cuts, default=-np.inf)))
    return out


def test_transfer_against_the_formula_on_seeded_traces():
    """600 seeded draws of distinct values (1-14 samples, bounds of 1 to 21 samples), offline and
    online: the block joins of both windows are hit far more often than by the chart draws above."""
    rng = np.random.default_rng(26)
    for _ in range(600):
        n = int(rng.integers(1, 15))
        w, x, y = (np.where(rng.random(n) < 0.1, -np.inf, np.round(rng.normal(0, 1, n), 1)) for _ in range(3))
        lo = int(rng.integers(1, 8))
        hi = None if rng.random() < 0.2 else lo + int(rng.integers(-1, 14))
        want = _formula(w, x, y, lo, hi)
        assert np.array_equal(bseq_transfer(w, x, y, lo, hi), want), (w, x, y, lo, hi)
        s = BSeqStream(lo, hi, [], [0], [1])
        assert [s.step(w[i], [x[i], y[i]]) for i in range(n)] == list(want[1:]), (w, x, y, lo, hi)
        # the hit automaton (a window beside not V, within V's bounds): x the window's margins, -y the negated one's
        want = np.full(n + 1, -np.inf)
        for e in range(1, n + 1):
            for b in range(max(0, e - hi) if hi is not None else 0, e - lo + 1):
                want[e] = max(want[e], min(w[b], x[b:e].min(), -y[b:e].min()))
        assert np.array_equal(hit_transfer(w, x, -y, lo, hi), want), (w, x, y, lo, hi)
        s = BSeqStream(lo, hi, [0], [1], hit=True)
        assert [s.step(w[i], [x[i], y[i]]) for i in range(n)] == list(want[1:]), (w, x, y, lo, hi)


def test_notwin_lengths_on_seeded_traces():
    """concurrent(W, not V) with bounds on both (or one), 400 seeded draws through the pass, against the
    value by its definition: ``-inf`` outside W's bounds, else ``min(W)``, and within V's bounds also
    ``max(-V)``: the node transfers of the lengths outside V's bounds and the hit automaton inside."""
    rng = np.random.default_rng(37)
    secs = [None, 0.1, 0.2, 0.3, 0.5, 0.8]
    for _ in range(400):
        n = int(rng.integers(1, 13))
        lo1, lo2 = rng.choice(secs[:4], 2)
        hi1, hi2 = (None if rng.random() < 0.3 or h is None else h for h in rng.choice(secs[1:], 2))
        hi1 = None if hi1 is None or lo1 is not None and hi1 < lo1 else hi1
        hi2 = None if hi2 is None or lo2 is not None and hi2 < lo2 else hi2
        x = Concurrent((anode("p0", lo1, hi1), Not(anode("p1", lo2, hi2))))
        if notwin_split(x) is None:
            continue
        m = {k: np.round(rng.normal(0, 1, n), 1) for k in ("p0", "p1")}
        w = np.where(rng.random(n) < 0.2, -np.inf, np.round(rng.normal(0, 1, n), 1))
        rp = R.RobustPass(m, 0.1, n)
        (_, a1, b1), (_, a2, b2) = rp.window(x.parts[0]), rp.window(x.parts[1].part)
        want = np.full(n + 1, -np.inf)
        for e in range(1, n + 1):
            for b in range(e):
                k = e - b
                if a1 <= k and (b1 is None or k <= b1):
                    inside = a2 <= k and (b2 is None or k <= b2)
                    v = min(m["p0"][b:e].min(), -m["p1"][b:e].min() if inside else np.inf)
                    want[e] = max(want[e], min(w[b], v))
        assert np.array_equal(rp.run(x, w), want), (x, n)


@st.composite
def bseq_charts(draw, kinds=("bseq", "notwin")):
    """seq(P, concurrent(B, seq(X, Y)), Q..) with P / Q bounded nodes, true or windows; the part
    sometimes in a choice; the whole sometimes the consequence, history or future of a
    premise-consequence chart."""
    names = NAMES[: draw(st.sampled_from([1, 2, 3]))]
    outer = timed(names) | st.just(TRUE) | windows(names)
    part = draw(st.one_of([{"bseq": bseqs, "notwin": notwins}[k](names) for k in kinds]))
    chart = in_sequence(draw, names, outer, part)
    return placed(draw, names, chart)


@settings(max_examples=80 * SCALE, **FIXED)
@given(bseq_charts(), st.integers(1, 8), st.sampled_from([0.1, 0.5, 1.0]), st.data())
def test_bseq_charts_against_the_reference(chart, n, dt, data):
    check_against_reference(chart, n, dt, data)


@settings(max_examples=20 * SCALE, **FIXED)
@given(bseq_charts(("bseq",)), st.sampled_from([1.0, 10.0, 50.0, 200.0, 1000.0]), st.sampled_from([0.5, 1.0, 3.0]),
       st.data())
def test_bseq_charts_at_rates(chart, hz, seconds, data):
    check_at_rates(chart, hz, seconds, data)


#: the bisection's clocked automaton of a negated bounded window inside a concurrency grows with the
#: bounds in samples: traces of at most 1 s here (a 3 s draw once took minutes)
@settings(max_examples=15 * SCALE, **FIXED)
@given(bseq_charts(("notwin",)), st.sampled_from([1.0, 10.0, 50.0, 200.0, 1000.0]), st.sampled_from([0.5, 1.0]),
       st.data())
def test_notwin_charts_at_rates(chart, hz, seconds, data):
    check_at_rates(chart, hz, seconds, data)


def test_cases():
    a, b, c, d = anode("p0"), anode("p1", 0.2, 0.5), anode("p2"), anode("p3")
    assert R.plan(Seq((a, Concurrent((b, Seq((c, Concurrent((d, a)))))), a))) == "forward"  # stop 36: None
    assert R.plan(Seq((a, Concurrent((b, Seq((TRUE, TRUE)))), a))) == "forward"
    assert R.plan(Seq((a, Concurrent((b, Seq((c, d, a)))), a))) == "forward"  # three parts: robust_chain (stop 38)
    assert R.plan(Seq((a, Concurrent((b, Seq((c, b)))), a))) is None  # a bounded part in the sequence
    assert R.plan(Seq((a, Concurrent((Not(b), c)), a))) == "forward"  # a negated bounded window beside a window
    assert R.plan(Seq((a, Concurrent((Not(b), Seq((c, d)))), a))) == "forward"  # beside a sequence: robust_chain
    assert lengths(2, 9, 4, 5) == ([(2, 3), (6, 9)], (4, 5)) and lengths(2, None, 4, None) == ([(2, 3)], (4, None))
    assert lengths(6, 9, 1, 5) == ([(6, 9)], None) and lengths(1, 3, 4, None) == ([(1, 3)], None)
    assert bseq_split(Concurrent((c, Seq((c, d))))) is None  # no bound: the max-min automaton's


@pytest.mark.parametrize("hz", [10.0, 50.0])  # 1 kHz: 150 s of the bisection (its clocked automaton)
def test_bench_chart_takes_the_pass(hz):
    """The benchmark's ``conc-bseq`` chart: read by the pass, equal to the bisection."""
    chart = Seq((anode("p0"), Concurrent((anode("p1", 1.0, 3.0), Seq((anode("p2"), Concurrent(
        (anode("p3"), anode("p0"))))))), anode("p3")))
    check_bench_chart(chart, hz)
