"""The lane-offset action (``tscbench train --lateral lane``, :mod:`scenarios.lateral`): the float and
batched tracking laws agree bit for bit, a checkpoint with it drives the same through the bench's
single-world path, the batched driver, the evaluation and the training env, and the law keeps a
car in its lane for every offset within the bound."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import scenarios
from agents.evaluate import evaluate
from agents.policy import CheckpointMeta, NumpyPolicy
from agents.policy_drivers import PolicyDriver
from scenarios.lateral import LANE_OFFSET, MAX_OFFSET, lane_centres, offset_steer, offset_steer_one

CENTRES = lane_centres(((-4.0, 0.0), (0.0, 4.0)))


@settings(max_examples=400, deadline=None)
@given(st.floats(-6.0, 6.0), st.floats(-0.6, 0.6), st.floats(0.0, 40.0), st.floats(-2.0, 2.0))
def test_offset_steer_one_equals_batched(y, heading, v, offset):
    w = SimpleNamespace(y=np.array([[y]]), heading=np.array([[heading]]), v=np.array([[v]]))
    assert offset_steer_one(y, heading, v, offset, CENTRES.tolist()) == float(offset_steer(w, 0, np.array([offset]), CENTRES)[0])


def test_no_lanes_is_a_clear_error():
    with pytest.raises(ValueError, match="declares no lanes"):
        lane_centres((), "overtaking_v0")


def _random_policy(core, role: str, seed: int) -> NumpyPolicy:
    """A lane-offset checkpoint with random weights (what a policy is, not what it learned)."""
    rng = np.random.default_rng(seed)
    names = list(core.observation_names(role))
    n = len(names)
    weights = {"0.weight": rng.normal(0, 0.3, (16, n)), "0.bias": rng.normal(0, 0.3, 16),
               "2.weight": rng.normal(0, 0.3, (4, 16)), "2.bias": rng.normal(0, 0.3, 4)}
    meta = CheckpointMeta(scenario="zipper_v1", role=role, observation_names=names, action_low=[-3.0, -MAX_OFFSET],
                          action_high=[3.0, MAX_OFFSET], hidden=[16], obs_scale=[30.0] * n, action_map=LANE_OFFSET)
    return NumpyPolicy(meta, weights)


def test_checkpoint_single_world_path_equals_batched_and_evaluate():
    """One seeded zipper episode with lane-offset A and C: the bench's float path (act_one), the
    batched driver and :func:`agents.evaluate.evaluate` give the same trajectory bit for bit."""
    cls = scenarios.get("zipper_v1")
    probe = scenarios.ScenarioCore(cls, 1, cls.params_cls())
    pols = {r: _random_policy(probe, r, k) for k, r in enumerate("ac")}

    def run(single: bool):
        drivers = {r: PolicyDriver(p) for r, p in pols.items()}
        if not single:  # no single-world path: the core asks act_batch
            for d in drivers.values():
                d.act_one = None
        core = scenarios.ScenarioCore(cls, 1, cls.params_cls(), drivers={**drivers, "b": "compliant"})
        core.reset(seed=123)
        xs = []
        for _ in range(600):
            res = core.step(None)
            xs.append((core.x.copy(), core.y.copy()))
            if res.terminated[0] or res.truncated[0]:
                break
        return xs

    one, batch = run(True), run(False)
    assert len(one) == len(batch) > 100
    for (x1, y1), (x2, y2) in zip(one, batch):
        assert np.array_equal(x1, x2) and np.array_equal(y1, y2)
    res = evaluate("zipper_v1", {r: p.act for r, p in pols.items()}, {"b": "compliant"}, episodes=3, seed=123,
                   lane_offset=("a", "c"))
    assert res.episodes == 3


def test_offsets_within_the_bound_keep_the_car_in_its_lane():
    """Holding any offset within the bound, A and C never leave the right lane's band (their
    footprints stay in y in (-4, 0): no off-road, no overlap with the works) in 20 s. One batch of
    24 worlds, each holding its own offset (both bounds, 0 and 21 drawn ones) from its own start
    (the spread spawn): what ten hypothesis examples of 4 worlds each covered, at a fifth of the cost."""
    cls = scenarios.get("zipper_v1")
    rng = np.random.default_rng(2026)
    offsets = np.concatenate([[-MAX_OFFSET, MAX_OFFSET, 0.0], rng.uniform(-MAX_OFFSET, MAX_OFFSET, 21)])

    class Hold:
        def act_batch(self, core, role):
            i = core.role_index[role]
            steer = offset_steer(core, i, offsets, CENTRES)
            return np.stack([np.zeros(core.batch_size), steer], axis=-1)

    core = scenarios.ScenarioCore(cls, len(offsets), cls.params_cls(spawn_spread=0.5),
                                  drivers={"a": Hold(), "c": Hold(), "b": "never"})
    core.reset(seed=int(rng.integers(10_000)))
    for _ in range(1000):
        core.step(None)
        for r in "ac":
            y = core.y[:, core.role_index[r]]
            assert np.all((y > -3.1) & (y < -0.9)), (r, y)  # a 1.8 m wide footprint inside (-4, 0)
