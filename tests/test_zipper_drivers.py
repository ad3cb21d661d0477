"""Scripted drivers: the charts tell the compliant drivers from the violators (whole episodes)."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios

B = 8  # worlds = seeds per case


def run(sid: str, drivers: dict, **params):
    """Run B worlds (seeds 100..) to their end; verdicts, final node values and safety flags per world."""
    core = scenarios.make_batched(sid, B, drivers=drivers, **params)
    core.reset(seed=100)
    done = np.zeros(B, dtype=bool)
    verdict = {n: np.empty(B, dtype=object) for n in core.chart_names}
    collided = np.zeros(B, dtype=bool)
    blocked = np.zeros(B, dtype=bool)
    q_ever = np.zeros(B, dtype=bool)
    q_view = None
    if sid == "zipper_v1":
        rule = core.compiled["zipper_rule"]
        q_view = core._bundle.letters.chart_views[core.chart_index["zipper_rule"]][rule.node_names.index("Q")]
    while not done.all():
        r = core.step(np.zeros((B, len(core.external), 2)))
        live = ~done
        collided |= core.collision.any(axis=1) & live
        blocked |= core.blocked.any(axis=1) & live
        if q_view is not None:
            q_ever |= core.view_values[:, q_view] & live
        end = (r.terminated | r.truncated) & live
        for n, v in core.verdicts().items():
            verdict[n][end] = v[end]
        done |= end
    return verdict, collided, blocked, q_ever


COMPLIANT = {"a": "compliant", "b": "compliant", "c": "compliant"}


def test_compliant_trio_satisfies_rule_and_script():
    verdict, collided, blocked, _ = run("zipper_v1", COMPLIANT)
    assert not collided.any() and not blocked.any()
    for chart in ("zipper_rule", "zipper_script", "zipper_a", "zipper_b", "zipper_c"):
        assert (verdict[chart] == "satisfied").all(), (chart, verdict[chart])


@pytest.mark.parametrize("b", ["late", "never"])
def test_b_in_the_works_violates_nw(b):
    verdict, collided, blocked, _ = run("zipper_v1", dict(COMPLIANT, b=b))
    assert blocked.all() and not collided.any()  # NW: b's footprint reached the works
    assert (verdict["zipper_rule"] == "violated").all()
    assert (verdict["zipper_script"] == "violated").all()


def test_b_cut_in_violates_the_order():
    verdict, collided, blocked, q_ever = run("zipper_v1", dict(COMPLIANT, b="cut_in"))
    assert not collided.any() and not blocked.any()  # NW holds throughout ...
    assert not q_ever.any()  # ... but the queue a, b, c never forms
    assert (verdict["zipper_rule"] == "violated").all()


def test_c_closing_the_gap_violates_the_rule():
    verdict, collided, blocked, q_ever = run("zipper_v1", dict(COMPLIANT, c="closes_gap"))
    assert not collided.any() and not blocked.any()
    assert not q_ever.any()
    assert (verdict["zipper_rule"] == "violated").all()


@pytest.mark.parametrize("other_speed", [0.0, 10.0])
def test_overtaking_compliant_satisfies_fig1(other_speed):
    verdict, collided, _, _ = run("overtaking_v0", {"ego": "compliant"}, other_speed=other_speed)
    assert not collided.any()
    assert (verdict["overtaking"] == "satisfied").all()


def test_overtaking_violator_violates_fig1():
    verdict, collided, _, _ = run("overtaking_v0", {"ego": "never_rejoins"})
    assert not collided.any()
    assert (verdict["overtaking"] == "violated").all()


def test_driver_as_controller_matches_batched_driver():
    """The per-episode Controller form of a driver drives exactly like the in-core form."""
    from scenarios.drivers import DRIVERS

    a = scenarios.make("zipper_v1", controllers={"b": DRIVERS["zipper_v1"]["b"]["compliant"].as_controller()})
    b = scenarios.make("zipper_v1", controllers={"b": "compliant"})
    oa, _ = a.reset(seed=4)
    ob, _ = b.reset(seed=4)
    for _ in range(300):
        act = {r: np.array([0.5, 0.0], dtype=np.float32) for r in a.agents}
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(act)
        for r in oa:
            assert np.allclose(oa[r], ob[r], atol=1e-6) and ra[r] == rb[r]
