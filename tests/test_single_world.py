"""The single-world glue (``ScenarioCore._step_one``, ``RewardTerms.compute_one``, the drivers'
``act_one``, the PettingZoo env's infos) equals the batched path bit for bit, for every scenario.

Two B = 1 cores of the same scenario, one on the single-world path (the default at B = 1) and one
on the batched path (``lean=False``), run the same seeded multi-step episodes from generated spawns
(a scenario subclass whose spawn draws vehicles anywhere near each other, on lane edges, off the
road, backwards, parked) with random, out-of-limit and non-finite actions, every declared driver
of every role, and reward specs with weights, bonuses, hold terms and deltas; every output is
compared as raw bytes. The drivers' ``act_one`` is also compared with ``act_batch`` on generated
worlds, and the PettingZoo env's infos are checked against the batched env and for aliasing.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

import scenarios
from scenarios.base import ScenarioCore, StepResult
from scenarios.drivers import Driver, single_world_path
from scenarios.overtaking.drivers import LaneKeeper, Overtaker
from scenarios.reward_spec import RewardSpecError

SIDS = sorted(scenarios.REGISTRY)


def _same(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape, what
    assert a.tobytes() == b.tobytes(), f"{what}: {a!r} != {b!r}"


def _generated(cls, seed):
    """``cls`` with a spawn of its own: every vehicle anywhere within 120 m of the first, any lane or
    edge, some backwards, parked or fast (drawn from the world's generator, so seeded)."""

    class Generated(cls):
        @classmethod
        def spawn(k, rng, params):
            n = len(cls.roles)
            base = np.asarray(cls.spawn(rng, params), dtype=float)
            out = base.copy()
            for i in range(n):
                kind = rng.integers(5)
                if kind == 0:
                    continue  # as the scenario spawns it
                out[i, 0] = base[0, 0] + rng.uniform(-120, 120)
                out[i, 1] = rng.choice([-3.1, -2.0, -0.9, 0.0, 0.9, 2.0, 3.1, rng.uniform(-4.5, 4.5)])
                out[i, 2] = rng.choice([0.0, -0.0, np.pi, rng.normal(0, 0.3)])
                out[i, 3] = rng.choice([0.0, 1.0, 30.0, rng.uniform(0, 25)])
            return out

    Generated.__name__ = f"Generated{seed}"
    return Generated


def _specs(sid):
    """Reward specs with general terms (bonus, hold, delta, violated value, weights) on every role's
    charts, kept where the scenario accepts them; the defaults first."""
    cls = scenarios.REGISTRY[sid]
    specs = [None, "delta@0.7,20"]
    items = []
    for r, charts in cls.reward_charts.items():
        for c in charts:
            for t in (f"{r}={c}*0.3@0.7,20~0.5,2!0.1", f"{r}={c}*1.7@0.3:delta", f"{r}={c}*0.1", f"{r}={c}*0.7:paper",
                      f"{r}={c}~0.2!0.3"):
                try:
                    ScenarioCore(cls, 1, reward=t)
                except RewardSpecError:
                    continue
                items.append(t)
    specs.append("; ".join(items))
    return specs


def _driver_sets(sid):
    """No drivers beyond the defaults, then every declared driver of every role alone (the other
    roles default or external)."""
    cls = scenarios.REGISTRY[sid]
    sets = [{}]
    for r, names in cls.drivers.items():
        for n in names:
            sets.append({r: n})
    return sets


def _actions(rng, n_ext):
    a = rng.uniform(-1, 1, size=(1, n_ext, 2)) * np.array([4.0, 0.6])
    k = rng.integers(12)
    if k == 0:
        a *= 10.0  # out of the limits
    elif k == 1:
        a[0, rng.integers(n_ext), rng.integers(2)] = rng.choice([np.nan, np.inf, -np.inf])
    elif k == 2:
        a[:] = 0.0
    return a


def _compare(one: ScenarioCore, ref: ScenarioCore, r1, r2, where: str) -> None:
    for role in one.roles:
        _same(r1.obs[role], r2.obs[role], f"{where} obs[{role}]")
        _same(r1.reward[role], r2.reward[role], f"{where} reward[{role}]")
        assert r1.terms[role].keys() == r2.terms[role].keys(), where
        for name in r1.terms[role]:
            _same(r1.terms[role][name], r2.terms[role][name], f"{where} term {role}/{name}")
    _same(r1.terminated, r2.terminated, f"{where} terminated")
    _same(r1.truncated, r2.truncated, f"{where} truncated")
    for name in ("_buf", "_act", "t", "steps", "out_of_bounds", "letters", "margins", "terminated", "truncated"):
        _same(getattr(one, name), getattr(ref, name), f"{where} {name}")
    _same(one.term_values, ref.term_values, f"{where} term_values")
    _same(one.reward_values, ref.reward_values, f"{where} reward_values")
    _same(one.flags, ref.flags, f"{where} flags")
    _same(one.monitors.state, ref.monitors.state, f"{where} monitor states")
    _same(one._rt._level, ref._rt._level, f"{where} levels of the general terms")
    t1, w1 = one.world_values()
    t2, w2 = ref.world_values()
    _same(np.array(t1), ref.term_values[:, 0], f"{where} world_values terms")
    _same(np.array(w1), ref.reward_values[:, 0], f"{where} world_values rewards")


@pytest.mark.parametrize("sid", SIDS)
def test_single_world_step_equals_batched(sid):
    rng = np.random.default_rng(sum(map(ord, sid)) + 1)
    cls = _generated(scenarios.REGISTRY[sid], 0)
    steps = 0
    for spec in _specs(sid):
        for drivers in _driver_sets(sid):
            kw = dict(reward_period=int(rng.choice([1, 3, 5])), reward_mode=str(rng.choice(["paper", "progress"])))
            if hasattr(cls.params_cls, "other_speed"):
                kw["other_speed"] = float(rng.choice([0.0, 3.3, 10.7]))
            p = cls.params_cls.from_kwargs(**kw)
            one = ScenarioCore(cls, 1, p, drivers=drivers, reward=spec)
            ref = ScenarioCore(cls, 1, p, drivers=drivers, reward=spec, lean=False)
            assert one._lean is not None and ref._lean is None
            n_ext = len(one.external)
            for _ in range(2):  # two seeded episodes per spec and driver set (three cost the suite ~15 s more)
                seed = int(rng.integers(1 << 30))
                one.reset(seed=seed)
                ref.reset(seed=seed)
                for k in range(int(rng.integers(20, 120))):
                    a = _actions(rng, n_ext) if n_ext else None
                    r1, r2 = one.step(a), ref.step(a)
                    steps += 1
                    _compare(one, ref, r1, r2, f"{sid} spec={spec!r} drivers={drivers} seed={seed} step {k}")
                    if r1.terminated[0] or r1.truncated[0]:
                        break
    assert steps > 500


@pytest.mark.parametrize("sid", SIDS)
def test_results_do_not_alias_later_steps(sid):
    """A step's StepResult and world_values stay as they were after later steps."""
    core = ScenarioCore(scenarios.REGISTRY[sid], 1)
    core.reset(seed=3)
    a = np.zeros((1, len(core.external), 2))
    res = core.step(a)
    kept = copy.deepcopy((res.obs, res.reward, res.terms, res.terminated, res.truncated))
    lists = core.world_values()
    kept_lists = copy.deepcopy(lists)
    for _ in range(30):
        core.step(a + 1.0)
    for role in core.roles:
        _same(res.obs[role], kept[0][role], "obs")
        _same(res.reward[role], kept[1][role], "reward")
        for name in res.terms[role]:
            _same(res.terms[role][name], kept[2][role][name], "term")
    _same(res.terminated, kept[3], "terminated")
    assert lists == kept_lists


def _worlds(rng, core, n):
    """Generated states for one core: vehicles within 200 m, any lateral position and heading."""
    N = len(core.roles)
    for _ in range(n):
        buf = np.empty((4, N))
        buf[0] = rng.uniform(-100, 400, N)
        buf[1] = rng.choice([-2.0, -1.2, 0.0, 2.0, -1.2000000000000002]) + rng.choice([0.0, 1.0]) * rng.normal(0, 1.5, N)
        buf[2] = rng.normal(0, 0.2, N)
        buf[3] = rng.choice([rng.uniform(0, 30), 1.0, 0.0]) + rng.choice([0.0, 1.0]) * rng.uniform(0, 10, N)
        if rng.integers(20) == 0:
            buf[rng.integers(4), rng.integers(N)] = rng.choice([np.nan, np.inf, 1e308])
        yield buf


@pytest.mark.parametrize("sid", SIDS)
@pytest.mark.parametrize("other_speed", [0.0, 7.3])
def test_act_one_equals_act_batch(sid, other_speed):
    cls = scenarios.REGISTRY[sid]
    rng = np.random.default_rng(11)
    kw = {"other_speed": other_speed} if hasattr(cls.params_cls, "other_speed") else {}
    core = ScenarioCore(cls, 1, cls.params_cls.from_kwargs(**kw))
    covered = 0
    for role, named in cls.drivers.items():
        for name, d in named.items():
            one = single_world_path(d)
            if one is None:
                continue
            outcomes = set()
            for buf in _worlds(rng, core, 2000):
                core._buf[0, :4] = buf
                out = one(core, role, core._buf[0, :4].tolist())
                outcomes.add(out is None)
                if out is None:
                    continue
                _same(np.array([out]), d.act_batch(core, role), f"{sid} {role}/{name} at {buf.tolist()}")
                covered += 1
            assert False in outcomes, f"{role}/{name} never took its single-world path"
    if sid.startswith("overtaking"):
        assert covered > 0


def test_patient_overtaker_at_its_threshold():
    """Oncoming-traffic overtaker: worlds where the oncoming car is within a few ulps of the
    distance at which the ego decides to go (the branch flips there: both paths must flip at the
    same ulp)."""
    cls = scenarios.REGISTRY["overtaking_oncoming_v0"]
    rng = np.random.default_rng(2)
    flips = 0
    for d in (cls.drivers["ego"]["compliant"], cls.drivers["ego"]["never_rejoins"]):
        core = ScenarioCore(cls, 1, cls.params_cls.from_kwargs(other_speed=float(rng.uniform(0, 12))))
        i, o, c = (core.role_index[r] for r in ("ego", "other", "oncoming"))
        for _ in range(300):
            buf = np.zeros((4, 3))
            buf[0, i], buf[1, i], buf[3, i] = rng.uniform(0, 50), -2.0, rng.uniform(5, 20)
            buf[0, o], buf[1, o], buf[3, o] = buf[0, i] + rng.uniform(46, 120), -2.0, rng.uniform(0, 12)
            buf[1, c], buf[2, c], buf[3, c] = 2.0, np.pi, rng.uniform(0, 20)
            x, v, ahead, v_o, v_on = buf[0, i], buf[3, i], buf[0, o] - buf[0, i], buf[3, o], buf[3, c]
            v_t = max(12.0, v_o + 8.0)
            back = (60.0 if d.rejoin is None else d.rejoin) + 15.0
            t_end = (ahead + back) / max(v_t - v_o, 1.0) + max(v_t - v, 0.0) / 2.0 + 1.0
            thr = 25.0 + 3.0 * (v_t + v_on) + d.reserve
            xc = x + thr + ahead + back + v_o * t_end + v_on * t_end
            seen = set()
            for k in range(-12, 13):
                buf[0, c] = xc + k * np.spacing(xc)
                core._buf[0, :4] = buf
                out = d.act_one(core, "ego", core._buf[0, :4].tolist())
                seen.add(out is None)
                if out is not None:
                    _same(np.array([out]), d.act_batch(core, "ego"), f"at x_oncoming={buf[0, c]!r}")
            flips += seen == {True, False}
    assert flips > 100


def test_single_world_path_only_where_the_batched_one_is_its_own():
    class Slower(LaneKeeper):
        def act_batch(self, world, role):
            return 0.5 * super().act_batch(world, role)

    class Same(Overtaker):
        pass

    class Plain(Driver):
        def act_batch(self, world, role):
            return np.zeros((len(world.x), 2))

    assert single_world_path(Slower()) is None
    assert single_world_path(Plain()) is None
    assert single_world_path(Same()) is not None
    assert single_world_path(LaneKeeper()) is not None
    core = ScenarioCore(scenarios.REGISTRY["overtaking_v0"], 1, drivers={"other": Slower()})
    ref = ScenarioCore(scenarios.REGISTRY["overtaking_v0"], 1, drivers={"other": Slower()}, lean=False)
    core.reset(seed=1)
    ref.reset(seed=1)
    for _ in range(20):
        a = np.zeros((1, 1, 2))
        _compare(core, ref, core.step(a), ref.step(a), "Slower")


@pytest.mark.parametrize("sid", SIDS)
@pytest.mark.parametrize("layout", ["nested", "flat"])
def test_env_infos_equal_batched_and_are_kept(sid, layout):
    env_a = scenarios.make(sid, info_layout=layout)
    env_b = scenarios.make(sid, info_layout=layout)
    env_b.core._lean = None
    rng = np.random.default_rng(5)
    kept = []
    for seed in (0, 4):
        oa, ia = env_a.reset(seed=seed)
        ob, ib = env_b.reset(seed=seed)
        assert ia == ib
        for k in range(150):
            acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) * np.float32(4.0) for a in env_a.agents}
            ra, rb = env_a.step(acts), env_b.step(acts)
            for r in ra[0]:
                assert ra[0][r].tobytes() == rb[0][r].tobytes()
            assert ra[1:] == rb[1:]
            for r, info in ra[4].items():
                d = info if layout == "flat" else info["tsc"]
                assert list(d) == env_a._info_keys[r]
                assert all(type(v) in (int, float) or isinstance(v, int) for v in d.values())
            if k % 37 == 0:
                kept.append((ra[4], copy.deepcopy(ra[4]), ra[1], copy.deepcopy(ra[1])))
            if not env_a.agents:
                break
    for infos, snapshot, rew, rew_snapshot in kept:
        assert infos == snapshot and rew == rew_snapshot


def test_compute_one_with_tables_computed_on_demand():
    """A chart without a full table gives per-state values on demand (``tsc_core.evaluation.rewards.OnDemand``,
    not a list): compute_one reads it as compute does, float32 values included."""
    from tsc_core.evaluation.rewards import OnDemand

    cls = scenarios.REGISTRY["zipper_v1"]
    rng = np.random.default_rng(4)
    for dtype in (np.float64, np.float32):
        core = ScenarioCore(cls, 1, cls.params_cls.from_kwargs(reward_period=1), lean=False)
        rt = core._rt
        demand = []
        for c, is_paper, tab, rows in rt._plain:
            values = np.asarray(tab, dtype=np.float64) * 0.3 + 0.1  # values a product with 0/1 keeps exact
            demand.append((c, is_paper, OnDemand(lambda s, v=values: v[s], dtype), rows))
        rt._plain = demand
        rt._plain_one = list(demand)
        core.reset(seed=2)
        for _ in range(60):
            core.step(rng.uniform(-2, 2, size=(1, len(core.external), 2)))
            T, R = rt.compute(core)
            t1, r1 = rt.compute_one(core, core.flags[:, 0].tolist())
            _same(np.array(t1), T[:, 0], "terms")
            _same(np.array(r1), R[:, 0], "rewards")


def test_a_refused_step_leaves_the_last_outputs():
    """Actions of the wrong shape are refused before anything changes: the last step's outputs
    (built or not yet built) still read as that step's."""
    for build in (False, True):
        core = ScenarioCore(scenarios.REGISTRY["overtaking_v0"], 1)
        ref = ScenarioCore(scenarios.REGISTRY["overtaking_v0"], 1, lean=False)
        core.reset(seed=9)
        ref.reset(seed=9)
        a = np.full((1, 1, 2), 0.4)
        for _ in range(7):
            r2 = ref.step(a)
            core.step_world(a)
        if build:
            core.terms  # noqa: B018  (built now)
        with pytest.raises(ValueError, match="actions must have shape"):
            core.step_world(np.zeros((1, 2, 2)))
        r1 = StepResult(core.obs, core.reward, core.terms, core.terminated, core.truncated)
        _compare(core, ref, r1, r2, f"after a refused step (built={build})")


def test_action_buffer_in_place_equals_a_copy():
    cls = scenarios.REGISTRY["overtaking_oncoming_v0"]
    assert ScenarioCore(cls, 2).action_buffer() is None
    assert ScenarioCore(cls, 1, external=("other", "ego"), drivers={"oncoming": "compliant"}).action_buffer() is None
    one = ScenarioCore(cls, 1)
    ref = ScenarioCore(cls, 1, lean=False)
    buf = one.action_buffer()
    assert buf.shape == (1, len(one.external), 2) and np.shares_memory(buf, one._act)
    rng = np.random.default_rng(8)
    one.reset(seed=5)
    ref.reset(seed=5)
    for k in range(200):
        a = _actions(rng, len(one.external))
        if k % 2:
            buf[...] = a  # in place
            one.step_world(buf)
        else:
            one.step(a)  # copied
        ref.step(a)
        outputs = [(c.obs, c.reward, c.terms, c.terminated, c.truncated) for c in (one, ref)]
        r1, r2 = (StepResult(*o) for o in outputs)
        _compare(one, ref, r1, r2, f"step {k}")
        if r1.terminated[0] or r1.truncated[0]:
            one.reset(seed=k)
            ref.reset(seed=k)


@pytest.mark.parametrize("sid", SIDS)
def test_a_step_interrupted_after_simulate_leaves_no_row_for_the_next_sample(sid):
    """simulate keeps the new row for the step's own sample only: a step interrupted between the
    two (here the sample raises) leaves nothing that the next reset's sample could take."""
    core = ScenarioCore(scenarios.REGISTRY[sid], 1)
    ref = ScenarioCore(scenarios.REGISTRY[sid], 1, lean=False)
    a = np.full((1, len(core.external), 2), 0.3)
    core.reset(seed=4)
    for _ in range(3):
        core.step_world(a)

    def fail(*args):
        raise KeyboardInterrupt

    core._sample_one = fail  # the step's sample (SingleWorld._sample_one)
    with pytest.raises(KeyboardInterrupt):
        core.step_world(a)
    del core._sample_one
    assert core._lean.next_row is None
    r1, r2 = core.reset(seed=5), ref.reset(seed=5)
    for r in r1:
        _same(r1[r], r2[r], f"{sid}: obs[{r}] after the interrupted step's reset")
    for _ in range(3):
        core.step_world(a)
        ref.step(a)
    for r in core.obs:
        _same(core.obs[r], ref.obs[r], f"{sid}: obs[{r}] three steps on")
