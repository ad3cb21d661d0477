"""Durations on clocks (tsc_core.semantics.clocks) against the reference and against unrolled counts.

- Generated charts with duration bounds at several sample rates (dt from 1/3 s down to 0.1 s,
  bounds of 0 to 20 samples): ``check_trace`` (verdict, robustness, Status per sample) and the
  online monitor on the lazy (clocked) path after every prefix, against the reference; "can hold"
  backed by a continuation the search finds (re-verified by the reference) or refused
  continuations; the clocked lazy path equals the full table where there is one.
- Long traces (400 samples, bounds of up to 100 samples, runs and noise): the clocked automaton
  gives the same accept bits after every sample as the automaton with unrolled counts, for the
  chart, its robustness term and its reversed sub-charts; that is what re-using a symbolic
  transition under other clock values must preserve.
- The number of symbolic states of "after overtaking, keep 20 m for 2 s" does not grow with the
  sample rate (a count, 10 Hz to 1 kHz); nor for a max_duration and an exact-duration chart.
- Irregular sample times: durations are counted in samples of the compiled period, whatever the
  reported times; a trace file sampled irregularly is refused for a chart with durations.
- Budgets: symbolic states and clock configurations each raise a located TooLargeError.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference as ref
from abstract_trace import BOARD, NAMES, anode, letters_of, signals_of, truth_of, truth_of_letters
from hypothesis import given, reject, settings
from hypothesis import strategies as st
from test_monitor_reference import SETTINGS, basic_charts, expected_status, ref_holds_prefix

from tsc_core.io.trace import Trace, TraceError
from tsc_core.semantics import automata as A
from tsc_core.semantics import clocks as K
from tsc_core.semantics import lazy as L
from tsc_core.semantics.monitor import OnlineMonitor, check_trace, compile_chart
from tsc_core.syntax.charts import (
    TRUE,
    Choice,
    Concurrent,
    Node,
    Not,
    PremiseConsequence,
    Seq,
    concurrent,
    iter_nodes,
    seq,
)
from tsc_core.syntax.world import VEHICLE, BulletinBoard

RATES = [1 / 3, 0.25, 0.2, 0.1]
SECONDS = [0.0, 0.2, 0.5, 0.7, 1.0, 1.5, 2.0]


@st.composite
def timed_nodes(draw, names):
    name = draw(st.sampled_from(names))
    lo = draw(st.none() | st.sampled_from(SECONDS))
    hi = draw(st.none() | st.sampled_from([d for d in SECONDS if lo is None or d >= lo]))
    if lo is None and hi is None:
        lo = draw(st.sampled_from(SECONDS[1:]))
    return anode(name, lo, hi)


@st.composite
def timed_charts(draw):
    """A small random chart where at least one node has a duration bound (PC charts included)."""
    names = NAMES[: draw(st.integers(1, 3))]
    small = basic_charts(names, 4, 3, (False, True, True))
    if draw(st.booleans()):
        chart = PremiseConsequence(draw(small), draw(small), draw(small))
    else:
        chart = draw(basic_charts(names, 6, 3, (False, True, True)))
    if not any(n.min_duration is not None or n.max_duration is not None for n in iter_nodes(chart)):
        extra = draw(timed_nodes(names))
        chart = (
            PremiseConsequence(chart.history, chart.future, Seq((chart.consequence, extra)))
            if isinstance(chart, PremiseConsequence)
            else Seq((chart, extra))
        )
    return chart


@st.composite
def timed_cases(draw):
    chart = draw(timed_charts())
    dt = draw(st.sampled_from(RATES))
    n = draw(st.integers(1, 14))
    names = sorted({nd.name for nd in iter_nodes(chart)})
    margins = {}
    for name in names:  # runs of truth (what a sampled signal looks like), flipped here and there
        truth, cur = [], draw(st.booleans())
        for _ in range(n):
            if draw(st.integers(0, 3)) == 0:
                cur = not cur
            truth.append(cur)
        margins[name] = [draw(st.sampled_from([0.5, 1.0, 2.0])) if t else draw(st.sampled_from([0.0, -1.0])) for t in truth]
    return chart, n, margins, dt


@settings(max_examples=300, **SETTINGS)
@given(timed_cases())
def test_clocked_lazy_path_against_reference(case):
    chart, n, margins, dt = case
    try:
        c = compile_chart(chart, BOARD, dt, max_states=5000)
        c.search.max_nodes = 20000
        assert isinstance(c.auto, K.ClockedAutomaton) == K.is_timed(c.terms)
        truth = truth_of(margins)
        res = check_trace(c, signals_of(margins), np.arange(n) * dt)
        assert res.verdict == ref.verdict(chart, truth, n, dt)
        assert res.robustness == ref.robustness(chart, margins, n, dt)
        c.table = None  # the online monitor on the clocked lazy automaton
        mon = OnlineMonitor(c, 1)
        letters = letters_of(c, truth, n)
        for i, a in enumerate(letters):
            status = int(mon.step_letters(np.array([a], dtype=np.int64))[0])
            assert status == res.status[i]
            s, L_ = int(mon.state[0]), i + 1
            assert bool(mon.holds[0]) == ref_holds_prefix(chart, truth, L_, dt)
            word = c.search.word(c.states.hold_goal(s))
            assert status == expected_status(chart, truth, L_, dt, word is not None)
            if word is not None:
                assert ref_holds_prefix(chart, truth_of_letters(c, letters[:L_] + word), L_ + len(word), dt)
            else:
                full = (1 << len(c.node_names)) - 1
                for fill in ([full] * 3, [0, 0], [full, 0, full]):
                    ext = truth_of_letters(c, letters[:L_] + fill)
                    assert not ref_holds_prefix(chart, ext, L_ + len(fill), dt)
    except A.TooLargeError:  # an explicit, located refusal (a budget), never a wrong answer
        reject()


@settings(max_examples=150, **SETTINGS)
@given(timed_cases())
def test_clocked_lazy_path_equals_table_path(case):
    chart, n, margins, dt = case
    table = compile_chart(chart, BOARD, dt)
    if table.table is None:
        return
    lazy = compile_chart(chart, BOARD, dt)
    lazy.table = None
    truth = truth_of(margins)
    letters = np.asarray(letters_of(table, truth, n), dtype=np.int64)
    flipped = letters ^ ((1 << len(table.node_names)) - 1)
    mt, ml = OnlineMonitor(table, 2), OnlineMonitor(lazy, 2)
    # no budget refusal here: where the lazy search's work budget is exceeded, the table answers it
    for i in range(n):
        step = np.array([letters[i], flipped[i]])
        assert (mt.step_letters(step) == ml.step_letters(step)).all()
        for k in ("holds", "can_hold", "status", "distance", "first_violation", "first_switch"):
            assert (np.asarray(getattr(mt, k)) == np.asarray(getattr(ml, k))).all(), k


# -- long traces: clocks against unrolled counts -----------------------------------------------


@st.composite
def long_cases(draw):
    names = NAMES[: draw(st.integers(1, 3))]
    dt = draw(st.sampled_from([0.05, 0.02, 0.01]))
    secs = [0.0, 0.1, 0.3, 0.5, 1.0]

    def timed(draw_name):
        lo = draw(st.none() | st.sampled_from(secs))
        hi = draw(st.none() | st.sampled_from([d for d in secs if lo is None or d >= lo]))
        return anode(draw_name, lo, hi)

    def tree(depth):
        kind = draw(st.sampled_from(["node", "node", "true"] + (["seq", "seq", "choice", "conc", "not"] if depth < 3 else [])))
        if kind == "node":
            return timed(draw(st.sampled_from(names)))
        if kind == "true":
            return TRUE
        if kind == "not":
            return Not(tree(depth + 1))
        parts = tuple(tree(depth + 1) for _ in range(draw(st.integers(1, 3))))
        return {"seq": Seq, "choice": Choice, "conc": Concurrent}[kind](parts)

    chart = tree(0)
    if draw(st.booleans()):
        chart = PremiseConsequence(tree(2), tree(2), tree(1))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    n = 400
    truth = {}
    for name in names:
        runs = rng.integers(1, int(rng.choice([5, 30, 120])), size=n)
        flips = np.zeros(n, dtype=bool)
        flips[np.minimum(np.cumsum(runs), n - 1)] = True
        noise = rng.uniform(size=n) < rng.choice([0.0, 0.02, 0.1])
        truth[name] = (np.cumsum(flips) % 2 == 0) ^ noise
    return chart, dt, truth


def _concrete_twin(clocked: K.ClockedAutomaton) -> L.Automaton:
    return L.Automaton(clocked.symbolic[0], clocked.n_bits, {}, 10**6)


@settings(max_examples=60, **SETTINGS)
@given(long_cases())
def test_clocks_equal_unrolled_counts_on_long_traces(case):
    chart, dt, truth = case
    c = compile_chart(chart, BOARD, dt)
    names = c.node_names
    letters = [sum(1 << j for j, nm in enumerate(names) if truth.get(nm, [False] * 400)[i]) for i in range(400)]
    autos = [c.auto]
    if not isinstance(chart, PremiseConsequence):
        parts = chart.parts if isinstance(chart, (Seq, Choice, Concurrent)) else (chart,)
        autos += [c.sub_auto(p, reverse=True) for p in parts]
    try:
        for auto in autos:
            if not isinstance(auto, K.ClockedAutomaton):
                continue
            twin = _concrete_twin(auto)
            got = [auto.accept[s] for s in auto.run_states(letters)]
            want = [twin.accept[s] for s in twin.run_states(letters)]
            assert got == want
        # the robustness automaton reads polarity-split bits: same letters for both polarities
        term, bits = c.robustness_term()
        rl = [sum(1 << j for j, (v, _) in enumerate(bits) if a >> v & 1) for a in letters]
        rob = c.rob_auto
        if isinstance(rob, K.ClockedAutomaton):
            twin = _concrete_twin(rob)
            assert [rob.accept[s] for s in rob.run_states(rl)] == [twin.accept[s] for s in twin.run_states(rl)]
    except A.TooLargeError:
        reject()


# -- the state count does not grow with the sample rate ------------------------------------------


BIG_BOARD = BulletinBoard({f"e{k}": VEHICLE for k in range(4)}, {})


def keep_chart(**bounds) -> PremiseConsequence:
    """After overtaking (p0), keep 20 m (p1) for 2 s: seq(true, O) => true ==> seq(K [2 s], true)."""
    return PremiseConsequence(seq(TRUE, anode("p0")), TRUE, seq(anode("p1", **bounds), TRUE))


def keep_trace(hz: float, seconds: float = 40.0):
    """The same 40 s at every rate: overtaking at 2 s and 22 s (0.5 s), then 3 s of keeping, a
    1.2 s keep after the second one (too short), and a few 0.3 s flickers elsewhere."""
    t = np.arange(int(round(seconds * hz))) / hz
    o = ((t >= 2.0) & (t < 2.5)) | ((t >= 22.0) & (t < 22.5))
    k = ((t >= 2.0) & (t < 5.5)) | ((t >= 22.0) & (t < 23.7)) | ((t % 7.0) < 0.3)
    return t, {"e0.v": np.where(o, 1.0, -1.0), "e1.v": np.where(k, 1.0, -1.0)}


@pytest.mark.parametrize(
    "bounds", [dict(min_duration=2.0), dict(max_duration=2.0), dict(min_duration=1.0, max_duration=3.0)]
)
def test_symbolic_states_do_not_grow_with_the_sample_rate(bounds):
    counts, verdicts = {}, {}
    for hz in (10.0, 50.0, 100.0, 1000.0):
        t, sig = keep_trace(hz)
        c = compile_chart(keep_chart(**bounds), BOARD, 1.0 / hz)
        res = check_trace(c, sig, t)
        verdicts[hz] = (res.verdict, res.robustness)
        subs = tuple(sorted(a.n_symbolic for a in c._sub.values()))
        counts[hz] = (c.auto.n_symbolic, c.rob_auto.n_symbolic, subs)
    assert len(set(counts.values())) == 1, counts  # the same counts at 10 Hz and at 1 kHz
    assert len(set(verdicts.values())) == 1, verdicts
    assert counts[10.0][0] <= 12


def test_keep_chart_verdicts_follow_the_duration():
    t, sig = keep_trace(100.0)
    c = compile_chart(keep_chart(min_duration=2.0), BOARD, 0.01)
    res = check_trace(c, sig, t)
    assert res.verdict == "violated"  # the second keep lasts 1.7 s
    assert res.first_violation == pytest.approx(23.7)
    t, sig = keep_trace(100.0, 20.0)  # only the first event: 3 s of keeping
    assert check_trace(c, sig, t).verdict == "satisfied"


# -- irregular sample times ----------------------------------------------------------------------


def test_durations_count_samples_whatever_the_reported_times():
    chart = seq(anode("p0", min_duration=1.0), anode("p1"))
    c = compile_chart(chart, BOARD, 0.25)
    sig = {"e0.v": np.array([1.0] * 4 + [-1.0] * 3), "e1.v": np.array([-1.0] * 4 + [1.0] * 3)}
    even = np.arange(7) * 0.25
    rng = np.random.default_rng(3)
    odd = np.cumsum(rng.uniform(0.05, 0.6, size=7))  # irregular times: only what is reported changes
    a, b = check_trace(c, sig, even), check_trace(c, sig, odd)
    assert a.verdict == b.verdict == "satisfied"
    assert a.robustness == b.robustness
    assert [s["end_index"] for s in a.segments] == [s["end_index"] for s in b.segments]
    sig["e0.v"][3] = -1.0  # p0 for 3 samples = 0.75 s < 1 s
    assert check_trace(c, sig, odd).verdict == "violated"
    jitter = even + rng.uniform(-1e-8, 1e-8, size=7)  # within the uniformity tolerance
    assert Trace(jitter, sig).dt == pytest.approx(0.25)
    tr = Trace(odd, sig, "odd.csv")
    with pytest.raises(TraceError, match="odd.csv: the chart has duration bounds"):
        tr.require(sig, durations=True)


# -- batches and budgets -------------------------------------------------------------------------


def test_lazy_table_steps_clocked_charts_like_single_runs():
    names = [f"e{k}" for k in range(12)]
    board = BulletinBoard({nm: VEHICLE for nm in names}, {})
    nd = [Node(f"p{k}", f"e{k}.v > 0") for k in range(12)]
    chart = PremiseConsequence(
        seq(TRUE, nd[0]), concurrent(*nd[2:11]) | TRUE, seq(Node("p1", "e1.v > 0", 0.3, 0.8), TRUE)
    )
    rng = np.random.default_rng(0)
    for n_bits_chart in (chart, PremiseConsequence(seq(TRUE, nd[0]), TRUE, seq(Node("p1", "e1.v > 0", 0.3, 0.8), TRUE))):
        c = compile_chart(n_bits_chart, board, 0.05)
        k = len(c.node_names)
        letters = rng.integers(0, 1 << k, size=(16, 200))
        letters[:, ::7] |= 1  # overtakings now and then
        letters[:8, :] |= 2  # half of the traces keep p1 a long time
        tab, state = c.lazy_table, np.zeros(16, dtype=np.int32)
        states = []
        for i in range(200):
            state = tab.step(state, letters[:, i])
            states.append(state.copy())
        for b in range(16):
            assert [int(s[b]) for s in states] == c.auto.run_states(letters[b].tolist())
        assert tab.dense == (k <= L.DENSE_MAX_BITS)


def test_budgets_name_the_duration_node():
    chart = keep_chart(min_duration=2.0)
    t, sig = keep_trace(100.0)
    c = compile_chart(chart, BOARD, 0.01, name="keep", max_states=50)
    assert check_trace(c, sig, t).verdict == "violated"  # 50 symbolic states are plenty at 100 Hz
    c = compile_chart(chart, BOARD, 0.01, name="keep", max_states=3)
    with pytest.raises(A.TooLargeError, match=r"chart 'keep'.*3 symbolic states.*node 'p1' \(min_duration 2.0 s = 200 samples"):
        check_trace(c, sig, t)
    c = compile_chart(chart, BOARD, 0.01, name="keep")
    c.auto.max_configs = 40
    with pytest.raises(A.TooLargeError, match=r"chart 'keep'.*40 clock configurations.*node 'p1' \(min_duration 2.0 s"):
        check_trace(c, sig, t)


def explosive_chart() -> PremiseConsequence:
    """A generated chart (hypothesis, big_cases) whose progress search used to run for 25-100 s
    before its budget: nested negations put 13 views under both polarities."""

    def n(k, lo=None, hi=None):
        return Node(f"p{k}", f"e{k}.v > 0", lo, hi)

    history = Seq((
        TRUE, Concurrent((TRUE, Not(n(1, 0.0, 3.0)))), TRUE,
        Not(Choice((Concurrent((n(8, 0.5), n(11, 1.5))), n(11, 0.5), Concurrent((n(9), TRUE, n(8)))))),
    ))
    future = Seq((
        Concurrent((Not(n(13)), Not(Choice((n(15), n(12), n(12, None, 0.0)))))),
        Not(Concurrent((n(19, 2.0, 3.0), TRUE))),
        Concurrent((Seq((Concurrent((TRUE, n(21, 0.5, 3.0), n(21, 0.0))), n(20))), n(20), n(21))),
        Not(Choice((Seq((n(27), n(26, 1.0, 1.5), n(27, 1.0, 2.0))), Seq((TRUE, n(26, 2.0))), n(24)))),
    ))
    return PremiseConsequence(history, future, TRUE)


def test_explosive_searches_are_refused_within_their_work_budget():
    names = sorted({nd.name for nd in iter_nodes(explosive_chart())}, key=lambda s: int(s[1:]))
    board = BulletinBoard({f"e{nm[1:]}": VEHICLE for nm in names}, {})
    c = compile_chart(explosive_chart(), board, 0.5)
    c.table = None
    c.search.max_nodes = 20_000
    mon = OnlineMonitor(c, 1)
    rng = np.random.default_rng(0)
    with pytest.raises(A.TooLargeError, match=r"exceeds 20000 units of work.*nodes 'p\d+'.*both negated and not"):
        for _ in range(5):
            mon.step_letters(rng.integers(0, 1 << len(names), size=1))
            before = A.WORK[0]
            try:
                _ = mon.distance
            finally:  # the work is checked before each expansion: at most one expansion beyond the budget
                assert A.WORK[0] - before <= 2 * c.search.max_nodes


def test_monitor_bank_steps_a_clocked_chart_like_online_monitors():
    from tsc_core.semantics.bank import MonitorBank

    keep = compile_chart(keep_chart(min_duration=0.5, max_duration=1.5), BOARD, 0.05)  # 10..30 samples
    small = compile_chart(seq(anode("p0"), anode("p1")), BOARD, 0.05)
    keep.table = None  # the clocked lazy automaton (at this rate its unrolled table would be large)
    charts = [small, keep]
    B = 8
    bank = MonitorBank(charts, B)
    singles = [OnlineMonitor(c, B) for c in charts]
    rng = np.random.default_rng(2)
    hold = rng.integers(0, 2, size=B).astype(bool)
    for i in range(200):
        o = (rng.uniform(size=B) < 0.05).astype(np.int64)
        k = ((rng.uniform(size=B) < 0.9) | hold).astype(np.int64)
        letters = np.stack([o | k << 1, o | k << 1], axis=1)
        if i == 120:
            bank.reset(hold)
            for m in singles:
                m.reset(hold)
        bank.step(letters)
        for j, m in enumerate(singles):
            m.step_letters(letters[:, j])
        assert (bank.status == np.stack([m.status for m in singles], axis=1)).all()
        assert (bank.can_hold == np.stack([m.can_hold for m in singles], axis=1)).all()
    assert keep.auto.clocked and keep.auto.n_symbolic <= 20 < keep.auto.n_states
