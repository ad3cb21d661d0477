"""Reactive traffic (issue 11, part 2): follower observations, safe-distance charts, the reactive
drivers, the training distribution of b, and the RSS shield."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from scenarios import safety
from scenarios.drivers import DRIVERS, Driver, lane_steer, stack_actions
from scenarios.follower import FEATURE_BOX, FEATURES, GAP_CAP, follower_features, lane_leaders, rss_brake
from scenarios.zipper.training import PROGRAMS, WideB
from tsc_core.evaluation.geometry import footprint_corners

LANES = ((-4.0, 0.0), (0.0, 4.0))
Z = scenarios.get("zipper_v1")


def random_states(rng, n):
    """n samples of 3 cars: lanes, lane changes, alongside, far apart (our own cases)."""
    x = rng.uniform(0, 80, (n, 3))
    y = rng.choice([-2.0, 2.0], (n, 3)) + rng.uniform(-1.8, 1.8, (n, 3))
    h = rng.uniform(-0.15, 0.15, (n, 3))
    v = rng.uniform(0, 20, (n, 3))
    return x, y, h, v


def test_own_lane_leader_is_the_safety_leader_where_the_follower_occupies_one_band():
    rng = np.random.default_rng(5)
    x, y, h, v = random_states(rng, 4000)
    c = footprint_corners(x, y, h, 4.5, 1.8, 2.8)
    states = {r: {"x": x[:, i], "y": y[:, i], "heading": h[:, i], "v": v[:, i]} for i, r in enumerate("abc")}
    fp = safety.footprints(states)
    gap, idx, _ = safety.leaders(fp, LANES)
    occ = safety.occupancy(fp, LANES)
    checked = 0
    for i in range(3):
        own_gap, own_j, _, _ = lane_leaders(c[..., 0], c[..., 1], y, [i], LANES)
        one = occ[:, i].sum(-1) == 1
        assert np.array_equal(own_gap[one, 0], gap[one, i])
        assert np.array_equal(own_j[one, 0], idx[one, i])
        checked += one.sum()
    assert checked > 5000


def test_follower_features_meaning_and_box():
    # c behind b in the right lane, a on the left lane ahead, merging right at 1 m/s lateral speed
    x = np.array([[60.0, 30.0, 10.0]])
    y = np.array([[1.5, -2.0, -2.0]])
    v = np.array([[12.0, 8.0, 14.0]])
    h = np.array([[-np.arcsin(1.0 / 12.0), 0.0, 0.0]])
    c = footprint_corners(x, y, h, 4.5, 1.8, 2.8)
    f = follower_features(c[..., 0], c[..., 1], y, h, v, [2], LANES)[0, 0]
    got = dict(zip(FEATURES, f))
    assert got["lead_gap"] == pytest.approx(20.0 - 4.5)
    assert got["lead_closing"] == pytest.approx(6.0)
    rear = x[0, 0] - 0.85 * np.cos(h[0, 0]) - 0.9 * abs(np.sin(h[0, 0]))  # the rotated rear corner
    assert got["adj_gap"] == pytest.approx(rear - (10.0 + 3.65))
    assert got["adj_closing"] == pytest.approx(2.0)
    assert got["merge_dy"] == pytest.approx(3.5)
    assert got["merge_vy"] == pytest.approx(1.0)
    # nobody ahead: the caps; far apart: clipped into the box
    x2 = np.array([[5.0, 500.0, 10.0]])
    c2 = footprint_corners(x2, y, h, 4.5, 1.8, 2.8)
    both = follower_features(c2[..., 0], c2[..., 1], y, h, v, [0, 2], LANES)[0]
    fa, fc = dict(zip(FEATURES, both[0])), dict(zip(FEATURES, both[1]))
    assert fa["lead_gap"] == GAP_CAP and fa["lead_closing"] == 0.0  # a on the left lane: nobody ahead there
    assert fc["lead_gap"] == GAP_CAP  # b 490 m ahead of c: clipped to the cap
    assert fc["adj_gap"] == GAP_CAP and fc["merge_dy"] == 8.0 and fc["merge_vy"] == 0.0  # a is behind c
    lo = np.array([FEATURE_BOX[k][0] for k in FEATURES])
    hi = np.array([FEATURE_BOX[k][1] for k in FEATURES])
    rng = np.random.default_rng(1)
    xs, ys, hs, vs = random_states(rng, 500)
    cs = footprint_corners(xs, ys, hs, 4.5, 1.8, 2.8)
    allf = follower_features(cs[..., 0], cs[..., 1], ys, hs, vs, [0, 1, 2], LANES)
    assert (allf >= lo).all() and (allf <= hi).all()


def test_core_observations_of_the_followers_and_b_unchanged():
    core = scenarios.ScenarioCore(Z, 8, Z.params_cls(), external=("a", "b", "c"))
    core.reset(seed=3)
    names_b = core.observation_names("b")
    assert len(names_b) == 18 and not any("safe" in n or "_gap" in n for n in names_b)
    rng = np.random.default_rng(0)
    for _ in range(30):
        core.step(rng.uniform([-3, -0.05], [2, 0.05], (8, 3, 2)))
    c = footprint_corners(core.x, core.y, core.heading, core.length, core.width, 2.8)
    for r in "ac":
        names = core.observation_names(r)
        assert names[-6:] == tuple(f"{r}.{f}" for f in FEATURES)
        want = follower_features(c[..., 0], c[..., 1], core.y, core.heading, core.v, [core.role_index[r]], LANES)[:, 0]
        alive = ~core.terminated
        np.testing.assert_allclose(core.obs[r][alive, -6:], want[alive].astype(np.float32), rtol=1e-6, atol=1e-5)


@pytest.mark.parametrize("role,lead", [("c", "b"), ("c", "a"), ("a", "b")])
def test_safe_distance_chart_atom_is_the_rss_distance(role, lead):
    core = scenarios.ScenarioCore(Z, 1, Z.params_cls(), external=("a", "b", "c"))
    core.reset(seed=0)
    comp = core.compiled[f"zipper_safe_{role}"]
    rng = np.random.default_rng(2)
    agree = 0
    other = ({"a", "b", "c"} - {role, lead}).pop()
    for _ in range(300):
        v_r, v_f = rng.uniform(0, 20, 2)
        gap = rng.uniform(0, 60)
        i, j, k = core.role_index[role], core.role_index[lead], core.role_index[other]
        core._buf[0, :4, i] = [100.0, -2.0, 0.0, v_r]
        core._buf[0, :4, j] = [100.0 + 4.5 + gap, -2.0, 0.0, v_f]
        core._buf[0, :4, k] = [-400.0, 2.0, 0.0, 5.0]  # far away on the other lane
        vals, _ = comp.view_values(core.signals)
        want = gap >= float(safety.rss_safe_distance(v_r, v_f))
        assert bool(np.asarray(vals[0]).reshape(-1)[0]) == want, (v_r, v_f, gap)
        agree += 1
    assert agree == 300


class HardBraker(Driver):
    """b in c's lane ahead: drives, brakes at 6 m/s^2 to a stop at t0, waits, drives, brakes again."""

    def act_batch(self, world, role):
        i = world.role_index[role]
        t = world.t
        brake = ((t > 4) & (t < 12)) | ((t > 18) & (t < 30))
        acc = np.where(brake, -6.0, np.clip(15.0 - world.v[:, i], -3, 3))
        return stack_actions(acc, lane_steer(world, i, -2.0))


class StopsLeft(Driver):
    """b stays on the left lane and stops at once for good."""

    def act_batch(self, world, role):
        i = world.role_index[role]
        return stack_actions(np.full(len(world.t), -6.0), lane_steer(world, i, 2.0))


def _run(drivers, episodes=8, seed=11):
    params = Z.params_cls.from_kwargs(action_repeat=5, terminate_on_blocked=False)
    core = scenarios.ScenarioCore(Z, episodes, params, drivers=drivers, external=())
    core.reset(seed=seed)
    hit = np.zeros(episodes, bool)
    vmin = np.full((episodes, 3), np.inf)
    for _ in range(400):
        r = core.step(None)
        hit |= core.collision.any(1)
        vmin = np.minimum(vmin, np.where((core.t > 10)[:, None], core.v, np.inf))
        if (r.terminated | r.truncated).all():
            break
    return core, hit, vmin


def test_reactive_c_does_not_rear_end_a_b_that_brakes_hard_in_its_lane():
    class Spawn(HardBraker):
        pass

    drivers = {"a": DRIVERS["zipper_v1"]["a"]["reactive"], "c": DRIVERS["zipper_v1"]["c"]["reactive"], "b": Spawn()}
    core, hit, _ = _run(drivers)
    assert not hit.any()
    # the first version's scripted c with the same b: the reactive one is what avoids it, or both do
    assert (core.x[:, core.role_index["c"]] > 60).all()  # c kept driving between the stops


def test_reactive_traffic_keeps_moving_past_a_b_that_stops_on_the_other_lane():
    drivers = {"a": DRIVERS["zipper_v1"]["a"]["reactive"], "c": DRIVERS["zipper_v1"]["c"]["reactive"], "b": StopsLeft()}
    _, hit, vmin = _run(drivers)
    assert not hit.any()
    assert (vmin[:, 0] > 5).all() and (vmin[:, 2] > 5).all()  # a and c never stand


def test_reactive_traffic_still_gives_the_compliant_b_the_zipper():
    drivers = {"a": DRIVERS["zipper_v1"]["a"]["reactive"], "c": DRIVERS["zipper_v1"]["c"]["reactive"],
               "b": DRIVERS["zipper_v1"]["b"]["compliant"]}
    core, hit, _ = _run(drivers, episodes=16)
    assert not hit.any()
    assert (core.verdicts()["zipper_rule"] == "satisfied").all()


def test_wide_b_is_reproducible_and_draws_every_program():
    def roll(seed):
        params = Z.params_cls.from_kwargs(action_repeat=5)
        b = WideB(seed=seed)
        core = scenarios.ScenarioCore(Z, 64, params, drivers={"b": b}, external=("a", "c"))
        core.reset(seed=0)
        acts = []
        for _ in range(50):
            core.step(np.zeros((64, 2, 2)))
            acts.append(core._act[:, 1].copy())
        return np.stack(acts), b._state[id(core)].prog.copy()

    a1, p1 = roll(4)
    a2, p2 = roll(4)
    a3, _ = roll(5)
    assert np.array_equal(a1, a2) and np.array_equal(p1, p2)
    assert not np.array_equal(a1, a3)
    assert len(set(p1.tolist())) >= len(PROGRAMS) - 2
    with pytest.raises(ValueError, match="unknown programs"):
        WideB(weights={"teleport": 1.0})


def test_wide_blocks_holds_a_b_that_starts_standing_and_leaves_wide_unchanged():
    params = Z.params_cls.from_kwargs(action_repeat=5, spawn_blocking=0.5)
    hold = WideB(seed=3, stop_prob=0.0, hold_max=20.0)
    core = scenarios.ScenarioCore(Z, 32, params, drivers={"b": hold}, external=("a", "c"))
    core.reset(seed=0)
    ib = core.roles.index("b")
    standing = np.asarray(core.v[:, ib]) == 0.0
    hold_t = hold._state[id(core)].u["hold_t"].copy()
    assert standing.any() and (~standing).any()
    assert (hold_t[~standing] == 0).all() and (hold_t[standing] > 0).all() and (hold_t <= 20).all()
    moved_at = np.full(32, np.inf)
    for k in range(1, 250):  # 25 s of decisions
        core.step(np.zeros((32, 2, 2)))
        moved = (np.asarray(core.v[:, ib]) > 0) & np.isinf(moved_at)
        moved_at[moved] = k * 0.1
    assert (moved_at[standing] >= hold_t[standing] - 1e-9).all()  # held still until its time
    assert np.isfinite(moved_at[standing & (hold_t < 15)]).all()  # and driving afterwards
    with pytest.raises(ValueError, match="hold_max"):
        WideB(hold_max=-1.0)
    # hold_max 0 (the wide mixes) draws nothing more: the same actions as before it existed
    _assert_same_episodes(params, WideB(seed=3, stop_prob=0.5), WideB(seed=3, stop_prob=0.5, hold_max=0.0))


def _assert_same_episodes(params, *bs: WideB) -> None:
    """Each B drives 8 worlds (seed 1) for 30 decisions; every world's positions are the same."""
    outs = []
    for d in bs:
        c = scenarios.ScenarioCore(Z, 8, params, drivers={"b": d}, external=("a", "c"))
        c.reset(seed=1)
        for _ in range(30):
            c.step(np.zeros((8, 2, 2)))
        outs.append(np.array(c.x))
    assert all(np.array_equal(outs[0], o) for o in outs[1:])


def test_spawn_spread_keeps_the_order_and_widens_the_ranges():
    p = Z.params_cls(spawn_spread=1.0)
    rng = np.random.default_rng(0)
    s = np.stack([Z.spawn(rng, p) for _ in range(2000)])
    x, v = s[:, :, 0], s[:, :, 3]
    assert (x[:, 2] + 6 <= x[:, 1] + 1e-9).all() and (x[:, 1] + 6 <= x[:, 0] + 1e-9).all()
    assert v.min() < 6 and v.max() > 19 and (v >= 2).all() and (v <= 25).all()
    with pytest.raises(ValueError):
        Z.params_cls(spawn_spread=-1.0)
    # the default is the first version's spawn, draw for draw
    r1, r2 = np.random.default_rng(9), np.random.default_rng(9)
    assert np.array_equal(Z.spawn(r1, Z.params_cls()), Z.spawn(r2, Z.params_cls(spawn_spread=0.0)))


def test_spawn_standing_stops_a_and_c_only_and_adds_draws_only_when_on():
    p = Z.params_cls(spawn_standing=0.3)
    rng = np.random.default_rng(0)
    v = np.stack([Z.spawn(rng, p) for _ in range(2000)])[:, :, 3]
    stood = (v == 0).mean(axis=0)
    assert 0.25 < stood[0] < 0.35 and stood[1] == 0 and 0.25 < stood[2] < 0.35
    assert ((v == 0) | (v >= 10)).all()
    with pytest.raises(ValueError):
        Z.params_cls(spawn_standing=1.5)
    r1, r2 = np.random.default_rng(4), np.random.default_rng(4)  # off: the same draws as before it existed
    assert np.array_equal(Z.spawn(r1, Z.params_cls()), Z.spawn(r2, Z.params_cls(spawn_standing=0.0)))
    pt = Z.draw_point(np.random.default_rng(5), Z.params_cls(spawn_standing=1.0))
    assert pt["a.v"] == 0.0 == pt["c.v"] and pt["b.v"] > 0


def test_spawn_blocking_puts_b_standing_in_cs_lane_and_adds_draws_only_when_on():
    p = Z.params_cls(spawn_blocking=0.4)
    rng = np.random.default_rng(1)
    s = np.stack([Z.spawn(rng, p) for _ in range(2000)])
    x, y, h, v = (s[:, :, k] for k in range(4))
    blocked = (y[:, 1] < 0)
    assert 0.35 < blocked.mean() < 0.45
    assert (v[blocked, 1] == 0).all() and (h[blocked, 1] == 0).all() and (v[~blocked, 1] >= 10).all()
    assert (y[blocked, 1] >= -2.3).all() and (y[blocked, 1] <= -1.7).all()
    gap = x[blocked, 1] - x[blocked, 2]
    assert (gap <= 60 + 1e-9).all() and (x[blocked, 1] <= x[blocked, 0] - 6 + 1e-9).all() and gap.max() > 50
    with pytest.raises(ValueError):
        Z.params_cls(spawn_blocking=-0.1)
    r1, r2 = np.random.default_rng(4), np.random.default_rng(4)  # off: the same draws as before it existed
    assert np.array_equal(Z.spawn(r1, Z.params_cls()), Z.spawn(r2, Z.params_cls(spawn_blocking=0.0)))
    # on, the draws of every other car are those of the setting without it (the three draws come last)
    r1, r2 = np.random.default_rng(8), np.random.default_rng(8)
    a, b = Z.spawn(r1, Z.params_cls(spawn_standing=0.3)), Z.spawn(r2, Z.params_cls(spawn_standing=0.3, spawn_blocking=1.0))
    assert np.array_equal(a[[0, 2]], b[[0, 2]]) and b[1, 3] == 0.0


def test_rss_brake_only_where_the_distance_is_violated():
    v = np.array([15.0, 15.0, 15.0, 15.0])
    vl = np.array([15.0, 15.0, 0.0, 0.0])
    gap = np.array([30.0, 10.0, np.inf, 3.0])
    acc, hit = rss_brake(gap, v, vl, np.array([1.0, 1.0, 1.0, -5.0]))
    assert hit.tolist() == [False, True, False, True]
    assert acc.tolist() == [1.0, -4.0, 1.0, -6.0]


def test_shield_changes_only_the_acceleration_and_counts():
    from agents.shield import ShieldedDriver, shield_of

    class Gas(Driver):
        def act_batch(self, world, role):
            return stack_actions(np.full(len(world.t), 2.0), np.full(len(world.t), 0.01))

    core = scenarios.ScenarioCore(Z, 2, Z.params_cls(), external=("a", "b"), drivers={"c": "compliant"})
    core.reset(seed=0)
    core._buf[:, :4, core.role_index["b"]] = [[60.0, -2.0, 0.0, 0.0], [400.0, 2.0, 0.0, 0.0]]
    core._buf[:, :4, core.role_index["c"]] = [[50.0, -2.0, 0.0, 15.0], [50.0, -2.0, 0.0, 15.0]]
    sh = ShieldedDriver(Gas())
    act = sh.act_batch(core, "c")
    assert act[:, 1].tolist() == [0.01, 0.01]
    assert act[0, 0] == -6.0 and act[1, 0] == 2.0  # world 0: a stopped car 5.5 m ahead
    assert sh.interventions == 1 and sh.decisions == 2

    class Meta:
        role = "c"
        config = {"deployment": {"shield": "magic"}}

    with pytest.raises(ValueError, match="unknown shield"):
        shield_of(Meta())


def test_chart_reward_paper_mode_pays_every_sample():
    from agents.torchrl_env import ChartReward

    spec = ChartReward.parse("zipper_safe_c:paper")
    assert spec.paper and spec.chart == "zipper_safe_c" and not spec.delta
    with pytest.raises(ValueError, match="no bonus"):
        ChartReward.parse("zipper_safe_c@1,30:paper")


def test_compiled_nonlinear_atoms_equal_the_evaluator_bit_for_bit():
    from tsc_core.syntax.views import Evaluator

    B = 512
    core = scenarios.ScenarioCore(Z, B, Z.params_cls(), external=("a", "b", "c"))
    core.reset(seed=0)
    rng = np.random.default_rng(8)
    core._buf[:, 0] = rng.uniform(0, 60, (B, 3))
    core._buf[:, 1] = rng.uniform(-3.5, 3.5, (B, 3))
    core._buf[:, 3] = rng.uniform(0, 25, (B, 3))
    core._sample(None)
    lt = core._bundle.letters
    assert len(lt._compiled_slow) >= 4 and not lt._slow  # the RSS atoms take the compiled path
    flips = 0
    for j, *_ in lt._compiled_slow:
        atom = lt.atoms[j]
        board = next(c.board for c in core.compiled.values() for v in c.views if atom in v.atoms)
        val, mar = Evaluator(board, core.signals).atom(atom)
        assert np.array_equal(core.margins[:, j], mar)
        assert np.array_equal(core._S.values[:, j], val)
        flips += int(val.any() and not val.all())
    assert flips >= 4


def test_the_shipped_traffic_is_deployed_with_its_shield_in_the_bench():
    from agents.policy import read_meta
    from agents.shield import ShieldedDriver, shield_of
    from agents.shipped import CHECKPOINTS
    from bench.config import BenchConfig, other_drivers

    for r in "ac":
        meta = read_meta(CHECKPOINTS / "zipper_v1" / r)
        assert shield_of(meta) == "rss"
        assert meta.observation_names[-6:] == [f"{r}.{f}" for f in FEATURES]
    drivers, described = other_drivers(BenchConfig("zipper_v1", "builtin:compliant", role="b"), Z, "b")
    assert isinstance(drivers["a"], ShieldedDriver) and isinstance(drivers["c"], ShieldedDriver)
    assert described["a"].endswith("+shield:rss") and described["c"].endswith("+shield:rss")


def test_wide_drift_stops_across_the_lane_line_and_leaves_wide_blocks_unchanged():
    params = Z.params_cls.from_kwargs(action_repeat=5)
    drift = WideB(seed=2, stop_prob=1.0, drift_prob=0.5)
    traffic = {"a": DRIVERS["zipper_v1"]["a"]["reactive"], "c": DRIVERS["zipper_v1"]["c"]["reactive"]}
    core = scenarios.ScenarioCore(Z, 64, params, drivers={**traffic, "b": drift}, external=())
    core.reset(seed=0)
    ib = core.roles.index("b")
    u = drift._state[id(core)].u
    drifting = np.isfinite(u["drift_t"])
    assert drifting.any() and (~drifting).any()
    assert np.all((u["stop_t"][drifting] - u["drift_t"][drifting] >= 1) & (u["stop_t"][drifting] - u["drift_t"][drifting] <= 4))
    assert np.all(np.abs(u["drift_y"]) <= 1.5)
    ended = np.zeros(64, dtype=bool)
    for _ in range(400):  # 40 s of decisions: every stop for good has begun (stop_t < 38 s)
        core.step()
        ended |= core.terminated
    alive = ~ended
    y = np.asarray(core.y[:, ib])
    v = np.asarray(core.v[:, ib])
    # a drifting b that stopped stands near its target, across the line
    near = drifting & alive & (v < 0.05) & (u["drift_t"] < 30)
    assert near.sum() >= 5
    assert np.median(np.abs(y[near] - u["drift_y"][near])) < 0.6
    assert (np.abs(y[near]) < 2.0).mean() > 0.8
    with pytest.raises(ValueError, match="drift_prob"):
        WideB(drift_prob=1.5)
    # drift_prob 0 (the older mixes) draws nothing more: the same episodes as before it existed
    _assert_same_episodes(params, WideB(seed=3, stop_prob=0.5, hold_max=60.0),
                          WideB(seed=3, stop_prob=0.5, hold_max=60.0, drift_prob=0.0))
