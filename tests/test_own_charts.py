"""``zipper_a_own`` / ``zipper_c_own``: a's and c's parts of the script without the final queue.

A reward on ``zipper_a`` (P -> A1 -> A2 -> Q) pays a for what b does: Q is the queue a, b, c, so the
chart completes only once b has merged, and a chart-taught a learned to wait for a b that does not
merge (the phantom stops of docs/results.md, stop 29). The own charts complete by the role's own
driving: here a drives its scripted way while b never merges; a's own chart completes, ``zipper_a``
does not."""

from __future__ import annotations

import scenarios
from agents.evaluate import evaluate
from scenarios.zipper import own_charts
from tsc_core import load, shipped_chart


def test_own_charts_are_the_branches_without_q():
    files = own_charts(load(shipped_chart("zipper_script")))
    assert sorted(files) == ["zipper_a_own", "zipper_c_own"]
    names = [n.name for n in files["zipper_a_own"].chart.parts]
    assert names == ["P", "A1", "A2"]
    assert [n.name for n in files["zipper_c_own"].chart.parts] == ["P", "C1", "C2"]


def test_own_charts_complete_without_b_merging():
    drivers = {"a": "compliant", "c": "compliant", "b": "never"}
    res = evaluate("zipper_v1", {}, drivers, episodes=8, seed=3)
    # (the scripted c yields to a b standing at the works, so it does not pass them here: only a's)
    assert res.completed["zipper_a_own"].all() and not res.completed["zipper_a"].any()
    both = evaluate("zipper_v1", {}, {"a": "compliant", "c": "compliant", "b": "compliant"}, episodes=8, seed=3)
    assert all(both.completed[c].all() for c in ("zipper_a_own", "zipper_c_own", "zipper_a", "zipper_c"))
    cls = scenarios.get("zipper_v1")
    core = scenarios.ScenarioCore(cls, 1, cls.params_cls())
    assert {"zipper_a_own", "zipper_c_own"} <= set(core.chart_names)
    terms = {t if isinstance(t, str) else t.chart for r in "ac" for t in core.chart_terms(r)}
    assert not {"zipper_a_own", "zipper_c_own"} & terms  # monitored, not default reward terms
