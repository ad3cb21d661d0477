"""Issue 26 stop 35: the rewrite that drops wrappers and ``not W`` as an automaton factor.

- The rewrite alone (``tsc_core.robust_nnf.simplify`` / ``normal``): on generated charts the
  rewritten chart's reference value equals the chart's on every trace, and no one-part
  ``seq`` / ``choice`` / ``concurrent``, nested same-kind one or ``true`` in a concurrency is left.
- ``not W`` (``W`` a window without duration bounds) inside a max-min automaton: the transfer
  and the meet against the max over every start and end of ``tests/reference.py``'s value;
  charts with such a concurrency between other parts (bounds in seconds on them), in choices and
  under a premise-consequence, against the reference (short traces), the bisection (1 Hz to
  1 kHz, the meet and the forward transfer both), irregular sample times (``check_trace``), and
  online after every sample.

Equality is ``==`` on floats (the sign of a zero result is open: tsc_core.robust's module doc).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import reference as ref
from abstract_trace import NAMES, anode, signals_of
from hypothesis import given, reject, settings
from hypothesis import strategies as st
from test_robust_nfa import reference_transfer, timed
from test_robust_pass import MARGIN, SCALE, SETTINGS, big_charts, compiled, walks

from tsc_core import robust as R
from tsc_core import robust_meet as M
from tsc_core import robust_nfa as N
from tsc_core import robust_online as RO
from tsc_core.robust_nnf import normal, simplify
from tsc_core.semantics.automata import TooLargeError
from tsc_core.semantics.monitor import check_trace, robustness
from tsc_core.syntax.charts import TRUE, Choice, Concurrent, Not, PremiseConsequence, Seq, iter_nodes


def _no_wrappers(x) -> bool:
    if isinstance(x, PremiseConsequence):
        return all(_no_wrappers(p) for p in (x.history, x.future, x.consequence))
    if isinstance(x, Not):
        return not isinstance(x.part, Not) and _no_wrappers(x.part)
    parts = getattr(x, "parts", None)
    if parts is None:
        return True
    if len(parts) == 1 or any(type(p) is type(x) for p in parts):
        return False
    if not isinstance(x, Seq) and len(set(parts)) < len(parts):  # a repeat counts once in a choice or concurrency
        return False
    if isinstance(x, Concurrent) and TRUE in parts or isinstance(x, Choice) and TRUE in parts:
        return False
    return all(_no_wrappers(p) for p in parts)


@settings(max_examples=120 * SCALE, **SETTINGS)
@given(big_charts(), st.integers(1, 7), st.sampled_from([0.5, 1.0]), st.data())
def test_simplify_keeps_the_value(chart, n, dt, data):
    names = sorted({nd.name for nd in iter_nodes(chart)})
    margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in names}
    want = ref.robustness(chart, margins, n, dt)
    for out in (simplify(chart), normal(chart)):
        assert _no_wrappers(out)
        assert ref.robustness(out, margins, n, dt) == want


def test_simplify_cases():
    a, b = anode("p0"), anode("p1", 0.2)
    nt = Not(TRUE)
    assert simplify(Seq((Seq((a,)),))) == a
    assert simplify(Seq((a, Seq((b, a))))) == Seq((a, b, a))
    assert simplify(Concurrent((a, TRUE, a))) == a
    assert simplify(Choice((a, nt))) == a and simplify(Choice((b, TRUE))) == TRUE
    assert simplify(Seq((a, nt))) == nt and simplify(Concurrent((a, Seq((nt,))))) == nt
    assert simplify(Not(Not(Seq((a,))))) == a
    x = Seq((a, b))
    assert simplify(x) is x  # nothing to drop: the same object


def free(names):
    """Unbounded parts, and ``not W`` of unbounded windows: what the automaton covers since stop 35."""
    node = st.sampled_from([anode(k) for k in names])
    window = node | st.builds(lambda a, b: Concurrent((a, b)), node, node | st.just(TRUE))
    leaf = node | st.just(TRUE) | st.builds(Not, window)
    return st.recursive(
        leaf,
        lambda inner: st.builds(lambda xs: Seq(tuple(xs)), st.lists(inner, min_size=2, max_size=3))
        | st.builds(lambda xs: Choice(tuple(xs)), st.lists(inner, min_size=2, max_size=2))
        | st.builds(lambda xs: Concurrent(tuple(xs)), st.lists(inner, min_size=2, max_size=2)),
        max_leaves=4,
    )


def _has_not(x) -> bool:
    return isinstance(x, Not) or any(_has_not(p) for p in getattr(x, "parts", ()))


@st.composite
def neg_parts(draw, names):
    """A concurrency with a ``not W`` inside that only the new automaton factor covers."""
    x = Concurrent(tuple(draw(st.lists(free(names), min_size=2, max_size=3))))
    if not _has_not(x):
        x = Concurrent((*x.parts, Not(anode(names[-1]))))
    if not N.nfa_ok(x, True):
        reject()
    return x


def in_sequence(draw, names, outer, part):
    """seq(X, part, Y..) with X / Y drawn from ``outer``, ``part`` sometimes in a choice with a
    bounded node (the generated charts of the robust tests that cover one new shape)."""
    if draw(st.booleans()):
        part = Choice((part, draw(timed(names))))
    return Seq((draw(outer), part, *draw(st.lists(outer, min_size=0, max_size=2))))


def placed(draw, names, chart):
    """``chart`` as it is, or the consequence, history or future of a premise-consequence chart."""
    where = draw(st.sampled_from(["basic", "basic", "consequence", "history", "future"]))
    if where == "consequence":
        return PremiseConsequence(draw(timed(names) | st.just(TRUE)), TRUE, chart)
    if where == "history":
        return PremiseConsequence(chart, TRUE, draw(timed(names)))
    if where == "future":
        return PremiseConsequence(draw(timed(names)), chart, draw(timed(names)))
    return chart


@st.composite
def neg_charts(draw):
    """seq(X, conc, Y..) with ``conc`` from :func:`neg_parts`, X / Y bounded nodes, true or free
    parts; the concurrency sometimes in a choice; the whole sometimes the consequence, history or
    future of a premise-consequence chart."""
    names = NAMES[: draw(st.sampled_from([1, 2, 3]))]
    outer = timed(names) | st.just(TRUE) | free(names)
    return placed(draw, names, in_sequence(draw, names, outer, draw(neg_parts(names))))


@settings(max_examples=100 * SCALE, **SETTINGS)
@given(st.data())
def test_transfer_and_meet_with_negated_windows(data):
    """``nfa_transfer`` against the max over every start of the reference; ``nfa_meet`` against
    the max over every start and end (weights with ties and infinities)."""
    names = NAMES[: data.draw(st.sampled_from([1, 2, 3]))]
    x = data.draw(neg_parts(names))
    assert N.nfa_ok(x, True) and not N.nfa_ok(x)
    n = data.draw(st.integers(1, 8))
    margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in names}
    w = np.array(data.draw(st.lists(MARGIN, min_size=n, max_size=n)))
    z = np.array(data.draw(st.lists(MARGIN, min_size=n + 1, max_size=n + 1)))
    want = reference_transfer(x, margins, w, n)
    arrays = {k: np.asarray(v, dtype=float) for k, v in margins.items()}
    assert np.array_equal(N.nfa_transfer(x, arrays, w), want), x
    assert M.nfa_meet(x, arrays, w, z) == np.minimum(want, z).max(), x


def pass_values(c, marg):
    """The pass (no fallback) with the meet where it fits, and with the forward transfer only."""
    old = M.MEET_MAX
    try:
        got = R.robustness_value(c, marg)
        M.MEET_MAX = 0
        fwd = R.robustness_value(c, marg)
    finally:
        M.MEET_MAX = old
    return got, fwd


def online_value(c, marg):
    on = RO.OnlineRobustness(c)
    v = -np.inf
    for i in range(len(marg[0])):
        v = on.step([m[i] for m in marg])
    return v


def streams_online(chart) -> bool:
    how, read = R.plan_chart(chart)
    return how == "forward" or RO.online_pc_supported(read)


def check_against_reference(chart, n: int, dt: float, data, plain_only: bool = True, bisection: bool = True) -> None:
    """The pass (and the bisection, and online where it streams) against tests/reference.py on
    short generated margins; ``plain_only``: the pass reads the chart without a rewrite."""
    if plain_only:
        assert R.plan(chart) is not None  # the pass alone
    c = compiled(chart, dt)
    names = sorted({nd.name for nd in iter_nodes(chart)})
    margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in names}
    marg = [np.asarray(margins[k], dtype=float) for k in c.node_names]
    want = ref.robustness(chart, margins, n, dt)
    assert pass_values(c, marg) == (want, want)
    if bisection:
        assert robustness(c, marg) == want
    if streams_online(chart):
        assert online_value(c, marg) == want


def check_at_rates(chart, hz: float, seconds: float, data, irregular: bool = True) -> None:
    """Long traces (bounds in seconds, up to 300 samples: the bisection is slow) against the
    bisection; ``irregular``: irregular sample times give the same value (bounds count samples)."""
    dt = 1.0 / hz
    n = max(1, min(300, int(round(seconds * hz))))
    c = compiled(chart, dt)
    m = data.draw(walks(len(c.node_names), n))
    marg = [m[j] for j in range(len(c.node_names))]
    try:
        want = robustness(c, marg)
    except TooLargeError:
        reject()
    assert pass_values(c, marg) == (want, want)
    if irregular:
        times = np.cumsum(np.random.default_rng(n).uniform(0.2 * dt, 3 * dt, n))
        sig = signals_of({name: marg[j] for j, name in enumerate(c.node_names)})
        assert check_trace(c, sig, times, dt).robustness == want
    if streams_online(chart) and n <= 120:
        assert online_value(c, marg) == want


@settings(max_examples=80 * SCALE, **SETTINGS)
@given(neg_charts(), st.integers(1, 8), st.sampled_from([0.1, 0.5, 1.0]), st.data())
def test_negated_factor_charts_against_the_reference(chart, n, dt, data):
    check_against_reference(chart, n, dt, data)


@settings(max_examples=50 * SCALE, **SETTINGS, derandomize=True)  # a random draw once hit the verdict search budget (TooLargeError)
@given(neg_charts(), st.sampled_from([1.0, 10.0, 50.0, 200.0, 1000.0]), st.sampled_from([0.5, 1.0, 3.0]), st.data())
def test_negated_factor_charts_at_rates(chart, hz, seconds, data):
    check_at_rates(chart, hz, seconds, data)


def check_bench_chart(chart, hz: float) -> None:
    """A benchmark chart of scripts/bench_robustness.py: read by the pass, equal to the bisection
    on a seeded random walk of 4 s of margins at ``hz``."""
    assert R.plan(chart) == "forward"
    c = compiled(chart, 1.0 / hz)
    rng = np.random.default_rng(7)
    m = np.round(np.cumsum(rng.normal(0, 0.1, (4, int(4 * hz))), axis=1), 2)
    marg = [m[c.node_names.index(k)] for k in c.node_names]
    assert pass_values(c, marg) == (robustness(c, marg),) * 2


@pytest.mark.parametrize("hz", [10.0, 1000.0])
def test_bench_chart_takes_the_pass(hz):
    """The benchmark's ``conc-not`` chart: read by the pass (the meet), equal to the bisection."""
    b, c, d = anode("p1"), anode("p2"), anode("p3")
    chart = Seq((anode("p0", 1.0, 4.0), Concurrent((Seq((b, c)), Not(d))), anode("p2", 1.0, 3.0)))
    check_bench_chart(chart, hz)


@st.composite
def tracked_neg_charts(draw):
    """Premise-consequence charts whose future has a ``not W`` factor (online ``TrackedPC``, since
    stop 35): a bounded or true history, a consequence of unbounded nodes, ``true`` and ``not X``
    (``X`` unbounded) under choice and concurrency."""
    names = NAMES[: draw(st.sampled_from([1, 2, 3]))]
    future = draw(free(names))
    if not _has_not(future):
        future = Concurrent((future, Not(anode(names[-1]))))
    node = st.sampled_from([anode(k) for k in names])
    plain = node | st.builds(lambda a, b: Seq((a, b)), node, node)
    leaf = node | st.just(TRUE) | st.builds(Not, plain)
    two = functools.partial(st.lists, min_size=2, max_size=2)
    cons = draw(st.recursive(leaf, lambda inner: st.builds(lambda xs: Choice(tuple(xs)), two(inner))
                             | st.builds(lambda xs: Concurrent(tuple(xs)), two(inner)), max_leaves=3))
    chart = PremiseConsequence(draw(timed(names) | st.just(TRUE)), future, cons)
    if not RO.online_pc_supported(chart):
        reject()
    return chart


@settings(max_examples=40 * SCALE, **SETTINGS)
@given(tracked_neg_charts(), st.sampled_from([1.0, 10.0, 200.0]), st.integers(1, 40), st.data())
def test_online_future_with_negated_window(chart, hz, n, data):
    """Online after every sample against the offline pass of the prefix (no fallback), and the
    last value against the bisection and (on up to 8 samples) the reference."""
    c = compiled(chart, 1.0 / hz)
    k = len(c.node_names)
    m = data.draw(walks(k, n))
    on = RO.OnlineRobustness(c)
    for i in range(n):
        v = on.step([m[j, i] for j in range(k)])
        assert v == R.robustness_value(c, [m[j, : i + 1] for j in range(k)])
    assert v == robustness(c, [m[j] for j in range(k)])
    if n <= 8:
        assert v == ref.robustness(chart, {name: list(m[j]) for j, name in enumerate(c.node_names)}, n, 1.0 / hz)
