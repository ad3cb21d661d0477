"""Training smoke tests (native env and PettingZooWrapper), checkpoints, policies, evaluation."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from agents.policy import CheckpointMeta, NumpyPolicy, save_checkpoint, to_vehicle_action  # noqa: E402
from agents.sac import SACConfig, make_actor  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def test_zero_centred_action_map():
    low, high = np.array([-6.0, -0.5]), np.array([3.0, 0.5])
    np.testing.assert_array_equal(to_vehicle_action(np.zeros(2), low, high), [0.0, 0.0])
    np.testing.assert_array_equal(to_vehicle_action(np.ones(2), low, high), high)
    np.testing.assert_array_equal(to_vehicle_action(-np.ones(2), low, high), low)
    np.testing.assert_allclose(to_vehicle_action(np.array([0.5, -0.5]), low, high), [1.5, -0.25])


def test_numpy_policy_matches_the_deterministic_torch_actor(tmp_path):
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    torch.manual_seed(0)
    actor, net = make_actor("ego", 8, -torch.ones(2), torch.ones(2), (32, 32))
    obs = torch.randn(16, 8)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        u = actor(TensorDict({("ego", "observation"): obs}, batch_size=[16]))["ego", "action"].numpy()
    meta = CheckpointMeta("overtaking_v0", "ego", [f"o{i}" for i in range(8)], [-6.0, -0.5], [3.0, 0.5], [32, 32],
                          obs_scale=[1.0] * 8)
    save_checkpoint(tmp_path / "ego", {k: v for k, v in net.state_dict().items()}, meta)
    pol = NumpyPolicy.load(tmp_path / "ego")
    expected = to_vehicle_action(u.astype(np.float64), np.array([-6.0, -0.5]), np.array([3.0, 0.5]))
    np.testing.assert_allclose(pol.act(obs.numpy()), expected, rtol=1e-5, atol=1e-6)
    assert json.loads((tmp_path / "ego" / "meta.json").read_text())["role"] == "ego"


def test_core_env_passes_check_env_specs():
    from torchrl.envs.utils import check_env_specs

    from agents.torchrl_env import CoreEnv

    env = CoreEnv("zipper_v1", 4, ["a", "c"], drivers={"b": "compliant"}, params={"action_repeat": 5},
                  progress_delta=True)
    check_env_specs(env)
    td = env.rollout(20, break_when_any_done=False)
    assert td["next", "a", "reward"].shape == (4, 20, 1)


def test_train_command_writes_a_checkpoint_that_reloads(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "tscbench", "train", "overtaking_v0", "--steps", "4000", "--eval-every", "4000",
           "--eval-episodes", "4", "--final-episodes", "4", "--num-envs", "4", "--updates-per-batch", "4",
           "--out", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for name in ("log.csv", "log.jsonl", "curve.png", "eval.json", "ego/policy.pt", "ego/meta.json"):
        assert (out / name).exists(), name
    meta = json.loads((out / "ego" / "meta.json").read_text())
    assert meta["scenario"] == "overtaking_v0" and meta["evaluation"]["final_episodes"] == 4
    assert 3000 <= meta["training"]["env_steps"] <= 4000  # whole collections of 4 envs x 16 decisions x 5 steps
    pol = NumpyPolicy.load(out / "ego")
    act = pol.act(np.zeros((3, len(meta["observation_names"]))))
    assert act.shape == (3, 2) and np.all(act[:, 0] >= -6.0) and np.all(act[:, 0] <= 3.0)
    header = (out / "log.csv").read_text().splitlines()[0].split(",")
    assert "eval/success_rate" in header


def test_pettingzoo_wrapper_path_trains_a_few_hundred_frames():
    """SAC through TorchRL's PettingZooWrapper over the PettingZoo env, end to end."""
    from tensordict.nn import TensorDictSequential
    from torchrl.collectors import Collector
    from torchrl.data import LazyTensorStorage, ReplayBuffer
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    import scenarios
    from agents.sac import Learner

    env = PettingZooWrapper(scenarios.make("overtaking_v0", info_layout="flat", action_repeat=5), use_mask=False)
    group = next(iter(env.group_map))
    n_obs = env.observation_spec[group, "observation"].shape[-1]
    spec = env.full_action_spec_unbatched[group, "action"]
    cfg = SACConfig(total_steps=1000, batch_size=32)
    low, high = spec.space.low.numpy().reshape(-1, 2)[0], spec.space.high.numpy().reshape(-1, 2)[0]
    learner = Learner.build(group, n_obs, low, high, cfg, spec)
    learner.loss.set_keys(done=(group, "done"), terminated=(group, "terminated"))
    collector = Collector(env, TensorDictSequential(learner.actor), frames_per_batch=100, total_frames=300,
                          auto_register_policy_transforms=False)
    buffer = ReplayBuffer(storage=LazyTensorStorage(1000), batch_size=32)
    frames = 0
    for batch in collector:
        buffer.extend(batch.reshape(-1))
        frames += batch.numel()
        stats = learner.update(buffer.sample())
        assert np.isfinite(stats["loss_qvalue"])
    collector.shutdown()
    assert frames >= 300


def test_evaluate_scripted_drivers_are_judged_by_the_monitor():
    from agents.evaluate import evaluate
    from scenarios.drivers import DRIVERS

    good = DRIVERS["overtaking_v0"]["ego"]["compliant"]
    bad = DRIVERS["overtaking_v0"]["ego"]["never_rejoins"]

    res_ok = evaluate("overtaking_v0", {}, {"ego": good}, {"action_repeat": 5}, episodes=8)
    res_bad = evaluate("overtaking_v0", {}, {"ego": bad}, {"action_repeat": 5}, episodes=8)
    assert res_ok.summary(("overtaking",))["success_rate"] == 1.0
    assert res_bad.summary(("overtaking",))["success_rate"] == 0.0
    # never rejoining: Eq. 3 pays 0.75 (D) but never 1, and the monitor never completes
    assert res_bad.summary(("overtaking",))["overtaking/paper_pays_rejected"] == 0


def test_chart_reward_parse_and_errors():
    from agents.torchrl_env import ChartReward

    assert ChartReward.parse("zipper_a@1,100") == ChartReward("zipper_a", 1.0, 100.0, 1.0, False)
    assert ChartReward.parse("zipper_script*2:delta") == ChartReward("zipper_script", 0.0, 30.0, 2.0, True)
    assert ChartReward.parse("zipper_a@2,300~0.5,1").hold == 0.5
    for bad in ("zipper_a:often", "zipper_a@x", "zipper_a@1,2,3", "@1", "zipper_a@1,0"):
        with pytest.raises(ValueError, match="chart reward"):
            ChartReward.parse(bad)


def test_chart_rewards_replace_the_core_terms_exactly():
    """Chart terms equal to the core's own (progress, no bonus) reproduce its reward; others add up."""
    from agents.torchrl_env import ChartReward, CoreEnv

    params = {"action_repeat": 5, "reward_mode": "progress"}
    same = {"a": [ChartReward("zipper_a"), ChartReward("zipper_rule"), ChartReward("zipper_safe_a")]}
    plain = CoreEnv("zipper_v1", 4, ["a", "c"], drivers={"b": "compliant"}, params=params, seed=3)
    mine = CoreEnv("zipper_v1", 4, ["a", "c"], drivers={"b": "compliant"}, params=params, seed=3, chart_rewards=same)
    torch.manual_seed(0)
    t1 = plain.rollout(30, break_when_any_done=False)
    torch.manual_seed(0)
    t2 = mine.rollout(30, break_when_any_done=False)
    torch.testing.assert_close(t2["next", "a", "reward"], t1["next", "a", "reward"], rtol=0, atol=1e-6)
    # the script chart instead: safety terms stay, chart terms are the script's progress value
    other = {"a": [ChartReward("zipper_script", weight=2.0)]}
    env = CoreEnv("zipper_v1", 2, ["a", "c"], drivers={"b": "compliant"}, params={**params, "reward_period": 1}, seed=3,
                  chart_rewards=other)
    env.reset()
    from tsc_core.evaluation.rewards import progress_table

    table = progress_table(env.core.compiled["zipper_script"])
    c = env.core.chart_index["zipper_script"]
    zero = {"a": {"action": torch.zeros(2, 2)}, "c": {"action": torch.zeros(2, 2)}}
    from tensordict import TensorDict

    out = env.step(TensorDict(zero, batch_size=[2]))
    safety = sum(env.core.terms["a"][k] for k in ("collision", "offroad", "blocked_area"))
    paid = env.core.steps % env.core.params.reward_period == 0
    expected = 2.0 * table.value[env.core.monitors.state[:, c]] * paid + safety
    np.testing.assert_allclose(out["next", "a", "reward"].numpy()[:, 0], expected, rtol=1e-6)
    with pytest.raises(ValueError, match="no chart"):
        CoreEnv("zipper_v1", 2, ["a"], drivers={"b": "compliant", "c": "compliant"}, params=params,
                chart_rewards={"a": [ChartReward("nope")]})


def test_from_vehicle_action_inverts_the_map():
    from agents.policy import from_vehicle_action

    low, high = np.array([-6.0, -0.5]), np.array([3.0, 0.5])
    u = np.random.default_rng(0).uniform(-1, 1, size=(50, 2))
    np.testing.assert_allclose(from_vehicle_action(to_vehicle_action(u, low, high), low, high), u, atol=1e-12)


def _guided_collection(frames: int, decisions: int = 0, **env_kw):
    """Collect ``frames`` from a 4-world zipper CoreEnv where a is guided by its compliant driver and
    a constant policy (0.9, 0.9) acts otherwise; also returns the guide's action in every state the
    policy saw (clipped to the normalised bounds), recorded by a spy on the env's step."""
    from tensordict.nn import TensorDictModule
    from torchrl.collectors import Collector

    from agents.policy import from_vehicle_action
    from agents.torchrl_env import CoreEnv
    from scenarios.drivers import DRIVERS

    env = CoreEnv("zipper_v1", 4, ["a", "c"], drivers={"b": "compliant"}, params={"action_repeat": 5}, seed=1,
                  guide={"a": "compliant"}, guide_decisions=10**9, guide_noise=(0.0, 0.0), **env_kw)
    env._guide_rng = np.random.default_rng(0)
    env._decisions = decisions

    class Constant(torch.nn.Module):
        def forward(self, oa, oc):
            return torch.full((oa.shape[0], 2), 0.9), torch.full((oc.shape[0], 2), 0.9)

    seen = []
    driver = DRIVERS["zipper_v1"]["a"]["compliant"]
    real_step = env._step

    def spy(td):  # the guide's action for a, computed from the state the policy saw
        seen.append(np.clip(from_vehicle_action(driver.act_batch(env.core, "a"), env.vehicle_low, env.vehicle_high), -1, 1))
        return real_step(td)

    env._step = spy
    pol = TensorDictModule(Constant(), in_keys=[("a", "observation"), ("c", "observation")],
                           out_keys=[("a", "action"), ("c", "action")])
    col = Collector(env, pol, frames_per_batch=frames, total_frames=frames, auto_register_policy_transforms=False)
    batch = next(iter(col))
    col.shutdown()
    return env, batch, np.stack(seen, axis=1)


def test_guided_worlds_store_the_guides_actions_and_the_share_decays():
    from agents.torchrl_env import CoreEnv

    env, batch, seen = _guided_collection(32)
    assert env._guided.all()  # share 1 at the start: every world guided
    np.testing.assert_allclose(batch["a", "action"].numpy(), seen, atol=1e-6)
    assert torch.all(batch["c", "action"] == 0.9)  # c has no guide: the policy's action
    env._decisions = 5 * 10**8
    assert env.guide_share() == 0.5
    with pytest.raises(ValueError, match="not a trained role"):
        CoreEnv("zipper_v1", 2, ["a", "c"], drivers={"b": "compliant"}, guide={"b": "compliant"})


def test_relabelled_worlds_carry_the_guides_action_in_every_state():
    """DAgger labels: (role, "expert") is the guide's noise-free action in the state of each stored
    transition, in the worlds the policy drives too; guided worlds apply that label plus noise."""
    from agents.torchrl_env import CoreEnv

    # half of the worlds guided at reset (the rest run the policy)
    env, batch, seen = _guided_collection(40, decisions=5 * 10**8, relabel=True)
    guided = batch["a", "guided"].reshape(4, -1)
    assert guided.any() and not guided.all()
    expert = batch["a", "expert"].numpy()
    np.testing.assert_allclose(expert, seen, atol=1e-6)  # labels in every world
    applied = batch["a", "action"].numpy()
    g = guided.numpy()  # per transition (a world redraws its guide when its episode restarts)
    np.testing.assert_allclose(applied[g], expert[g], atol=1e-6)
    assert np.all(applied[~g] == np.float32(0.9))
    assert ("c", "expert") not in batch.keys(include_nested=True)  # c has no guide
    with pytest.raises(ValueError, match="relabel needs a guide"):
        CoreEnv("zipper_v1", 2, ["a", "c"], drivers={"b": "compliant"}, relabel=True)


def _toy_cloning(extra=None, hidden=(32, 32), **cfg_kw):
    """A small SAC learner for role a (``hidden`` layers, ``cfg_kw`` for its SACConfig) and a batch
    whose actions (or labels) follow a known function of the observation; ``extra`` replaces batch
    entries by functions of that target. Returns the learner, the batch and the actor's mean error
    on the target."""
    from tensordict import TensorDict
    from torchrl.data import Bounded
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from agents.sac import Learner

    torch.manual_seed(0)
    cfg = SACConfig(hidden=hidden, **cfg_kw)
    spec = Bounded(-torch.ones(2), torch.ones(2), (2,), dtype=torch.float32)
    lr = Learner.build("a", 3, -np.ones(2), np.ones(2), cfg, spec)
    n = 64
    obs = torch.randn(n, 3)
    target = torch.stack([0.5 * torch.tanh(obs[:, 0]), -0.3 * torch.ones(n)], dim=1)
    batch = TensorDict({
        ("a", "observation"): obs, ("a", "action"): target,
        ("next", "a", "observation"): obs, ("next", "a", "reward"): torch.zeros(n, 1),
        ("next", "done"): torch.zeros(n, 1, dtype=torch.bool), ("next", "terminated"): torch.zeros(n, 1, dtype=torch.bool),
    }, batch_size=[n])
    for key, value in (extra or {}).items():
        batch[key] = value(target)

    def error():
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            return float((lr.actor(batch.select(("a", "observation")).clone())["a", "action"] - target).abs().mean())

    return lr, batch, error


def test_relabelled_cloning_term_pulls_every_transition_to_the_label():
    lr, batch, error = _toy_cloning({
        ("a", "expert"): lambda t: t,  # the label; the stored actions are noise
        ("a", "action"): lambda t: torch.rand(t.shape) * 2 - 1,
        ("a", "guided"): lambda t: torch.zeros(t.shape[0], 1, dtype=torch.bool),  # nobody guided: only labels teach
    })
    before = error()
    for _ in range(300):
        lr.update(batch, bc_weight=10.0)
    assert error() < 0.1 < before


@pytest.mark.parametrize("extra, message", [
    (["--chart-reward", "b=zipper_b"], "one of the trained roles"),
    (["--chart-reward", "a=nope"], "has no chart 'nope'"),
    (["--success-chart", "nope"], "has no chart 'nope'"),
    (["--guide", "a=reckless"], "no builtin driver 'reckless' for zipper_v1 role 'a'"),
    (["--guide", "b=compliant"], "--guide 'b=compliant': no role 'b' here (roles: a)"),
    (["--driver", "a=compliant"], "--driver 'a=compliant': no role 'a' here (roles: b, c)"),
    (["--driver", "b"], "--driver 'b': expected ROLE=SPEC"),
    (["--eval-driver", "b=mix:late+never@x"], "mix noise 'x'"),
    (["--eval-driver", "b=exec:python x.py"], "only be the controller under test"),
    (["--max-steer", "0.9"], "--max-steer must be in"),
    (["--relabel"], "--relabel needs --guide"),
    (["--relabel", "--guide", "a=compliant"], "--relabel needs --bc or --bc-weight"),
    (["--clone-only"], "--clone-only needs"),
])
def test_train_option_errors_exit_2(tmp_path, capsys, extra, message):
    # in this process (a subprocess per case cost 6 CPU-s of imports each); the command's own
    # exit path, as tests/test_train_collectors.py does
    from tscbench.cli import main

    args = ["train", "zipper_v1", "--role", "a", "--driver", "b=compliant", "--driver", "c=compliant",
            "--steps", "100", "--out", str(tmp_path / "run"), *extra]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err, err[-2000:]
    assert not (tmp_path / "run").exists()


def test_behaviour_cloning_update_moves_the_actor_to_the_stored_actions():
    lr, batch, error = _toy_cloning()
    before = error()
    for _ in range(300):
        lr.update(batch, clone=True)
    assert error() < 0.05 < before


def test_observation_scale_by_feature_name():
    from agents.torchrl_env import HEADING_SCALE, observation_scale

    names = ["margin[a.x < b.x]", "margin[a.y < lane.y_max]", "a.heading", "a.v"]
    np.testing.assert_array_equal(observation_scale(names), [20.0, 2.0, HEADING_SCALE, 10.0])
    assert observation_scale(names, heading_scale=1.0)[2] == 1.0


def test_reset_observation_scale_bounds_the_start_and_keeps_small_features():
    """--obs-scale reset: the zipper's distance to the works (about 300 m at the start, named like a
    lateral margin: 2 m) is raised to a power of two that brings every reset world within the bound;
    a feature already within it keeps its name's scale."""
    import scenarios
    from agents.torchrl_env import RESET_BOUND, observation_scale, reset_observation_scales

    sc = scenarios.get("zipper_v1")
    core = scenarios.ScenarioCore(sc, 32, sc.params_cls.from_kwargs(), external=("a", "b", "c"))
    names = core.observation_names("c")
    base = observation_scale(names)
    scale = reset_observation_scales(core, ["c"], seed=3)["c"]
    obs = np.abs(np.asarray(core.reset(seed=3)["c"], dtype=np.float64))
    assert (obs / scale).max() <= RESET_BOUND
    works = names.index("margin[overlaps(c, works)]")
    assert base[works] == 2.0 and scale[works] > 2.0 and np.log2(scale[works]).is_integer()
    small = (obs / base).max(axis=0) <= RESET_BOUND
    assert small.sum() > 20 and np.array_equal(scale[small], base[small])
    ot = scenarios.get("overtaking_v0")  # reset observations within the bound: the names' scales exactly
    core = scenarios.ScenarioCore(ot, 32, ot.params_cls(), external=ot.roles)
    np.testing.assert_array_equal(reset_observation_scales(core, ["ego"])["ego"],
                                  observation_scale(core.observation_names("ego")))


def test_entropy_floor_holds_alpha_and_only_where_asked():
    """--alpha-min: with a wide initial policy the learned coefficient falls (entropy above the
    target); with the floor it stops at it, without it goes below."""
    noise = {("a", "action"): lambda t: torch.rand(t.shape) * 2 - 1}  # the stored actions: uniform noise
    free, batch, _ = _toy_cloning(noise, hidden=(16, 16))
    floored, _, _ = _toy_cloning(noise, hidden=(16, 16), alpha_min=0.15)
    for lr in (free, floored):
        lr.optim.param_groups[1]["lr"] = 0.05  # fast alpha (and critics) so that 60 updates move it far
        for _ in range(60):
            out = lr.update(batch)
    assert float(free.loss._alpha) < 0.15
    assert out["alpha"] == pytest.approx(0.15, rel=1e-5) and float(floored.loss._alpha) >= 0.15 * (1 - 1e-6)
    with pytest.raises(ValueError, match="alpha_min"):
        SACConfig(alpha_min=0.5)
    with pytest.raises(ValueError, match="keep_best_by"):
        SACConfig(keep_best_by="return")


def test_final_success_counts_only_charts_that_hold_on_the_whole_trace():
    from agents.evaluate import EvalResult

    z = np.zeros(3, dtype=bool)
    res = EvalResult(3, {"c": np.array([True, True, False])}, {"c": np.array(["satisfied", "violated", "violated"])},
                     z, z, z, np.full(3, 20.0))
    assert res.success(("c",)).tolist() == [True, True, False]
    assert res.success(("c",), final=True).tolist() == [True, False, False]
    s = res.summary(("c",))
    assert s["success_rate"] == pytest.approx(2 / 3) and s["final_success_rate"] == pytest.approx(1 / 3)
