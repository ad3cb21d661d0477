"""The general reward terms' levels on the single-world path (``RewardTerms._levels_one``, read by
``RewardTerms.compute_one``) equal the batched numpy code (``RewardTerms._levels`` / ``compute``)
bit for bit, for every registered scenario.

Specs: each shipped checkpoint's own (its ``meta.json`` config, as the bench reads it), the bench's
mix of them (every role its own checkpoint's terms) and generated ones (robustness and hold
bonuses at tiny to large scales, weights including 0 and negative, delta, violated values, paper
terms with a weight), under both reward modes and several reward periods. Episodes are seeded,
with random, out-of-limit and non-finite actions (so margins go nan and inf and charts get
violated). After every step of a ``B = 1`` core (the single-world path), the step's terms are
compared with :meth:`RewardTerms.compute` from the same previous levels, and ``_levels_one`` with
``_levels``, as raw bytes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import scenarios
from scenarios.base import ScenarioCore
from scenarios.reward_spec import ChartTerm, RewardSpec, RewardSpecError

SIDS = sorted(scenarios.REGISTRY)
CHECKPOINTS = Path(__file__).resolve().parents[1] / "agents" / "checkpoints"


def _same(a, b, what):
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape, what
    assert a.tobytes() == b.tobytes(), f"{what}: {a!r} != {b!r}"


def _shipped(sid):
    """(spec, reward_mode) of each shipped checkpoint of ``sid``, then the bench's mix (every role
    with a checkpoint on its own checkpoint's terms)."""
    out, mixed = [], []
    for meta in sorted((CHECKPOINTS / sid).glob("*/meta.json")):
        config = json.loads(meta.read_text())["config"] or {}
        spec = RewardSpec.from_checkpoint_config(config, str(meta))
        mode = (config.get("scenario_params") or {}).get("reward_mode", "paper")
        out.append((spec, mode))
        own = spec.role_terms(meta.parent.name)
        if own is not None:
            mixed.append((meta.parent.name, own))
    if mixed:
        out.append((RewardSpec(tuple(mixed)), "progress"))
    return out


def _generated(sid, rng, n):
    """``n`` random specs with general terms on every role's reward charts (kept where accepted)."""
    cls = scenarios.REGISTRY[sid]
    out = []
    while len(out) < n:
        terms = []
        for r, charts in cls.reward_charts.items():
            ts = []
            for c in charts:
                paper = rng.random() < 0.15
                ts.append(ChartTerm(
                    c,
                    shaping=0.0 if paper or rng.random() < 0.3 else float(rng.choice([0.1, 2.0, rng.uniform(0, 5)])),
                    scale=float(rng.choice([1e-3, 0.7, 30.0, 300.0, rng.uniform(0.01, 100)])),
                    weight=float(rng.choice([1.0, 0.0, -0.6, rng.uniform(-3, 3)])),
                    delta=bool(rng.random() < 0.4),
                    violated=float(rng.choice([-1.0, 0.0, -0.0, 0.25, rng.uniform(-2, 2)])),
                    hold=0.0 if paper or rng.random() < 0.3 else float(rng.choice([0.5, rng.uniform(0, 2)])),
                    hold_scale=float(rng.choice([1.0, 1e-3, rng.uniform(0.1, 50)])),
                    paper=paper,
                    accept=0.0 if paper or rng.random() < 0.5 else float(rng.choice([1.0, rng.uniform(-3, 10)])),
                ))
            terms.append((r, tuple(ts)))
        spec = RewardSpec(tuple(terms))
        mode = str(rng.choice(["paper", "progress"]))
        try:
            ScenarioCore(cls, 1, cls.params_cls.from_kwargs(reward_mode=mode), reward=spec)
        except RewardSpecError:
            continue
        out.append((spec, mode))
    return out


def _actions(rng, n_ext):
    a = rng.normal(0, 1, size=(1, n_ext, 2)) * np.array([3.0, 0.4])
    k = rng.integers(10)
    if k == 0:
        a *= 20.0
    elif k == 1:
        a[0, rng.integers(n_ext), rng.integers(2)] = rng.choice([np.nan, np.inf, -np.inf])
    return a


@pytest.mark.parametrize("sid", SIDS)
def test_levels_one_equal_batched_levels(sid):
    rng = np.random.default_rng(sum(map(ord, sid)) + 15)
    cls = scenarios.REGISTRY[sid]
    specs = _shipped(sid) + _generated(sid, rng, 4)
    checked = bonus_steps = 0
    for spec, mode in specs:
        p = cls.params_cls.from_kwargs(reward_mode=mode, reward_period=int(rng.choice([1, 2, 5])))
        core = ScenarioCore(cls, 1, p, reward=spec)
        rt = core._rt
        assert core._lean is not None
        n_ext = len(core.external)
        for _ in range(2):
            core.reset(seed=int(rng.integers(1 << 30)))
            for k in range(int(rng.integers(30, 90))):
                before = rt._level.copy()
                core.step(_actions(rng, n_ext) if n_ext else None)  # compute_one, from `before`
                where = f"{sid} mode={mode} spec={spec.to_text()!r} step {k}"
                one_terms, one_rewards, one_level = core.term_values.copy(), core.reward_values.copy(), rt._level
                _same(rt._levels_one(core), rt._levels(core)[:, 0], f"{where}: levels")
                rt._level = before
                T, R = rt.compute(core)
                _same(one_terms, T, f"{where}: terms")
                _same(one_rewards, R, f"{where}: rewards")
                _same(one_level, rt._level, f"{where}: kept levels")
                checked += 1
                bonus_steps += any(g.term.shaping or g.term.hold for g in rt._general)
                if core.terminated[0] or core.truncated[0]:
                    break
    assert checked > 200 and bonus_steps > 100


@pytest.mark.parametrize("sid", SIDS)
def test_levels_one_on_generated_atoms(sid):
    """Out of distribution: the atoms' margins and values of real monitor states replaced by
    generated ones (nan, -nan, +-inf, +-0.0, ties, values that disagree with their margins) in
    every combination the views meet; ``_levels_one`` equals ``_levels`` bit for bit."""
    rng = np.random.default_rng(sum(map(ord, sid)) + 150)
    cls = scenarios.REGISTRY[sid]
    pool = np.array([np.nan, -np.nan, np.inf, -np.inf, 0.0, -0.0, 0.5, -0.5, 1e-300, 3.0, -7.25, 40.0, 1.5e308])
    checked = 0
    for spec, mode in _shipped(sid) + _generated(sid, rng, 3):
        core = ScenarioCore(cls, 1, cls.params_cls.from_kwargs(reward_mode=mode), reward=spec)
        rt = core._rt
        if not len(rt._one_cols):
            continue
        core.reset(seed=int(rng.integers(1 << 30)))
        n_ext = len(core.external)
        for k in range(40):
            core.step(_actions(rng, n_ext) if n_ext else None)
            if core.terminated[0] or core.truncated[0]:
                core.reset(seed=int(rng.integers(1 << 30)))
            cols = rt._one_cols
            for _ in range(5):
                m = rng.choice(pool, size=len(cols)) if rng.random() < 0.7 else rng.normal(0, 2, size=len(cols))
                core.margins[0, cols] = m
                core.atom_values[0, cols] = rng.random(len(cols)) < 0.5
                _same(rt._levels_one(core), rt._levels(core)[:, 0], f"{sid} mode={mode} spec={spec.to_text()!r}"
                      f" step {k} margins={m.tolist()}")
                checked += 1
    assert checked >= 100
