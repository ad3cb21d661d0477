"""The road-position action (``tscbench train --lateral road``, :mod:`scenarios.lateral`) and the
footprint overtaking chart (``overtaking_lanes``) that keeps it honest.

The road-position action is the lane-offset law with the road's middle as the only centre, so a
checkpoint with it drives the same through the bench's single-world path and the batched driver.
With it an untrained policy (offset about 0) drives along the centre line with its rear axle just
right of it, and the rear-axle chart ``overtaking`` accepts that as an overtake; the footprint
chart does not, and it accepts the scripted overtaker's lane changes."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from agents.evaluate import evaluate
from agents.policy import CheckpointMeta, NumpyPolicy
from agents.policy_drivers import PolicyDriver
from scenarios.lateral import LANE_OFFSET, ROAD_POSITION, action_centres, default_bound, offset_bound

OT = scenarios.get("overtaking_v0")


def test_centres_and_bounds():
    assert action_centres(OT, ROAD_POSITION).tolist() == [0.0]
    assert default_bound(OT, ROAD_POSITION) == pytest.approx(2.8)  # 4 m half road less 1.2 m
    zipper = scenarios.get("zipper_v1")
    assert action_centres(zipper, LANE_OFFSET).tolist() == [-2.0, 2.0]
    with pytest.raises(ValueError, match="declares no lanes"):
        default_bound(OT, LANE_OFFSET, "overtaking_v0")
    with pytest.raises(ValueError, match=r"--max-offset must be in \(0, 4\] m"):
        offset_bound(OT, ROAD_POSITION, 4.5, "--max-offset")
    with pytest.raises(ValueError, match="no lateral action map"):
        action_centres(OT, "steer_twice")


def _policy(core, bias: float, action_map: str = ROAD_POSITION, seed: int = 0) -> NumpyPolicy:
    """A road-position checkpoint: small random weights, the offset's pre-tanh mean ``bias``."""
    rng = np.random.default_rng(seed)
    names = list(core.observation_names("ego"))
    n = len(names)
    weights = {"0.weight": rng.normal(0, 0.05, (16, n)), "0.bias": rng.normal(0, 0.05, 16),
               "2.weight": rng.normal(0, 0.05, (4, 16)), "2.bias": np.array([0.3, bias, 0.0, 0.0])}
    bound = default_bound(OT, ROAD_POSITION)
    meta = CheckpointMeta(scenario="overtaking_v0", role="ego", observation_names=names, action_low=[-3.0, -bound],
                          action_high=[3.0, bound], hidden=[16], obs_scale=[30.0] * n, action_map=action_map)
    return NumpyPolicy(meta, weights)


def test_single_world_path_equals_batched():
    probe = scenarios.ScenarioCore(OT, 1, OT.params_cls())
    pol = _policy(probe, 0.4, seed=3)

    def run(single: bool):
        d = PolicyDriver(pol)
        if not single:
            d.act_one = None
        core = scenarios.ScenarioCore(OT, 1, OT.params_cls(), drivers={"ego": d})
        core.reset(seed=7)
        xs = []
        for _ in range(800):
            res = core.step(None)
            xs.append((core.x.copy(), core.y.copy()))
            if res.terminated[0] or res.truncated[0]:
                break
        return xs

    one, batch = run(True), run(False)
    assert len(one) == len(batch) > 100
    assert all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) for a, b in zip(one, batch))


def _success(pol, chart: str, episodes: int = 20) -> float:
    res = evaluate("overtaking_v0", {"ego": pol.act}, episodes=episodes, seed=11, road_position=("ego",))
    return float(res.success([chart]).mean())


def _centre_line_policy(probe, side: float) -> NumpyPolicy:
    """Offset +``side`` m (axle just left of the middle) while behind Other, -``side`` once ahead:
    ``tanh(k * (other.x - ego.x))`` scaled to a bound of ``side``."""
    names = list(probe.observation_names("ego"))
    n, k = len(names), names.index("margin[(other.x - ego.x) > 0]")
    w0 = np.zeros((2, n))
    w0[0, k], w0[1, k] = 1.0, -1.0
    weights = {"0.weight": w0, "0.bias": np.zeros(2), "2.weight": np.array([[0.0, 0.0], [20.0, -20.0], [0, 0], [0, 0]]),
               "2.bias": np.array([0.3, 0.0, 0.0, 0.0])}
    meta = CheckpointMeta(scenario="overtaking_v0", role="ego", observation_names=names, action_low=[-3.0, -side],
                          action_high=[3.0, side], hidden=[2], obs_scale=[30.0] * n, action_map=ROAD_POSITION)
    return NumpyPolicy(meta, weights)


def test_centre_line_pass_fools_the_axle_chart_not_the_footprint_chart():
    """Along the centre line, the axle 0.15 m left of it while behind Other and 0.15 m right of it
    once ahead: the rear-axle chart says overtaken (Other is passed 0.35 m apart), the
    footprint chart says violated; a held offset of +2 m (the left lane's centre) never rejoins."""
    probe = scenarios.ScenarioCore(OT, 1, OT.params_cls())
    straddle = _centre_line_policy(probe, 0.15)
    assert _success(straddle, "overtaking") == 1.0
    assert _success(straddle, "overtaking_lanes") == 0.0
    left = _policy(probe, float(np.arctanh(2.0 / 2.8)))
    assert _success(left, "overtaking_lanes") == 0.0
    assert _success(left, "overtaking") == 0.0


def test_scripted_overtaker_completes_the_footprint_chart():
    res = evaluate("overtaking_v0", {}, {"ego": "compliant"}, episodes=20, seed=11)
    assert res.success(["overtaking_lanes"]).mean() == 1.0
    res = evaluate("overtaking_v0", {}, {"ego": "never_rejoins"}, episodes=20, seed=11)
    assert res.success(["overtaking_lanes"]).mean() == 0.0


def test_a_road_position_checkpoint_under_test_steers_by_the_tracking_law(tmp_path):
    """``--controller checkpoint:PATH`` of a road-position checkpoint: the bench turns the offset
    into steering as the traffic's PolicyDriver does (it used to apply the offset as a steering
    angle and leave the road), so the bench's trace is the batched core's run, sample for sample."""
    import csv

    import torch

    from agents.policy import save_checkpoint
    from bench.config import BenchConfig
    from bench.run import run_bench

    probe = scenarios.ScenarioCore(OT, 1, OT.params_cls())
    pol = _policy(probe, 0.4, seed=3)
    state = {}
    for i, (w, b) in enumerate(pol.layers):  # NumpyPolicy keeps (in, out) matrices; torch (out, in)
        state[f"{2 * i}.weight"], state[f"{2 * i}.bias"] = torch.as_tensor(w.T.copy()), torch.as_tensor(b)
    save_checkpoint(tmp_path / "ego", state, pol.meta)
    cfg = BenchConfig(scenario="overtaking_v0", controller=f"checkpoint:{tmp_path / 'ego'}", episodes=1, seed=7,
                      agents="builtin")
    run_bench(cfg, tmp_path / "r", quiet=True, traces=True)
    with open(tmp_path / "r" / "traces" / "episode-000.csv") as f:
        rows = [(float(r["ego.x"]), float(r["ego.y"])) for r in csv.DictReader(f)]
    core = scenarios.ScenarioCore(OT, 1, OT.params_cls(), drivers={"ego": PolicyDriver(pol)})
    core.reset(seed=7)
    ego = core.role_index["ego"]
    ref = [(float(core.x[0, ego]), float(core.y[0, ego]))]
    while True:
        res = core.step(None)
        ref.append((float(core.x[0, ego]), float(core.y[0, ego])))
        if res.terminated[0] or res.truncated[0]:
            break
    assert len(rows) == len(ref) > 500  # the same episode, as long (the old path left the road within 1 s)
    assert max(abs(a[0] - b[0]) + abs(a[1] - b[1]) for a, b in zip(rows, ref)) < 1e-9
