"""Issue 26 stop 38: a duration-bounded window beside a sequence of ``k >= 2`` unbounded windows, and
windows beside such a sequence and one ``not V``, both ends free, in the single pass
(``tsc_core.robust_chain``).

- The transfers alone (``chain_transfer`` offline, ``ChainStream`` online) against their defining
  formula, enumerated over every start and cut, on seeded draws (1-13 samples, bounds of 1 to 21
  samples, chains of 1 to 4 parts, with and without the ``not V`` hit), and against a plain per-start
  run of the chain on longer draws (20-160 samples: the multi-block scans).
- The parts through :class:`tsc_core.robust.RobustPass` against the max over every start of
  ``tests/reference.py``'s value.
- Charts with such a part between other parts, in a choice and under a premise-consequence chart:
  against the reference (short traces; the pass, the bisection, online where it streams) and the
  bisection (1 Hz to 1 kHz, irregular sample times).

Equality is ``==`` on floats (the sign of a zero result is open: tsc_core.robust's module doc).
"""

from __future__ import annotations

import itertools

import numpy as np
from abstract_trace import NAMES, anode
from hypothesis import given, reject, settings
from hypothesis import strategies as st
from test_robust_bseq import FIXED, HIS_T, LOS_T, bounded, windows
from test_robust_negauto import check_against_reference, check_at_rates, in_sequence, placed
from test_robust_nfa import reference_transfer, timed
from test_robust_pass import SCALE

from tsc_core import robust as R
from tsc_core.robust_bseq import bseq_split, seqnot_split
from tsc_core.robust_chain import ChainStream, chain_transfer
from tsc_core.syntax.charts import TRUE, Concurrent, Not, Seq


def _formula(w, xs, lo, hi, q=None):
    """``max_b min(w[b], max over cuts of min_j min(xs[j] on its segment)[, max q[b:e]])``, enumerated."""
    n, k = len(w), len(xs)
    out = np.full(n + 1, -np.inf)
    for e in range(1, n + 1):
        for b in range(0 if hi is None else max(0, e - hi), e - lo + 1):
            ms = [(b, *c, e) for c in itertools.combinations(range(b + 1, e), k - 1)]
            v = max((min(xs[j][m[j] : m[j + 1]].min() for j in range(k)) for m in ms), default=-np.inf)
            out[e] = max(out[e], min(w[b], v, np.inf if q is None else q[b:e].max()))
    return out


def _per_start(w, xs, lo, hi, q=None):
    """The chain run from every start on its own (state values after each sample), plain Python."""
    n, k = len(w), len(xs)
    out = np.full(n + 1, -np.inf)
    for b in range(n):
        v = {(j, h): -np.inf for j in range(k + 1) for h in (0, 1)}
        v[(0, 0)] = w[b]
        for i in range(b, n):
            hit = -np.inf if q is None else q[i]
            new = {}
            for j in range(1, k + 1):
                stay0, stay1 = (v[(j, 0)], v[(j, 1)]) if i > b else (-np.inf, -np.inf)
                go0, go1 = (v[(j - 1, 0)], v[(j - 1, 1)]) if j > 1 or i == b else (-np.inf, -np.inf)
                new[(j, 0)] = min(xs[j - 1][i], max(stay0, go0))
                new[(j, 1)] = min(xs[j - 1][i], max(stay1, go1, min(max(stay0, go0), hit)))
            v = {**{(0, h): -np.inf for h in (0, 1)}, **new}
            if lo <= i + 1 - b and (hi is None or i + 1 - b <= hi):
                out[i + 1] = max(out[i + 1], v[(k, 0 if q is None else 1)])
    return out


def _draw(rng, n, k):
    return [np.where(rng.random(n) < 0.1, -np.inf, np.round(rng.normal(0, 1, n), 1)) for _ in range(k)]


def _check(w, xs, lo, hi, q, want):
    assert np.array_equal(chain_transfer(w, xs, lo, hi, q), want), (w, xs, lo, hi, q)
    k = len(xs)
    s = ChainStream(lo, hi, [], [[j] for j in range(k)], None if q is None else [k])
    row = [[x[i] for x in xs] + ([] if q is None else [-q[i]]) for i in range(len(w))]
    assert [s.step(w[i], row[i]) for i in range(len(w))] == list(want[1:]), (w, xs, lo, hi, q)


def test_transfer_against_the_formula_on_seeded_traces():
    """500 seeded draws (1-13 samples, 1-4 parts, half with the hit of ``not V``), offline and online."""
    rng = np.random.default_rng(38)
    for i in range(500):
        n, k = int(rng.integers(1, 14)), int(rng.integers(1, 5 if i % 2 else 4))
        w, *xs = _draw(rng, n, k + 1)
        q = _draw(rng, n, 1)[0] if i % 2 == 0 else None
        lo = int(rng.integers(1, 8))
        hi = None if rng.random() < 0.2 else lo + int(rng.integers(-1, 14))
        _check(w, xs, lo, hi, q, _formula(w, xs, lo, hi, q))


def test_transfer_on_longer_seeded_traces():
    """40 seeded draws of 20-160 samples (several blocks of both windows and of the scans' own blocks),
    bounds up to 100 samples, starts weighing ``-inf`` before a random sample: against the run per start."""
    rng = np.random.default_rng(380)
    for i in range(40):
        n, k = int(rng.integers(20, 161)), int(rng.integers(2, 5))
        w, *xs = _draw(rng, n, k + 1)
        if rng.random() < 0.3:
            w[: int(rng.integers(0, n))] = -np.inf
        q = _draw(rng, n, 1)[0] if i % 2 else None
        lo = int(rng.integers(1, 40))
        hi = None if rng.random() < 0.2 else lo + int(rng.integers(-1, 60))
        _check(w, xs, lo, hi, q, _per_start(w, xs, lo, hi, q))


@st.composite
def chain_parts(draw, names, los=tuple(LOS_T), his=tuple(HIS_T)):
    """``concurrent(B, seq(X1..Xk))`` (k 3 or 4) or ``concurrent(W.., seq(X1..Xk), not V)`` (k 2 or 3,
    a bound on a window or on V) in any order, the X and W windows without bounds."""
    if draw(st.booleans()):
        parts = [draw(bounded(names, los, his)), Seq(tuple(draw(st.lists(windows(names), min_size=3, max_size=4))))]
    else:
        one = bounded(names, los, his) | windows(names)
        parts = [Seq(tuple(draw(st.lists(windows(names), min_size=2, max_size=3)))), Not(draw(one))]
        parts += draw(st.lists(one, max_size=1))
    if draw(st.booleans()):
        parts.append(draw(timed(names) | windows(names)))
    x = Concurrent(tuple(draw(st.permutations(parts))))
    if bseq_split(x) is None and seqnot_split(x) is None:
        reject()
    return x


@settings(max_examples=60 * SCALE, **FIXED)
@given(st.data())
def test_parts_against_every_start(data):
    names = NAMES[: data.draw(st.sampled_from([1, 3, 4]))]
    x = data.draw(chain_parts(names))
    assert R.supported(x, False)
    n = data.draw(st.integers(1, 10))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    margins = {k: list(np.round(rng.normal(0, 1, n), 1)) for k in names}
    w = np.where(rng.random(n) < 0.2, -np.inf, np.round(rng.normal(0, 1, n), 1))
    want = reference_transfer(x, margins, w, n, 0.1)
    rp = R.RobustPass({k: np.asarray(v, dtype=float) for k, v in margins.items()}, 0.1, n)
    assert np.array_equal(rp.run(x, w), want), x
    assert rp.final(x, w) == want[n], x


@st.composite
def chain_charts(draw):
    """seq(P, part, Q..) with ``part`` from :func:`chain_parts`, P / Q bounded nodes, true or windows; the
    part sometimes in a choice; the whole sometimes a premise-consequence chart's consequence, history or future."""
    names = NAMES[: draw(st.sampled_from([1, 2, 3]))]
    outer = timed(names) | st.just(TRUE) | windows(names)
    return placed(draw, names, in_sequence(draw, names, outer, draw(chain_parts(names, los=(None, 0.5, 1.0, 2.0),
                                                                                 his=(None, 0.5, 1.0, 2.0, 3.0)))))


@settings(max_examples=40 * SCALE, **FIXED)
@given(chain_charts(), st.integers(1, 7), st.sampled_from([0.1, 0.5, 1.0]), st.data())
def test_chain_charts_against_the_reference(chart, n, dt, data):
    check_against_reference(chart, n, dt, data)


@settings(max_examples=10 * SCALE, **FIXED)
@given(chain_charts(), st.sampled_from([1.0, 10.0, 50.0, 200.0, 1000.0]), st.sampled_from([0.5, 1.0]), st.data())
def test_chain_charts_at_rates(chart, hz, seconds, data):
    check_at_rates(chart, hz, seconds, data)


def test_cases():
    a, b, c, d = anode("p0"), anode("p1", 0.2, 0.5), anode("p2"), anode("p3")
    assert R.plan(Seq((a, Concurrent((b, Seq((c, d, a)))), a))) == "forward"  # stop 37: None
    assert R.plan(Seq((a, Concurrent((b, Seq((TRUE, c, c)))), a))) == "forward"
    assert R.plan(Seq((a, Concurrent((Seq((c, d)), Not(b))), a))) == "forward"  # stop 37: None
    assert R.plan(Seq((a, Concurrent((Seq((c, d, c)), Not(b), a)), a))) == "forward"
    assert R.plan(Seq((a, Concurrent((b, Seq((c, b, a)))), a))) is None  # a bounded part in the sequence
    assert R.plan(Seq((a, Concurrent((Seq((c, d)), Not(b), Not(c))), a))) is None  # two nots
    assert seqnot_split(Concurrent((Seq((c, d)), Not(c)))) is None  # no bound: the max-min automaton's


def test_seqnot_lengths_on_seeded_traces():
    """``concurrent(seq(X, Y[, Z]), not V, W)`` with W's lengths on both sides of V's (two ranges outside,
    one inside), 60 seeded draws through the pass against the max over every start of the reference."""
    rng = np.random.default_rng(381)
    for i in range(60):
        n = int(rng.integers(4, 11))
        lo2 = float(rng.choice([0.2, 0.3]))
        v, wn = anode("p2", lo2, lo2 + float(rng.choice([0.0, 0.1]))), anode("p3", None, float(rng.choice([0.7, 0.9])))
        seq = Seq(tuple(anode(k) for k in ("p0", "p1", "p0")[: 2 + i % 2]))
        x = Concurrent((seq, Not(v), wn))
        margins = {k: list(np.round(rng.normal(0, 1, n), 1)) for k in ("p0", "p1", "p2", "p3")}
        w = np.where(rng.random(n) < 0.2, -np.inf, np.round(rng.normal(0, 1, n), 1))
        rp = R.RobustPass({k: np.asarray(a, dtype=float) for k, a in margins.items()}, 0.1, n)
        assert np.array_equal(rp.run(x, w), reference_transfer(x, margins, w, n, 0.1)), x
