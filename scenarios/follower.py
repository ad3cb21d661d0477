"""What a follower sees of the cars around it, and the RSS braking response (numpy, batched).

Owns the *follower observations* of the traffic roles (``Scenario.followers``, for the zipper
``a`` and ``c``) and the RSS braking rule shared by the scripted reactive drivers
(:mod:`scenarios.zipper.reactive`) and the deployed safety layer (``agents.shield``). Everything is
computed from footprints with the definitions of :mod:`scenarios.safety` (lane bands occupied by
more than ``LANE_OVERLAP``, bumper gaps along x, "ahead" = the other's rear bumper at or beyond
one's own front bumper), so that a follower observes exactly the leader the blame rule and the
stress suite judge it by.

Features of a follower ``i`` (names ``f"{role}.{feature}"``, in this order):

==============  ======================================================================  ==========
feature         meaning                                                                 box
==============  ======================================================================  ==========
``lead_gap``    bumper gap [m] to the nearest vehicle ahead occupying ``i``'s own lane  [0, 100]
                band (the lane of its rear axle); 100 when there is none (or farther)
``lead_closing`` ``v_i - v_leader`` [m/s] (> 0: closing in); 0 when there is none       [-40, 40]
``adj_gap``     the same for the nearest vehicle ahead occupying another lane band      [0, 100]
``adj_closing`` its closing speed [m/s]                                                 [-40, 40]
``merge_dy``    lateral distance [m] between that vehicle's rear axle and ``i``'s;       [0, 8]
                8 when there is none
``merge_vy``    its lateral speed towards ``i``'s lane [m/s] (``v sin(heading)``,       [-10, 10]
                positive = moving towards ``i``); 0 when there is none
==============  ======================================================================  ==========

A vehicle that occupies both bands (a car in the middle of its lane change) is both the own-lane
and the adjacent-lane leader. Where ``i`` occupies only its own lane band, ``lead_gap`` equals
``scenarios.safety.leaders``'s gap (when below the cap); the tests check it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .safety import DEFAULT_RSS, LANE_OVERLAP, RSS, rss_safe_distance, rss_safe_distance_one

__all__ = ["FEATURES", "FEATURE_BOX", "GAP_CAP", "follower_features", "lane_extents_one", "lane_leader_one", "lane_leaders",
           "leader_in_lane_one", "rss_brake", "rss_brake_one"]

GAP_CAP = 100.0  #: [m] gaps beyond it (or no vehicle) read as this
FEATURES = ("lead_gap", "lead_closing", "adj_gap", "adj_closing", "merge_dy", "merge_vy")
FEATURE_BOX = {
    "lead_gap": (0.0, GAP_CAP),
    "lead_closing": (-40.0, 40.0),
    "adj_gap": (0.0, GAP_CAP),
    "adj_closing": (-40.0, 40.0),
    "merge_dy": (0.0, 8.0),
    "merge_vy": (-10.0, 10.0),
}
_LO = np.array([FEATURE_BOX[f][0] for f in FEATURES])
_HI = np.array([FEATURE_BOX[f][1] for f in FEATURES])


def _own_lane(y: np.ndarray, lanes: np.ndarray) -> np.ndarray:
    """Index of the lane whose centre is nearest each rear axle ``y`` (b, R)."""
    centre = 0.5 * (lanes[:, 0] + lanes[:, 1])
    return np.argmin(np.abs(y[..., None] - centre), axis=-1)


def lane_leaders(cx: np.ndarray, cy: np.ndarray, y: np.ndarray, rows: Sequence[int],
                 lanes: Sequence[tuple[float, float]]):
    """Own-lane and adjacent-lane leaders of the vehicles ``rows``.

    ``cx``, ``cy``: footprint corners (b, N, 4); ``y``: rear-axle y (b, N). Returns
    ``(own_gap, own_j, adj_gap, adj_j)``, each (b, R): bumper gaps [m] (``inf`` where none) and
    vehicle indices (``-1`` where none)."""
    lanes = np.asarray(lanes, dtype=np.float64)
    rows = np.asarray(rows, dtype=np.intp)
    # elementwise over the 4 corners (numpy reduces a short last axis slowly)
    x_lo = np.minimum(np.minimum(cx[..., 0], cx[..., 1]), np.minimum(cx[..., 2], cx[..., 3]))
    x_hi = np.maximum(np.maximum(cx[..., 0], cx[..., 1]), np.maximum(cx[..., 2], cx[..., 3]))
    y_lo = np.minimum(np.minimum(cy[..., 0], cy[..., 1]), np.minimum(cy[..., 2], cy[..., 3]))
    y_hi = np.maximum(np.maximum(cy[..., 0], cy[..., 1]), np.maximum(cy[..., 2], cy[..., 3]))
    overlap = np.minimum(y_hi[..., None], lanes[:, 1]) - np.maximum(y_lo[..., None], lanes[:, 0])
    occ = overlap > LANE_OVERLAP  # (b, N, L)
    own = _own_lane(y[:, rows], lanes)  # (b, R)
    gap = x_lo[:, None, :] - x_hi[:, rows, None]  # (b, R, N): j's rear minus i's front
    ahead = gap > -1e-9
    ahead[:, np.arange(len(rows)), rows] = False
    # does j occupy i's own lane, another lane? (b, R, N)
    in_own = np.zeros(gap.shape, dtype=bool)
    for lane in range(len(lanes)):
        in_own |= (own == lane)[:, :, None] & occ[:, None, :, lane]
    in_adj = (occ.sum(-1)[:, None, :] - in_own) > 0
    out = []
    for mask in (ahead & in_own, ahead & in_adj):
        g = np.where(mask, gap, np.inf)
        j = np.argmin(g, axis=-1)
        best = np.take_along_axis(g, j[..., None], axis=-1)[..., 0]
        out += [best, np.where(np.isfinite(best), j, -1)]
    return tuple(out)


def lane_leader_one(x: Sequence[float], y: Sequence[float], cos: Sequence[float], sin: Sequence[float],
                    length: Sequence[float], width: Sequence[float], i: int, lanes: Sequence[tuple[float, float]],
                    wheelbase: float = 2.8) -> tuple[float, int]:
    """The own-lane leader of vehicle ``i`` of one world on Python floats: ``(gap, j)`` equal to
    ``lane_leaders(c[..., 0], c[..., 1], y, [i], lanes)``'s own-lane part (gap ``inf`` and ``j = -1``
    where none) for the footprints ``c = tsc_core.evaluation.geometry.footprint_corners(x, y, heading, length,
    width, wheelbase)`` with ``cos`` / ``sin`` of the headings (numpy's, of the same array).

    The same IEEE operations in the same order as the numpy code (corners, then minima / maxima in
    pairs of pairs, lane overlaps, bumper gaps, the first minimum), for finite inputs; the caller
    checks finiteness (a non-finite value: use the numpy path)."""
    return leader_in_lane_one(lane_extents_one(x, y, cos, sin, length, width, lanes, wheelbase), y, i, lanes)


def lane_extents_one(x: Sequence[float], y: Sequence[float], cos: Sequence[float], sin: Sequence[float],
                     length: Sequence[float], width: Sequence[float], lanes: Sequence[tuple[float, float]],
                     wheelbase: float = 2.8) -> tuple[list, list, list]:
    """The part of :func:`lane_leader_one` that does not depend on the follower ``i``: every
    vehicle's footprint extent in x (``x_lo``, ``x_hi``) and its lane bands (``occ[j][lane]``: the
    footprint overlaps the band by more than ``LANE_OVERLAP``), so that several followers of one
    world share it (:func:`leader_in_lane_one` takes it)."""
    hwb = 0.5 * wheelbase
    x_lo, x_hi, occ = [], [], []
    for k in range(len(x)):
        xk, yk, c, s = x[k], y[k], cos[k], sin[k]
        hl, hw = 0.5 * length[k], 0.5 * width[k]
        am, ap = hwb + hl * -1.0, hwb + hl * 1.0  # half_wb + lx, lx = (0.5 * length) * unit x
        lm, lp = hw * -1.0, hw * 1.0  # ly = (0.5 * width) * unit y
        # corners rear-right, front-right, front-left, rear-left (units (-1,-1), (1,-1), (1,1), (-1,1))
        c0, c1, c2, c3 = xk + c * am - s * lm, xk + c * ap - s * lm, xk + c * ap - s * lp, xk + c * am - s * lp
        d0, d1, d2, d3 = yk + s * am + c * lm, yk + s * ap + c * lm, yk + s * ap + c * lp, yk + s * am + c * lp
        a, b = (c0 if c0 < c1 else c1), (c2 if c2 < c3 else c3)  # np.minimum / np.maximum (second on ties)
        x_lo.append(a if a < b else b)
        a, b = (c0 if c0 > c1 else c1), (c2 if c2 > c3 else c3)
        x_hi.append(a if a > b else b)
        a, b = (d0 if d0 < d1 else d1), (d2 if d2 < d3 else d3)
        ylo = a if a < b else b
        a, b = (d0 if d0 > d1 else d1), (d2 if d2 > d3 else d3)
        yhi = a if a > b else b
        occ.append([(yhi if yhi < hi else hi) - (ylo if ylo > lo else lo) > LANE_OVERLAP for lo, hi in lanes])
    return x_lo, x_hi, occ


def leader_in_lane_one(extents: tuple[list, list, list], y: Sequence[float], i: int,
                       lanes: Sequence[tuple[float, float]]) -> tuple[float, int]:
    """:func:`lane_leader_one`'s own-lane leader of vehicle ``i`` from the world's
    :func:`lane_extents_one`."""
    x_lo, x_hi, occ = extents
    yi = y[i]
    own, best_d = 0, math.inf
    for lane, (lo, hi) in enumerate(lanes):  # argmin: the first minimum
        d = abs(yi - 0.5 * (lo + hi))
        if lane == 0 or d < best_d:
            own, best_d = lane, d
    gap, j_best = math.inf, -1
    xh = x_hi[i]
    for j in range(len(x_lo)):
        if j == i or not occ[j][own]:
            continue
        g = x_lo[j] - xh
        if g > -1e-9 and g < gap:
            gap, j_best = g, j
    return gap, j_best


def follower_features(cx: np.ndarray, cy: np.ndarray, y: np.ndarray, heading: np.ndarray, v: np.ndarray,
                      rows: Sequence[int], lanes: Sequence[tuple[float, float]]) -> np.ndarray:
    """The :data:`FEATURES` of the vehicles ``rows``: (b, R, 6), clipped into :data:`FEATURE_BOX`."""
    rows = np.asarray(rows, dtype=np.intp)
    own_gap, own_j, adj_gap, adj_j = lane_leaders(cx, cy, y, rows, lanes)
    v_i = v[:, rows]
    b = np.arange(v.shape[0])[:, None]
    out = np.empty(own_gap.shape + (len(FEATURES),))
    for k, (g, j) in enumerate(((own_gap, own_j), (adj_gap, adj_j))):
        has = j >= 0
        jj = np.maximum(j, 0)
        out[..., 2 * k] = np.where(has, g, GAP_CAP)
        out[..., 2 * k + 1] = np.where(has, v_i - v[b, jj], 0.0)
    has = adj_j >= 0
    jj = np.maximum(adj_j, 0)
    dy = y[b, jj] - y[:, rows]
    out[..., 4] = np.where(has, np.abs(dy), 8.0)
    toward = -np.sign(dy)  # a vehicle above (dy > 0) moves towards i when its y decreases
    out[..., 5] = np.where(has, toward * v[b, jj] * np.sin(heading[b, jj]), 0.0)
    np.clip(out, _LO, _HI, out=out)
    return out


def rss_brake_one(gap: float, v: float, v_lead: float, accel: float, p: RSS = DEFAULT_RSS, a_min: float = -6.0,
                  standstill_gap: float = 0.0) -> tuple[float, bool]:
    """:func:`rss_brake` of one follower on finite Python floats (``gap`` may be ``inf``: no leader);
    the same operations in the same order. Returns ``(accel, intervened)``."""
    vl = v_lead if gap < math.inf else 0.0
    unsafe = gap < rss_safe_distance_one(v, vl, p) + standstill_gap
    if not unsafe:
        return accel, False
    if gap < v * v / (2.0 * abs(a_min)) - vl * vl / (2.0 * p.b_max) + 1.0:
        return a_min, True
    b = -p.b_min
    return (accel if accel < b else b), True


def rss_brake(gap: np.ndarray, v: np.ndarray, v_lead: np.ndarray, accel: np.ndarray,
              p: RSS = DEFAULT_RSS, a_min: float = -6.0, standstill_gap: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The RSS proper response: where the bumper ``gap`` [m] to the leader is below the RSS safe
    distance for ``(v, v_lead)`` plus ``standstill_gap`` [m] (0: RSS alone, which at a stand is
    0.375 m), the acceleration becomes ``min(accel, -b_min)``, and
    ``a_min`` (full braking) where the gap is also below what braking at ``|a_min|`` from now on
    needs (``v^2 / (2 |a_min|) - v_lead^2 / (2 b_max)`` plus 1 m); elsewhere ``accel`` is kept.
    ``gap = inf`` means no leader. Returns ``(accel, intervened)``."""
    gap = np.asarray(gap, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    vl = np.where(np.isfinite(gap), np.asarray(v_lead, dtype=np.float64), 0.0)
    unsafe = gap < rss_safe_distance(v, vl, p) + standstill_gap
    need_full = gap < v * v / (2.0 * abs(a_min)) - vl * vl / (2.0 * p.b_max) + 1.0
    out = np.where(unsafe, np.minimum(accel, -p.b_min), accel)
    out = np.where(unsafe & need_full, a_min, out)
    return out, unsafe
