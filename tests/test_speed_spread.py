"""``other_speed_spread`` / ``oncoming_speed_spread``: per-world speeds for training (stop 32).

Default 0 keeps every episode as before (the declared space is unchanged, so the existing pins
of seeded episodes hold); with a spread each world spawns Other (and the oncoming car) at its own
speed in the declared range, and the scripted lane keeper keeps that speed, on the batched and the
single-world path alike.
"""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from scenarios.declaration import ParamsError


def _core(sid: str, n: int, **params):
    cls = scenarios.get(sid)
    return scenarios.ScenarioCore(cls, n, cls.params_cls.from_kwargs(**params))


@pytest.mark.parametrize("sid", ["overtaking_v0", "overtaking_oncoming_v0"])
def test_default_space_unchanged(sid):
    cls = scenarios.get(sid)
    base = cls.space(cls.params_cls.from_kwargs())
    zero = cls.space(cls.params_cls.from_kwargs(other_speed_spread=0.0))
    assert base == zero
    assert [p.dist for p in base.params if p.name == "other.v"] == ["fixed"]


@pytest.mark.parametrize("sid", ["overtaking_v0", "overtaking_oncoming_v0"])
def test_spread_draws_per_world_and_other_keeps_its_speed(sid):
    core = _core(sid, 16, other_speed=2.0, other_speed_spread=6.0)
    core.reset(seed=11)
    o = core.role_index["other"]
    v0 = core.v[:, o].copy()
    assert np.all((v0 >= 2.0) & (v0 <= 8.0)) and np.ptp(v0) > 1.0
    for _ in range(20):
        core.step(np.zeros((16, 1, 2)))
    alive = ~(core.terminated | core.truncated)
    assert alive.any()
    np.testing.assert_allclose(core.v[alive, o], v0[alive], atol=1e-9)


def test_single_world_lane_keeper_matches_batched():
    from scenarios.overtaking.drivers import LaneKeeper

    core = _core("overtaking_v0", 1, other_speed_spread=5.0)
    core.reset(seed=4)
    lk = LaneKeeper()
    state = [core.x[0].tolist(), core.y[0].tolist(), core.heading[0].tolist(), core.v[0].tolist()]
    one = lk.act_one(core, "other", state)
    batch = lk.act_batch(core, "other")[0]
    assert one is not None
    assert one[0] == batch[0] == 0.0 and one[1] == pytest.approx(batch[1], abs=1e-12)


def test_oncoming_speed_spread():
    core = _core("overtaking_oncoming_v0", 32, oncoming_speed=10.0, oncoming_speed_spread=15.0)
    core.reset(seed=2)
    present = np.array([pt["oncoming.present"] == 1 for pt in core.points])
    v = core.v[present, core.role_index["oncoming"]]  # an absent car is parked
    assert present.sum() > 10 and np.all((v >= 10.0) & (v <= 25.0)) and np.ptp(v) > 5.0


@pytest.mark.parametrize("sid,kw", [
    ("overtaking_v0", {"other_speed_spread": -1.0}),
    ("overtaking_v0", {"other_speed": 25.0, "other_speed_spread": 10.0}),
    ("overtaking_oncoming_v0", {"oncoming_speed": 20.0, "oncoming_speed_spread": 15.0}),
])
def test_bad_spreads_are_refused(sid, kw):
    cls = scenarios.get(sid)
    with pytest.raises(ParamsError, match="spread"):
        cls.params_cls.from_kwargs(**kw)
