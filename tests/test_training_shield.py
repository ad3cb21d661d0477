"""The RSS shield in the training loop (agents.training_shield, ``tscbench train --train-shield``).

Equal to the deployed shield's rule on the same state (agents.shield.ShieldedDriver), the penalty
on exactly the decisions it changed, the policy's own action kept, and refused where no trained
role is a follower.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

import scenarios
from agents.shield import ShieldedDriver
from agents.torchrl_env import CoreEnv
from agents.training_shield import TrainingShield


class _Const:
    def __init__(self, acts):
        self.acts = acts

    def act_batch(self, core, role):
        return self.acts[role]


def test_same_rule_as_the_deployed_shield():
    cls = scenarios.get("zipper_v1")
    core = scenarios.ScenarioCore(cls, 32, cls.params_cls.from_kwargs(spawn_spread=0.5), drivers={"b": "compliant"},
                                 external=("a", "c"))
    core.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(30):  # drive the worlds into varied gaps: full throttle for c, braking for a
        act = np.stack([np.c_[rng.uniform(-4, 0, 32), np.zeros(32)], np.c_[rng.uniform(0, 3, 32), np.zeros(32)]], axis=1)
        core.step(act)
    proposed = np.stack([np.c_[rng.uniform(-4, 3, 32), rng.uniform(-0.1, 0.1, 32)] for _ in range(2)], axis=1)
    sh = TrainingShield(core, ("a", "c"), penalty=2.0)
    act = proposed.copy()
    hits = sh.apply(act)
    for k, r in enumerate(("a", "c")):
        want = ShieldedDriver(_Const({r: proposed[:, k].copy()})).act_batch(core, r)
        np.testing.assert_array_equal(act[:, k], want)
        np.testing.assert_array_equal(hits[:, k], act[:, k, 0] < proposed[:, k, 0])
    assert hits.any(), "the states should include unsafe gaps"
    np.testing.assert_array_equal(act[:, :, 1], proposed[:, :, 1])  # steering untouched
    r = sh.penalised(np.ones(32), hits, 1)
    np.testing.assert_array_equal(r, 1.0 - 2.0 * hits[:, 1])


def test_env_pays_the_penalty_and_keeps_the_policy_action():
    envs = {p: CoreEnv("zipper_v1", 8, ("a", "c"), drivers={"b": "compliant"}, seed=3, train_shield=p, max_brake=4.0)
            for p in (0.0, 5.0)}
    tds = {p: e.reset() for p, e in envs.items()}
    full = torch.tensor([[1.0, 0.0]]).expand(8, 2)  # c at full throttle, wheels straight: it runs up on b / a
    paid = 0
    for _ in range(80):
        before = envs[5.0].shield.interventions.copy()
        outs = {}
        for p, e in envs.items():
            tds[p]["a", "action"] = torch.zeros(8, 2)
            tds[p]["c", "action"] = full.clone()
            outs[p] = e.step(tds[p])["next"]
            assert torch.equal(tds[p]["c", "action"], full)  # the buffer keeps what the policy chose
        # same dynamics (the penalty changes no action): the rewards differ by 5 per intervention, world by world
        for k, r in enumerate(("a", "c")):
            diff = (outs[0.0][r, "reward"] - outs[5.0][r, "reward"]).reshape(-1).double() / 5.0
            assert torch.all((diff.abs() < 1e-5) | ((diff - 1).abs() < 1e-5))
            assert int(diff.round().sum()) == envs[5.0].shield.interventions[k] - before[k]
            paid += int(diff.round().sum())
        assert torch.equal(outs[0.0]["c", "observation"], outs[5.0]["c", "observation"])
        if bool(outs[0.0]["done"].any()):
            break
        tds = {p: o.clone() for p, o in outs.items()}
    assert paid > 0 and envs[5.0].shield.interventions[1] > 0


def test_refused_without_a_follower():
    with pytest.raises(ValueError, match="follower"):
        CoreEnv("overtaking_v0", 2, ("ego",), seed=0, train_shield=1.0)
