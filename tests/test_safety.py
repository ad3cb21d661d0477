"""scenarios.safety on constructed trajectories: every branch of the collision blame rule, near
misses, phantom stops (with and without a leader, a blocked area, a car pulling in alongside)."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.safety import (
    RSS,
    blame_collision,
    footprints,
    leaders,
    near_misses,
    phantom_stops,
    rss_safe_distance,
)
from tsc_core.evaluation.geometry import polygon_distance

LANES = [(-4.0, 0.0), (0.0, 4.0)]  # right, left
DT = 0.1
REAR, FRONT = 0.85, 3.65  # footprint x extent relative to the rear axle (4.5 m car, 2.8 m wheelbase)


def car(x, y, v=None, n=None):
    """A vehicle's trajectory from per-sample x and y (scalars broadcast); v from x unless given."""
    x = np.asarray(x, dtype=float)
    n = n or max(np.size(x), np.size(y))
    x = np.broadcast_to(x, (n,)).astype(float)
    y = np.broadcast_to(np.asarray(y, dtype=float), (n,)).astype(float)
    if v is None:
        v = np.gradient(x, DT) if n > 1 else np.zeros(n)
    v = np.broadcast_to(np.asarray(v, dtype=float), (n,)).astype(float)
    return {"x": x, "y": y, "heading": np.zeros(n), "v": v, "length": np.full(n, 4.5), "width": np.full(n, 1.8)}


def times(n):
    return np.arange(n) * DT


def contact(states, a, b):
    """First sample at which the footprints of a and b touch."""
    fp = footprints(states, (a, b))
    d = polygon_distance(fp.corners[:, 0], fp.corners[:, 1])
    hits = np.flatnonzero(d <= 1e-9)
    assert len(hits), "constructed trajectories never touch"
    return int(hits[0])


def lane_change(n, start, end, y0, y1):
    y = np.full(n, float(y0))
    y[start:end] = np.linspace(y0, y1, end - start)
    y[end:] = y1
    return y


# -- RSS distance ----------------------------------------------------------------------------------


def test_rss_safe_distance_formula_and_clamp():
    p = RSS()
    v_r, v_f = 10.0, 10.0
    hand = v_r * 0.5 + 0.5 * 2.0 * 0.25 + (v_r + 0.5 * 2.0) ** 2 / (2 * 4.0) - v_f**2 / (2 * 6.0)
    assert rss_safe_distance(v_r, v_f, p) == pytest.approx(hand)
    assert rss_safe_distance(0.0, 30.0) == 0.0  # a much faster front car: no distance needed
    d = rss_safe_distance(np.array([5.0, 10.0, 20.0]), 10.0)
    assert np.all(np.diff(d) > 0)  # monotone in the rear car's speed
    assert rss_safe_distance(10.0, 10.0, RSS(rho=1.0)) > rss_safe_distance(10.0, 10.0)


# -- blame ------------------------------------------------------------------------------------------


def test_rear_end_in_a_shared_lane_is_the_followers_fault_whatever_the_pair_order():
    n = 60
    lead = car(50.0 + 5.0 * times(n), -2.0)  # 5 m/s
    foll = car(30.0 + 12.0 * times(n), -2.0)  # 12 m/s, closes 7 m/s
    st = {"a": lead, "c": foll}
    k = contact(st, "a", "c")
    for pair in (("a", "c"), ("c", "a")):
        r = blame_collision(st, times(n), pair, k, LANES)
        assert (r["caused_by"], r["other"], r["rule"], r["tau"]) == ("c", "a", "rear_end", None)
        assert "from behind" in r["why"]


def test_cut_in_below_the_safe_distance_is_the_cut_in_cars_fault():
    n = 80
    t = times(n)
    # b on the left lane 3 m (bumper) ahead of c, both 12 m/s, moves right over samples 5..25, then brakes
    xb = 30.0 + 3.0 + FRONT + REAR + 12.0 * t
    xb[30:] = xb[29] + np.cumsum(np.maximum(12.0 - 6.0 * (t[30:] - t[29]), 0.0) * DT)
    st = {"b": car(xb, lane_change(n, 5, 25, 2.0, -2.0)), "c": car(30.0 + 12.0 * t, -2.0)}
    k = contact(st, "b", "c")
    r = blame_collision(st, t, ("c", "b"), k, LANES)
    assert r["caused_by"] == "b" and r["rule"] == "cut_in_below_safe_distance"
    assert 0.5 < r["tau"] < 2.5
    assert "below the RSS safe distance" in r["why"]


def test_cut_in_at_or_above_the_safe_distance_then_rear_end_is_the_followers_fault():
    n = 200
    t = times(n)
    # b merges 40 m ahead of c (safe distance at 12/12 m/s is about 15 m), then stops hard
    xb = 30.0 + 40.0 + FRONT + REAR + 12.0 * t
    brake = 40
    vb = np.where(t < t[brake], 12.0, np.maximum(12.0 - 6.0 * (t - t[brake]), 0.0))
    xb = xb[0] + np.concatenate([[0.0], np.cumsum(vb[:-1] * DT)])
    st = {"b": car(xb, lane_change(n, 5, 25, 2.0, -2.0), v=vb), "c": car(30.0 + 12.0 * t, -2.0, v=12.0)}
    safe = float(rss_safe_distance(12.0, 12.0))
    assert 40.0 > safe
    k = contact(st, "b", "c")
    r = blame_collision(st, t, ("b", "c"), k, LANES)
    assert (r["caused_by"], r["other"], r["rule"]) == ("c", "b", "rear_end_after_safe_cut_in")


def test_lateral_intrusion_alongside_is_the_entering_cars_fault():
    n = 40
    t = times(n)
    st = {"b": car(40.0 + 12.0 * t, lane_change(n, 5, 35, 2.0, -1.0)), "a": car(41.0 + 12.0 * t, -2.0)}
    k = contact(st, "a", "b")
    r = blame_collision(st, t, ("a", "b"), k, LANES)
    assert (r["caused_by"], r["rule"]) == ("b", "lateral_intrusion")


def test_a_shallow_side_swipe_is_still_a_lateral_intrusion():
    # b reaches only 0.1 m into the right lane (less than LANE_OVERLAP) and swipes c, whose
    # footprint is near the line: judged on any lateral overlap, not as a rear-end
    n = 30
    t = times(n)
    st = {"b": car(40.0 + 12.0 * t, lane_change(n, 5, 25, 2.0, 0.8)), "c": car(38.0 + 12.0 * t, -0.95)}
    k = contact(st, "b", "c")
    r = blame_collision(st, t, ("c", "b"), k, LANES)
    assert (r["caused_by"], r["rule"]) == ("b", "lateral_intrusion")


def test_entering_behind_and_driving_into_the_other_is_the_entering_cars_fault():
    n = 80
    t = times(n)
    # b on the left lane 10 m behind a, moves right, then drives into the slower a from behind
    st = {"a": car(60.0 + 8.0 * t, -2.0), "b": car(60.0 - 10.0 - FRONT - REAR + 14.0 * t, lane_change(n, 2, 12, 2.0, -2.0))}
    k = contact(st, "a", "b")
    r = blame_collision(st, t, ("a", "b"), k, LANES)
    assert (r["caused_by"], r["other"], r["rule"]) == ("b", "a", "rear_end")
    assert r["tau"] is not None and "behind it" in r["why"]


def test_blame_rejects_bad_arguments():
    st = {"a": car(np.zeros(5), -2.0), "b": car(np.zeros(5) + 10, -2.0)}
    with pytest.raises(ValueError, match="two distinct"):
        blame_collision(st, times(5), ("a", "a"), 2, LANES)
    with pytest.raises(ValueError, match="outside"):
        blame_collision(st, times(5), ("a", "b"), 5, LANES)


def test_leaders_ignore_other_lanes_and_cars_alongside():
    n = 3
    st = {"a": car(np.full(n, 100.0), -2.0, v=10.0), "b": car(np.full(n, 100.5), 2.0, v=9.0),
          "c": car(np.full(n, 80.0), -2.0, v=12.0)}
    fp = footprints(st)
    gap, idx, vl = leaders(fp, LANES)
    ia, ib, ic = 0, 1, 2
    assert idx[0, ic] == ia and gap[0, ic] == pytest.approx(100.0 - REAR - (80.0 + FRONT)) and vl[0, ic] == 10.0
    assert idx[0, ia] == -1 and np.isinf(gap[0, ia])  # b is in the other lane
    assert idx[0, ib] == -1


# -- near misses ------------------------------------------------------------------------------------


def test_near_miss_is_a_close_pass_that_never_touches():
    n = 60
    t = times(n)
    # a overtakes b on the next lane with 1 m between the footprints (y distance 2.8 - 1.8)
    st = {"a": car(20.0 + 20.0 * t, 0.9), "b": car(40.0 + 10.0 * t, -1.9), "c": car(np.full(n, 0.0), -2.0)}
    ev = near_misses(st, t)
    assert [e["entities"] for e in ev] == [["a", "b"]]
    assert ev[0]["min_distance"] == pytest.approx(1.0, abs=1e-6)
    assert near_misses(st, t, threshold=0.5) == []
    # the same pass with touching footprints is a collision, not a near miss
    st["a"] = car(20.0 + 20.0 * t, -0.5)
    assert near_misses(st, t, roles=("a", "b")) == []


# -- phantom stops ----------------------------------------------------------------------------------


def _stop_trace(n, x_stop=100.0):
    """A car that arrives at x_stop at 10 m/s, stands still from sample 20 on."""
    t = times(n)
    x = np.minimum(x_stop - 20 * DT * 10.0 + 10.0 * t, x_stop)
    v = np.where(t < t[20], 10.0, 0.0)
    return car(x, -2.0, v=v)


def test_phantom_stop_on_an_empty_road():
    n = 100
    st = {"a": _stop_trace(n), "b": car(np.full(n, 0.0), 2.0, v=10.0)}
    ev = phantom_stops(st, times(n), ["a"], LANES)
    assert ev == [{"t": pytest.approx(2.0), "entity": "a", "duration": pytest.approx(8.0)}]
    # shorter than min_duration: none
    assert phantom_stops(st, times(n), ["a"], LANES, min_duration=9.0) == []


def test_no_phantom_stop_behind_a_leader_but_one_behind_a_far_leader():
    n = 100
    for gap, expect in ((10.0, 0), (50.0, 1)):
        lead = car(np.full(n, 100.0 + FRONT + REAR + gap), -2.0, v=0.0)
        st = {"a": _stop_trace(n), "l": lead}
        assert len(phantom_stops(st, times(n), ["a"], LANES)) == expect, gap


def test_no_phantom_stop_before_a_blocked_area_in_its_lane_but_one_beside_it():
    n = 100
    in_lane = (100.0 + FRONT + 10.0, 160.0, -4.0, 0.0)
    other_lane = (100.0 + FRONT + 10.0, 160.0, 0.0, 4.0)
    st = {"a": _stop_trace(n)}
    assert phantom_stops(st, times(n), ["a"], LANES, blocked=[in_lane]) == []
    assert len(phantom_stops(st, times(n), ["a"], LANES, blocked=[other_lane])) == 1


def test_a_car_pulling_in_alongside_blocks_the_way_but_one_in_the_other_lane_does_not():
    n = 100
    for y_b, expect in ((-0.3, 0), (2.0, 1)):  # straddling into a's lane vs keeping its own lane
        st = {"a": _stop_trace(n), "b": car(np.full(n, 101.0), y_b, v=0.0)}
        assert len(phantom_stops(st, times(n), ["a"], LANES)) == expect, y_b
    with pytest.raises(ValueError, match="no vehicle 'z'"):
        phantom_stops(st, times(n), ["z"], LANES)
