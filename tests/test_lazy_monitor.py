"""The lazy automaton (tsc_core.semantics.lazy) against the reference and against the full table.

- Generated charts with 12-28 views and duration bounds at 1 to 10 Hz (premise-consequence included), short
  abstract traces: ``check_trace`` (verdict, robustness, witness, switching points) and the online
  monitor on the lazy path after every prefix (holds, Status); "can hold" and the progress
  distance are backed by a shortest continuation from the search, re-verified by the reference,
  and refuted continuations must be refused by the reference too.
- Small generated charts: the lazy path and the full table give the same Status, holds, can-hold,
  distance and first violation / switch after every prefix, and the same batched verdicts.
- The literal Fig. 2b chart (zipper_script.yaml) and its rewritten form agree on generated
  kinematic traces; the per-role charts come out as before.
- One compiled chart serves repeated checks with no recompiles (budgets: tests/test_clocks.py);
  a MonitorBank mixing table and lazy charts equals one OnlineMonitor per chart; > 32 views work.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import reference as ref
from abstract_trace import truth_of_letters
from hypothesis import assume, given, reject, settings
from hypothesis import strategies as st
from test_monitor_reference import (
    SETTINGS,
    basic_charts,
    cases,
    compiled_for,
    expected_status,
    ref_holds_prefix,
    ref_target_prefix,
    segment_parses,
)

from tsc_core import load, shipped_chart
from tsc_core.semantics import automata as A
from tsc_core.semantics import dfa as D
from tsc_core.semantics.monitor import (
    OnlineMonitor,
    Status,
    check_trace,
    compile_chart,
    final_states,
    verdict_of_state,
    verdicts_batch,
)
from tsc_core.syntax.charts import TRUE, Choice, Concurrent, Node, PremiseConsequence, Seq, iter_nodes, seq
from tsc_core.syntax.world import VEHICLE, BulletinBoard

BIG = 40
BIG_NAMES = tuple(f"p{k}" for k in range(BIG))
BIG_BOARD = BulletinBoard({f"e{k}": VEHICLE for k in range(BIG)}, {})
POS = st.sampled_from([0.25, 0.5, 1.0, 2.0]) | st.floats(1e-3, 10.0)
NONPOS = st.sampled_from([0.0, -0.5, -1.0]) | st.floats(-10.0, 0.0)


def big_node(k: int, lo=None, hi=None) -> Node:
    return Node(f"p{k}", f"e{k}.v > 0", lo, hi)


@st.composite
def big_charts(draw):
    """Groups of 4 names, one small random chart per group, combined by random combinators."""
    groups = draw(st.integers(4, 7))
    parts = []
    for g in range(groups):
        names = BIG_NAMES[4 * g : 4 * g + 4]
        parts.append(draw(basic_charts(names, 6, 3, (False, True, True))))
    while len(parts) > 1:
        k = draw(st.integers(2, min(3, len(parts))))
        kind = draw(st.sampled_from([Seq, Seq, Concurrent, Choice]))
        i = draw(st.integers(0, len(parts) - k))
        parts[i : i + k] = [kind(tuple(parts[i : i + k]))]
    chart = parts[0]
    if draw(st.booleans()) and isinstance(chart, (Seq, Concurrent, Choice)) and len(chart.parts) >= 2:
        h, *rest = chart.parts
        f = rest[0]
        c = rest[1] if len(rest) > 1 else TRUE
        chart = PremiseConsequence(h, f, c)
    return chart


@st.composite
def big_cases(draw):
    chart = draw(big_charts())
    names = sorted({nd.name for nd in iter_nodes(chart)})
    assume(len(names) >= 12)
    n = draw(st.integers(1, 5))
    margins = {}
    for name in names:
        truth = draw(st.lists(st.booleans(), min_size=n, max_size=n))
        margins[name] = [draw(POS) if t else draw(NONPOS) for t in truth]
    return chart, n, margins, draw(st.sampled_from([0.5, 1.0, 0.25, 0.1]))  # bounds of up to 30 samples


def signals(margins):
    return {f"e{name[1:]}.v": np.asarray(m, dtype=float) for name, m in margins.items()}


def letters_for(c, truth, n):
    return [sum(1 << j for j, name in enumerate(c.node_names) if truth[name][i]) for i in range(n)]


@settings(max_examples=40, **SETTINGS)
@given(big_cases())
def test_big_charts_lazy_against_reference(case):
    try:
        _big_case(case)
    except A.TooLargeError:  # an explicit, located refusal (a budget), never a wrong answer
        reject()


def _big_case(case):
    chart, n, margins, dt = case
    c = compile_chart(chart, BIG_BOARD, dt, max_states=5000)
    c.search.max_nodes = 5000  # small budgets keep the rare explosive nested negations quick refusals
    assert 12 <= len(c.node_names) <= 28 and c.table is None
    truth = {k: [x > 0 for x in v] for k, v in margins.items()}
    res = check_trace(c, signals(margins), np.arange(n) * dt)
    want = ref.verdict(chart, truth, n, dt)
    assert res.verdict == want
    assert res.robustness == ref.robustness(chart, margins, n, dt)
    segs = [(s["node"], s["start_index"], s["end_index"]) for s in res.segments]
    if isinstance(chart, PremiseConsequence):
        ms = ref.switching_points(chart, truth, n, dt)
        assert res.switching_points == [float(m * dt) for m in ms]
    elif want == "satisfied":
        assert len(segs) in segment_parses(chart, 0, n, segs, 0, truth, dt)

    c.table = None  # the lazy online path, whatever the size
    mon = OnlineMonitor(c, 1)
    letters = letters_for(c, truth, n)
    rng = np.random.default_rng(n)
    for i, a in enumerate(letters):
        status = int(mon.step_letters(np.array([a], dtype=np.int64))[0])
        assert status == res.status[i]
        L = i + 1
        s = int(mon.state[0])
        assert bool(mon.holds[0]) == ref_holds_prefix(chart, truth, L, dt)
        word = c.search.word(c.states.hold_goal(s))
        assert (word is not None) == (status != Status.VIOLATED)
        assert status == expected_status(chart, truth, L, dt, word is not None)
        if word is not None:  # the continuation the search found is a real one
            ext = truth_of_letters(c, letters[:L] + word)
            assert ref_holds_prefix(chart, ext, L + len(word), dt)
        else:  # violated for good: the reference refuses continuations too
            for _ in range(3):
                extra = rng.integers(0, 1 << len(c.node_names), size=int(rng.integers(0, 3))).tolist()
                for fill in (extra, [(1 << len(c.node_names)) - 1] * 2, [0, 0]):
                    ext = truth_of_letters(c, letters[:L] + fill)
                    assert not ref_holds_prefix(chart, ext, L + len(fill), dt)
        d = float(mon.distance[0])
        word = c.search.word(c.states.target_goal(s))
        assert (word is None) == (d == math.inf)
        if word is not None:
            assert len(word) == d
            ext = truth_of_letters(c, letters[:L] + word)
            assert ref_target_prefix(chart, ext, L + len(word), dt)
            if d >= 1:  # one letter less never reaches the target along that word
                ext = truth_of_letters(c, letters[:L] + word[:-1])
                assert not ref_target_prefix(chart, ext, L + len(word) - 1, dt)


@settings(max_examples=150, **SETTINGS)
@given(cases(max_names=4, max_leaves=8, max_n=8))
def test_lazy_path_equals_table_path(case):
    chart, n, margins, dt = case
    table = compiled_for(chart, dt)
    if table.table is None:
        return
    lazy = compiled_for(chart, dt)
    lazy.table = None
    truth = {k: [x > 0 for x in v] for k, v in margins.items()}
    letters = np.asarray(letters_for(table, truth, n), dtype=np.int64)
    mt, ml = OnlineMonitor(table, 2), OnlineMonitor(lazy, 2)
    flipped = letters ^ ((1 << len(table.node_names)) - 1)  # a second, different trace
    # no budget refusal here: where the lazy search's work budget is exceeded, the table answers it
    for i in range(n):
        step = np.array([letters[i], flipped[i]])
        assert (mt.step_letters(step) == ml.step_letters(step)).all()
        for k in ("holds", "can_hold", "violated", "status", "distance", "first_violation", "first_switch", "samples"):
            assert (np.asarray(getattr(mt, k)) == np.asarray(getattr(ml, k))).all(), k
    both = np.stack([letters, flipped])
    many = np.repeat(both, 4, axis=0)
    for c in (table, lazy):
        want = [verdict_of_state(table, int(s)) for s in verdicts_batch(table, many)]
        assert [verdict_of_state(c, int(s)) for s in verdicts_batch(c, many)] == want
        assert [verdict_of_state(c, int(s)) for s in verdicts_batch(c, both)] == want[::4]
        if c.node_names:
            sig = {f"e{name[1:]}.v": np.where(many >> j & 1, 1.0, -1.0) for j, name in enumerate(c.node_names)}
            assert [verdict_of_state(c, int(s)) for s in final_states(c, sig, chunk=3)] == want


# -- the literal Fig. 2b -------------------------------------------------------------------------


def rewritten(literal):
    """seq(concurrent(seq(P, true), SA, SB, SC), Q): the form zipper_script.yaml used to state."""
    p, conc, q = literal.parts
    return Seq((Concurrent((Seq((p, TRUE)),) + conc.parts), q))


@functools.lru_cache(maxsize=1)
def zipper_forms():
    """The literal and the rewritten zipper_script, compiled once (their memos fill across examples)."""
    script = load(shipped_chart("zipper_script"))
    return script.compile(0.1), compile_chart(rewritten(script.chart), script.board, 0.1, "rewritten", script.views)


@st.composite
def zipper_traces(draw):
    """Three cars driving towards the works (x 300..360, left lane) at 10 Hz; b merges at some time."""
    n = 300
    t = np.arange(n) * 0.1
    x0 = [draw(st.floats(60, 95)), draw(st.floats(35, 70)), draw(st.floats(5, 40))]
    v = [draw(st.floats(8, 15)) for _ in range(3)]
    merge = draw(st.floats(0, 30))
    dur = draw(st.floats(1.0, 4.0))
    frac = np.clip((t - merge) / dur, 0.0, 1.0)
    out = {f"{r}.x": x0[i] + v[i] * t for i, r in enumerate("abc")}
    out["a.y"] = np.full(n, -2.0) + draw(st.floats(-0.5, 0.5))
    out["c.y"] = np.full(n, -2.0) + draw(st.floats(-0.5, 0.5))
    out["b.y"] = 2.0 - 4.0 * frac
    return out, t


@settings(max_examples=25, **SETTINGS)
@given(zipper_traces())
def test_literal_zipper_script_agrees_with_its_rewritten_form(trace):
    sig, t = trace
    lit, rew = zipper_forms()
    a, b = check_trace(lit, sig, t, 0.1), check_trace(rew, sig, t, 0.1)
    assert a.verdict == b.verdict
    assert a.robustness == b.robustness
    ma, mb = OnlineMonitor(lit, 1), OnlineMonitor(rew, 1)
    for letter in lit.letters(sig).tolist():
        ma.step_letters(np.array([letter]))
        mb.step_letters(np.array([letter]))
        assert ma.holds[0] == mb.holds[0]


def test_zipper_script_is_the_literal_form_and_the_role_charts_are_unchanged():
    from scenarios.zipper import ZipperScenario

    script = load(shipped_chart("zipper_script"))
    top = script.chart
    assert isinstance(top, Seq) and [type(p) for p in top.parts] == [Node, Concurrent, Node]
    files = ZipperScenario.chart_files()
    p, conc, q = top.parts
    for role, branch, names in zip("abc", conc.parts, (["A1", "A2"], ["B1", "B2", "B3", "B4"], ["C1", "C2"])):
        chart = files[f"zipper_{role}"].chart
        assert chart == seq(p, *branch.parts, q)
        assert [nd.name for nd in iter_nodes(chart)] == ["P", *names, "Q"]
        assert files[f"zipper_{role}"].compile(0.1).table is not None  # training keeps the full table


# -- budgets, sharing, batches -------------------------------------------------------------------


def test_one_compiled_chart_serves_repeated_checks(monkeypatch):
    chart = PremiseConsequence(seq(big_node(0), big_node(1)), seq(big_node(2), TRUE), Choice((big_node(3), big_node(4, 1.0))))
    c = compile_chart(chart, BIG_BOARD, 0.5)
    rng = np.random.default_rng(1)
    sig = {f"e{k}.v": rng.normal(size=60) + 0.3 for k in range(5)}
    monkeypatch.setattr(D, "compile_dfa", lambda *a, **k: pytest.fail("check_trace compiled a table"))
    first = check_trace(c, sig, np.arange(60) * 0.5)
    sizes = (c.auto.n_states, c.rob_auto.n_states, len(c._sub), sum(s.n_states for s in c._sub.values()), len(c.memo))
    again = check_trace(c, sig, np.arange(60) * 0.5)
    assert again.as_dict() == first.as_dict()
    assert (c.auto.n_states, c.rob_auto.n_states, len(c._sub), sum(s.n_states for s in c._sub.values()), len(c.memo)) == sizes


def test_monitor_bank_mixes_table_and_lazy_charts():
    from scenarios.base import MonitorBank

    small = compile_chart(seq(big_node(0), big_node(1)), BIG_BOARD, 1.0)
    pc = compile_chart(PremiseConsequence(big_node(0), seq(big_node(1), TRUE), big_node(2)), BIG_BOARD, 1.0)
    big = compile_chart(seq(*(big_node(k) for k in range(14))), BIG_BOARD, 1.0)
    forced = compile_chart(Seq((big_node(3), Choice((big_node(4), big_node(5))))), BIG_BOARD, 1.0)
    forced.table = None
    charts = [small, pc, big, forced]
    assert [c.uses_table for c in charts] == [True, True, False, False]
    B, n = 6, 30
    bank = MonitorBank(charts, B)
    singles = [OnlineMonitor(c, B) for c in charts]
    rng = np.random.default_rng(0)
    for i in range(n):
        letters = np.stack([rng.integers(0, 1 << len(c.node_names), size=B) for c in charts], axis=1)
        if i % 7 == 3:  # a fraction of the runs steps only some worlds
            mask = rng.uniform(size=B) < 0.5
            bank.step(letters, mask)
            for k, m in enumerate(singles):
                saved = m.get_state()
                m.step_letters(letters[:, k])
                for key, v in saved.items():
                    getattr(m, key)[~mask] = v[~mask]
        else:
            bank.step(letters)
            for k, m in enumerate(singles):
                m.step_letters(letters[:, k])
        want = np.stack([m.status for m in singles], axis=1)
        assert (bank.status == want).all()
        assert (bank.holds == np.stack([m.holds for m in singles], axis=1)).all()
        assert (bank.can_hold == np.stack([m.can_hold for m in singles], axis=1)).all()
        assert (bank.first_violation == np.stack([m.first_violation for m in singles], axis=1)).all()
        info = bank.info_table[bank.global_states()]
        assert (info[..., 0] == want).all()


def test_more_than_32_views():
    k = 36
    chart = seq(*(big_node(i) for i in range(k)))
    c = compile_chart(chart, BIG_BOARD, 1.0)
    n = 3 * k
    sig = {f"e{i}.v": np.where(np.arange(n) // 3 == i, 1.0, -1.0) for i in range(k)}
    res = check_trace(c, sig, np.arange(n) * 1.0)
    assert res.verdict == "satisfied" and res.robustness == 1.0
    assert [s["node"] for s in res.segments] == [f"p{i}" for i in range(k)]
    letters = np.asarray(c.letters(sig))
    assert letters.dtype == np.uint64
    mon = OnlineMonitor(c, 3)
    for a in letters.tolist():
        status = mon.step_letters(np.array([a, a, 0], dtype=np.uint64).astype(np.int64))
    assert status.tolist() == [Status.HOLDS, Status.HOLDS, Status.VIOLATED]


def test_progress_values_on_the_lazy_path_equal_the_table():
    from tsc_core.evaluation.rewards import progress_table, progress_values

    for chart in (
        seq(big_node(0), big_node(1, 1.0), big_node(2)),
        PremiseConsequence(big_node(0), seq(big_node(1), TRUE), seq(TRUE, big_node(2))),
    ):
        table = compile_chart(chart, BIG_BOARD, 0.5)
        lazy = compile_chart(chart, BIG_BOARD, 0.5)
        lazy.table = None
        mt, ml = OnlineMonitor(table, 16), OnlineMonitor(lazy, 16)
        tab = progress_table(table).value
        rng = np.random.default_rng(3)
        for _ in range(12):
            letters = rng.integers(0, 8, size=16)
            mt.step_letters(letters)
            ml.step_letters(letters)
            assert (progress_values(lazy, ml.state) == tab[mt.state]).all()
            assert (progress_values(table, mt.state) == tab[mt.state]).all()
        lt, tt = progress_table(lazy), progress_table(table)
        assert lt.stage == tt.stage
        for s_l, s_t in zip(ml.state.tolist(), mt.state.tolist()):
            assert lt.value[s_l] == tt.value[s_t]
            assert lt.needed[s_l] == tt.needed[s_t]
