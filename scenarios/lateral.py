"""The lane-offset action: a car's lateral command as a target offset from its lane's centre.

A trained role's action is ``[accel, steer]`` by default. With the lane-offset action
(``tscbench train --lateral lane``) it is ``[accel, offset]``: ``offset`` [m] is where, across its
own lane, the car should be (0: the centre; the bound, 0.8 m by default, keeps a 1.8 m wide car inside
a 4 m lane), and a fixed tracking law turns it into steering: :func:`scenarios.drivers.lane_steer`
towards ``centre + offset``, the lane being the one whose centre is nearest the rear axle now. The
law knows nothing of any chart or scenario rule (no speed, no gap, no yielding: it only holds a
lateral position); what the car does along the road, and where it sits in its lane, is learned.
It is an action space, as highway-env's discrete meta-actions or a lane-keeping assist are.

The road-position action (``tscbench train --lateral road``) is the same law for a role that must
change lanes (the overtaking egos): ``[accel, offset]`` with ``offset`` [m] from the middle of the
road (the scenario's ``road`` band), bounded by the half width less :data:`ROAD_MARGIN` (a 1.8 m car
keeps 0.3 m to the edge, as in the lane mode). Where to be across the road (which lane, when to pull
out and back in) is learned; the law only gets the car there. It is the lane mode with one "lane
centre", the road's middle, so both share every function below (:func:`action_centres`).

Both the batched form (the training env, the evaluation, the bench's checkpoint traffic) and the
single-world one (:func:`offset_steer_one`, the bench's float path) compute the same operations in
the same order, so a checkpoint drives the same in both (tested bit for bit).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .drivers import lane_steer, lane_steer_one

__all__ = ["LANE_OFFSET", "LATERAL_MAPS", "MAX_OFFSET", "ROAD_MARGIN", "ROAD_POSITION", "action_centres",
           "default_bound", "lane_centres", "offset_bound", "offset_steer", "offset_steer_one", "steer_offsets"]

LANE_OFFSET = "lane_offset"  #: the checkpoint's ``action_map`` of the lane-offset action
ROAD_POSITION = "road_position"  #: the checkpoint's ``action_map`` of the road-position action
LATERAL_MAPS = {"lane": LANE_OFFSET, "road": ROAD_POSITION}  #: ``--lateral`` -> ``action_map``
MAX_OFFSET = 0.8  #: [m] the default bound of the offset (a 1.8 m car in a 4 m lane keeps 0.3 m, overshoot included)
ROAD_MARGIN = 1.2  #: [m] the road mode's bound is the road's half width less this (0.9 m half car + 0.3 m)


def lane_centres(lanes: Sequence[tuple[float, float]], where: str = "the scenario") -> np.ndarray:
    """The lane centres [m] of a scenario's lane bands; a clear error where it declares none."""
    if not lanes:
        raise ValueError(f"{where} declares no lanes: the lane-offset action needs them (use --lateral steer)")
    return np.asarray([0.5 * (lo + hi) for lo, hi in lanes], dtype=np.float64)


def _road(scenario, where: str) -> tuple[float, float]:
    road = getattr(scenario, "road", None)
    if not road or len(road) != 2 or not road[0] < road[1]:
        raise ValueError(f"{where} declares no road band: the road-position action needs one (use --lateral steer)")
    return float(road[0]), float(road[1])


def action_centres(scenario, action_map: str, where: str = "the scenario") -> np.ndarray:
    """The centres the offsets of ``action_map`` are measured from: the lane centres
    (:data:`LANE_OFFSET`) or the road's middle alone (:data:`ROAD_POSITION`)."""
    if action_map == LANE_OFFSET:
        return lane_centres(scenario.lanes, where)
    if action_map == ROAD_POSITION:
        lo, hi = _road(scenario, where)
        return np.asarray([0.5 * (lo + hi)], dtype=np.float64)
    raise ValueError(f"{where}: no lateral action map {action_map!r} (known: {', '.join(LATERAL_MAPS.values())})")


def default_bound(scenario, action_map: str, where: str = "the scenario") -> float:
    """The default bound [m] of the offset: :data:`MAX_OFFSET` in a lane, the road's half width less
    :data:`ROAD_MARGIN` across the road."""
    if action_map == ROAD_POSITION:
        lo, hi = _road(scenario, where)
        bound = 0.5 * (hi - lo) - ROAD_MARGIN
        if bound <= 0:
            raise ValueError(f"{where}: the road ({lo}, {hi}) is too narrow for the road-position action")
        return bound
    action_centres(scenario, action_map, where)  # a clear error where the scenario declares no lanes
    return MAX_OFFSET


def offset_bound(scenario, action_map: str, given: float | None, option: str = "max_offset",
                 where: str = "the scenario") -> float:
    """``given`` (or :func:`default_bound`) checked: in (0, 2] m in a lane, in (0, half road width] m
    across the road; a ValueError naming ``option`` otherwise."""
    if given is None:
        return default_bound(scenario, action_map, where)
    if action_map == LANE_OFFSET:
        top = 2.0
    else:
        lo, hi = _road(scenario, where)
        top = 0.5 * (hi - lo)
    if not 0 < given <= top:
        raise ValueError(f"{option} must be in (0, {top:g}] m, got {given!r}")
    return float(given)


def _nearest(y, centres: np.ndarray):
    return centres[np.argmin(np.abs(np.asarray(y)[..., None] - centres), axis=-1)]


def offset_steer(world, i: int, offset: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Steering [rad] (B,) that brings vehicle ``i`` to ``offset`` [m] from its lane's centre."""
    return lane_steer(world, i, _nearest(world.y[:, i], centres) + offset)


def steer_offsets(world, actions: np.ndarray, roles: Sequence[str], columns: Sequence[int], centres: np.ndarray) -> None:
    """In place: the offsets [m] in ``actions[:, k, 1]`` of the columns ``k`` (role ``roles[k]``) turned
    into steering by :func:`offset_steer` (the batched ``(B, n_roles, 2)`` actions of a core step)."""
    for k in columns:
        actions[:, k, 1] = offset_steer(world, world.role_index[roles[k]], actions[:, k, 1], centres)


def offset_steer_one(y: float, heading: float, v: float, offset: float, centres: Sequence[float]) -> float:
    """:func:`offset_steer` of one vehicle on Python floats (the same nearest centre, the same law)."""
    best, centre = None, 0.0
    for c in centres:  # np.argmin: the first of equal distances
        d = abs(y - c)
        if best is None or d < best:
            best, centre = d, c
    return lane_steer_one(y, heading, v, centre + offset)
