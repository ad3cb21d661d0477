"""Tabulated lazy charts (tsc_core.semantics.tabulate): the feasible letters and the bank stepped on the table
equal the lazy automaton exactly, on generated letter sequences (feasible ones, and arbitrary
letters that meet -1 cells and states beyond the table)."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from scenarios.base import ScenarioCore
from tsc_core.semantics.bank import MonitorBank
from tsc_core.semantics.tabulate import consistent, feasible_letters, tabulate


def _lazy_charts():
    out = []
    for sid in sorted(scenarios.REGISTRY):
        core = ScenarioCore(scenarios.REGISTRY[sid], 1)
        for name, c in core.compiled.items():
            if not c.uses_table:
                out.append((sid, name))
    return out


LAZY = _lazy_charts()


def test_some_shipped_chart_is_tabulated():
    assert ("zipper_v1", "zipper_script") in LAZY
    core = ScenarioCore(scenarios.REGISTRY["zipper_v1"], 1)
    c = core.chart_index["zipper_script"]
    assert c in core.monitors._tabulated and c not in core.monitors._lazy


def test_difference_constraints():
    # nodes: 0 = the constant 0, 1 = x, 2 = y; an edge (u, v, k, strict) is x_u - x_v < k (<= k)
    assert consistent(2, [(1, 0, 1.0, True), (0, 1, -0.5, False)])  # x < 1, x >= 0.5
    assert not consistent(2, [(1, 0, 1.0, True), (0, 1, -2.0, False)])  # x < 1, x >= 2
    assert consistent(2, [(1, 0, 1.0, False), (0, 1, -1.0, False)])  # x <= 1, x >= 1
    assert not consistent(2, [(1, 0, 1.0, True), (0, 1, -1.0, False)])  # x < 1, x >= 1
    # x - y < 0, y - x < 0: a strict cycle of weight 0
    assert not consistent(3, [(1, 2, 0.0, True), (2, 1, 0.0, True)])
    assert consistent(3, [(1, 2, 0.0, False), (2, 1, 0.0, False)])
    # x < y - 5, y < 3, x > -1: x < -2 and x > -1
    assert not consistent(3, [(1, 2, -5.0, True), (2, 0, 3.0, True), (0, 1, 1.0, True)])


@pytest.mark.parametrize(("sid", "name"), LAZY)
def test_feasible_letters_cover_sampled_states(sid, name):
    """Every letter of a sampled state (boundary values included) is among the feasible letters."""
    cls = scenarios.REGISTRY[sid]
    B = 20000
    core = ScenarioCore(cls, B)
    c = core.chart_index[name]
    feasible = set(feasible_letters(core._bundle.letters, c).tolist())
    rng = np.random.default_rng(11)
    thresholds = np.array([0.0, 270.0, 275.0, 280.0, 291.0, 295.0, 296.0, 300.0, 301.0, 360.0])
    n = len(cls.roles)
    for _ in range(3):
        core._buf[:, 0] = rng.choice(thresholds, (B, n)) + rng.choice([0.0, -5.0, 5.0, -0.5, 0.5, -10.0], (B, n))
        core._buf[:, 1] = rng.choice([-4.5, -4.0, -3.0, -1.0, 0.0, 1.0, 3.0, 4.0, 4.5], (B, n))
        core._buf[:, 0] += np.where(rng.random((B, n)) < 0.3, rng.uniform(-50, 50, (B, n)), 0.0)
        core._sample(None)
        got = set(core.letters[:, c].tolist())
        assert got <= feasible, sorted(got - feasible)
    assert len(feasible) < 1 << len(core.compiled[name].views)  # the analysis rules letters out


def _walk(rng, feasible, n, width):
    """Letter sequences: runs of feasible letters, now and then an arbitrary one."""
    out, cur = [], int(rng.choice(feasible))
    for _ in range(n):
        r = rng.random()
        if r < 0.3:
            cur = int(rng.choice(feasible))
        elif r < 0.33:
            cur = int(rng.integers(width))
        out.append(cur)
    return out


@pytest.mark.parametrize(("sid", "name"), LAZY)
@pytest.mark.parametrize("batch", [1, 4])
def test_tabulated_bank_equals_lazy_bank(sid, name, batch):
    core = ScenarioCore(scenarios.REGISTRY[sid], 1)
    c = core.chart_index[name]
    chart = core.compiled[name]
    feasible = feasible_letters(core._bundle.letters, c)
    tab = tabulate(chart, feasible)
    assert tab is not None
    table_charts = [ch for ch in core.compiled.values() if ch.uses_table][:2]
    charts = [chart, *table_charts]
    widths = [1 << len(ch.views) for ch in charts]
    rng = np.random.default_rng(batch)
    fast = MonitorBank(charts, batch, {0: tab})
    slow = MonitorBank(charts, batch)
    assert not fast._lazy and slow._lazy == [0]
    for episode in range(12):
        fast.reset()
        slow.reset()
        seqs = [[_walk(rng, feasible, 120, widths[0])] + [rng.integers(w, size=120).tolist() for w in widths[1:]]
                for _ in range(batch)]
        for t in range(120):
            letters = np.array([[s[k][t] for k in range(len(charts))] for s in seqs], dtype=np.int64)
            mask = None if batch == 1 or rng.random() < 0.7 else rng.random(batch) < 0.5
            fast.step(letters, mask)
            slow.step(letters, mask)
            where = f"episode {episode} sample {t}"
            assert np.array_equal(fast.state, slow.state), where
            assert np.array_equal(fast.first_violation, slow.first_violation), where
            assert np.array_equal(fast.samples, slow.samples), where
            for prop in ("status", "holds", "can_hold"):
                assert np.array_equal(getattr(fast, prop), getattr(slow, prop)), f"{where} {prop}"
            assert np.array_equal(fast.info_table[fast.global_states()], slow.info_table[slow.global_states()])
    assert (slow.first_violation >= 0).any() or (slow.status != 0).all()


def test_a_state_beyond_the_table_switches_to_lazy():
    """A letter sequence the env cannot produce leads beyond the table: the bank goes on lazily."""
    core = ScenarioCore(scenarios.REGISTRY["zipper_v1"], 1)
    c = core.chart_index["zipper_script"]
    chart = core.compiled["zipper_script"]
    tab = core._bundle.tabulated[c]
    fast, slow = MonitorBank([chart], 1, {0: tab}), MonitorBank([chart], 1)
    rng = np.random.default_rng(5)
    switched = False
    for _ in range(2000):
        a = np.array([[int(rng.integers(1 << len(chart.views)))]])
        fast.step(a)
        slow.step(a)
        assert np.array_equal(fast.state, slow.state) and np.array_equal(fast.status, slow.status)
        switched |= bool(fast._lazy)
        if rng.random() < 0.05:
            fast.reset()
            slow.reset()
    assert switched
