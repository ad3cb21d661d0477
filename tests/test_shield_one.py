"""The single-world (``B = 1``) paths of the deployed traffic against their batched twins, bit for bit:
the leader search and the RSS response on floats (``scenarios.follower.lane_leader_one``,
``rss_brake_one``, ``scenarios.safety.rss_safe_distance_one``), the shield's ``act_one``
(``agents.shield.ShieldedDriver``) and the numpy policy's ``act_one`` (``agents.policy``), on
generated states, and on seeded bench episodes with the shipped checkpoints, where the shield's
fallback counter must stay 0."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.policy import CheckpointMeta, NumpyPolicy
from agents.policy_drivers import PolicyDriver
from agents.shield import ShieldedDriver
from scenarios.follower import lane_leader_one, lane_leaders, rss_brake, rss_brake_one
from scenarios.safety import rss_safe_distance, rss_safe_distance_one
from tsc_core.evaluation.geometry import footprint_corners

LANES = ((-4.0, 0.0), (0.0, 4.0))
coord = st.floats(-400.0, 400.0, allow_nan=False, width=64)
lat = st.one_of(st.floats(-6.0, 6.0), st.sampled_from([-2.0, 0.0, 2.0, -0.0, 1.9, 2.1]))
speed = st.one_of(st.floats(0.0, 40.0), st.sampled_from([0.0, 5.0, 15.0]))
heading = st.one_of(st.floats(-0.6, 0.6), st.just(0.0))
size = st.one_of(st.floats(0.0, 6.0), st.sampled_from([4.5, 1.8, 0.0]))


@st.composite
def worlds(draw, n_min: int = 2, n_max: int = 5):
    n = draw(st.integers(n_min, n_max))
    cols = {k: [draw(s) for _ in range(n)] for k, s in
            (("x", coord), ("y", lat), ("heading", heading), ("v", speed), ("length", size), ("width", size))}
    if draw(st.booleans()):  # close together, so that leaders and RSS distances matter
        x0 = cols["x"][0]
        cols["x"] = [x0 + draw(st.floats(-15.0, 30.0)) for _ in range(n)]
    return SimpleNamespace(**{k: np.array([v]) for k, v in cols.items()}, role_index={f"r{i}": i for i in range(n)},
                           n=n)


@settings(max_examples=300, deadline=None)
@given(worlds(), st.data())
def test_lane_leader_one_equals_lane_leaders(w, data):
    i = data.draw(st.integers(0, w.n - 1))
    wb = data.draw(st.sampled_from([2.8, 0.0, 3.3]))
    c = footprint_corners(w.x, w.y, w.heading, w.length, w.width, wb)
    gap, j, _, _ = lane_leaders(c[..., 0], c[..., 1], w.y, [i], LANES)
    cos, sin = np.cos(w.heading).tolist()[0], np.sin(w.heading).tolist()[0]
    g1, j1 = lane_leader_one(w.x[0].tolist(), w.y[0].tolist(), cos, sin, w.length[0].tolist(), w.width[0].tolist(),
                             i, LANES, wb)
    assert (g1, j1) == (float(gap[0, 0]), int(j[0, 0]))


finite_gap = st.one_of(st.floats(-5.0, 120.0), st.just(math.inf), st.sampled_from([0.0, 0.375, 2.0]))


@settings(max_examples=500, deadline=None)
@given(finite_gap, speed, speed, st.floats(-8.0, 5.0), st.sampled_from([0.0, 2.0]))
def test_rss_brake_one_equals_rss_brake(gap, v, vl, accel, standstill):
    assert rss_safe_distance_one(v, vl) == float(rss_safe_distance(np.array([v]), np.array([vl]))[0])
    out, hit = rss_brake(np.array([gap]), np.array([v]), np.array([vl]), np.array([accel]), standstill_gap=standstill)
    assert rss_brake_one(gap, v, vl, accel, standstill_gap=standstill) == (float(out[0]), bool(hit[0]))


class _Fixed:
    """A driver with a fixed action (and no single-world path of its own)."""

    def __init__(self, act):
        self.act = np.asarray(act, dtype=np.float64)

    def act_batch(self, core, role):
        return self.act[None].copy()


@settings(max_examples=300, deadline=None)
@given(worlds(), st.data())
def test_shield_act_one_equals_act_batch(w, data):
    i = data.draw(st.integers(0, w.n - 1))
    accel = data.draw(st.one_of(st.floats(-8.0, 4.0), st.sampled_from([math.nan, math.inf, -4.0, 0.0])))
    steer = data.draw(st.floats(-0.5, 0.5))
    gap = data.draw(st.sampled_from([0.0, 1.5]))
    batched = ShieldedDriver(_Fixed([accel, steer]), standstill_gap=gap)
    one = ShieldedDriver(_Fixed([accel, steer]), standstill_gap=gap)
    role = f"r{i}"
    ref = batched.act_batch(w, role)[0].tolist()
    state = [w.x[0].tolist(), w.y[0].tolist(), w.heading[0].tolist(), w.v[0].tolist()]
    got = list(one.act_one(w, role, state))
    assert np.array(got).tobytes() == np.array(ref).tobytes()  # bit for bit (nan included)
    assert (one.interventions, one.decisions) == (batched.interventions, batched.decisions)
    assert one.fallbacks == (0 if math.isfinite(accel) else 1)


def _random_policy(rng, n_obs: int, hidden=(32, 32)) -> NumpyPolicy:
    sizes = [n_obs, *hidden, 4]
    weights = {}
    for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        weights[f"net.{2 * k}.weight"] = rng.normal(0, 1.0 / math.sqrt(a), (b, a))
        weights[f"net.{2 * k}.bias"] = rng.normal(0, 0.1, b)
    meta = CheckpointMeta(scenario="s", role="r", observation_names=[f"o{i}" for i in range(n_obs)],
                          action_low=[-6.0, -0.5], action_high=[3.0, 0.5], hidden=list(hidden),
                          obs_scale=list(rng.uniform(0.5, 50.0, n_obs)))
    return NumpyPolicy(meta, weights)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 40))
def test_policy_act_one_equals_act(seed, n_obs):
    rng = np.random.default_rng(seed)
    pol = _random_policy(rng, n_obs)
    for scale in (1.0, 100.0, 1e4):
        obs = (rng.normal(0, scale, (1, n_obs))).astype(np.float32)
        ref = pol.act(obs)[0].tolist()
        assert list(pol.act_one(obs)) == ref
        world = SimpleNamespace(obs={"r": obs})
        assert list(PolicyDriver(pol).act_one(world, "r", [])) == PolicyDriver(pol).act_batch(world, "r")[0].tolist()
    assert pol.act_one(np.zeros((2, n_obs), dtype=np.float32)) is None  # a batch: not the single-world path


@pytest.mark.parametrize("controller", ["builtin:compliant", "builtin:late"])
def test_seeded_bench_episodes_single_world_equal_batched_and_no_fallback(controller):
    """The shipped checkpoint traffic with its shield: the single-world drivers' episodes equal the
    batched drivers' bit for bit, and the shield never falls back to numpy."""
    from bench.config import BenchConfig
    from bench.run import EpisodeRunner

    cfg = BenchConfig(scenario="zipper_v1", controller=controller, episodes=2, params={"episode_time": 16.0})
    fast, slow = EpisodeRunner(cfg), EpisodeRunner(cfg)
    slow.core._driver_one = [(r, i, d, None) for r, i, d, _ in slow.core._driver_one]  # the batched drivers
    try:
        assert all(isinstance(d, ShieldedDriver) and one is not None for _, _, d, one in fast.core._driver_one)
        for k in range(2):
            a, b = fast.run(k), slow.run(k)
            assert np.array_equal(a.t, b.t)
            for r in a.states:
                for attr in a.states[r]:
                    assert a.states[r][attr].tobytes() == b.states[r][attr].tobytes()
            assert {c: r.verdict for c, r in a.charts.items()} == {c: r.verdict for c, r in b.charts.items()}
        drivers = [d for _, _, d, _ in fast.core._driver_one]
        assert sum(d.decisions for d in drivers) > 0
        assert [d.fallbacks for d in drivers] == [0, 0]
        assert [d.interventions for d in drivers] == [d.interventions for _, _, d, _ in slow.core._driver_one]
    finally:
        fast.close()
        slow.close()
