"""The no-stop-on-a-free-way charts ``zipper_flow_a`` / ``zipper_flow_c`` against the bench's
phantom-stop rule (:func:`scenarios.safety.phantom_stops`): at every sample of generated states
with the cars at heading 0, the chart's view fails exactly where the rule sees the car stopped
(v < 1 m/s) on a free way."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from scenarios import safety

Z = scenarios.get("zipper_v1")
WORKS = (300.0, 360.0, 0.0, 4.0)


@pytest.mark.parametrize("role", ["a", "c"])
def test_flow_chart_is_the_phantom_stop_rule_sample_by_sample(role):
    n = 4000
    rng = np.random.default_rng(11 if role == "a" else 12)
    core = scenarios.ScenarioCore(Z, n, Z.params_cls(), external=("a", "b", "c"))
    core.reset(seed=0)
    x0 = rng.uniform(200.0, 380.0, n)
    states = {}
    for r in "abc":
        if r == role:
            x = x0
        else:  # close ahead or behind, so that the 30 m horizon matters
            x = x0 + rng.uniform(-40.0, 60.0, n) * (rng.uniform(size=n) < 0.8) + 500.0 * (rng.uniform(size=n) >= 0.8)
        y = rng.choice([-2.0, 2.0, -0.5, 0.5, -3.5, 3.5, 0.0], n) + rng.uniform(-0.3, 0.3, n)
        v = np.where(rng.uniform(size=n) < 0.6, rng.uniform(0.0, 1.5, n), rng.uniform(1.0, 20.0, n))
        states[r] = {"x": x, "y": y, "heading": np.zeros(n), "v": v}
        i = core.role_index[r]
        core._buf[:, :4, i] = np.stack([x, y, np.zeros(n), v], axis=1)
    vals, _ = core.compiled[f"zipper_flow_{role}"].view_values(core.signals)
    holds = np.broadcast_to(np.asarray(vals[0]).reshape(-1), (n,))
    # the rule per sample: each sample its own one-sample "trace" (min_duration 0 counts every stop)
    t = np.arange(n) * 1e-9  # one trace of n samples would join runs; judge each sample alone instead
    stopped_free = np.zeros(n, dtype=bool)
    for k in range(n):
        one = {r: {a: s[a][k:k + 1] for a in s} for r, s in states.items()}
        stopped_free[k] = bool(safety.phantom_stops(one, t[k:k + 1], [role], Z.lanes, [WORKS], min_duration=0.0))
    assert np.array_equal(holds, ~stopped_free)
    assert 200 < stopped_free.sum() < n - 200  # both outcomes are well represented


@pytest.mark.parametrize("role", ["a", "c"])
def test_speed_chart_holds_exactly_at_or_below_60_kmh_for_its_own_role(role):
    core = scenarios.ScenarioCore(Z, 5, Z.params_cls(), external=("a", "b", "c"))
    core.reset(seed=0)
    for r in "abc":
        core._buf[:, 3, core.role_index[r]] = [0.0, 16.0, 16.67, 16.68, 30.0] if r == role else 30.0
    vals, _ = core.compiled[f"zipper_speed_{role}"].view_values(core.signals)
    assert np.broadcast_to(np.asarray(vals[0]).reshape(-1), (5,)).tolist() == [True, True, True, False, False]


@pytest.mark.parametrize("role", ["a", "c"])
def test_resume_chart_asks_for_8_ms_past_the_works_start_on_a_free_way_only(role):
    """Before the works anything goes; past their start (front bumper at x >= 300) the car drives
    at least 8 m/s unless a car ahead in its lane band is within 30 m (the flow chart's exemption)."""
    other = "b" if role != "b" else "a"
    cases = [  # (x of the role's rear axle, its v, the other's x in the same lane band)
        (200.0, 0.0, 900.0, True),  # before the works: a stop is the flow chart's business
        (296.0, 7.0, 900.0, True),  # front at 299.65: not yet past the start
        (296.5, 7.0, 900.0, False),  # front at 300.15, free way, too slow
        (320.0, 8.0, 900.0, True),
        (320.0, 2.0, 340.0, True),  # a car 20 m ahead: the way is not free
        (320.0, 2.0, 360.0, False),  # 40 m ahead: free
    ]
    n = len(cases)
    core = scenarios.ScenarioCore(Z, n, Z.params_cls(), external=("a", "b", "c"))
    core.reset(seed=0)
    for r in "abc":
        i = core.role_index[r]
        if r == role:
            core._buf[:, :4, i] = [[x, -2.0, 0.0, v] for x, v, _, _ in cases]
        elif r == other:
            core._buf[:, :4, i] = [[xo, -2.0, 0.0, 0.0] for _, _, xo, _ in cases]
        else:
            core._buf[:, :4, i] = [[900.0, 2.0, 0.0, 10.0]] * n  # far ahead, other lane
    vals, _ = core.compiled[f"zipper_resume_{role}"].view_values(core.signals)
    assert np.broadcast_to(np.asarray(vals[0]).reshape(-1), (n,)).tolist() == [c[3] for c in cases]
