"""Every fast path of the TSC core against the slow reference (``tests/reference.py``).

Generated charts (random nesting of node / true / seq / choice / concurrent / not, 1-4 node
names, optional duration bounds, premise-consequence at the top) and generated abstract traces
(truth and margins per node, margins > 0 exactly where the node's view is true, exact zeros
included). Compared with the reference: the online monitor after every prefix (holds, can_hold,
Status codes, first violation and first switch), batched against single stepping, ``verdicts_batch``
with ``verdict_of_state``, exact robustness, ``check_trace`` witnesses and switching points, and
``can_hold`` / ``distance`` against brute force over all short continuations plus a DFA-derived
continuation re-verified by the reference.
"""

from __future__ import annotations

import itertools
import math
from collections import deque

import numpy as np
import pytest
import reference as ref
from abstract_trace import BOARD, NAMES, anode, letters_of, signals_of, truth_of, truth_of_letters
from hypothesis import HealthCheck, example, given, reject, settings
from hypothesis import strategies as st

from tsc_core.semantics.automata import TooLargeError
from tsc_core.semantics.monitor import (
    OnlineMonitor,
    Status,
    check_trace,
    compile_chart,
    final_states,
    robustness,
    verdict_of_state,
    verdicts_batch,
)
from tsc_core.syntax.charts import (
    TRUE,
    Choice,
    Concurrent,
    Node,
    Not,
    PremiseConsequence,
    Seq,
    TrueChart,
    iter_nodes,
    label,
)

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

# ---------------------------------------------------------------------------------------------
# Strategies

DURATIONS = [0.0, 0.5, 1.0, 1.5, 2.0, 3.0]
DTS = [0.5, 1.0, 0.3]


@st.composite
def nodes(draw, names, bounds=(False, False, True)):
    name = draw(st.sampled_from(names))
    if not draw(st.sampled_from(bounds)):  # by default mostly no bounds
        return anode(name)
    lo = draw(st.none() | st.sampled_from(DURATIONS))
    hi = draw(st.none() | st.sampled_from([d for d in DURATIONS if lo is None or d >= lo]))
    return anode(name, lo, hi)


@st.composite
def basic_charts(draw, names, max_leaves=8, max_depth=4, bounds=(False, False, True)):
    """A random basic chart: nesting up to ``max_depth`` combinators, at most ``max_leaves`` leaves."""
    budget = [max_leaves]

    def tree(depth: int):
        kinds = ["node", "node", "node", "true"]
        if depth < max_depth and budget[0] > 1:
            kinds += ["seq", "seq", "seq", "choice", "choice", "concurrent", "concurrent", "not", "not"]
        kind = draw(st.sampled_from(kinds))
        if kind in ("node", "true") or budget[0] <= 1 and kind != "not":
            budget[0] -= 1
            return draw(nodes(names, bounds)) if kind != "true" else TRUE
        if kind == "not":
            return Not(tree(depth + 1))
        k = draw(st.sampled_from([1, 2, 2, 2, 3, 3]))
        parts = []
        for _ in range(k):
            if budget[0] <= 0:
                break
            parts.append(tree(depth + 1))
        if not parts:
            parts.append(draw(nodes(names, bounds)))
        return {"seq": Seq, "choice": Choice, "concurrent": Concurrent}[kind](tuple(parts))

    return tree(0)


@st.composite
def charts(draw, max_names=4, max_leaves=8, bounds=(False, False, True)):
    k = draw(st.sampled_from(range(1, max_names + 1)))
    names = NAMES[:k]
    if draw(st.sampled_from([False, False, True])):
        small = basic_charts(names, 4, 3, bounds)
        return PremiseConsequence(draw(small), draw(small), draw(small))
    return draw(basic_charts(names, max_leaves, 4, bounds))


POS = st.sampled_from([0.25, 0.5, 1.0, 2.0, 3.0]) | st.floats(1e-3, 10.0)
NONPOS = st.sampled_from([0.0, 0.0, -0.5, -1.0, -2.0]) | st.floats(-10.0, 0.0)


@st.composite
def traces(draw, chart, max_n=12):
    """Margins per node name of the chart (truth = margin > 0)."""
    n = draw(st.sampled_from(range(1, max_n + 1)))
    names = sorted({nd.name for nd in iter_nodes(chart)})
    margins = {}
    for name in names:
        truth = draw(st.lists(st.booleans(), min_size=n, max_size=n))
        margins[name] = [draw(POS) if t else draw(NONPOS) for t in truth]
    return n, margins


@st.composite
def cases(draw, max_names=4, max_leaves=8, max_n=12, bounds=(False, False, True), dts=DTS):
    chart = draw(charts(max_names, max_leaves, bounds))
    n, margins = draw(traces(chart, max_n))
    dt = draw(st.sampled_from(dts))
    return chart, n, margins, dt


# ---------------------------------------------------------------------------------------------
# Reference helpers


def is_pc(chart) -> bool:
    return isinstance(chart, PremiseConsequence)


def pc_prefix(chart: PremiseConsequence, truth, L: int, dt):
    """(premise, violated, history) of the prefix [0, L) by the reference."""
    ms = [m for m in range(1, L) if ref.holds(chart.history, truth, 0, m, dt) and ref.holds(chart.future, truth, m, L, dt)]
    premise = bool(ms)
    violated = any(not ref.holds(chart.consequence, truth, m, L, dt) for m in ms)
    history = any(ref.holds(chart.history, truth, 0, m, dt) for m in range(1, L + 1))
    return premise, violated, history


def ref_holds_prefix(chart, truth, L, dt) -> bool:
    """What OnlineMonitor.holds means: basic: holds on [0, L); PC: not violated on [0, L)."""
    if is_pc(chart):
        return not pc_prefix(chart, truth, L, dt)[1]
    return ref.holds(chart, truth, 0, L, dt)


def ref_target_prefix(chart, truth, L, dt) -> bool:
    """The progress target: basic: holds; PC: the premise holds and the rule is not violated."""
    if is_pc(chart):
        premise, violated, _ = pc_prefix(chart, truth, L, dt)
        return premise and not violated
    return ref.holds(chart, truth, 0, L, dt)


def expected_status(chart, truth, L, dt, can_hold: bool) -> int:
    if not can_hold:
        return Status.VIOLATED
    if is_pc(chart):
        premise, violated, history = pc_prefix(chart, truth, L, dt)
        if premise and not violated:
            return Status.SATISFIED
        return Status.ACTIVE if history else Status.VACUOUS
    return Status.HOLDS if ref.holds(chart, truth, 0, L, dt) else Status.PENDING


def segment_parses(chart, b, e, segs, i, truth, dt) -> set[int]:
    """Indices j such that segs[i:j] is a valid witness of ``chart`` on [b, e) (reference-checked)."""
    if not ref.holds(chart, truth, b, e, dt):
        return set()
    if isinstance(chart, (Node, TrueChart, Not)):
        name = chart.name if isinstance(chart, Node) else label(chart)
        if i < len(segs) and segs[i] == (name, b, e):
            return {i + 1}
        return set()
    if isinstance(chart, Choice):
        out: set[int] = set()
        for p in chart.parts:
            out |= segment_parses(p, b, e, segs, i, truth, dt)
        return out
    if isinstance(chart, Concurrent):
        at = {i}
        for p in chart.parts:
            at = {j for a in at for j in segment_parses(p, b, e, segs, a, truth, dt)}
        return at
    assert isinstance(chart, Seq)
    out = set()
    for ms in ref.splits(b, e, len(chart.parts)):
        at = {i}
        for k, p in enumerate(chart.parts):
            at = {j for a in at for j in segment_parses(p, ms[k], ms[k + 1], segs, a, truth, dt)}
        out |= at
    return out


def compiled_for(chart, dt):
    """Compile, or reject the example if the table monitor refuses the chart as too large.

    A refusal is an explicit TooLargeError, never a wrong answer; it is rare for generated charts
    (nested negations of duration-bounded sequences) and is not what this file tests.
    """
    try:
        return compile_chart(chart, BOARD, dt)
    except TooLargeError:
        reject()


# ---------------------------------------------------------------------------------------------
# Offline: verdicts, robustness, witnesses, switching points


@settings(max_examples=700, **SETTINGS)
@given(cases())
def test_offline_against_reference(case):
    chart, n, margins, dt = case
    truth = truth_of(margins)
    c = compiled_for(chart, dt)
    times = np.arange(n) * dt
    res = check_trace(c, signals_of(margins), times)

    want = ref.verdict(chart, truth, n, dt)
    assert res.verdict == want

    rob = ref.robustness(chart, margins, n, dt)
    assert res.robustness == rob, (res.robustness, rob)
    if rob > 0:
        assert want in ("satisfied", "vacuous")
    if rob < 0:
        assert want == "violated"

    # robustness() directly, single and batched (the same trace twice, and its negation as a second row)
    marg = [np.asarray(margins[name], dtype=float) for name in c.node_names]
    if marg:
        assert robustness(c, marg) == rob
        flipped = {k: [-x if x != 0 else 0.0 for x in v] for k, v in margins.items()}
        both = robustness(c, [np.stack([m, np.asarray(flipped[name])]) for m, name in zip(marg, c.node_names)])
        assert both.shape == (2,)
        assert both[0] == rob
        assert both[1] == ref.robustness(chart, flipped, n, dt)

    # letters from signals, verdicts_batch (scalar and flattened paths) + verdict_of_state, final_states
    letters = np.asarray([letters_of(c, truth, n)], dtype=np.int64)
    if c.node_names:
        assert (np.asarray(c.letters(signals_of(margins))) == letters[0]).all()
    state = verdicts_batch(c, letters)
    assert verdict_of_state(c, int(state[0])) == want
    many = np.repeat(letters, 6, axis=0)
    assert (verdicts_batch(c, many) == state[0]).all()
    if c.node_names:
        sig = {k: np.repeat(np.asarray(v)[None], 6, axis=0) for k, v in signals_of(margins).items()}
        assert (final_states(c, sig, chunk=3) == state[0]).all()

    segs = [(s["node"], s["start_index"], s["end_index"]) for s in res.segments]
    for s in res.segments:
        assert s["start"] == times[s["start_index"]]
        assert math.isclose(s["end"], s["end_index"] * dt)
    if is_pc(chart):
        ms = ref.switching_points(chart, truth, n, dt)
        assert res.switching_points == [float(times[m]) for m in ms]
        if not ms:
            assert segs == []
        else:
            bad = [m for m in ms if not ref.holds(chart.consequence, truth, m, n, dt)]
            m = bad[0] if bad else ms[0]
            at = segment_parses(chart.history, 0, m, segs, 0, truth, dt)
            at = {j for a in at for j in segment_parses(chart.future, m, n, segs, a, truth, dt)}
            if not bad:
                at = {j for a in at for j in segment_parses(chart.consequence, m, n, segs, a, truth, dt)}
            assert len(segs) in at, segs
    elif want == "satisfied":
        assert len(segs) in segment_parses(chart, 0, n, segs, 0, truth, dt), segs
    else:
        assert segs == []
        assert res.switching_points == []

    # the per-sample status of check_trace is the online status
    mon = OnlineMonitor(c, 1)
    for i, a in enumerate(letters[0]):
        assert mon.step_letters(np.array([a]))[0] == res.status[i]
    if (res.status == Status.VIOLATED).any():
        i = int(np.flatnonzero(res.status == Status.VIOLATED)[0])
        assert res.first_violation == pytest.approx(i * dt)
        assert res.cause is not None
    else:
        assert res.first_violation is None
        # a cause is given exactly when the whole trace is violated (here: ended while pending)
        assert (res.cause is not None) == (want == "violated")


@settings(max_examples=400, **SETTINGS)
@given(cases(max_names=2, max_leaves=5, bounds=(True, True, False), dts=[0.25, 0.5]))
def test_durations_against_reference(case):
    """Duration-heavy charts: overlapping, adjacent and separated count ranges of one node."""
    chart, n, margins, dt = case
    truth = truth_of(margins)
    c = compiled_for(chart, dt)
    letters = letters_of(c, truth, n)
    mon = OnlineMonitor(c, 1)
    for i, a in enumerate(letters):
        mon.step_letters(np.array([a], dtype=np.int64))
        assert bool(mon.holds[0]) == ref_holds_prefix(chart, truth, i + 1, dt)
    res = check_trace(c, signals_of(margins), np.arange(n) * dt)
    assert res.verdict == ref.verdict(chart, truth, n, dt)
    assert res.robustness == ref.robustness(chart, margins, n, dt)


def test_separated_count_ranges():
    """choice(p0 for 0.5..1 s, p0 for 2..3 s) at dt = 0.5: 1-2 or 4-6 samples, never 3."""
    chart = Choice((anode("p0", 0.5, 1.0), anode("p0", 2.0, 3.0)))
    c = compiled_for(chart, 0.5)
    for n in range(1, 9):
        res = check_trace(c, signals_of({"p0": [1.0] * n}), np.arange(n) * 0.5)
        assert res.verdict == ("satisfied" if n in (1, 2, 4, 5, 6) else "violated"), n


# ---------------------------------------------------------------------------------------------
# Online: every prefix


@settings(max_examples=600, **SETTINGS)
@given(cases())
def test_online_prefixes_against_reference(case):
    chart, n, margins, dt = case
    truth = truth_of(margins)
    c = compiled_for(chart, dt)
    letters = letters_of(c, truth, n)
    mon = OnlineMonitor(c, 1)
    first_violation = -1
    first_switch = -1
    was_violated = False
    for i, a in enumerate(letters):
        status = mon.step_letters(np.array([a], dtype=np.int64))
        L = i + 1
        h = bool(mon.holds[0])
        assert h == ref_holds_prefix(chart, truth, L, dt), (i, label(chart) if not is_pc(chart) else chart)
        can = bool(mon.can_hold[0])
        if h:
            assert can
        assert bool(mon.violated[0]) == (not can)
        assert status[0] == mon.status[0] == expected_status(chart, truth, L, dt, can)
        if not can and first_violation < 0:
            first_violation = i
        if was_violated:
            assert not can, "violated for good must stay violated"
        was_violated = not can
        if is_pc(chart) and first_switch < 0 and pc_prefix(chart, truth, L, dt)[2]:
            first_switch = L
        assert mon.first_violation[0] == first_violation
        assert mon.first_switch[0] == (first_switch if is_pc(chart) else -1)
        assert mon.samples[0] == L
    # the final verdict agrees with the reference
    assert verdict_of_state(c, int(mon.state[0])) == ref.verdict(chart, truth, n, dt)


# ---------------------------------------------------------------------------------------------
# Batched stepping equals single stepping (and reset / get_state / set_state)


@st.composite
def batch_cases(draw):
    chart = draw(charts())
    dt = draw(st.sampled_from(DTS))
    n = draw(st.integers(1, 10))
    B = draw(st.sampled_from([2, 3, 4, 5, 7]))
    k = len({nd.name for nd in iter_nodes(chart)})
    letters = draw(st.lists(st.lists(st.integers(0, (1 << k) - 1), min_size=n, max_size=n), min_size=B, max_size=B))
    reset_at = draw(st.none() | st.integers(0, n - 1))
    reset_mask = draw(st.lists(st.booleans(), min_size=B, max_size=B))
    return chart, dt, np.asarray(letters, dtype=np.int64), reset_at, np.asarray(reset_mask)


@settings(max_examples=250, **SETTINGS)
@given(batch_cases())
def test_batched_equals_single(case):
    chart, dt, letters, reset_at, reset_mask = case
    c = compiled_for(chart, dt)
    B, n = letters.shape
    batch = OnlineMonitor(c, B)
    singles = [OnlineMonitor(c, 1) for _ in range(B)]
    saved = None
    for i in range(n):
        if reset_at == i:
            batch.reset(reset_mask)
            for b in range(B):
                if reset_mask[b]:
                    singles[b].reset()
        st_b = batch.step_letters(letters[:, i])
        for b in range(B):
            st_s = singles[b].step_letters(letters[b : b + 1, i])
            assert st_b[b] == st_s[0]
            assert batch.state[b] == singles[b].state[0]
            assert batch.first_violation[b] == singles[b].first_violation[0]
            assert batch.first_switch[b] == singles[b].first_switch[0]
            assert batch.samples[b] == singles[b].samples[0]
        if i == n // 2:
            saved = batch.get_state()
    # get_state is a copy; set_state restores it and stepping again reproduces the same states
    if saved is not None and n > 1:
        end = batch.get_state()
        batch.set_state(saved)
        for k, v in saved.items():
            assert (getattr(batch, k) == v).all()
        for i in range(n // 2 + 1, n):
            batch.step_letters(letters[:, i])
        if reset_at is None or reset_at <= n // 2:
            for k, v in end.items():
                assert (getattr(batch, k) == v).all(), k
    # verdicts_batch and final_states (atom-letter and view-letter paths, in time chunks) equal
    # the final online states when nothing was reset
    if reset_at is None:
        finals = np.array([s.state[0] for s in singles])
        assert (verdicts_batch(c, letters) == finals).all()
        assert (verdicts_batch(c, letters[:3]) == finals[:3]).all()
        if c.node_names:
            sig = {f"e{name[1:]}.v": np.where(letters >> j & 1, 1.0, 0.0) for j, name in enumerate(c.node_names)}
            for chunk in (1, 4, 256):
                assert (final_states(c, sig, chunk=chunk) == finals).all()
            c.atom_offsets = None  # force the view-letter path
            assert (final_states(c, sig, chunk=3) == finals).all()


# ---------------------------------------------------------------------------------------------
# can_hold and distance against brute force over continuations, plus DFA witnesses


def bfs(c, start: int, target: np.ndarray) -> list[int] | None:
    """A shortest letter word leading the chart's DFA from ``start`` into ``target`` (own BFS)."""
    table = c.dfa.table
    prev = {start: None}
    q = deque([start])
    while q:
        s = q.popleft()
        if target[s]:
            word = []
            while prev[s] is not None:
                s, a = prev[s]
                word.append(a)
            return word[::-1]
        for a in range(table.shape[1]):
            t = int(table[s, a])
            if t not in prev:
                prev[t] = (s, a)
                q.append(t)
    return None


def witnesses(c, s: int) -> tuple[list[int] | None, float, list[int] | None]:
    """From state ``s``: a shortest word after which the chart holds, the progress distance and a
    shortest word to the progress target; the table's own BFS where the chart has a table, else
    the lazy path's search (the online monitor then steps the lazy automaton)."""
    if c.uses_table:
        return bfs(c, s, c.holds), c.distance[s], bfs(c, s, c.target)
    try:
        return c.search.word(c.states.hold_goal(s)), c.states.distance(s), c.search.word(c.states.target_goal(s))
    except TooLargeError:  # a located budget refusal, not what this test checks
        reject()


def _no_table_chart():
    """Hypothesis found (10x examples): 3 views, a 3 s bound at dt 0.3 make 12,818 table states, over
    the table budget; the test read the table anyway (NoTableError). It is checked on the lazy path."""
    consequence = Seq((Seq((Seq((TRUE, anode("p2"))),)), anode("p0"), anode("p1", 3.0)))
    return PremiseConsequence(anode("p0"), anode("p1"), consequence), 1, {"p0": [0.0], "p1": [0.0], "p2": [0.0]}, 0.3


def bound_for(k: int) -> int:
    return {0: 4, 1: 4, 2: 3, 3: 2, 4: 1}[k]


@settings(max_examples=400, **SETTINGS)
@given(cases(max_names=3, max_leaves=5, max_n=6))
@example(_no_table_chart())
def test_can_hold_and_distance_against_continuations(case):
    chart, n, margins, dt = case
    truth = truth_of(margins)
    c = compiled_for(chart, dt)
    k = len(c.node_names)
    letters = letters_of(c, truth, n)
    bound = bound_for(k)
    mon = OnlineMonitor(c, 1)
    for i, a in enumerate(letters):
        mon.step_letters(np.array([a], dtype=np.int64))
        s = int(mon.state[0])
        prefix = letters[: i + 1]
        # brute force: the shortest continuation (up to the bound) making the chart hold / reach the target
        shortest_hold = shortest_target = None
        for length in range(bound + 1):
            for word in itertools.product(range(1 << k), repeat=length):
                ext = truth_of_letters(c, prefix + list(word))
                L = len(prefix) + length
                if shortest_hold is None and ref_holds_prefix(chart, ext, L, dt):
                    shortest_hold = length
                if shortest_target is None and ref_target_prefix(chart, ext, L, dt):
                    shortest_target = length
            if shortest_hold is not None and shortest_target is not None:
                break
        can = bool(mon.can_hold[0])
        if shortest_hold is not None:
            assert can, (i, shortest_hold)
        # can_hold True: the DFA knows a continuation; the reference must accept it
        word, d, target_word = witnesses(c, s)
        assert (word is not None) == can
        if word is not None:
            ext = truth_of_letters(c, prefix + word)
            assert ref_holds_prefix(chart, ext, len(prefix) + len(word), dt)
            if shortest_hold is not None:
                assert len(word) == shortest_hold
            else:
                assert len(word) > bound
        # distance to the progress target: exact within the bound, and realised by a real continuation
        word = target_word
        if word is None:
            assert d == np.inf
            assert shortest_target is None
        else:
            assert d == len(word)
            ext = truth_of_letters(c, prefix + word)
            assert ref_target_prefix(chart, ext, len(prefix) + len(word), dt)
            if shortest_target is not None:
                assert d == shortest_target
            else:
                assert d > bound
