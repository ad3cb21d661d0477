"""The one RSS shield rule (``agents.shield.rss_response`` / ``rss_response_one``) against the two
code paths it replaced, kept here as the reference: ``ShieldedDriver._shielded`` (the deployed
shield) and ``TrainingShield.apply`` (the shield of the training loop) as they were before the
rule moved into one function. On generated batched states (vehicles close together, so that
gaps are unsafe; proposals below ``a_min``, at the response's values, nan and inf included) the
new paths must give the same actions bit for bit and the same counts; and the single-world twin
the same ``(response, changed)`` as the batched function where it answers."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import scenarios
from agents.shield import LANES, ShieldedDriver, rss_response, rss_response_one
from agents.training_shield import TrainingShield
from scenarios.follower import lane_leaders, rss_brake
from tsc_core.evaluation.geometry import footprint_corners


def old_shielded(core, i, act, lanes, standstill_gap):
    """The deployed shield's rule as ``ShieldedDriver._shielded`` had it: ``(act, interventions)``."""
    c = footprint_corners(core.x, core.y, core.heading, core.length, core.width, 2.8)
    gap, j, _, _ = lane_leaders(c[..., 0], c[..., 1], core.y, [i], lanes)
    gap, j = gap[:, 0], j[:, 0]
    vl = core.v[np.arange(len(j)), np.maximum(j, 0)]
    accel, hit = rss_brake(gap, core.v[:, i], vl, act[:, 0], standstill_gap=standstill_gap)
    n = int(np.count_nonzero(hit & (accel < act[:, 0])))
    act[:, 0] = accel
    return act, n


def old_training_apply(core, slots, n_roles, act):
    """The training shield's rule as ``TrainingShield.apply`` had it: ``(hits, interventions)``."""
    hits = np.zeros(act.shape[:2], dtype=bool)
    interventions = np.zeros(n_roles, dtype=np.int64)
    c = footprint_corners(core.x, core.y, core.heading, core.length, core.width, 2.8)
    idx = [i for _, i in slots]
    gap, j, _, _ = lane_leaders(c[..., 0], c[..., 1], core.y, idx, LANES)
    rows = np.arange(len(core.x))
    for col, (k, i) in enumerate(slots):
        vl = core.v[rows, np.maximum(j[:, col], 0)]
        accel, hit = rss_brake(gap[:, col], core.v[:, i], vl, act[:, k, 0])
        changed = hit & (accel < act[:, k, 0])
        act[:, k, 0] = np.where(changed, accel, act[:, k, 0])
        hits[:, k] = changed
        interventions[k] += int(changed.sum())
    return hits, interventions


lat = st.one_of(st.floats(-6.0, 6.0), st.sampled_from([-2.0, 0.0, 2.0, 1.9]))
speed = st.one_of(st.floats(0.0, 40.0), st.sampled_from([0.0, 5.0, 15.0]))
heading = st.one_of(st.floats(-0.6, 0.6), st.just(0.0))
size = st.one_of(st.floats(0.5, 6.0), st.sampled_from([4.5, 1.8]))
proposal = st.one_of(st.floats(-9.0, 4.0), st.sampled_from([-4.0, -6.0, -7.5, 0.0, math.nan, math.inf, -math.inf]))


@st.composite
def batched_worlds(draw):
    """A core-like namespace: ``b`` worlds of ``n`` vehicles, mostly within a few car lengths."""
    b, n = draw(st.integers(1, 4)), draw(st.integers(2, 5))  # worlds, vehicles
    cols = {k: [[draw(s) for _ in range(n)] for _ in range(b)] for k, s in
            (("y", lat), ("heading", heading), ("v", speed), ("length", size), ("width", size))}
    cols["x"] = [[draw(st.floats(-15.0, 40.0)) for _ in range(n)] for _ in range(b)]
    roles = {f"r{i}": i for i in range(n)}
    followers = draw(st.lists(st.sampled_from(sorted(roles)), min_size=1, max_size=n, unique=True))
    return SimpleNamespace(**{k: np.array(v, dtype=np.float64) for k, v in cols.items()}, role_index=roles,
                           scenario=SimpleNamespace(id="generated", followers=tuple(followers)))


class _Const:
    def __init__(self, acts):
        self.acts = acts

    def act_batch(self, core, role):
        return self.acts[role].copy()


def _check(core, data):
    names = sorted(core.role_index)
    roles = data.draw(st.lists(st.sampled_from(names), min_size=1, max_size=len(names), unique=True))
    if not set(roles) & set(core.scenario.followers):  # the training shield needs a follower among them
        roles.append(core.scenario.followers[0])
    proposed = np.array([[[data.draw(proposal), data.draw(st.floats(-0.5, 0.5))] for _ in roles]
                         for _ in range(len(core.x))], dtype=np.float64)
    # the deployed shield, role by role, against its old code path
    gap = data.draw(st.sampled_from([0.0, 1.5]))
    for k, r in enumerate(roles):
        sd = ShieldedDriver(_Const({r: proposed[:, k]}), standstill_gap=gap)
        got = sd.act_batch(core, r)
        want, n = old_shielded(core, core.role_index[r], proposed[:, k].copy(), LANES, gap)
        assert got.tobytes() == want.tobytes()  # bit for bit, nan included
        assert (sd.interventions, sd.decisions) == (n, len(core.x))
    # the training shield on all roles at once, against its old code path
    sh = TrainingShield(core, roles, penalty=1.0)
    got = proposed.copy()
    hits = sh.apply(got)
    want = proposed.copy()
    want_hits, want_n = old_training_apply(core, sh.slots, len(roles), want)
    assert got.tobytes() == want.tobytes()
    np.testing.assert_array_equal(hits, want_hits)
    np.testing.assert_array_equal(sh.interventions, want_n)
    assert sh.decisions == len(core.x)
    return roles, proposed


@settings(max_examples=150, deadline=None)
@given(batched_worlds(), st.data())
def test_rss_response_equals_the_old_shield_paths(core, data):
    roles, proposed = _check(core, data)
    # the single-world twin: world 0 alone, where it answers (finite values)
    one = SimpleNamespace(**{k: getattr(core, k)[:1] for k in ("x", "y", "heading", "v", "length", "width")})
    state = [one.x[0].tolist(), one.y[0].tolist(), one.heading[0].tolist(), one.v[0].tolist()]
    for k, r in enumerate(roles):
        i, accel = core.role_index[r], float(proposed[0, k, 0])
        resp, changed = rss_response(one, [i], proposed[:1, k:k + 1, 0])
        got = rss_response_one(one, i, state, accel, LANES)
        if math.isfinite(accel):
            assert got is not None and np.array([got[0]]).tobytes() == resp[0].tobytes() and got[1] == changed[0, 0]
        else:
            assert got is None


def test_rss_response_equals_the_old_shield_paths_on_a_driven_core():
    """The same on states of the zipper's own core, driven into varied gaps (a few seeds)."""
    cls = scenarios.get("zipper_v1")
    core = scenarios.ScenarioCore(cls, 16, cls.params_cls.from_kwargs(spawn_spread=0.5), drivers={"b": "compliant"},
                                  external=("a", "c"))

    @settings(max_examples=8, deadline=None)
    @given(st.integers(0, 2**31 - 1), st.integers(0, 40), st.data())
    def check(seed, steps, data):
        core.reset(seed=seed)
        rng = np.random.default_rng(seed)
        for _ in range(steps):  # a braking, c at throttle: c runs up on a / b
            core.step(np.stack([np.c_[rng.uniform(-4, 0, 16), np.zeros(16)],
                                np.c_[rng.uniform(0, 3, 16), np.zeros(16)]], axis=1))
        _check(core, data)

    check()
