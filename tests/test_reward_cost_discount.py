"""Issue 21's reward-spec pay modes: ``:cost`` (Eq. 3 clipped to <= 0, a constraint instead of a
per-sample bonus) and ``:delta^G`` (potential-based shaping discounted by G per decision), on the
batched and the single-world paths; the specs that existed before them keep their terms and records."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import scenarios
from scenarios.reward_spec import ChartTerm, RewardSpec, RewardSpecError

CHECKPOINTS = Path(__file__).resolve().parents[1] / "agents" / "checkpoints"


def _closing_actions(n: int) -> np.ndarray:
    """a brakes hard, c accelerates: c closes on a in the right lane (the safe distance breaks)."""
    act = np.zeros((n, 2, 2))
    act[:, 0, 0] = -6.0
    act[:, 1, 0] = 3.0
    return act


@pytest.mark.parametrize("worlds", [1, 3])  # 1: the single-world path (compute_one)
def test_cost_is_eq3_clipped_to_zero_on_a_closing_trace(worlds):
    spec = "a=zipper_safe_a:paper; a=zipper_safe_a:cost; c=zipper_safe_c:paper; c=zipper_safe_c:cost"
    core = scenarios.make_batched("zipper_v1", worlds, drivers={"b": "compliant"}, reward=spec, reward_period=1)
    core.reset(seed=3)
    seen = set()
    for _ in range(60):
        core.step(_closing_actions(worlds))
        for r in ("a", "c"):
            paper = np.asarray(core.terms[r][f"zipper_safe_{r}"], dtype=float)
            cost = np.asarray(core.terms[r][f"zipper_safe_{r}#2"], dtype=float)
            assert np.array_equal(cost, np.minimum(paper, 0.0)), (r, paper, cost)
            seen |= {(r, float(x)) for x in cost}
        if core.terminated.any():
            break
    assert ("c", -1.0) in seen and ("c", 0.0) in seen  # the trace holds the view, then breaks it
    assert {x for _, x in seen} <= {0.0, -1.0}


@pytest.mark.parametrize("worlds", [1, 2])
def test_discounted_delta_is_potential_based_shaping(worlds):
    """``:delta^G`` pays G * level_t - level_(t-1) (the level: the same term paid as its level),
    so its discounted sum telescopes to G^T * level_T - level_0."""
    g = 0.9
    spec = f"a=zipper_a@2,300~0.5,1:delta^{g}!0; a=zipper_a@2,300~0.5,1!0"
    core = scenarios.make_batched("zipper_v1", worlds, drivers={"b": "compliant"}, reward=spec, reward_period=1)
    core.reset(seed=5)
    act = np.zeros((worlds, 2, 2))
    act[:, :, 0] = 1.0
    levels, pays = [], []
    for _ in range(50):
        core.step(act)
        pays.append(np.asarray(core.terms["a"]["zipper_a"], dtype=float).copy())
        levels.append(np.asarray(core.terms["a"]["zipper_a#2"], dtype=float).copy())
    levels, pays = np.array(levels), np.array(pays)
    assert np.abs(levels[1:] - levels[:-1]).max() > 0  # the level moved
    np.testing.assert_allclose(pays[1:], g * levels[1:] - levels[:-1], rtol=0, atol=1e-12)
    level0 = g * levels[0] - pays[0]  # the level at the reset sample
    T = len(pays)
    discounted = sum(g ** t * pays[t] for t in range(T))
    np.testing.assert_allclose(discounted, g ** T * levels[-1] - level0, rtol=0, atol=1e-9)
    # G = 1 is the plain delta, bit for bit
    plain = scenarios.make_batched("zipper_v1", worlds, drivers={"b": "compliant"},
                                   reward="a=zipper_a@2,300~0.5,1:delta!0", reward_period=1)
    one = scenarios.make_batched("zipper_v1", worlds, drivers={"b": "compliant"},
                                 reward="a=zipper_a@2,300~0.5,1:delta^1!0", reward_period=1)
    plain.reset(seed=5)
    one.reset(seed=5)
    for _ in range(20):
        plain.step(act)
        one.step(act)
        assert np.array_equal(np.asarray(plain.terms["a"]["zipper_a"]), np.asarray(one.terms["a"]["zipper_a"]))


def test_existing_spec_strings_keep_their_terms_and_records():
    # the cloned A (shipped until stop 39): a record written before the cost and discount options
    config = json.loads((CHECKPOINTS.parents[1] / "examples" / "cloned_zipper_v1" / "a" / "meta.json").read_text())["config"]
    text = "a=zipper_a@2,300~0.5,1!0; a=zipper_script!0; a=zipper_safe_a:paper!0"
    spec = RewardSpec.parse(text)
    assert spec.to_dict()["terms"]["a"] == config["chart_rewards"]["a"]  # no new keys in old records
    assert RewardSpec.from_checkpoint_config(config).role_terms("a") == spec.role_terms("a")
    assert all(not t.cost and t.discount == 1.0 for t in spec.role_terms("a"))
    assert ChartTerm.parse("zipper_a:delta^1") == ChartTerm.parse("zipper_a:delta")
    assert ChartTerm.parse("zipper_a:delta^1").to_text() == "zipper_a:delta"


@pytest.mark.parametrize("text", ["a=zipper_safe_a:cost", "a=zipper_a@2,300:delta^0.99!0; c=zipper_safe_c*2:cost",
                                  "a=zipper_a*10@2,300~0.5,1$5:delta!0", "ego=overtaking_lanes*10$10:delta", "a=x$-1e2"])
def test_new_pay_modes_round_trip(text):
    spec = RewardSpec.parse(text)
    assert RewardSpec.parse(spec.to_text()) == spec
    assert RewardSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec


@pytest.mark.parametrize("text, match", [
    ("a=zipper_a:paper^0.9", "needs the delta pay mode"),
    ("a=zipper_a:delta^0", r"in \(0, 1\]"),
    ("a=zipper_a:delta^1.5", r"in \(0, 1\]"),
    ("a=zipper_a:delta^x", "the discount must be a number"),
    ("a=zipper_safe_a@2:cost", "cost pay mode takes no bonus"),
    ("a=zipper_safe_a$2:cost", "cost pay mode takes no bonus"),
    ("a=zipper_a$1:paper", "paper pay mode takes no bonus"),
    ("a=zipper_a$:delta", "the acceptance bonus must be a number"),
    ("a=zipper_a$inf", "the acceptance bonus must be finite"),
    ("a=zip$per", "the acceptance bonus must be a number"),
])
def test_bad_new_pay_modes_are_clear_errors(text, match):
    with pytest.raises(RewardSpecError, match=match):
        RewardSpec.parse(text)


def test_max_brake_bounds_the_trained_policies_braking():
    """``--max-brake M`` (CoreEnv ``max_brake``): the normalised action -1 brakes at M, not the vehicle's 6."""
    from agents.torchrl_env import CoreEnv

    env = CoreEnv("zipper_v1", 1, ["a", "c"], drivers={"b": "compliant"}, max_brake=3.0)
    assert env.vehicle_low[0] == -3.0 and env.vehicle_high[0] == env.core.limits.a_max
    assert CoreEnv("zipper_v1", 1, ["a", "c"], drivers={"b": "compliant"}).vehicle_low[0] == env.core.limits.a_min
    with pytest.raises(ValueError, match="max_brake"):
        CoreEnv("zipper_v1", 1, ["a", "c"], drivers={"b": "compliant"}, max_brake=7.0)


def test_acceptance_bonus_is_paid_once_when_the_chart_completes():
    """``$B`` with ``:delta``: the scripted overtaker's footprint chart pays ``B`` (times the weight)
    once, at the sample its monitor first accepts; a car that never rejoins never gets it."""
    import scenarios

    cls = scenarios.get("overtaking_v0")
    for driver, bonus in (("compliant", 7.0), ("never_rejoins", 0.0)):
        sums = {}
        for text in ("ego=overtaking_lanes*2:delta", "ego=overtaking_lanes*2$3.5:delta"):
            core = scenarios.ScenarioCore(cls, 3, cls.params_cls.from_kwargs(reward_mode="progress"),
                                          drivers={"ego": driver}, reward=text)
            core.reset(seed=5)
            k = core.term_names("ego").index("overtaking_lanes")  # ego is the first role: its rows come first
            total = np.zeros(3)
            alive = np.ones(3, dtype=bool)
            for _ in range(2000):
                res = core.step(None)
                total += np.where(alive, core.term_values[k], 0.0)
                alive &= ~(res.terminated | res.truncated)
                if not alive.any():
                    break
            sums[text] = total
        diff = sums["ego=overtaking_lanes*2$3.5:delta"] - sums["ego=overtaking_lanes*2:delta"]
        assert np.allclose(diff, bonus), (driver, diff)
