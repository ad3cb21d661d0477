"""The lazy path answers where the chart's full table does (tsc_core.lazy.ChartStates, issue 15).

The lazy monitors' "can it still hold" / progress-distance search has a deterministic work budget
(tsc_core.lazy.MAX_SEARCH). A small chart can need more than that while its full table (all
letters, at most 2**10 per state) is cheap to build; there the lazy path reads the table's answer
for the same state (CompiledChart.table_answer) instead of refusing. Checked here:

- the chart clean-ci found (timed, premise-consequence, 3 views, 2,304 table states): the lazy
  online monitor refused after one sample; it now answers, equal to the table monitor, on
  random traces; with the table answer switched off it still refuses (so the test can fail);
- on generated charts with a table, timed (clocks) and untimed: wherever a lazy state reached has
  a table state with exactly its terms (at least one per chart), the table's answer equals the
  search's own answer (unlimited budget): the fallback is exact, not a guess; a state written in
  another normal form than the table's is not found and keeps the refusal;
- a chart without a table still refuses with the located budget error.
"""

from __future__ import annotations

import numpy as np
import pytest
from abstract_trace import BOARD, letters_of, truth_of
from hypothesis import given, settings
from test_clocks import _explosive_chart, timed_cases
from test_monitor_reference import SETTINGS, cases, compiled_for

from tsc_core import automata as A
from tsc_core import lazy as L
from tsc_core.charts import TRUE, Choice, Concurrent, Node, Not, PremiseConsequence, Seq, iter_nodes
from tsc_core.monitor import OnlineMonitor, compile_chart
from tsc_core.world import VEHICLE, BulletinBoard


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


def assert_table_answers_every_state(c) -> int:
    """Every state the lazy automaton reached that the table has (same terms): the table's answer
    agrees with the full search. Returns how many were found.

    Not every lazy state has a table state with exactly its terms: hypothesis found a clocked state
    ``(p0{0,} | ε)`` whose table twin is written ``p0{0,}`` (the same language, another normal form).
    There ``table_answer`` is None and the lazy path keeps its located budget refusal: no answer is
    ever read from a state that is not the same."""
    assert c.full_table is not None
    search = L.Search(c.memo, max_nodes=10**9)
    states = L.ChartStates(c.auto, c.is_pc, search)  # no fallback: the search alone
    found = 0
    for s in range(c.auto.n_states):
        answer = c.table_answer(tuple(c.auto.terms[s]))
        if answer is None:
            continue
        found += 1
        assert answer == (states.can_hold(s), states.distance(s)), s
    return found


def run_lazy(c, letters) -> None:
    c.table = None
    mon = OnlineMonitor(c, len(letters))
    for i in range(letters.shape[1]):
        mon.step_letters(letters[:, i])


@settings(max_examples=150, **SETTINGS)
@given(timed_cases())
def test_timed_lazy_states_are_table_states_with_the_same_answers(case):
    chart, n_samples, margins, dt = case
    c = compile_chart(chart, BOARD, dt)
    if c.full_table is None:
        return
    letters = np.asarray(letters_of(c, truth_of(margins), n_samples), dtype=np.int64)
    run_lazy(c, np.stack([letters, letters ^ ((1 << len(c.node_names)) - 1)]))
    assert assert_table_answers_every_state(c) >= 1


@settings(max_examples=150, **SETTINGS)
@given(cases(max_names=4, max_leaves=8, max_n=8))
def test_untimed_lazy_states_are_table_states_with_the_same_answers(case):
    chart, n_samples, margins, dt = case
    c = compiled_for(chart, dt)
    if c.full_table is None:
        return
    truth = {k: [x > 0 for x in v] for k, v in margins.items()}
    letters = np.asarray(letters_of(c, truth, n_samples), dtype=np.int64)
    run_lazy(c, np.stack([letters, letters ^ ((1 << len(c.node_names)) - 1)]))
    assert assert_table_answers_every_state(c) >= 1


def test_a_chart_without_a_table_is_still_refused():
    """The explosive chart of tests/test_clocks.py (28 views: no table) keeps its located refusal."""
    chart = _explosive_chart()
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
