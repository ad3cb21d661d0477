"""The single-pass robustness (tsc_core.robust) against the bisection and the plain reference.

Equality is ``==`` on floats: bit for bit, except that the sign of a zero result is defined by
neither path (see the tsc_core.robust module doc). Generators:

- short traces (n <= 10) on generated charts, larger than the shipped ones (up to 16 leaves,
  nesting depth 6), against ``tests/reference.py`` and the bisection;
- long traces at 1 to 1,000 Hz with duration bounds in seconds (so up to hundreds of samples per
  bound), smooth random-walk margins with exact zeros and ties, against the bisection; once more
  with a tiny scan block so the blocked scans recurse;
- irregular sample times: the value does not read the times (bounds count samples);
- sequences with ``not W`` after the first part (``W`` a window), which the pass reads from
  weighted starts (robust_scan.window_not, itself against every start): against the reference,
  the bisection at 10 Hz to 1 kHz and the online value.

``TSC_ROBUST_EXAMPLES=10`` multiplies the examples, ``TSC_ROBUST_MAX_N=3000`` lengthens the long
traces (300 samples by default: the bisection reference is slow on them), for a harder run.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
import reference as ref
from abstract_trace import BOARD, NAMES, anode, signals_of
from hypothesis import HealthCheck, given, reject, settings
from hypothesis import strategies as st
from test_monitor_reference import basic_charts

from tsc_core import robust as R
from tsc_core import robust_online as RO
from tsc_core import robust_scan as RS
from tsc_core.semantics.automata import TooLargeError
from tsc_core.semantics.monitor import check_trace, compile_chart, robustness
from tsc_core.syntax.charts import TRUE, Choice, Concurrent, Not, PremiseConsequence, Seq, iter_nodes

SCALE = int(os.environ.get("TSC_ROBUST_EXAMPLES", "1"))
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def compiled(chart, dt):
    try:
        return compile_chart(chart, BOARD, dt)
    except TooLargeError:
        reject()


@st.composite
def big_charts(draw, bounds=(False, False, True)):
    names = NAMES[: draw(st.sampled_from([1, 2, 3, 4]))]
    if draw(st.booleans()):
        part = basic_charts(names, 6, 4, bounds)
        return PremiseConsequence(draw(part), draw(part), draw(part))
    return draw(basic_charts(names, 16, 6, bounds))


MARGIN = st.sampled_from([0.0, 0.0, 1.0, -1.0, 0.5, -0.5, 2.0, np.inf, -np.inf]) | st.floats(-5.0, 5.0)


@settings(max_examples=120 * SCALE, **SETTINGS)
@given(big_charts(), st.integers(1, 9), st.sampled_from([0.5, 1.0, 0.3]), st.data())
def test_pass_equals_reference_and_bisection(chart, n, dt, data):
    c = compiled(chart, dt)
    names = sorted({nd.name for nd in iter_nodes(chart)})
    margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in names}
    want = ref.robustness(chart, margins, n, dt)
    marg = [np.asarray(margins[k], dtype=float) for k in c.node_names]
    if not marg:
        return
    got = R.robustness_value(c, marg, robustness)
    assert got == want, (got, want)
    assert robustness(c, marg) == want
    res = check_trace(c, signals_of(margins), np.arange(n) * dt)
    assert res.robustness == want


DURS = [None, None, 0.0, 0.01, 0.05, 0.2, 0.5, 1.0, 2.0]
RATES = [1.0, 10.0, 50.0, 200.0, 1000.0]
MAX_N = int(os.environ.get("TSC_ROBUST_MAX_N", "300"))


@st.composite
def timed_node(draw, names):
    name = draw(st.sampled_from(names))
    lo = draw(st.sampled_from(DURS))
    hi = draw(st.sampled_from([d for d in DURS if d is None or lo is None or d >= lo]))
    return anode(name, lo, hi)


@st.composite
def timed_charts(draw):
    """Charts in the pass's fragment and outside it, with bounds in seconds."""
    names = NAMES[: draw(st.sampled_from([1, 2, 3]))]
    leaf = timed_node(names) | st.just(TRUE)
    part = st.recursive(
        leaf,
        lambda inner: st.builds(lambda xs: Seq(tuple(xs)), st.lists(inner, min_size=2, max_size=3))
        | st.builds(lambda xs: Choice(tuple(xs)), st.lists(inner, min_size=2, max_size=2))
        | st.builds(lambda xs: Concurrent(tuple(xs)), st.lists(inner, min_size=2, max_size=2))
        | st.builds(Not, inner),
        max_leaves=6,
    )
    if draw(st.booleans()):
        return PremiseConsequence(draw(part), draw(part), draw(part))
    return draw(part)


@st.composite
def walks(draw, k: int, n: int):
    """Smooth margins (random walks), rounded so that exact zeros and ties occur."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    step = draw(st.sampled_from([0.05, 0.2, 1.0]))
    m = np.cumsum(rng.normal(0, step, (k, n)), axis=1) + rng.normal(0, 1, (k, 1))
    return np.round(m, draw(st.sampled_from([1, 2, 6])))


def _long_case(chart, hz, seconds, data):
    dt = 1.0 / hz
    n = max(1, min(MAX_N, int(round(seconds * hz))))  # the bisection is slow on long timed traces
    c = compiled(chart, dt)
    if not c.node_names:
        return None
    marg = data.draw(walks(len(c.node_names), n))
    return c, [marg[j] for j in range(len(c.node_names))]


@settings(max_examples=60 * SCALE, **SETTINGS)
@given(timed_charts(), st.sampled_from(RATES), st.sampled_from([0.5, 1.0, 3.0]), st.data())
def test_pass_equals_bisection_at_rates(chart, hz, seconds, data):
    case = _long_case(chart, hz, seconds, data)
    if case is None:
        return
    c, marg = case
    try:
        want = robustness(c, marg)
    except TooLargeError:
        reject()
    assert R.robustness_value(c, marg, robustness) == want


@settings(max_examples=25 * SCALE, **SETTINGS)
@given(timed_charts(), st.sampled_from([50.0, 200.0]), st.data())
def test_pass_with_tiny_scan_blocks(chart, hz, data):
    case = _long_case(chart, hz, 1.0, data)
    if case is None:
        return
    c, marg = case
    try:
        want = robustness(c, marg)
    except TooLargeError:
        reject()
    old = RS.SCAN_BLOCK
    RS.SCAN_BLOCK = 4  # the blocked prefix scans recurse three levels deep
    try:
        assert R.robustness_value(c, marg, robustness) == want
    finally:
        RS.SCAN_BLOCK = old


def test_batched_rows_and_irregular_times():
    """(B, n) margins give one value per row; irregular sample times change nothing."""
    chart = PremiseConsequence(Seq((TRUE, anode("p0", 0.2, 0.5))), TRUE, Seq((anode("p1", 0.3), TRUE)))
    c = compile_chart(chart, BOARD, 0.1)
    rng = np.random.default_rng(3)
    m = np.round(np.cumsum(rng.normal(0, 0.3, (2, 3, 80)), axis=2), 2)
    both = R.robustness_value(c, [m[0], m[1]], robustness)
    assert both.shape == (3,)
    for r in range(3):
        assert both[r] == robustness(c, [m[0, r], m[1, r]])
    sig = {"e0.v": m[0, 0], "e1.v": m[1, 0]}
    regular = check_trace(c, sig, np.arange(80) * 0.1, 0.1)
    times = np.cumsum(rng.uniform(0.02, 0.2, 80))
    irregular = check_trace(c, sig, times, 0.1)
    assert irregular.robustness == regular.robustness == both[0]


def test_plan_covers_the_shipped_shapes():
    a, b, q = anode("p0"), anode("p1"), anode("p2")
    # both ends free: a max-min automaton without duration bounds (tsc_core.robust_nfa), else bisection
    assert R.plan(Seq((a, Concurrent((Seq((a, b)), Seq((b, a)))), q))) == "forward"
    assert R.plan(Seq((a, Concurrent((Seq((anode("p0", 0.2), b)), Seq((b, a)))), q))) is None
    assert R.plan(Seq((a, Not(Seq((a, b))), q))) == "forward"  # four running maxima (robust_notseq, stop 36)
    assert R.plan(Seq((a, Not(Seq((a, b, a))), q))) is None
    assert R.plan(Seq((a, Concurrent((a, b)), q))) == "forward"  # a concurrency of nodes is one node
    assert R.plan(Seq((a, Not(b)))) == "forward"  # a negated window from weighted starts (window_not)
    assert R.plan(Seq((a, Not(Concurrent((anode("p1", 0.2, 0.5), TRUE))), q))) == "forward"
    assert R.plan(Seq((a, Not(Choice((a, anode("p1", 0.2)))), q))) is None  # not X, X no window: the bisection
    assert R.plan(Seq((a, Not(Choice((a, b))), q))) == "forward"  # concurrent(not a, not b): an automaton
    assert R.plan(Seq((a, Not(Not(Choice((a, b)))), q))) == "forward"  # not not X is X (stop 34)
    assert R.plan(Seq((Not(Seq((a, b))), a))) == "forward"  # its start is fixed
    zipper = PremiseConsequence(a, TRUE, Concurrent((Seq((TRUE, q)), b)))
    assert R.plan(zipper) == "pc"


def test_result_decisive_and_atoms():
    """The decisive sample's signed margin is the value; atoms report the closest approach."""
    chart = PremiseConsequence(anode("p0"), TRUE, Seq((TRUE, anode("p1", 0.3))))
    c = compile_chart(chart, BOARD, 0.1)
    rng = np.random.default_rng(5)
    sig = {"e0.v": np.round(rng.normal(1, 1, 50), 3), "e1.v": np.round(rng.normal(0, 1, 50), 3)}
    res = R.robustness_result(c, sig, robustness)
    assert res.method == "pass"
    assert res.value == check_trace(c, sig, np.arange(50) * 0.1).robustness
    d = res.deciding
    assert d is not None and d.sign * d.margin == res.value
    j = c.node_names.index(d.node)
    assert sig[f"e{j}.v"][d.index] == d.margin
    assert {a.node for a in res.atoms} == set(c.node_names)
    for a in res.atoms:
        m = sig[f"e{a.node[1:]}.v"]
        assert a.closest_margin == m[np.argmin(np.abs(m))]
        assert a.decisive_margin == m[d.index]
    assert res.node_closest["p1"][1] == sig["e1.v"][np.argmin(np.abs(sig["e1.v"]))]


@settings(max_examples=60 * SCALE, **SETTINGS)
@given(timed_charts(), st.sampled_from([1.0, 10.0, 50.0, 200.0]), st.integers(1, 60), st.data())
def test_online_running_robustness_equals_prefixes(chart, hz, n, data):
    """OnlineRobustness after every sample = the offline pass (and the bisection) of that prefix."""
    if R.plan(chart) != "forward":
        return
    c = compiled(chart, 1.0 / hz)
    if not c.node_names:
        return
    m = data.draw(walks(len(c.node_names), n))
    on = RO.OnlineRobustness(c)
    k = len(c.node_names)
    for i in range(n):
        v = on.step([m[j, i] for j in range(k)])
        assert v == R.robustness_value(c, [m[j, : i + 1] for j in range(k)], robustness)
    assert v == robustness(c, [m[j] for j in range(k)])
    on.reset()
    assert on.step([m[j, 0] for j in range(k)]) == R.robustness_value(c, [m[j, :1] for j in range(k)], robustness)


def test_online_refuses_premise_consequence_outside_its_fragment():
    for chart in (PremiseConsequence(anode("p0"), TRUE, Seq((anode("p0"), anode("p1")))),
                  PremiseConsequence(anode("p0"), anode("p1", 0.2), anode("p1")),
                  PremiseConsequence(anode("p0"), TRUE, Choice((anode("p1", 0.2), anode("p2"))))):
        assert not RO.online_pc_supported(chart)
        c = compile_chart(chart, BOARD, 0.1)
        with pytest.raises(NotImplementedError, match="online robustness covers basic charts"):
            RO.OnlineRobustness(c)


@st.composite
def online_pc_charts(draw, names=None):
    """Premise-consequence charts in :func:`online_pc_supported`'s fragment: a history the forward
    pass reads, the future true, a consequence of windows, seq(true, W), seq(W, true), not X and
    concurrency (nested), bounds in seconds."""
    names = names or NAMES[: draw(st.sampled_from([1, 2, 3]))]
    node = timed_node(names)
    window = node | st.just(TRUE) | st.builds(lambda a, b: Concurrent((a, b)), node, node | st.just(TRUE))
    positive = _basic_timed(names)
    leaf = (window | st.builds(lambda w: Seq((TRUE, w)), window) | st.builds(lambda w: Seq((w, TRUE)), window)
            | st.builds(Not, positive.filter(lambda p: R.supported(p, False))))
    cons = st.recursive(leaf, lambda inner: st.builds(lambda xs: Concurrent(tuple(xs)), st.lists(inner, min_size=2,
                                                                                                   max_size=3)),
                        max_leaves=5)
    history = draw(_basic_timed(names).filter(R.supported))
    chart = PremiseConsequence(history, TRUE, draw(cons))
    assert RO.online_pc_supported(chart)
    return chart


def _basic_timed(names):
    leaf = timed_node(names) | st.just(TRUE)
    return st.recursive(
        leaf,
        lambda inner: st.builds(lambda xs: Seq(tuple(xs)), st.lists(inner, min_size=2, max_size=3))
        | st.builds(lambda xs: Choice(tuple(xs)), st.lists(inner, min_size=2, max_size=2))
        | st.builds(lambda xs: Concurrent(tuple(xs)), st.lists(inner, min_size=2, max_size=2))
        | st.builds(Not, inner),
        max_leaves=5,
    )


@settings(max_examples=80 * SCALE, **SETTINGS)
@given(online_pc_charts(), st.sampled_from([0.1, 0.25, 0.5]), st.integers(1, 9), st.data())
def test_online_pc_equals_reference_on_every_prefix(chart, dt, n, data):
    """Premise-consequence online: after every sample, tests/reference.py's value of the prefix."""
    c = compiled(chart, dt)
    names = sorted({nd.name for nd in iter_nodes(chart)})
    margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in names}
    on = RO.OnlineRobustness(c)
    rows = [[margins[k][i] for k in c.node_names] for i in range(n)]
    for i in range(n):
        v = on.step(rows[i])
        want = ref.robustness(chart, {k: margins[k][: i + 1] for k in names}, i + 1, dt)
        assert v == want, (i, v, want)


@settings(max_examples=30 * SCALE, **SETTINGS)
@given(online_pc_charts(), st.sampled_from([10.0, 50.0, 200.0, 1000.0]), st.integers(1, 120), st.data())
def test_online_pc_equals_offline_pass_at_rates(chart, hz, n, data):
    """Long windows (bounds of up to hundreds of samples): after every sample, the offline pass
    of the prefix (itself held to the reference and the bisection above)."""
    c = compiled(chart, 1.0 / hz)
    k = len(c.node_names)
    if not k:  # no views: the offline value has no margins to read (the short test covers it)
        return
    m = data.draw(walks(k, n))
    on = RO.OnlineRobustness(c)
    for i in range(n):
        v = on.step([m[j, i] for j in range(k)])
        assert v == R.robustness_value(c, [m[j, : i + 1] for j in range(k)], robustness), i


def test_online_monitor_tracks_robustness():
    """OnlineMonitor(..., robustness=True): per trace of a batch, the prefix values; reset and
    get_state / set_state carry the streams."""
    from tsc_core.semantics.monitor import OnlineMonitor

    chart = Seq((anode("p0", 0.2, 0.6), Concurrent((anode("p1"), anode("p0"))), anode("p2", 0.3)))
    c = compile_chart(chart, BOARD, 0.1)
    rng = np.random.default_rng(7)
    m = np.round(np.cumsum(rng.normal(0, 0.4, (3, 2, 40)), axis=2), 1)  # view, trace, sample
    mon = OnlineMonitor(c, 2, robustness=True)
    saved = None
    for i in range(40):
        mon.step({f"e{j}.v": m[j, :, i] for j in range(3)})
        for b in range(2):
            assert mon.robustness[b] == robustness(c, [m[j, b, : i + 1] for j in range(3)])
        if i == 19:
            saved = mon.get_state()
    mon.set_state(saved)
    assert mon.robustness[0] == robustness(c, [m[j, 0, :20] for j in range(3)])
    mon.reset(np.array([True, False]))
    assert mon.robustness[0] == -np.inf and mon.robustness[1] == robustness(c, [m[j, 1, :20] for j in range(3)])
    with pytest.raises(ValueError, match="robustness=True"):
        _ = OnlineMonitor(c, 1).robustness


def test_shipped_charts_plans():
    """Every shipped chart is read by the single pass, the literal Fig. 2b script (a concurrency of
    sequences between two nodes, no duration bounds) through a max-min automaton."""
    from tsc_core import CHARTS_DIR, load_chart

    plans = {p.stem: R.plan(load_chart(p).chart) for p in sorted(CHARTS_DIR.glob("*.yaml"))}
    assert plans["zipper_script"] == "forward"
    assert all(v is not None for v in plans.values()), plans


@settings(max_examples=200 * SCALE, **SETTINGS)
@given(st.integers(1, 70), st.integers(1, 12), st.one_of(st.none(), st.integers(0, 40)), st.data())
def test_window_node_against_every_start(k, lo, extra, data):
    """The node transfer on weights per start (trimmed to the weights that are not -inf, blocks of
    the window for a maximum duration) against the max over every admissible start."""
    hi = None if extra is None else lo + extra
    vals = st.sampled_from([-np.inf, np.inf, 0.0, 1.0, -1.0]) | st.floats(-3, 3)
    w = np.array(data.draw(st.lists(vals, min_size=k, max_size=k)))
    m = np.array(data.draw(st.lists(vals, min_size=k, max_size=k)))
    want = np.full(k + 1, -np.inf)
    for e in range(1, k + 1):
        for b in range(e):
            if lo <= e - b and (hi is None or e - b <= hi):
                want[e] = max(want[e], min(w[b], m[b:e].min()))
    assert np.array_equal(RS.window_node(w, m, lo, hi), want)
    assert np.array_equal(R.RobustPass({}, None, k).node(m, lo, hi, w), want)


@settings(max_examples=60 * SCALE, **SETTINGS)
@given(st.integers(0, 30), st.integers(1, 8), st.sampled_from([None, 0, 1, 2, 5, 12]), st.data())
def test_window_not_against_every_start(k, lo, hi, data):
    """``not W`` from weighted starts: max_b min(w[b], -rob(W, [b, e))), every start tried."""
    w = np.array(data.draw(st.lists(MARGIN, min_size=k, max_size=k)), dtype=float)
    q = np.array(data.draw(st.lists(MARGIN, min_size=k, max_size=k)), dtype=float)
    want = np.full(k + 1, -np.inf)
    for e in range(1, k + 1):
        for b in range(e):
            inside = lo <= e - b and (hi is None or e - b <= hi)
            want[e] = max(want[e], min(w[b], q[b:e].max() if inside else np.inf))
    assert np.array_equal(RS.window_not(w, q, lo, hi), want)


@st.composite
def later_not_charts(draw):
    """Sequences with ``not W`` (W a node with bounds, true, or a concurrency of them) after the
    first part, nested in choices; the pass reads them (before: the bisection), online too."""
    names = NAMES[: draw(st.sampled_from([1, 2, 3]))]
    node = timed_node(names)
    window = node | st.just(TRUE) | st.builds(lambda a, b: Concurrent((a, b)), node, node | st.just(TRUE))
    negated = st.builds(Not, window)
    part = node | st.just(TRUE) | negated | st.builds(lambda a, b: Choice((a, b)), node, negated)
    parts = draw(st.lists(part, min_size=1, max_size=3))
    chart = Seq((draw(part), draw(negated), *parts))
    return PremiseConsequence(draw(part), TRUE, chart) if draw(st.booleans()) else chart


@settings(max_examples=60 * SCALE, **SETTINGS)
@given(later_not_charts(), st.sampled_from([0.1, 0.5, 1.0]), st.integers(1, 8), st.data())
def test_later_not_equals_reference(chart, dt, n, data):
    assert R.plan(chart) is not None
    c = compiled(chart, dt)
    names = sorted({nd.name for nd in iter_nodes(chart)})
    margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in names}
    marg = [np.asarray(margins[k], dtype=float) for k in c.node_names]
    if not marg:  # no views: nothing for the pass to read (the check decides such a chart)
        return
    want = ref.robustness(chart, margins, n, dt)
    assert R.robustness_value(c, marg) == want  # no fallback: the pass alone
    if R.plan(chart) == "forward":
        on = RO.OnlineRobustness(c)
        for i in range(n):
            v = on.step([m[i] for m in marg])
        assert v == want


@settings(max_examples=12 * SCALE, **SETTINGS)
@given(later_not_charts(), st.sampled_from([10.0, 200.0, 1000.0]), st.data())
def test_later_not_equals_bisection_at_rates(chart, hz, data):
    case = _long_case(chart, hz, 0.3, data)
    if case is None:
        return
    c, marg = case
    try:
        want = robustness(c, marg)
    except TooLargeError:
        reject()
    assert R.robustness_value(c, marg) == want
    if R.plan(chart) == "forward":
        on = RO.OnlineRobustness(c)
        n = len(marg[0])
        for i in range(n):
            v = on.step([m[i] for m in marg])
            if i % 37 == 0 or i == n - 1:
                assert v == R.robustness_value(c, [m[: i + 1] for m in marg]), i


@st.composite
def double_not_charts(draw):
    """Sequences with ``not not X`` after the first part (``X`` a node with bounds, true, a window or
    a negated node), nested in choices, under a premise-consequence: the pass reads ``not not X``
    as ``X`` (issue 26 stop 34; before, with both ends free, the bisection)."""
    names = NAMES[: draw(st.sampled_from([1, 2, 3]))]
    node = timed_node(names)
    inner = node | st.just(TRUE) | st.builds(Not, node) | st.builds(lambda a, b: Concurrent((a, b)), node, node)
    twice = st.builds(lambda x: Not(Not(x)), inner)
    part = node | st.just(TRUE) | twice | st.builds(lambda a, b: Choice((a, b)), node, twice)
    chart = Seq((draw(part), draw(twice), *draw(st.lists(part, min_size=1, max_size=2))))
    return PremiseConsequence(draw(part), TRUE, chart) if draw(st.booleans()) else chart


@settings(max_examples=40 * SCALE, **SETTINGS)
@given(double_not_charts(), st.sampled_from([0.1, 0.5, 1.0]), st.integers(1, 7), st.data())
def test_double_not_equals_reference_and_bisection(chart, dt, n, data):
    assert R.plan(chart) is not None
    pass_and_online_equal_reference(chart, dt, n, data)


def pass_and_online_equal_reference(chart, dt: float, n: int, data, online_chart=None) -> None:
    """On drawn margins of ``n`` samples: the pass alone (no fallback) equals the reference and the
    bisection, and where ``online_chart`` (default: ``chart``) streams, the online value after the last
    sample equals the reference too."""
    c = compiled(chart, dt)
    names = sorted({nd.name for nd in iter_nodes(chart)})
    margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in names}
    marg = [np.asarray(margins[k], dtype=float) for k in c.node_names]
    if not marg:
        return
    want = ref.robustness(chart, margins, n, dt)
    assert R.robustness_value(c, marg) == want == robustness(c, marg)  # no fallback: the pass alone
    if R.plan(chart) == "forward" or RO.online_pc_supported(chart if online_chart is None else online_chart):
        on = RO.OnlineRobustness(c)
        for i in range(n):
            v = on.step([m[i] for m in marg])
        assert v == want
