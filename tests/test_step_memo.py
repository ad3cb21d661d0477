"""The single-world step's memo (``SingleWorld._sample_one``, ``MonitorBank.advance_one``, the
PettingZoo env's info dicts keyed by ``world_key``) gives the batched path's results bit for bit.

A single-world core with a memo of a few keys only (emptied all the time), and one with the
default size, run seeded episodes with random, extreme and non-finite actions next to a batched
core; monitor states, first violations, sample counts, verdicts, terms, rewards and flags are
compared as raw bytes after every step, and the replay path is checked to have run. Charts on
their lazy automaton and general reward terms keep the memo out of what it cannot decide.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

import scenarios
from scenarios.base import ScenarioCore
from tsc_core.semantics.bank import MonitorBank

SIDS = sorted(scenarios.REGISTRY)


def _same(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape, what
    assert a.tobytes() == b.tobytes(), f"{what}: {a!r} != {b!r}"


def _actions(rng, n_ext):
    a = rng.uniform(-1, 1, size=(1, n_ext, 2)) * np.array([4.0, 0.6])
    k = rng.integers(10)
    if k == 0:
        a *= 10.0
    elif k == 1:
        a[0, rng.integers(n_ext), rng.integers(2)] = rng.choice([np.nan, np.inf, -np.inf])
    elif k == 2:
        a[:] = 0.0
    return a


def _compare(one, ref, where):
    for r in one.roles:
        _same(one.reward[r], ref.reward[r], f"{where} reward[{r}]")
        for name in one.terms[r]:
            _same(one.terms[r][name], ref.terms[r][name], f"{where} term {r}/{name}")
    _same(one.terminated, ref.terminated, f"{where} terminated")
    _same(one.truncated, ref.truncated, f"{where} truncated")
    _same(one.flags, ref.flags, f"{where} flags")
    _same(one.out_of_bounds, ref.out_of_bounds, f"{where} out of bounds")
    m1, m2 = one.monitors, ref.monitors
    _same(m1.state, m2.state, f"{where} monitor states")
    _same(m1.first_violation, m2.first_violation, f"{where} first violations")
    _same(m1.samples, m2.samples, f"{where} samples")
    _same(m1.status, m2.status, f"{where} status")
    for name, v in one.verdicts().items():
        _same(v, ref.verdicts()[name], f"{where} verdict {name}")
    t1, w1 = one.world_values()
    _same(np.array(t1), ref.term_values[:, 0], f"{where} world_values terms")
    _same(np.array(w1), ref.reward_values[:, 0], f"{where} world_values rewards")


def _count_replays(core):
    calls = [0]
    bank = core.monitors
    advance = bank.advance_one

    def counted(row, violated):
        calls[0] += 1
        return advance(row, violated)

    bank.advance_one = counted
    return calls


def _run(one, ref, rng, episodes, where, params_seed=0):
    n_ext = len(one.external)
    steps = 0
    for e in range(episodes):
        seed = int(rng.integers(1 << 30))
        one.reset(seed=seed)
        ref.reset(seed=seed)
        for k in range(int(rng.integers(30, 160))):
            a = _actions(rng, n_ext)
            one.step(a)
            ref.step(a)
            steps += 1
            _compare(one, ref, f"{where} episode {e} step {k}")
            if ref.terminated[0] or ref.truncated[0]:
                break
    return steps


@pytest.mark.parametrize("sid", SIDS)
@pytest.mark.parametrize("memo_max", [1, 3, None])
def test_memo_replays_equal_the_batched_step(sid, memo_max):
    """Every step (replayed or not) equals the batched one; with a tiny memo it is emptied often."""
    cls = scenarios.REGISTRY[sid]
    rng = np.random.default_rng(sum(map(ord, sid)) + (memo_max or 0))
    p = cls.params_cls.from_kwargs(reward_period=int(rng.choice([1, 3, 5])), end_when_decided=bool(memo_max == 3))
    one = ScenarioCore(cls, 1, p)
    ref = ScenarioCore(cls, 1, p, lean=False)
    if memo_max is not None:
        one.MEMO_MAX = memo_max
    replays = _count_replays(one)
    steps = _run(one, ref, rng, 8, f"{sid} memo_max={memo_max}")
    assert len(one._memo) <= (memo_max or one.MEMO_MAX)
    if memo_max is None:
        assert replays[0] > steps // 2, "the memo's replay path ran"
    elif memo_max == 3:
        assert replays[0] > 0


def test_replayed_transition_records_a_first_violation():
    """An episode in which a chart is violated for good, run again after another one: its steps
    are replayed from the memo, and the replay records the first violation at this episode's
    sample, as the batched bank does."""
    cls = scenarios.REGISTRY["zipper_v1"]
    one = ScenarioCore(cls, 1)
    ref = ScenarioCore(cls, 1, lean=False)
    rng = np.random.default_rng(0)
    found = None
    for seed in range(40):  # an episode (seed, actions) with a violation, on the batched core
        ref.reset(seed=seed)
        acts = []
        for _ in range(300):
            acts.append(rng.uniform(-1, 1, (1, 3, 2)) * np.array([4.0, 0.6]))
            ref.step(acts[-1])
            if ref.terminated[0] or ref.truncated[0]:
                break
        if (ref.monitors.first_violation >= 0).any():
            found = (seed, acts)
            break
    assert found is not None
    seed, acts = found
    replays = _count_replays(one)
    for episode, (s, prefix) in enumerate(((seed, 0), (seed + 1, 0), (seed, 0), (seed, 3))):
        one.reset(seed=s)
        ref.reset(seed=s)
        for k, a in enumerate([np.zeros((1, 3, 2))] * prefix + acts):
            one.step(a)
            ref.step(a)
            _compare(one, ref, f"episode {episode} step {k}")
            if ref.terminated[0] or ref.truncated[0]:
                break
        if episode == 2:
            assert replays[0] >= k and (ref.monitors.first_violation >= 0).any()


def test_memo_is_not_used_while_a_chart_is_lazy():
    """Zipper's tabulated script chart stepped on its lazy automaton (no tabulation): the memo
    keeps nothing and the steps still equal the batched ones."""
    cls = scenarios.REGISTRY["zipper_v1"]
    one = ScenarioCore(cls, 1)
    ref = ScenarioCore(cls, 1, lean=False)
    for core in (one, ref):
        core.monitors = MonitorBank(core._bundle.compiled, 1)  # no tabulation: lazy charts
    assert one.monitors._lazy
    replays = _count_replays(one)
    rng = np.random.default_rng(1)
    _run(one, ref, rng, 4, "lazy bank")
    assert not one._memo and replays[0] == 0 and one.world_key() is None


@pytest.mark.parametrize("sid", SIDS)
def test_general_terms_are_computed_every_step(sid):
    """A spec with bonuses and deltas: the memo keeps the monitor transition only (no key for the
    infos), and the terms equal the batched path's."""
    cls = scenarios.REGISTRY[sid]
    role, charts = next(iter(cls.reward_charts.items()))
    spec = f"{role}={charts[0]}*0.3@0.7,20:delta"
    one = ScenarioCore(cls, 1, reward=spec)
    ref = ScenarioCore(cls, 1, reward=spec, lean=False)
    rng = np.random.default_rng(2)
    _run(one, ref, rng, 3, f"{sid} {spec}")
    assert one._memo and all(v[2] is None for v in one._memo.values())
    assert one.world_key() is None
    plain = ScenarioCore(cls, 1)
    plain.reset(seed=0)
    plain.step(np.zeros((1, len(plain.external), 2)))
    assert plain.world_key() is not None


@pytest.mark.parametrize("sid", SIDS)
def test_env_infos_by_key_are_fresh_and_equal_batched(sid):
    """The env's info dicts kept per key: every step's infos equal the batched env's, are new dicts
    (mutating them changes no later step) and the dicts of equal keys are not the same objects."""
    env_a = scenarios.make(sid)
    env_b = scenarios.make(sid)
    env_b.core._lean = None
    rng = np.random.default_rng(9)
    kept, last = [], None
    for seed in (0, 1, 2):
        ia = env_a.reset(seed=seed)[1]
        assert ia == env_b.reset(seed=seed)[1]
        for k in range(120):
            acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) * np.float32(3.0) for a in env_a.agents}
            ra, rb = env_a.step(acts), env_b.step(acts)
            assert ra[1:] == rb[1:]
            for r, info in ra[4].items():
                assert list(info["tsc"]) == env_a._info_keys[r]
                if last is not None and r in last:
                    assert info is not last[r] and info["tsc"] is not last[r]["tsc"]
            last = ra[4]
            if k % 13 == 0:
                kept.append((ra[4], copy.deepcopy(ra[4])))
            for info in ra[4].values():  # a user's edits stay in their own dicts
                info["tsc"]["t"] = -1.0
                info["tsc"]["collision"] = 7
            if not env_a.agents:
                break
    assert env_a._step_infos, "the infos were built from the key cache"
    for infos, snapshot in kept:
        for r in infos:
            assert infos[r]["tsc"]["t"] == -1.0  # the user's edit, nothing else changed it
            snapshot[r]["tsc"]["t"] = -1.0
            snapshot[r]["tsc"]["collision"] = 7
        assert infos == snapshot


def test_step_infos_start_afresh_when_full(monkeypatch):
    """The env's per-key info dicts are bounded (emptied when full) and stay equal to the batched env's."""
    import scenarios.parallel_env as pe

    monkeypatch.setattr(pe, "_INFO_CACHE", 2)
    env_a = scenarios.make("zipper_v1", info_layout="flat")
    env_b = scenarios.make("zipper_v1", info_layout="flat")
    env_b.core._lean = None
    rng = np.random.default_rng(3)
    sizes = set()
    for seed in range(4):
        assert env_a.reset(seed=seed)[1] == env_b.reset(seed=seed)[1]
        while env_a.agents:
            acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) * np.float32(3.0) for a in env_a.agents}
            ra, rb = env_a.step(acts), env_b.step(acts)
            assert ra[1:] == rb[1:]
            sizes.add(len(env_a._step_infos))
    assert max(sizes) <= 2 and 1 in sizes


@pytest.mark.parametrize("sid", SIDS)
def test_env_step_refuses_missing_actions_and_serves_edited_agents(sid):
    """A missing agent's action is a KeyError naming it; with ``agents`` edited by the caller the
    step's dicts have the remaining agents' keys, as the batched env's."""
    env_a = scenarios.make(sid)
    env_b = scenarios.make(sid)
    env_b.core._lean = None
    env_a.reset(seed=1)
    env_b.reset(seed=1)
    acts = {a: np.zeros(2, np.float32) for a in env_a.agents}
    missing = env_a.agents[-1]
    with pytest.raises(KeyError, match=f"missing action for agent '{missing}'"):
        env_a.step({a: v for a, v in acts.items() if a != missing})
    for env in (env_a, env_b):
        env.reset(seed=1)
        env.agents = env.agents[:-1] if len(env.agents) > 1 else list(env.agents)
    for _ in range(30):
        ra, rb = env_a.step(acts), env_b.step(acts)
        for k in range(5):
            assert list(ra[k]) == list(rb[k]) == (env_b.agents or list(rb[k]))
        assert ra[1:] == rb[1:]
        if not env_a.agents:
            break


def test_reset_gives_reset_batch_drivers_their_mask():
    """Drivers with reset_batch get a (B,) bool mask: all True on a full reset, the mask otherwise."""
    cls = scenarios.REGISTRY["overtaking_v0"]
    seen = []

    class Recording:
        def act_batch(self, world, role):
            return np.zeros((len(world.x), 2))

        def reset_batch(self, world, role, mask):
            seen.append((role, np.array(mask)))

    for B in (1, 3):
        seen.clear()
        core = ScenarioCore(cls, B, drivers={"other": Recording()})
        core.reset(seed=0)
        core.step(np.zeros((B, 1, 2)))
        mask = np.arange(B) == B - 1
        core.reset(mask=mask)
        assert [r for r, _ in seen] == ["other", "other"]
        _same(seen[0][1], np.ones(B, dtype=bool), "full reset mask")
        _same(seen[1][1], mask, "masked reset")
        _same(core.steps, (~mask).astype(np.int64), "steps after the masked reset")
        _same(core.t, np.where(mask, 0.0, core.dt), "t after the masked reset")
