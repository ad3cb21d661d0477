"""Issue 22 item 4: the ``:adversary`` pay mode (traffic paid for lowering the role under test's
clipped, normalised margins on a rule chart), its literals, its exact payments on a trace (batched
and single-world paths) and its spec text."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from scenarios.reward_adversary import ADVERSARY_CLIP, AdversaryPlan, adversary_plan, node_kinds
from scenarios.reward_spec import ChartTerm, RewardSpec, RewardSpecError


def _plan(core) -> AdversaryPlan:
    comp = core.compiled["zipper_rule"]
    return adversary_plan(comp, "b", {a: j for j, a in enumerate(core.atoms)}, "test")  # the margins' columns


def test_the_literals_are_b_s_in_the_consequence():
    core = scenarios.make_batched("zipper_v1", 1)
    kinds = node_kinds(core.compiled["zipper_rule"].chart)
    assert kinds == {"Q": "final", "NW": "invariant"}  # P is in the premise: left out
    labels = _plan(core).labels
    assert "invariant NW: not overlaps(b, works)" in labels
    assert not any("overlaps(a" in x or "overlaps(c" in x for x in labels)  # a's and c's own parts are theirs
    assert all(x.startswith("final Q: ") for x in labels if not x.startswith("invariant"))
    assert not any("a." in x or "c." in x for x in labels)  # b's literals alone: b.x < a.x - 5 is a's as well
    assert sorted(labels) == ["final Q: b.y < right_lane.y_max", "final Q: right_lane.y_min < b.y",
                              "invariant NW: not overlaps(b, works)"]


def test_sample_values_on_hand_made_margins():
    plan = AdversaryPlan([0, 1], [1.0, -1.0], [2], [1.0], ["i0", "i1", "f2"])
    m = np.array([[3.0, -4.0, 25.0],      # inv: min(0.3, 0.4) = 0.3; fin: clip 25 -> 1
                  [np.nan, 2.0, -1.0]])   # inv: nan counts as C (1), -2 -> -0.2; fin -0.1
    inv, fin = plan.sample(m)
    assert inv.tolist() == [3.0 / ADVERSARY_CLIP, -2.0 / ADVERSARY_CLIP]
    assert fin.tolist() == [1.0, -1.0 / ADVERSARY_CLIP]
    for k in range(2):
        assert plan.sample_one(m[k].tolist()) == (inv[k], fin[k])


def _reference_pays(margins_seq, plan):
    """Plain Python: level_t = min(running min of the invariants, the finals now); pay = level_(t-1) - level_t."""
    run, prev, pays = np.inf, None, []
    for row in margins_seq:
        inv = min(min(max(s * (ADVERSARY_CLIP if x != x else x), -ADVERSARY_CLIP), ADVERSARY_CLIP) / ADVERSARY_CLIP
                  for x, s in zip(row[plan.inv_cols], plan.inv_signs))
        fin = min(min(max(s * x, -ADVERSARY_CLIP), ADVERSARY_CLIP) / ADVERSARY_CLIP
                  for x, s in zip(row[plan.fin_cols], plan.fin_signs))
        run = min(run, inv)
        level = min(run, fin)
        if prev is not None:
            pays.append(prev - level)
        prev = level
    return pays, prev


@pytest.mark.parametrize("worlds", [1, 2])  # 1: the single-world path (compute_one)
def test_payments_are_the_drop_of_the_level(worlds):
    k = 3.0
    core = scenarios.make_batched("zipper_v1", worlds, drivers={"b": "compliant"},
                                  reward=f"a=zipper_rule*{k}:adversary; c=zipper_rule:adversary", reward_period=1)
    plan = _plan(core)
    core.reset(seed=4)
    margins = [core.margins.copy()]
    pays_a, pays_c = [], []
    act = np.zeros((worlds, 2, 2))
    act[:, 1, 0] = 3.0  # c closes up on b's merge gap
    for _ in range(80):
        core.step(act)
        if core.terminated.any() or core.truncated.any():
            break
        margins.append(core.margins.copy())
        pays_a.append(np.asarray(core.terms["a"]["zipper_rule"], dtype=float).copy())
        pays_c.append(np.asarray(core.terms["c"]["zipper_rule"], dtype=float).copy())
    assert len(pays_a) > 40
    for w in range(worlds):
        ref, _ = _reference_pays([m[w] for m in margins], plan)
        assert [p[w] for p in pays_c] == ref  # exact, bit for bit
        np.testing.assert_allclose([p[w] for p in pays_a], k * np.array(ref), rtol=0, atol=1e-15)
    assert any(p != 0 for w in range(worlds) for p in [q[w] for q in pays_c])  # the level moved


def test_text_record_and_errors():
    t = ChartTerm.parse("zipper_rule*2:adversary")
    assert t.adversary and t.weight == 2.0 and not t.plain
    assert ChartTerm.parse(t.to_text()) == t and ChartTerm.from_dict(t.record()) == t
    assert "adversary" not in ChartTerm("zipper_rule").record()  # the older records stay as they were
    spec = RewardSpec.parse("a=zipper_rule:adversary; a=zipper_safe_a:cost")
    assert RewardSpec.from_dict(spec.to_dict()) == spec
    for bad in ("zipper_rule@2:adversary", "zipper_rule:adversary!0", "zipper_rule$1:adversary"):
        with pytest.raises(RewardSpecError):
            ChartTerm.parse(bad)
    with pytest.raises(RewardSpecError, match="role under test"):  # b cannot be paid against itself
        scenarios.make_batched("zipper_v1", 1, reward="b=zipper_rule:adversary")
    with pytest.raises(RewardSpecError, match="names the role under test"):  # zipper_safe_a does not name b
        scenarios.make_batched("zipper_v1", 1, reward="a=zipper_safe_a:adversary")
