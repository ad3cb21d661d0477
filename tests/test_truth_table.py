"""tsc_core.evaluation.letters.truth_table (the views' truth tables, built once over all rows at start-up)
equals the row-by-row tree walk of tsc_core.evaluation.letters.truth on every view of the shipped scenarios."""

from __future__ import annotations

import pytest

import scenarios
from scenarios.bundle import bundle
from tsc_core.evaluation.letters import truth, truth_table


@pytest.mark.parametrize("sid", ["zipper_v1", "overtaking_v0", "overtaking_oncoming_v0"])
def test_truth_table_equals_the_tree_walk(sid):
    sc = scenarios.get(sid)
    p = sc.params_cls()
    views = bundle(sc, p.step_dt, p).letters.views
    assert views
    for v in views:
        va = v.atoms
        ref = [truth(v.expr, {a: bool(bits >> q & 1) for q, a in enumerate(va)}) for bits in range(1 << len(va))]
        tab = truth_table(v.expr, va)
        assert tab.dtype == bool and tab.tolist() == ref, v.text
