"""Conformance suite over every registered scenario (PettingZoo, TorchRL, Gymnasium, batching)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import scenarios
from scenarios.base import ParamsError
from scenarios.drivers import DRIVERS
from scenarios.follower import FEATURES
from tsc_core import OnlineMonitor
from tsc_core.semantics.compiled import pack_letters, unpack_letters

IDS = scenarios.ids()  # every registered scenario (installed plugins included)


def policy(rng: np.random.Generator, env) -> dict:
    return {a: env.action_space(a).sample() * 0.3 for a in env.agents}


def rollout(env, seed: int, steps: int = 150) -> list:
    rng = np.random.default_rng(seed)
    for a in env.possible_agents:
        env.action_space(a).seed(seed)
    out = [env.reset(seed=seed)]
    for _ in range(steps):
        if not env.agents:
            break
        out.append(env.step(policy(rng, env)))
    return out


def assert_same(x, y) -> None:
    if isinstance(x, dict):
        assert x.keys() == y.keys()
        for k in x:
            assert_same(x[k], y[k])
    elif isinstance(x, (list, tuple)):
        assert len(x) == len(y)
        for a, b in zip(x, y):
            assert_same(a, b)
    else:
        assert np.array_equal(np.asarray(x), np.asarray(y)), (x, y)


@pytest.mark.parametrize("sid", IDS)
def test_parallel_api(sid):
    from pettingzoo.test import parallel_api_test

    parallel_api_test(scenarios.make(sid), num_cycles=200)


@pytest.mark.parametrize("sid", IDS)
def test_multi_step_determinism(sid):
    a, b = rollout(scenarios.make(sid), 7), rollout(scenarios.make(sid), 7)
    assert len(a) > 50
    assert_same(a, b)
    c = rollout(scenarios.make(sid), 8)
    agent = scenarios.make(sid).possible_agents[0]
    assert not np.array_equal(a[0][0][agent], c[0][0][agent])  # the seed matters


def controller_roles(cls) -> tuple[str, str | None]:
    """A role to hand to a per-episode Controller (a scripted one if there is one, else the last
    agent), and an agent role to give an in-core scripted driver while another agent remains."""
    scripted = [r for r in cls.roles if r not in cls.agent_roles and "compliant" in cls.drivers.get(r, {})]
    role = scripted[-1] if scripted else cls.agent_roles[-1]
    rest = [r for r in cls.agent_roles if r != role]
    in_core = rest[0] if len(rest) >= 2 and "compliant" in cls.drivers.get(rest[0], {}) else None
    return role, in_core


@pytest.mark.parametrize("sid", IDS)
def test_determinism_with_controllers(sid):
    role, in_core = controller_roles(scenarios.get(sid))
    ctrl = {role: DRIVERS[sid][role]["compliant"].as_controller()}
    if in_core is not None:
        ctrl[in_core] = "compliant"  # in-core scripted driver
    a = rollout(scenarios.make(sid, controllers=ctrl), 3)
    b = rollout(scenarios.make(sid, controllers=ctrl), 3)
    assert_same(a, b)
    env = scenarios.make(sid, controllers=ctrl)
    assert role not in env.possible_agents


@pytest.mark.parametrize("sid", IDS)
def test_info_keys_fixed_and_numeric(sid):
    env = scenarios.make(sid)
    _, infos = env.reset(seed=0)
    keys = {a: list(infos[a]["tsc"]) for a in env.agents}
    for _ in range(30):
        _, rew, _, _, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
        for a in infos:
            assert list(infos[a]["tsc"]) == keys[a]
            assert all(isinstance(v, (int, float)) for v in infos[a]["tsc"].values())
            terms = [v for k, v in infos[a]["tsc"].items() if k.startswith("reward/")]
            assert np.isclose(sum(terms), rew[a])
        if not env.agents:
            break


@pytest.mark.parametrize("sid", IDS)
def test_torchrl_check_env_specs(sid):
    pytest.importorskip("torchrl")
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = PettingZooWrapper(scenarios.make(sid, info_layout="flat"), use_mask=False)
        check_env_specs(env, seed=0)


@pytest.mark.parametrize("sid", IDS)
def test_batched_equals_separate_runs(sid):
    B, steps = 4, 120
    cls = scenarios.get(sid)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, size=(steps, B, len(cls.agent_roles), 2)) * np.array([2.0, 0.05])
    big = scenarios.make_batched(sid, B)
    big.reset(seed=[11, 12, 13, 14])
    rec = []
    for k in range(steps):
        r = big.step(acts[k])
        rec.append((dict(r.obs), dict(r.reward), r.terminated.copy(), big.monitors.state.copy(), big._buf.copy()))
        rec[-1] = tuple(({a: v.copy() for a, v in x.items()} if isinstance(x, dict) else x) for x in rec[-1])
    for w in range(B):
        one = scenarios.make_batched(sid, 1)
        one.reset(seed=11 + w)
        for k in range(steps):
            r = one.step(acts[k, w : w + 1])
            obs, rew, term, mon, buf = rec[k]
            for a in r.obs:
                assert np.array_equal(r.obs[a][0], obs[a][w])
                assert np.array_equal(r.reward[a][0], rew[a][w])
            assert r.terminated[0] == term[w]
            assert np.array_equal(one.monitors.state[0], mon[w])
            assert np.array_equal(one._buf[0], buf[w])


@pytest.mark.parametrize("sid", IDS)
def test_fast_letters_match_reference_and_monitors(sid):
    cls = scenarios.get(sid)
    B = 32
    core = scenarios.make_batched(sid, B)
    core.reset(seed=5)
    rng = np.random.default_rng(1)
    mons = {n: OnlineMonitor(core.compiled[n], B) for n in core.chart_names}
    for n in mons:
        mons[n].step(core.signals)
    for step in range(100):
        core._buf[:, 1] += rng.normal(0, 0.3, size=core._buf[:, 1].shape)  # wander across boundaries
        core.step(rng.uniform(-1, 1, size=(B, len(cls.agent_roles), 2)) * np.array([3.0, 0.1]))
        for c, n in enumerate(core.chart_names):
            assert np.array_equal(core.compiled[n].letters(core.signals), core.letters[:, c])
            if step % 10 == 0:  # the views' values back from the letter (agents.evaluate reads them so)
                values, _ = core.compiled[n].view_values(core.signals)
                back = unpack_letters(core.letters[:, c], len(values))
                assert all(np.array_equal(np.broadcast_to(v, (B,)), u) for v, u in zip(values, back))
            mons[n].step_letters(core.letters[:, c])
            assert np.array_equal(mons[n].state, core.monitors.state[:, c])
            assert np.array_equal(mons[n].status, core.monitors.status[:, c])


@pytest.mark.parametrize("n", [1, 7, 8, 9, 16, 17, 33, 63])
def test_unpack_letters_inverts_pack_letters(n):
    values = list(np.random.default_rng(n).random((n, 50)) < 0.5)
    back = unpack_letters(pack_letters(values).astype(np.int64), n)
    assert len(back) == n and all(np.array_equal(v, u) and u.dtype == bool for v, u in zip(values, back))


@pytest.mark.parametrize("sid", IDS)
def test_collision_and_offroad_match_sim(sid):
    from scenarios.sim import offroad, pairwise_collisions

    core = scenarios.make_batched(sid, 256)
    core.reset(seed=0)
    rng = np.random.default_rng(2)
    core._buf[:, 0] = rng.uniform(0, 12, size=core._buf[:, 0].shape)
    core._buf[:, 1] = rng.uniform(-5, 5, size=core._buf[:, 1].shape)
    core._buf[:, 2] = rng.uniform(-1, 1, size=core._buf[:, 2].shape)
    core._sample(None)
    assert core.collision.any() and not core.collision.all()
    assert np.array_equal(core.collision, pairwise_collisions(core.state))
    assert np.array_equal(core.offroad, offroad(core.state, *cls_road(sid)))


def cls_road(sid):
    return scenarios.get(sid).road


@pytest.mark.parametrize("sid", IDS)
def test_observation_names_match_dims(sid):
    env = scenarios.make(sid)
    obs, _ = env.reset(seed=0)
    for a in env.agents:
        names = env.observation_names(a)
        assert len(names) == env.observation_space(a).shape[0] == obs[a].shape[0]
        assert len(set(names)) == len(names)
        extra = len(FEATURES) if a in scenarios.get(sid).followers else 0  # follower features come last
        assert names[len(names) - extra - 2 : len(names) - extra] == (f"{a}.heading", f"{a}.v")
        assert obs[a].dtype == np.float32 and env.observation_space(a).contains(obs[a])


def test_overtaking_observation_is_the_papers():
    core = scenarios.make_batched("overtaking_v0", 1)
    names = core.observation_names("ego")
    assert names == (
        "margin[(other.x - ego.x) > 50]",
        "margin[right_lane.y_min < ego.y]",
        "margin[ego.y < right_lane.y_max]",
        "margin[(other.x - ego.x) > 0]",
        "margin[ego.y < left_lane.y_max]",
        "margin[(other.x - ego.x) < -50]",
        "ego.heading",
        "ego.v",
    )
    q = scenarios.make_batched("overtaking_v0", 1, obs_dedupe="quantities")
    assert q.observation_names("ego") == (
        "margin[(other.x - ego.x) > 50]",
        "margin[right_lane.y_min < ego.y]",
        "ego.heading",
        "ego.v",
    )
    core.reset(seed=0)
    x, y = core.x[0].copy(), core.y[0].copy()
    o = core.obs["ego"][0]
    np.testing.assert_allclose(o[:6], [x[1] - x[0] - 50, y[0] + 4, -y[0], x[1] - x[0], 4 - y[0], x[0] - x[1] - 50],
                               rtol=1e-6)


@pytest.mark.parametrize(
    "pos, expected",
    [
        ((0.0, -2.0), 0.25),  # A (and B): 100 m behind on the right lane -> 0.25 (footnote 5)
        ((80.0, -2.0), 0.25),  # B only
        ((90.0, 2.0), 0.5),  # C, still behind
        ((110.0, 2.0), 0.75),  # D (left lane, ahead)
        ((130.0, -2.0), 0.75),  # D, ahead < 50 m on the right lane
        ((160.0, -2.0), 1.0),  # E
        ((90.0, 5.0), -1.0),  # off the road: no node
    ],
)
def test_paper_reward_eq3(pos, expected):
    core = scenarios.make_batched("overtaking_v0", 1, reward_period=1)
    core.reset(seed=0)
    core._buf[0, 0, 0], core._buf[0, 1, 0], core._buf[0, 3, 0] = pos[0], pos[1], 0.0
    core._buf[0, 2, 0] = 0.0
    r = core.step(np.zeros((1, 1, 2)))
    assert r.terms["ego"]["overtaking"][0] == expected


def test_reward_period_and_safety_terms():
    core = scenarios.make_batched("overtaking_v0", 1)  # reward_period = 5
    core.reset(seed=0)
    paid = [core.step(np.zeros((1, 1, 2))).terms["ego"]["overtaking"][0] != 0 for _ in range(10)]
    assert paid == [False, False, False, False, True] * 2
    core._buf[0, 0, 0], core._buf[0, 1, 0] = 99.0, -2.0  # onto Other
    r = core.step(np.zeros((1, 1, 2)))
    assert r.terms["ego"]["collision"][0] == -1.0 and r.terminated[0]


@pytest.mark.parametrize(
    "sid, kwargs, match",
    [
        ("overtaking_v0", {"other_speed": -1.0}, "other_speed"),
        ("overtaking_v0", {"other_sped": 1.0}, "unknown parameter"),
        ("overtaking_v0", {"reward_mode": "fancy"}, "reward_mode"),
        ("zipper_v1", {"dt": 0.0}, "dt"),
        ("zipper_v1", {"action_repeat": 1.5}, "action_repeat"),
        ("zipper_v1", {"end_when_decided": 1}, "end_when_decided"),
    ],
)
def test_params_validation(sid, kwargs, match):
    with pytest.raises(ParamsError, match=match):
        scenarios.make(sid, **kwargs)


def test_unknown_scenario_lists_known():
    with pytest.raises(KeyError, match="overtaking_v0"):
        scenarios.make("zipper_v9")


def test_episode_length_and_action_repeat():
    core = scenarios.make_batched("overtaking_v0", 1, action_repeat=5, other_speed=10.0)
    assert core.max_steps == 400 and np.isclose(core.dt, 0.1)
    assert scenarios.make_batched("zipper_v1", 1).max_steps == 2000


@pytest.mark.parametrize("sid", IDS)
def test_gymnasium_view_passes_check_env(sid):
    from gymnasium.utils.env_checker import check_env

    from scenarios.gym_env import TscGymEnv

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(TscGymEnv(sid), skip_render_check=True)


@pytest.mark.parametrize("sid", IDS)
def test_masked_reset_equals_full_sample(sid):
    """A masked reset evaluates only the reset worlds; the result equals a full evaluation."""
    from scenarios.sample import Scratch

    cls = scenarios.get(sid)
    B = 16
    core = scenarios.make_batched(sid, B)
    core.reset(seed=3)
    rng = np.random.default_rng(4)
    for _ in range(30):
        r = core.step(rng.uniform(-1, 1, size=(B, len(cls.agent_roles), 2)) * np.array([2.0, 0.05]))
    kept = {a: v.copy() for a, v in r.obs.items()}
    mask = np.zeros(B, dtype=bool)
    mask[[1, 5, 6, 15]] = True
    obs = core.reset(mask=mask)
    for a in kept:  # the arrays returned by step are not overwritten by the reset
        assert np.array_equal(r.obs[a], kept[a])
        assert np.array_equal(obs[a][~mask], kept[a][~mask])
    S = Scratch(B, len(cls.roles), core.margins.shape[1], core._obs_arr.shape[1], core._n_extra)
    vv, letters, full_obs = core._compute(core._buf, S)
    assert np.array_equal(letters, core.letters) and np.array_equal(vv, core.view_values)
    assert np.array_equal(full_obs, core._obs_arr)
    assert np.array_equal(S.F, core._S.F) and np.array_equal(S.M, core._S.M)
    assert np.array_equal(S.oob, core.out_of_bounds)
    assert (core.monitors.samples[mask] == 1).all() and (core.monitors.samples[~mask] == 31).all()


@pytest.mark.parametrize("sid", IDS)
def test_declaration_is_consistent(sid):
    cls = scenarios.get(sid)
    scenarios.registry.check_declaration(cls)
    files = cls.chart_files()
    assert set(cls.rule_charts) <= set(files)
    assert all(set(c) <= set(files) for c in cls.reward_charts.values())
    assert "compliant" in cls.drivers[cls.role_under_test] and len(cls.drivers[cls.role_under_test]) >= 2


@pytest.mark.parametrize("sid", IDS)
def test_rule_charts_tell_the_declared_drivers_apart(sid):
    """Every role but the one under test drives its compliant driver; the role under test's
    ``compliant`` driver completes every rule chart in every world, and each of its other drivers
    (the declared violators) fails some rule chart in some world (style rule 7)."""
    from agents.evaluate import evaluate

    cls = scenarios.get(sid)
    rut = cls.role_under_test
    traffic = {r: cls.drivers[r]["compliant"] for r in cls.roles if r != rut}
    for name, driver in cls.drivers[rut].items():
        res = evaluate(sid, {}, drivers={**traffic, rut: driver}, episodes=24, seed=77)
        kept = np.logical_and.reduce([res.completed[c] for c in cls.rule_charts])
        if name == "compliant":
            assert kept.all() and not (res.collision | res.offroad | res.blocked).any(), name
        else:
            assert not kept.all(), f"{sid}: the rule charts do not catch {rut}/{name}"
