"""The lazy path answers where the chart's full table does (tsc_core.semantics.lazy.ChartStates, issue 15).

The lazy monitors' "can it still hold" / progress-distance search has a deterministic work budget
(tsc_core.semantics.search.MAX_SEARCH). A small chart can need more than that while its full table (all
letters, at most 2**10 per state) is cheap to build; there the lazy path reads the table's answer
for the same state (CompiledChart.table_answer) instead of refusing. Checked here:

- the chart clean-ci found (timed, premise-consequence, 3 views, 2,304 table states): the lazy
  online monitor refused after one sample; it now answers, equal to the table monitor, on
  random traces; with the table answer switched off it still refuses (so the test can fail);
- on generated charts with a table, timed (clocks) and untimed: every lazy state reached (by the
  traces, and breadth first by every letter) has the table state reached by the same word as its
  twin, with exactly its terms, so ``table_answer`` finds it, and the table's answer equals the
  search's own answer (unlimited budget): the fallback is exact, not a guess. This needs one normal
  form on both paths (tsc_core.semantics.automata: merges of entered and not-entered copies of one obligation,
  and unions absorbing ``X`` into ``p{0,h}·X`` and ``ε`` into a nullable member); the charts on which
  hypothesis found two forms of one state are explicit regression cases below;
- a chart without a table still refuses with the located budget error.
"""

from __future__ import annotations

import numpy as np
import pytest
from abstract_trace import BOARD, letters_of, truth_of
from hypothesis import example, given, settings
from test_clocks import explosive_chart, timed_cases
from test_monitor_reference import SETTINGS, cases, compiled_for

from tsc_core.semantics import automata as A
from tsc_core.semantics import lazy as L
from tsc_core.semantics.monitor import OnlineMonitor, compile_chart
from tsc_core.semantics.search import Search
from tsc_core.syntax.charts import TRUE, Choice, Concurrent, Node, Not, PremiseConsequence, Seq, iter_nodes
from tsc_core.syntax.world import VEHICLE, BulletinBoard


def n(k: int, lo=None, hi=None) -> Node:
    return Node(f"p{k}", f"e{k}.v > 0", lo, hi)


def found_chart() -> PremiseConsequence:
    """The chart hypothesis found in clean-ci (tests/test_clocks.py, lazy-vs-table property)."""
    side = Concurrent((Choice((Not(n(2, 1.0)), n(1))), Not(Seq((TRUE, n(0, None, 1.0))))))
    consequence = Seq((Seq((Concurrent((n(0, 0.5), n(0))), n(1, 0.5))), n(0, 2.0, 3.0)))
    return PremiseConsequence(side, side, consequence)


DT = 1 / 3


def test_the_found_chart_is_answered_on_the_lazy_path_like_the_table():
    table = compile_chart(found_chart(), BOARD, DT)
    assert table.table is not None and table.table.n_states == 2304 and len(table.node_names) == 3
    lazy = compile_chart(found_chart(), BOARD, DT)
    lazy.table = None  # the lazy online path
    rng = np.random.default_rng(0)
    letters = rng.integers(0, 8, size=(6, 13))
    letters[0, 0] = 6  # one sample of this letter was enough for a refusal
    mt, ml = OnlineMonitor(table, 6), OnlineMonitor(lazy, 6)
    for i in range(letters.shape[1]):
        assert (mt.step_letters(letters[:, i]) == ml.step_letters(letters[:, i])).all()
        for k in ("holds", "can_hold", "status", "distance", "first_violation"):
            assert (np.asarray(getattr(mt, k)) == np.asarray(getattr(ml, k))).all(), k


def test_without_the_table_answer_the_found_chart_is_refused():
    c = compile_chart(found_chart(), BOARD, DT)
    c.table = None
    c.states.table_answer = None
    mon = OnlineMonitor(c, 1)
    mon.step_letters(np.array([6]))
    with pytest.raises(A.TooLargeError, match=r"exceeds 100000 units of work"):
        _ = mon.distance


def table_twins(c, words) -> int:
    """Every state the lazy automaton reaches by ``words`` has the table state reached by the same
    word as its twin: exactly the same terms (so ``table_answer`` finds it), and the table's answer
    equals the full search's. Returns how many lazy states were checked."""
    assert c.full_table is not None
    table = c.full_table
    search = Search(c.memo, max_nodes=10**9)
    states = L.ChartStates(c.auto, c.is_pc, search)  # no fallback: the search alone
    checked: dict[int, int] = {}
    for word in words:
        s = k = 0
        for a in word:
            s, k = c.auto.step(s, int(a)), int(table.table[k, a])
            if checked.setdefault(s, k) != k:  # one lazy state, two table states: not a twin
                raise AssertionError(f"lazy state {s} is table states {checked[s]} and {k}")
    for s, k in checked.items():
        assert tuple(c.auto.terms[s]) == table.terms[k], (c.auto.terms[s], table.terms[k])
        assert c.table_answer(tuple(c.auto.terms[s])) == (states.can_hold(s), states.distance(s)), s
    return len(checked)


def all_words(c, cap: int = 300) -> list[list[int]]:
    """A word to each lazy state reachable by any letters, breadth first, up to ``cap`` states."""
    words, seen, queue = [], {0: []}, [0]
    for s in queue:
        for a in range(1 << len(c.node_names)):
            t = c.auto.step(s, a)
            if t not in seen and len(seen) < cap:
                seen[t] = seen[s] + [a]
                words.append(seen[t])
                queue.append(t)
    return words


def assert_lazy_states_are_table_states(c, letters) -> None:
    words = [letters, letters ^ ((1 << len(c.node_names)) - 1)]
    run_lazy(c, np.stack(words))
    try:
        words += all_words(c)
    except A.TooLargeError:  # a budget refusal is located elsewhere; the twins are checked as far as it got
        pass
    assert table_twins(c, words) >= 1


def run_lazy(c, letters) -> None:
    c.table = None
    mon = OnlineMonitor(c, len(letters))
    for i in range(letters.shape[1]):
        mon.step_letters(letters[:, i])


def _two_forms_timed():
    """choice(concurrent(p0, true), p0 for at most 1 s) at dt 0.5: the clocked automaton reached
    ``(p0{0,} | ε)`` where the table writes ``p0{0,}`` (the two copies of p0 merge in the table,
    in the clocked automaton only once an entered leaf could merge with a plain one)."""
    return Choice((Concurrent((n(0), TRUE)), n(0, None, 1.0))), 4, {"p0": [1.0] * 4}, 0.5


def _two_forms_rest():
    """not(seq(choice(p1, p0 for 0.5..1 s), seq(p1, p0 for 0.5..1 s), seq(p0 for 0.5..1 s, p1))) at
    dt 0.5, p1 for two samples, then p0: ``!((p1{0,1} p0{1,}) | p0{1,})`` (the copy of p1 that ended
    left its rest ``p0{1,}`` beside the one still running) against the table's ``!(p1{0,1} p0{1,})``."""
    p0 = n(0, 0.5, 1.0)
    chart = Not(Seq((Choice((n(1), p0)), Seq((n(1), p0)), Seq((p0, n(1))))))
    return chart, 5, {"p0": [-1.0, -1.0, 1.0, 1.0, 1.0], "p1": [1.0, 1.0, -1.0, -1.0, -1.0]}, 0.5


@settings(max_examples=150, **SETTINGS)
@given(timed_cases())
@example(_two_forms_timed())
@example(_two_forms_rest())
def test_timed_lazy_states_are_table_states_with_the_same_answers(case):
    chart, n_samples, margins, dt = case
    c = compile_chart(chart, BOARD, dt)
    if c.full_table is None:
        return
    assert_lazy_states_are_table_states(c, np.asarray(letters_of(c, truth_of(margins), n_samples), dtype=np.int64))


@settings(max_examples=150, **SETTINGS)
@given(cases(max_names=4, max_leaves=8, max_n=8))
def test_untimed_lazy_states_are_table_states_with_the_same_answers(case):
    chart, n_samples, margins, dt = case
    c = compiled_for(chart, dt)
    if c.full_table is None:
        return
    truth = {k: [x > 0 for x in v] for k, v in margins.items()}
    assert_lazy_states_are_table_states(c, np.asarray(letters_of(c, truth, n_samples), dtype=np.int64))


def test_a_chart_without_a_table_is_still_refused():
    """The explosive chart of tests/test_clocks.py (28 views: no table) keeps its located refusal."""
    chart = explosive_chart()
    names = sorted({nd.name for nd in iter_nodes(chart)}, key=lambda s: int(s[1:]))
    c = compile_chart(chart, BulletinBoard({f"e{nm[1:]}": VEHICLE for nm in names}, {}), 0.5)
    assert c.full_table is None and c.table_answer(tuple(c.auto.terms[0])) is None
    c.search.max_nodes = 20_000
    mon = OnlineMonitor(c, 1)
    rng = np.random.default_rng(0)
    with pytest.raises(A.TooLargeError, match=r"exceeds 20000 units of work"):
        for _ in range(5):
            mon.step_letters(rng.integers(0, 1 << len(names), size=1))
            _ = mon.distance
