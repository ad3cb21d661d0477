"""Safety notions shared by the bench, the stress suite and training (numpy only, no torch).

One place for what "careful traffic" means, so that the blame in a report, the stress suite's
counts and the training signals use the same definitions:

- :func:`rss_safe_distance`: the RSS safe longitudinal distance (Shalev-Shwartz, Shammah and
  Shashua 2017, "On a formal model of safe and scalable self-driving cars", Def. 1) between a rear
  car at ``v_rear`` and a front car at ``v_front``: the rear car may accelerate at up to
  ``a_accel`` during its response time ``rho``, then brakes at least ``b_min``; the front car
  brakes at most ``b_max`` (the bicycle model's limit, 6 m/s^2):

      d_min = max(0, v_r rho + a_accel rho^2 / 2 + (v_r + rho a_accel)^2 / (2 b_min) - v_f^2 / (2 b_max))

- lane bands: a vehicle *occupies* a lane when its footprint's lateral extent overlaps the
  lane's band ``(y_min, y_max)`` by more than ``LANE_OVERLAP`` (0.2 m);
- :func:`leaders`: per vehicle and sample, the nearest vehicle ahead (bumper to bumper, along x)
  that shares a lane band with it, its gap and its speed;
- :func:`blame_collision`: who caused a vehicle-vehicle collision, by the rule of docs/design.md
  sec. 7 (see its docstring);
- :func:`near_misses`: pairs whose footprints came closer than ``2 m`` without touching;
- :func:`phantom_stops`: a vehicle that stands (``v < 1 m/s`` for at least 2 s) while its way is
  free (no vehicle sharing its lane band whose front is ahead of its own front, and no blocked
  area, within 30 m ahead).

Trajectories are ``states[role][attr]`` arrays of shape ``(n,)`` (``x``, ``y`` rear-axle centre,
``heading``, ``v``, ``length``, ``width``; optional ``wheelbase``, default 2.8 m) with sample times
``t`` of shape ``(n,)``, as in the bench's episode records. Roads are assumed to run along +x.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from tsc_core.evaluation.geometry import footprint_corners, polygon_distance

__all__ = [
    "LANE_OVERLAP",
    "RSS",
    "Footprints",
    "blame_collision",
    "footprints",
    "leaders",
    "near_misses",
    "phantom_stops",
    "rss_safe_distance",
    "rss_safe_distance_one",
]

LANE_OVERLAP = 0.2  # [m] lateral overlap with a lane band that counts as occupying it


@dataclass(frozen=True)
class RSS:
    """RSS parameters: response time ``rho`` [s], the rear car's acceleration during it
    ``a_accel`` [m/s^2], its committed braking ``b_min`` [m/s^2], the front car's hardest braking
    ``b_max`` [m/s^2] (the bicycle model's limit)."""

    rho: float = 0.5
    a_accel: float = 2.0
    b_min: float = 4.0
    b_max: float = 6.0


DEFAULT_RSS = RSS()


def rss_safe_distance(v_rear, v_front, p: RSS = DEFAULT_RSS) -> np.ndarray:
    """RSS safe longitudinal (bumper) distance [m] for speeds [m/s]; broadcasts, ``>= 0``."""
    v_r = np.asarray(v_rear, dtype=np.float64)
    v_f = np.asarray(v_front, dtype=np.float64)
    v_resp = v_r + p.rho * p.a_accel
    d = v_r * p.rho + 0.5 * p.a_accel * p.rho**2 + v_resp**2 / (2.0 * p.b_min) - v_f**2 / (2.0 * p.b_max)
    return np.maximum(d, 0.0)


def rss_safe_distance_one(v_rear: float, v_front: float, p: RSS = DEFAULT_RSS) -> float:
    """:func:`rss_safe_distance` of Python floats: the same operations in the same order (numpy's
    ``a ** 2`` of an array is ``a * a``; ``np.maximum(d, 0.0)`` picks 0.0 on ties)."""
    v_resp = v_rear + p.rho * p.a_accel
    d = v_rear * p.rho + 0.5 * p.a_accel * p.rho**2 + v_resp * v_resp / (2.0 * p.b_min) - v_front * v_front / (2.0 * p.b_max)
    return d if d > 0.0 else 0.0


@dataclass(frozen=True)
class Footprints:
    """Per-sample footprint data of ``N`` vehicles over ``n`` samples (arrays ``(n, N)``)."""

    roles: tuple[str, ...]
    corners: np.ndarray  # (n, N, 4, 2)
    x_lo: np.ndarray  # rear bumper x
    x_hi: np.ndarray  # front bumper x
    y_lo: np.ndarray
    y_hi: np.ndarray
    v: np.ndarray


def footprints(states: Mapping[str, Mapping[str, np.ndarray]], roles: Sequence[str] | None = None) -> Footprints:
    """Footprints of the vehicles ``roles`` (default: all, in ``states`` order)."""
    roles = tuple(roles if roles is not None else states)

    def col(attr: str, default: float) -> np.ndarray:
        n = len(states[roles[0]]["x"])
        return np.stack([np.asarray(states[r].get(attr, np.full(n, default)), dtype=np.float64) for r in roles], axis=1)

    c = footprint_corners(col("x", 0.0), col("y", 0.0), col("heading", 0.0), col("length", 4.5), col("width", 1.8),
                          col("wheelbase", 2.8))
    return Footprints(roles, c, c[..., 0].min(-1), c[..., 0].max(-1), c[..., 1].min(-1), c[..., 1].max(-1), col("v", 0.0))


def occupancy(fp: Footprints, lanes: Sequence[tuple[float, float]], min_overlap: float = LANE_OVERLAP) -> np.ndarray:
    """``(n, N, n_lanes)``: does each footprint overlap each lane band by more than ``min_overlap`` [m]?"""
    if len(lanes) == 0:
        raise ValueError("need at least one lane band (y_min, y_max)")
    lo = np.array([a for a, _ in lanes], dtype=np.float64)
    hi = np.array([b for _, b in lanes], dtype=np.float64)
    overlap = np.minimum(fp.y_hi[..., None], hi) - np.maximum(fp.y_lo[..., None], lo)
    return overlap > min_overlap


def shares_lane(occ: np.ndarray) -> np.ndarray:
    """``(n, N, N)``: do vehicles i and j occupy a common lane band?"""
    return (occ[:, :, None, :] & occ[:, None, :, :]).any(-1)


def leaders(fp: Footprints, lanes: Sequence[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest vehicle ahead sharing a lane band: ``(gap, index, v_leader)``, each ``(n, N)``.

    ``gap`` is the bumper gap along x [m] (``inf`` and index ``-1`` where there is none; a vehicle
    whose rear bumper is behind the other's front bumper and whose rear axle is ahead is not
    "ahead" but alongside, and does not count)."""
    occ = occupancy(fp, lanes)
    share = shares_lane(occ)
    n, N = fp.x_lo.shape
    gap = fp.x_lo[:, None, :] - fp.x_hi[:, :, None]  # (n, i, j): j's rear minus i's front
    ahead = share & (gap > -1e-9)
    idx = np.arange(N)
    ahead[:, idx, idx] = False
    g = np.where(ahead, gap, np.inf)
    j = np.argmin(g, axis=2)
    best = np.take_along_axis(g, j[..., None], axis=2)[..., 0]
    j = np.where(np.isfinite(best), j, -1)
    vl = np.where(j >= 0, np.take_along_axis(fp.v, np.maximum(j, 0), axis=1), np.nan)
    return best, j, vl


def blame_collision(
    states: Mapping[str, Mapping[str, np.ndarray]],
    t: np.ndarray,
    pair: tuple[str, str],
    k: int,
    lanes: Sequence[tuple[float, float]],
    rss: RSS = DEFAULT_RSS,
) -> dict:
    """Who caused the collision of ``pair`` at sample ``k``, and why (a dict for the report).

    The rule (docs/design.md sec. 7, RSS-style):

    1. Find ``tau``, the sample at which the two last began to share a lane band (their footprints
       both occupy one lane, by more than ``LANE_OVERLAP``; if at the contact sample ``k`` they do
       not, as in a side-swipe where one reaches only a few centimetres into the other's lane, by
       any overlap). If they shared one from the first sample on, the collision is a *rear-end*:
       the vehicle behind (smaller rear-bumper x at ``k``) caused it (``rear_end``; likewise,
       degenerate, when they share no lane band even at contact, off the road).
    2. Otherwise the vehicle that entered the shared band at ``tau`` (it occupied the lane at
       ``tau`` but not at ``tau - 1``; if both did, the one with the larger lateral speed) moved
       laterally into the other's lane band:
       - if at ``tau`` the two overlapped longitudinally (side by side), the entering vehicle
         caused it (``lateral_intrusion``);
       - if the entering vehicle was ahead and its bumper gap at ``tau`` was below the RSS safe
         distance for the two speeds, it cut in too close and caused it (``cut_in_below_safe_distance``);
         with a gap at or above it, the follower had room to respond and caused it (``rear_end_after_safe_cut_in``);
       - if the entering vehicle was behind, it drove into the other (``rear_end``, entering car).

    Returns ``{"caused_by", "other", "rule", "why", "tau"}`` (``tau`` the time [s] the shared band
    began, or None).
    """
    a, b = pair
    if a == b or a not in states or b not in states:
        raise ValueError(f"blame_collision: need two distinct vehicles of the trajectory, got {pair!r}")
    n = len(np.asarray(t))
    if not 0 <= k < n:
        raise ValueError(f"blame_collision: sample {k} outside the trajectory (0 .. {n - 1})")
    fp = footprints(states, (a, b))
    names = (a, b)
    occ = occupancy(fp, lanes)[: k + 1]  # (k+1, 2, L)
    share = (occ[:, 0] & occ[:, 1]).any(-1)
    if not share[k]:
        # a side-swipe in which one footprint reaches less than LANE_OVERLAP into the other's lane:
        # judge it on any lateral overlap with a lane band
        occ = occupancy(fp, lanes, 0.0)[: k + 1]
        share = (occ[:, 0] & occ[:, 1]).any(-1)
    behind, ahead_ = (0, 1) if fp.x_lo[k, 0] < fp.x_lo[k, 1] else (1, 0)
    not_shared = np.flatnonzero(~share)
    if len(not_shared) == 0 or not share[k]:
        # shared a lane band from the first sample on (or, off the road, none at contact)
        d = float(fp.x_lo[k, ahead_] - fp.x_hi[k, behind])
        where = "in a shared lane" if share[k] else "with no lane band in common (off the road)"
        why = (f"{names[behind]} drove into {names[ahead_]} from behind {where} "
               f"(bumper gap {d:.1f} m at contact, {names[behind]} at {fp.v[k, behind]:.1f} m/s, "
               f"{names[ahead_]} at {fp.v[k, ahead_]:.1f} m/s)")
        return {"caused_by": names[behind], "other": names[ahead_], "rule": "rear_end", "why": why, "tau": None}
    tau = int(not_shared[-1]) + 1
    both = occ[tau, 0] & occ[tau, 1]  # (L,): the lane bands shared at tau
    entered = (occ[tau] & ~occ[tau - 1] & both[None, :]).any(-1)  # (2,): newly entered a shared band
    if entered.all():
        vy = np.abs(np.asarray([states[r]["y"][tau] - states[r]["y"][tau - 1] for r in names], dtype=np.float64))
        e = int(np.argmax(vy))
    else:
        e = int(np.flatnonzero(entered)[0])
    o = 1 - e
    t_tau = float(t[tau])
    side_by_side = fp.x_hi[tau, e] > fp.x_lo[tau, o] and fp.x_hi[tau, o] > fp.x_lo[tau, e]
    if side_by_side:
        why = (f"{names[e]} moved laterally into {names[o]}'s lane band at t = {t_tau:.2f} s while "
               f"alongside it")
        return {"caused_by": names[e], "other": names[o], "rule": "lateral_intrusion", "why": why, "tau": t_tau}
    if fp.x_lo[tau, e] > fp.x_lo[tau, o]:  # the entering car was ahead: a cut-in
        gap = float(fp.x_lo[tau, e] - fp.x_hi[tau, o])
        safe = float(rss_safe_distance(fp.v[tau, o], fp.v[tau, e], rss))
        if gap < safe:
            why = (f"{names[e]} cut in ahead of {names[o]} at t = {t_tau:.2f} s with a {gap:.1f} m gap, "
                   f"below the RSS safe distance {safe:.1f} m ({names[o]} at {fp.v[tau, o]:.1f} m/s, "
                   f"{names[e]} at {fp.v[tau, e]:.1f} m/s)")
            return {"caused_by": names[e], "other": names[o], "rule": "cut_in_below_safe_distance", "why": why,
                    "tau": t_tau}
        why = (f"{names[e]} cut in ahead of {names[o]} at t = {t_tau:.2f} s with a {gap:.1f} m gap, at or above "
               f"the RSS safe distance {safe:.1f} m; {names[o]} then drove into it from behind")
        return {"caused_by": names[o], "other": names[e], "rule": "rear_end_after_safe_cut_in", "why": why,
                "tau": t_tau}
    gap = float(fp.x_lo[tau, o] - fp.x_hi[tau, e])
    why = (f"{names[e]} moved into {names[o]}'s lane band behind it at t = {t_tau:.2f} s ({gap:.1f} m gap) "
           f"and drove into it from behind")
    return {"caused_by": names[e], "other": names[o], "rule": "rear_end", "why": why, "tau": t_tau}


def near_misses(
    states: Mapping[str, Mapping[str, np.ndarray]],
    t: np.ndarray,
    threshold: float = 2.0,
    roles: Sequence[str] | None = None,
) -> list[dict]:
    """Near misses: for each pair, each maximal run of samples with footprint distance in
    ``(0, threshold)`` [m] in which the two never touch gives one event
    ``{"t", "entities", "min_distance"}`` (``t`` the time of the closest approach)."""
    fp = footprints(states, roles)
    out = []
    N = len(fp.roles)
    for i in range(N):
        for j in range(i + 1, N):
            d = polygon_distance(fp.corners[:, i], fp.corners[:, j])
            close = d < threshold
            touch = d <= 0.0
            for s, e in _runs(close):
                if touch[s:e].any():
                    continue
                m = s + int(np.argmin(d[s:e]))
                out.append({"t": round(float(t[m]), 6), "entities": [fp.roles[i], fp.roles[j]],
                            "min_distance": round(float(d[m]), 3)})
    out.sort(key=lambda ev: (ev["t"], ev["entities"]))
    return out


def phantom_stops(
    states: Mapping[str, Mapping[str, np.ndarray]],
    t: np.ndarray,
    who: Sequence[str],
    lanes: Sequence[tuple[float, float]],
    blocked: Sequence[tuple[float, float, float, float]] = (),
    v_stop: float = 1.0,
    min_duration: float = 2.0,
    horizon: float = 30.0,
) -> list[dict]:
    """Stops of the vehicles ``who`` on a free way: a maximal run of samples with ``v < v_stop``
    [m/s] while its way is free, lasting at least ``min_duration`` [s]. The way of vehicle ``i``
    is *not* free while some vehicle ``j`` shares a lane band with it, reaches further ahead
    (``j``'s front bumper ahead of ``i``'s) and starts within ``horizon`` [m] of ``i``'s front
    bumper (``j``'s rear bumper at most ``horizon`` ahead of it; a car alongside that is pulling
    into ``i``'s lane counts), or a blocked box ``(x_min, x_max, y_min, y_max)`` overlapping a lane
    band ``i`` occupies lies ahead within ``horizon``. Events ``{"t", "entity", "duration"}``
    (``t`` the start of the stop [s], ``duration`` [s] counting each sample as one period)."""
    fp = footprints(states)
    occ = occupancy(fp, lanes)
    share = shares_lane(occ)
    out = []
    t = np.asarray(t, dtype=np.float64)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    for r in who:
        if r not in fp.roles:
            raise ValueError(f"phantom_stops: no vehicle {r!r} in the trajectory (vehicles: {', '.join(fp.roles)})")
        i = fp.roles.index(r)
        front = fp.x_hi[:, i : i + 1]
        obstacle = share[:, i, :] & (fp.x_hi > front) & (fp.x_lo - front <= horizon)
        obstacle[:, i] = False
        free = ~obstacle.any(-1)
        for box in blocked:
            x0, x1, y0, y1 = box
            lane_hit = np.array([min(y1, hi) - max(y0, lo) > 0 for lo, hi in lanes])
            in_lane = (occ[:, i, :] & lane_hit).any(-1)
            ahead = (x1 > fp.x_hi[:, i]) & (x0 - fp.x_hi[:, i] <= horizon)
            free &= ~(in_lane & ahead)
        stopped = (fp.v[:, i] < v_stop) & free
        for s, e in _runs(stopped):
            dur = float(t[e - 1] - t[s]) + dt
            if dur >= min_duration - 1e-9:
                out.append({"t": round(float(t[s]), 6), "entity": r, "duration": round(dur, 3)})
    out.sort(key=lambda ev: (ev["t"], ev["entity"]))
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs ``[s, e)`` of True in a 1-D bool array."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))
