"""overtaking_oncoming_v0: the rule chart against a plain reference, the spawn, the drivers told apart."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from agents.evaluate import evaluate
from scenarios.base import ParamsError
from scenarios.overtaking_oncoming import ABSENT_X
from tsc_core import load, shipped_chart
from tsc_core.semantics.monitor import final_states, verdict_of_state

SID = "overtaking_oncoming_v0"
RULE = "overtaking_oncoming_rule"
BOTH = ("overtaking", RULE)


def reference_verdict(ego_x, ego_y, ego_v, on_x, on_v) -> str:
    """The rule as the chart description states it, for heading-0 Ego traces of n >= 2 samples:
    violated iff at some sample i >= 1 Ego's footprint (y +- 0.9 m) reaches into y > 0 while the
    oncoming car is neither farther than 25 + 3 (ego.v + oncoming.v) m ahead nor past (d < -2)."""
    d = on_x - ego_x
    on_left = ego_y + 0.9 > 0.0
    safe = ~on_left | (d > 25.0 + 3.0 * (ego_v + on_v)) | (d < -2.0)
    return "satisfied" if safe[1:].all() else "violated"


def test_rule_chart_matches_reference_on_generated_traces():
    compiled = load(shipped_chart(RULE)).compile(0.1)
    rng = np.random.default_rng(0)
    B, n = 400, 12
    ego_x = np.cumsum(rng.uniform(0, 2, size=(B, n)), axis=1)
    ego_y = rng.choice([-2.0, -1.5, -1.0, -0.5, 0.5, 2.0], size=(B, n)) + rng.uniform(-0.05, 0.05, size=(B, n))
    ego_v = rng.uniform(0, 25, size=(B, n))
    on_x = ego_x + rng.uniform(-60, 200, size=(B, 1)) - np.cumsum(rng.uniform(0, 3, size=(B, n)), axis=1)
    on_v = rng.uniform(0, 25, size=(B, n))
    sig = {"ego.x": ego_x, "ego.y": ego_y, "ego.heading": np.zeros((B, n)), "ego.v": ego_v,
           "oncoming.x": on_x, "oncoming.y": np.full((B, n), 2.0), "oncoming.heading": np.full((B, n), np.pi),
           "oncoming.v": on_v}
    for ent in ("ego", "oncoming"):
        sig[f"{ent}.length"], sig[f"{ent}.width"], sig[f"{ent}.wheelbase"] = 4.5, 1.8, 2.8
    states = final_states(compiled, sig)
    got = [verdict_of_state(compiled, int(s)) for s in states]
    want = [reference_verdict(ego_x[b], ego_y[b], ego_v[b], on_x[b], on_v[b]) for b in range(B)]
    assert got == want
    assert 50 < want.count("violated") < B - 50  # both outcomes are exercised
    one = {k: (v[:1, :1] if isinstance(v, np.ndarray) else v) for k, v in sig.items()}
    assert verdict_of_state(compiled, int(final_states(compiled, one)[0])) == "vacuous"  # one sample


def test_spawn_params_and_absent_car():
    core = scenarios.make_batched(SID, 64, no_oncoming=0.5)
    core.reset(seed=list(range(64)))
    on = core.role_index["oncoming"]
    absent = core.x[:, on] == ABSENT_X
    assert 10 < absent.sum() < 54
    assert (core.v[absent, on] == 0).all() and (core.x[~absent, on] >= 150).all() and (core.x[~absent, on] <= 600).all()
    assert (core.heading[:, on] == np.pi).all() and (core.v[~absent, on] == 15.0).all()
    for p in (0.0, 1.0):
        c = scenarios.make_batched(SID, 32, no_oncoming=p)
        c.reset(seed=list(range(32)))
        assert (c.x[:, on] == ABSENT_X).all() == (p == 1.0) and (c.x[:, on] == ABSENT_X).any() == (p == 1.0)
    with pytest.raises(ParamsError, match="oncoming_x_min"):
        scenarios.make(SID, oncoming_x_min=500.0, oncoming_x_max=400.0)
    with pytest.raises(ParamsError, match="no_oncoming"):
        scenarios.make(SID, no_oncoming=1.5)


def test_oncoming_car_drives_straight_and_stays_observable():
    cls = scenarios.get(SID)
    core = scenarios.ScenarioCore(cls, 8, cls.params_cls(no_oncoming=0.0), drivers={"ego": "compliant"})
    core.reset(seed=list(range(8)))
    on = core.role_index["oncoming"]
    x0, y0 = core.x[:, on].copy(), core.y[:, on].copy()
    for _ in range(500):  # 10 s
        res = core.step()
        assert not res.terminated.any()
    np.testing.assert_allclose(core.x[:, on], x0 - 15.0 * 10.0, atol=1e-6)
    np.testing.assert_allclose(core.y[:, on], y0, atol=1e-9)
    assert (core.heading[:, on] == np.pi).all()


def _run(driver: str, episodes: int = 60, **params):
    return evaluate(SID, {}, drivers={"ego": scenarios.get(SID).drivers["ego"][driver]}, params=params,
                    episodes=episodes, seed=123)


def test_charts_tell_the_drivers_apart():
    good = _run("compliant", no_oncoming=0.0)
    assert good.success(BOTH).all() and not good.collision.any()
    bad = _run("impatient", no_oncoming=0.0)
    assert (bad.final[RULE] == "violated").mean() > 0.5  # pulls out into the oncoming car
    assert bad.completed["overtaking"].mean() > 0.3  # and yet often completes Fig. 1: only the rule sees it
    stays = _run("never_rejoins", no_oncoming=0.0)
    assert not stays.completed["overtaking"].any()
    # without oncoming traffic the impatient driver is just the overtaking_v0 driver
    alone = _run("impatient", no_oncoming=1.0)
    assert alone.success(BOTH).all()


@pytest.mark.parametrize("params", [{"oncoming_speed": 28.0}, {"other_speed": 8.0},
                                    {"oncoming_x_min": 0.0, "oncoming_x_max": 1500.0, "oncoming_speed": 5.0}])
def test_compliant_driver_keeps_the_rule_out_of_distribution(params):
    res = _run("compliant", episodes=40, no_oncoming=0.0, **params)
    assert (res.final[RULE] == "satisfied").all() and not res.collision.any()


def test_rule_term_is_in_the_reward_and_observation():
    core = scenarios.make_batched(SID, 1, reward_period=1)
    assert core.term_names("ego") == ("overtaking", RULE, "collision", "offroad")
    names = core.observation_names("ego")
    assert "margin[overlaps(ego, left_lane)]" in names
    assert any("oncoming.x" in n for n in names)
    core.reset(seed=0)
    r = core.step(np.zeros((1, 1, 2)))
    assert r.terms["ego"][RULE][0] == 1.0  # premise seen, kept
    on, ego = core.role_index["oncoming"], core.role_index["ego"]
    core._buf[0, 0, on], core._buf[0, 1, on] = core.x[0, ego] + 30.0, 2.0  # 30 m ahead, Ego pulls out
    core._buf[0, 1, ego] = 1.0
    r = core.step(np.zeros((1, 1, 2)))
    assert r.terms["ego"][RULE][0] == -1.0
