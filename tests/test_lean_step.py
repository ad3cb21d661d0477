"""The lean B = 1 step (scenarios.lean) equals the batched path bit for bit, for every scenario.

Two B = 1 cores of the same scenario, one on the lean path and one on the batched path, get the
same seeds and actions (random, some extreme, some non-finite) and the same state perturbations
(vehicles teleported next to each other, onto the road edge and into blocked areas, so that
collisions, refinements near 0 and the fallbacks run); every output is compared as raw bytes.
"""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from scenarios.base import ScenarioCore


def _same(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape, what
    assert a.tobytes() == b.tobytes(), f"{what}: {a} != {b}"


def _compare(lean: ScenarioCore, ref: ScenarioCore, where: str) -> None:
    for r in lean.roles:
        _same(lean.obs[r], ref.obs[r], f"{where} obs[{r}]")
        _same(lean.reward[r], ref.reward[r], f"{where} reward[{r}]")
        for name in lean.terms[r]:
            _same(lean.terms[r][name], ref.terms[r][name], f"{where} term {r}/{name}")
    for name in ("_buf", "margins", "view_values", "letters", "terminated", "truncated", "t", "steps", "out_of_bounds"):
        _same(getattr(lean, name), getattr(ref, name), f"{where} {name}")
    _same(lean.flags, ref.flags, f"{where} flags")
    _same(lean._S.values, ref._S.values, f"{where} atom values")
    _same(lean._S.M, ref._S.M, f"{where} margins + state + features")
    _same(lean.monitors.state, ref.monitors.state, f"{where} monitor states")
    _same(lean.monitors.first_violation, ref.monitors.first_violation, f"{where} first violations")
    for name, v in lean.verdicts().items():
        _same(v, ref.verdicts()[name], f"{where} verdict {name}")


def _perturb(rng, core_a, core_b):
    """The same random teleport in both cores: a vehicle next to another, on an edge, or anywhere."""
    n = len(core_a.roles)
    buf = core_a._buf[0, :4].copy()
    i = int(rng.integers(n))
    kind = rng.integers(4)
    if kind == 0 and n > 1:  # touching or overlapping another vehicle
        j = (i + 1 + int(rng.integers(n - 1))) % n
        buf[0, i] = buf[0, j] + rng.choice([-4.5, -4.4, 0.0, 4.4, 4.5, 4.500000000000001])
        buf[1, i] = buf[1, j] + rng.choice([0.0, 1.8, -1.8, 1.7999999999999998, 0.5])
        buf[2, i] = rng.choice([0.0, buf[2, j], 0.3])
    elif kind == 1:  # on the road edge / a lane boundary
        buf[1, i] = rng.choice([-4.0 + 0.9, 4.0 - 0.9, 0.0, 0.9, -0.9, 3.0])
        buf[2, i] = rng.choice([0.0, -0.0, 1e-17])
    elif kind == 2:
        buf[0, i] += rng.normal(0, 30)
        buf[1, i] += rng.normal(0, 1.5)
    else:
        buf[3, i] = rng.choice([0.0, 30.0, rng.uniform(0, 20)])
    for c in (core_a, core_b):
        c._buf[0, :4] = buf
        c._sample(None)


@pytest.mark.parametrize("sid", sorted(scenarios.REGISTRY))
def test_lean_equals_batched(sid):
    cls = scenarios.REGISTRY[sid]
    lean = ScenarioCore(cls, 1, lean=True)
    ref = ScenarioCore(cls, 1, lean=False)
    assert lean._lean is not None and ref._lean is None
    rng = np.random.default_rng(sum(map(ord, sid)))
    n_ext = len(lean.external)
    steps = 0
    for episode in range(60):
        if steps >= 400:
            break
        seed = 100 + episode
        lean.reset(seed=seed)
        ref.reset(seed=seed)
        _compare(lean, ref, f"{sid} reset {seed}")
        for t in range(150):
            a = rng.uniform(-1, 1, (1, n_ext, 2)) * np.array([4.0, 0.2])
            if rng.random() < 0.05:
                a *= 100.0  # beyond the actuator limits
            if rng.random() < 0.01:
                a[0, 0, 0] = np.nan  # the fallback path
            lean.step(a)
            ref.step(a)
            steps += 1
            where = f"{sid} episode {episode} step {t}"
            _compare(lean, ref, where)
            if rng.random() < 0.1:
                _perturb(rng, lean, ref)
                _compare(lean, ref, where + " (perturbed)")
            if lean.terminated[0] or lean.truncated[0]:
                break
    assert steps >= 400


@pytest.mark.parametrize("sid", sorted(scenarios.REGISTRY))
def test_env_lean_equals_batched(sid):
    """The PettingZoo env (lean by default) gives the batched env's observations, rewards and infos."""
    env_a = scenarios.make(sid)
    env_b = scenarios.make(sid)
    env_b.core._lean = None
    assert env_a.core._lean is not None
    rng = np.random.default_rng(7)
    for seed in (0, 1):
        oa, ia = env_a.reset(seed=seed)
        ob, ib = env_b.reset(seed=seed)
        assert ia == ib
        for _ in range(120):
            acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) * np.float32(3.0) for a in env_a.agents}
            ra = env_a.step(acts)
            rb = env_b.step(acts)
            for k in (0, 1, 2, 3, 4):
                assert ra[k].keys() == rb[k].keys()
            for r in ra[0]:
                assert ra[0][r].tobytes() == rb[0][r].tobytes()
            assert ra[1:] == rb[1:]
            if not env_a.agents:
                break


def test_lean_needs_one_world():
    with pytest.raises(ValueError, match="lean path steps one world"):
        ScenarioCore(scenarios.REGISTRY["overtaking_v0"], 2, lean=True)
    assert ScenarioCore(scenarios.REGISTRY["overtaking_v0"], 2)._lean is None


@pytest.mark.parametrize("sid", sorted(scenarios.REGISTRY))
def test_bank_single_world_equals_batched(sid):
    """MonitorBank's B = 1 step on Python ints equals world 0 of the batched step (random letters)."""
    from tsc_core.bank import MonitorBank

    core = ScenarioCore(scenarios.REGISTRY[sid], 1)
    charts = [c for c in core.compiled.values() if c.uses_table]
    one, many = MonitorBank(charts, 1), MonitorBank(charts, 3)
    rng = np.random.default_rng(3)
    width = np.array([1 << len(c.views) for c in charts])
    for t in range(400):
        if t % 97 == 0:
            one.reset()
            many.reset()
        letters = (rng.random((3, len(charts))) * width).astype(np.int64)
        if rng.random() < 0.5:  # long runs of one letter reach the absorbing states
            letters[:] = letters[:1]
        one.step(letters[:1])
        many.step(letters)
        _same(one.state[0], many.state[0], f"{sid} state at {t}")
        _same(one.first_violation[0], many.first_violation[0], f"{sid} first violation at {t}")
        _same(one.samples, many.samples[:1], "samples")
        _same(one.status, many.status[:1], "status")
    assert (many.first_violation >= 0).any()
