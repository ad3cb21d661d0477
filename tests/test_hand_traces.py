"""Hand-computed traces per combinator, the paper's overtaking chart, and the rewards (Eq. 3).

Nodes ``pK`` read ``eK.v > 0`` (see ``abstract_trace``): the numbers below are the margins,
a node is true exactly where its margin is > 0. Expected verdicts, robustness values, segments
(as ``(node, start_index, end_index)``), switching points and online statuses are worked out by
hand in the comments.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from abstract_trace import BOARD, anode, signals_of

from tsc_core import load, shipped_chart
from tsc_core.evaluation.rewards import RewardError, paper_reward, progress_reward, progress_table
from tsc_core.semantics.monitor import OnlineMonitor, Status, check_trace, compile_chart
from tsc_core.syntax.charts import TRUE, Choice, Concurrent, Not, PremiseConsequence, Seq

P0, P1, P2 = anode("p0"), anode("p1"), anode("p2")
INF = math.inf
V, PE, H = Status.VIOLATED, Status.PENDING, Status.HOLDS


def run(chart, margins, dt=1.0):
    n = len(next(iter(margins.values()))) if margins else 3
    c = compile_chart(chart, BOARD, dt)
    res = check_trace(c, signals_of(margins), np.arange(n) * dt)
    segs = [(s["node"], s["start_index"], s["end_index"]) for s in res.segments]
    return res, segs


# -- node ---------------------------------------------------------------------------------------


def test_node_holds_everywhere():
    res, segs = run(P0, {"p0": [1.0, 2.0, 0.5]})
    assert res.verdict == "satisfied"
    assert res.robustness == 0.5  # min of the margins
    assert segs == [("p0", 0, 3)]
    assert list(res.status) == [H, H, H]
    assert res.first_violation is None


def test_node_boundary_zero_is_false():
    # margin 0 at sample 1: "e0.v > 0" is false there, robustness is exactly 0
    res, segs = run(P0, {"p0": [1.0, 0.0, 2.0]}, dt=0.5)
    assert res.verdict == "violated"
    assert res.robustness == 0.0
    assert segs == []
    assert list(res.status) == [H, V, V]
    assert res.first_violation == 0.5  # sample 1 at dt = 0.5


def test_node_fails():
    res, _ = run(P0, {"p0": [1.0, -1.0, 2.0]})
    assert (res.verdict, res.robustness) == ("violated", -1.0)


# -- true ---------------------------------------------------------------------------------------


def test_true():
    c = compile_chart(TRUE, BOARD, 1.0)
    res = check_trace(c, {}, np.arange(3.0))
    assert (res.verdict, res.robustness) == ("satisfied", INF)
    assert [(s["node"], s["start_index"], s["end_index"]) for s in res.segments] == [("true", 0, 3)]
    res = check_trace(compile_chart(Not(TRUE), BOARD, 1.0), {}, np.arange(3.0))
    assert (res.verdict, res.robustness) == ("violated", -INF)


def test_seq_of_true_needs_enough_samples():
    # seq(true, true) needs two nonempty segments: false on one sample (robustness -inf: no split)
    c = compile_chart(Seq((TRUE, TRUE)), BOARD, 1.0)
    assert check_trace(c, {}, np.arange(1.0)).verdict == "violated"
    assert check_trace(c, {}, np.arange(1.0)).robustness == -INF
    assert check_trace(c, {}, np.arange(2.0)).verdict == "satisfied"


# -- seq ----------------------------------------------------------------------------------------


def test_seq_switching_points_and_robustness():
    # p0 = [3, 2, 1, -1], p1 = [-2, .5, 1, 4]; seq(p0, p1) on [0, 4): m in {1, 2, 3}
    # m=1: min(3, min(.5, 1, 4)) = .5; m=2: min(2, 1) = 1; m=3: min(1, 4) = 1  -> robustness 1
    # the witness takes the latest switching point: p0 [0, 3), p1 [3, 4)
    res, segs = run(Seq((P0, P1)), {"p0": [3.0, 2.0, 1.0, -1.0], "p1": [-2.0, 0.5, 1.0, 4.0]})
    assert res.verdict == "satisfied"
    assert res.robustness == 1.0
    assert segs == [("p0", 0, 3), ("p1", 3, 4)]
    # online: one sample is too short for two segments; from sample 1 on it holds
    assert list(res.status) == [PE, H, H, H]


def test_seq_without_switching_point():
    # p0 = [1, -1, 1], p1 = [-1, -1, 1]: m=1 needs p1 on [1, 3) (fails at 1), m=2 needs p0 on [0, 2)
    # robustness: m=1: min(1, -1) = -1; m=2: min(-1, 1) = -1  -> -1
    res, segs = run(Seq((P0, P1)), {"p0": [1.0, -1.0, 1.0], "p1": [-1.0, -1.0, 1.0]}, dt=0.5)
    assert res.verdict == "violated"
    assert res.robustness == -1.0
    assert segs == []
    # sample 0: pending; sample 1: p0 and p1 both false, no continuation can repair [0, 2)
    assert list(res.status) == [PE, V, V]
    assert res.first_violation == 0.5
    assert res.cause is not None and "p0" in res.cause


def test_seq_three_parts_latest_switching():
    # p0 p0 p1 p1 p2 with p0 true on 0..2, p1 on 1..3, p2 on 3..4 -> p0 [0,3) p1 [3,4) p2 [4,5)
    m = {"p0": [1.0, 1.0, 1.0, -1.0, -1.0], "p1": [-1.0, 1.0, 1.0, 1.0, -1.0], "p2": [-1.0, -1.0, -1.0, 1.0, 1.0]}
    res, segs = run(Seq((P0, P1, P2)), m)
    assert res.verdict == "satisfied"
    assert segs == [("p0", 0, 3), ("p1", 3, 4), ("p2", 4, 5)]
    assert res.robustness == 1.0


# -- choice, concurrent, not -------------------------------------------------------------------


def test_choice():
    res, segs = run(Choice((P0, P1)), {"p0": [1.0, -1.0], "p1": [-1.0, 2.0]})
    assert (res.verdict, res.robustness, segs) == ("violated", -1.0, [])  # max(min(1,-1), min(-1,2))
    res, segs = run(Choice((P0, P1)), {"p0": [1.0, -1.0], "p1": [0.5, 2.0]})
    assert (res.verdict, res.robustness) == ("satisfied", 0.5)  # max(-1, .5)
    assert segs == [("p1", 0, 2)]


def test_concurrent():
    res, segs = run(Concurrent((P0, P1)), {"p0": [1.0, 2.0], "p1": [3.0, 0.5]})
    assert (res.verdict, res.robustness) == ("satisfied", 0.5)
    assert segs == [("p0", 0, 2), ("p1", 0, 2)]
    res, _ = run(Concurrent((P0, P1)), {"p0": [1.0, 2.0], "p1": [3.0, -0.5]})
    assert (res.verdict, res.robustness) == ("violated", -0.5)


def test_not():
    res, segs = run(Not(P0), {"p0": [1.0, -0.5, 2.0]})
    assert (res.verdict, res.robustness) == ("satisfied", 0.5)  # -min(1, -.5, 2)
    assert segs == [("not p0", 0, 3)]
    res, _ = run(Not(P0), {"p0": [1.0, 2.0]})
    assert (res.verdict, res.robustness) == ("violated", -1.0)
    # p0 true so far: not p0 fails, but one later sample with p0 false makes it hold
    assert list(res.status) == [PE, PE]
    res, _ = run(Not(P0), {"p0": [1.0, 2.0, -1.0]})
    assert list(res.status) == [PE, PE, H]


# -- durations (dt = 0.5) -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "lo, hi, n, ok",
    [
        (1.0, None, 1, False),  # 0.5 s < 1 s
        (1.0, None, 2, True),  # 2 * 0.5 == 1.0: the boundary counts
        (1.0, None, 5, True),
        (None, 1.0, 2, True),  # 1.0 <= 1.0
        (None, 1.0, 3, False),  # 1.5 s > 1 s
        (0.75, 1.25, 1, False),  # 0.5 < .75
        (0.75, 1.25, 2, True),
        (0.75, 1.25, 3, False),  # 1.5 > 1.25
        (0.0, 0.4, 1, False),  # not even one sample (0.5 s) fits in 0.4 s
    ],
)
def test_duration_bounds(lo, hi, n, ok):
    res, segs = run(anode("p0", lo, hi), {"p0": [2.0] * n}, dt=0.5)
    assert res.verdict == ("satisfied" if ok else "violated")
    assert res.robustness == (2.0 if ok else -INF)
    assert segs == ([("p0", 0, n)] if ok else [])


def test_duration_rounding_dt_01():
    # 0.3 / 0.1 = 2.9999999999999996: three samples of 0.1 s do last 0.3 s, both as min and max
    for n, ok in [(2, False), (3, True)]:
        assert run(anode("p0", 0.3), {"p0": [1.0] * n}, dt=0.1)[0].verdict == ("satisfied" if ok else "violated")
    for n, ok in [(3, True), (4, False)]:
        assert run(anode("p0", None, 0.3), {"p0": [1.0] * n}, dt=0.1)[0].verdict == ("satisfied" if ok else "violated")


def test_seq_with_duration():
    # seq(p0 >= 1 s, p1) at dt = .5: p0 = [3, 2, 1, -1, -1], p1 = [-1, -1, .5, 2, 2]
    # m=1: p0 lasts .5 s (-inf); m=2: min(2, .5) = .5; m=3: min(1, 2) = 1; m=4: min(-1, 2) = -1  -> 1
    chart = Seq((anode("p0", 1.0), P1))
    res, segs = run(chart, {"p0": [3.0, 2.0, 1.0, -1.0, -1.0], "p1": [-1.0, -1.0, 0.5, 2.0, 2.0]}, dt=0.5)
    assert res.verdict == "satisfied"
    assert res.robustness == 1.0
    assert segs == [("p0", 0, 3), ("p1", 3, 5)]


def test_max_duration_violated_for_good():
    # p0 for at most 1 s then p1: at dt=.5 a third p0-only sample ends every chance
    chart = Seq((anode("p0", None, 1.0), P1))
    res, _ = run(chart, {"p0": [1.0, 1.0, 1.0], "p1": [-1.0, -1.0, -1.0]}, dt=0.5)
    assert list(res.status) == [PE, PE, V]
    assert res.first_violation == 1.0


# -- premise-consequence ------------------------------------------------------------------------

PC = PremiseConsequence(P0, P1, P2)  # whenever p0 then p1, p2 holds alongside p1


def test_pc_vacuous():
    # p0 never holds: no switching point; robustness -max_m min(-1, 1, 1) = 1
    res, segs = run(PC, {"p0": [-1.0, -1.0, -1.0], "p1": [1.0, 1.0, 1.0], "p2": [-1.0, -1.0, -1.0]})
    assert (res.verdict, res.robustness, segs, res.switching_points) == ("vacuous", 1.0, [], [])
    assert list(res.status) == [Status.VACUOUS] * 3


def test_pc_satisfied():
    # S = {1}: p0 on [0,1), p1 on [1,3), p2 on [1,3) holds
    # robustness: m=1: min(1, 1, -2) = -2; m=2: min(-1, 1, -3) = -3  -> 2
    m = {"p0": [1.0, -1.0, -1.0], "p1": [-1.0, 1.0, 1.0], "p2": [-1.0, 2.0, 3.0]}
    res, segs = run(PC, m, dt=0.5)
    assert res.verdict == "satisfied"
    assert res.robustness == 2.0
    assert res.switching_points == [0.5]
    assert segs == [("p0", 0, 1), ("p1", 1, 3), ("p2", 1, 3)]
    assert list(res.status) == [Status.ACTIVE, Status.SATISFIED, Status.SATISFIED]


def test_pc_violated_but_recoverable_online():
    # p2 fails at sample 2: with m=1, p1 on [1,3) but p2 not -> violated; robustness
    # m=1: min(1, 1, -min(2, -.5)) = .5; m=2: min(-1, ..) -> -.5
    m = {"p0": [1.0, -1.0, -1.0], "p1": [-1.0, 1.0, 1.0], "p2": [-1.0, 2.0, -0.5]}
    res, segs = run(PC, m)
    assert res.verdict == "violated"
    assert res.robustness == -0.5
    assert segs == [("p0", 0, 1), ("p1", 1, 3)]  # H and F of the violating switching point
    # online: after sample 2 the rule is violated on [0, 3), but p1 failing at sample 3 would
    # make the premise fail and the rule hold again: not violated for good
    assert list(res.status) == [Status.ACTIVE, Status.SATISFIED, Status.ACTIVE]
    assert res.first_violation is None


def test_pc_violated_for_good():
    # future = true: once p2 fails after the history, no continuation repairs it
    chart = PremiseConsequence(P0, TRUE, P2)
    m = {"p0": [1.0, -1.0, -1.0], "p2": [-1.0, 2.0, -0.5]}
    res, _ = run(chart, m, dt=0.5)
    assert res.verdict == "violated"
    assert list(res.status) == [Status.ACTIVE, Status.SATISFIED, Status.VIOLATED]
    assert res.first_violation == 1.0
    mon = OnlineMonitor(compile_chart(chart, BOARD, 0.5))
    for a in (0b01, 0b10, 0b00):  # bits in node order (p0, p2)
        mon.step_letters(np.array([a]))
    assert mon.first_switch[0] == 1 and mon.first_violation[0] == 2


# -- the paper's overtaking chart (Fig. 1, Eq. 2) -----------------------------------------------

OTHER_X = 100.0


def overtaking_trace(ego_x, ego_y):
    n = len(ego_x)
    return {"ego.x": np.asarray(ego_x, float), "ego.y": np.asarray(ego_y, float), "other.x": np.full(n, OTHER_X)}


@pytest.fixture(scope="module")
def overtaking():
    return load(shipped_chart("overtaking")).compile(0.5)


def test_overtaking_proper(overtaking):
    # gap = other.x - ego.x: 100 70 | 40 10 | -10 -40 | -60 -80   lanes: right right left left left left right right
    sig = overtaking_trace([0, 30, 60, 90, 110, 140, 160, 180], [-2, -2, 1, 2, 2, 1, -2, -2])
    res = check_trace(overtaking, sig, np.arange(8) * 0.5)
    assert res.verdict == "satisfied"
    assert res.robustness > 0
    segs = [(s["node"], s["start_index"], s["end_index"]) for s in res.segments]
    # latest switching points: A [0,2) B [2,4) C [4,6) D [6,7) E [7,8)
    assert segs == [("A", 0, 2), ("B", 2, 4), ("C", 4, 6), ("D", 6, 7), ("E", 7, 8)]
    assert res.status[-1] == Status.HOLDS and res.first_violation is None


def test_overtaking_staying_right_is_violated_when_passing(overtaking):
    # never in the left lane: at sample 4 ego is ahead (gap -10) but C was never seen
    sig = overtaking_trace([0, 30, 60, 90, 110, 140, 160], [-2] * 7)
    res = check_trace(overtaking, sig, np.arange(7) * 0.5)
    assert res.verdict == "violated"
    assert res.robustness < 0
    assert list(res.status[:4]) == [PE] * 4 and (res.status[4:] == V).all()
    assert res.first_violation == 2.0  # sample 4
    assert "C" in res.cause


def test_overtaking_never_reaching_other(overtaking):
    # still approaching when the trace ends: the whole-trace verdict is "violated", online still pending
    sig = overtaking_trace([0, 10, 20], [-2, -2, -2])
    res = check_trace(overtaking, sig, np.arange(3) * 0.5)
    assert res.verdict == "violated"
    assert list(res.status) == [PE, PE, PE]
    assert res.first_violation is None


# -- rewards ------------------------------------------------------------------------------------


def test_paper_reward_eq3(overtaking):
    # view order of the compiled chart is A..E; values are per sample
    def reward(*true):
        vals = [np.array([k in true]) for k in overtaking.node_names]
        return float(paper_reward(overtaking, vals)[0])

    assert reward("A", "B", "C", "D", "E") == 1.0
    assert reward("D", "E") == 1.0
    assert reward("C", "D") == 0.75
    assert reward("B", "C") == 0.5
    assert reward("A", "B") == 0.25
    assert reward("A") == 0.0  # never happens on a real trace (A implies B), footnote 5
    assert reward() == -1.0
    # from real views: a batch of positions
    sig = overtaking_trace([0, 60, 110, 160, 0], [-2, 1, 2, -2, 10])
    values, _ = overtaking.view_values(sig)
    assert list(paper_reward(overtaking, values)) == [0.25, 0.5, 0.75, 1.0, -1.0]


def test_paper_reward_needs_a_sequence_of_nodes():
    with pytest.raises(RewardError):
        paper_reward(compile_chart(Choice((P0, P1)), BOARD, 1.0), [np.array([True])] * 2)


def test_progress_reward(overtaking):
    table = progress_table(overtaking)
    mon = OnlineMonitor(overtaking, 2)
    proper = overtaking_trace([0, 30, 60, 90, 110, 140, 160, 180], [-2, -2, 1, 2, 2, 1, -2, -2])
    right = overtaking_trace([0, 30, 60, 90, 110, 140, 160, 180], [-2] * 8)
    rewards = []
    for i in range(8):
        sig = {k: np.array([proper[k][i], right[k][i]]) for k in proper}
        mon.step(sig)
        rewards.append(progress_reward(overtaking, table, mon.state))
    rewards = np.array(rewards)
    assert rewards[-1, 0] == 1.0  # the chart holds on the whole proper overtake
    assert (rewards[4:, 1] == -1.0).all() and (rewards[:4, 1] >= 0).all()  # violated for good at sample 4
    assert (np.diff(rewards[:, 0]) >= 0).all()  # the proper overtake never loses progress here
    assert 0.0 <= rewards[0, 0] < 1.0
