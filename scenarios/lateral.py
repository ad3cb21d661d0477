"""The lane-offset action: a car's lateral command as a target offset from its lane's centre.

A trained role's action is ``[accel, steer]`` by default. With the lane-offset action
(``tscbench train --lateral lane``) it is ``[accel, offset]``: ``offset`` [m] is where, across its
own lane, the car should be (0: the centre; the bound, 0.8 m by default, keeps a 1.8 m wide car inside
a 4 m lane), and a fixed tracking law turns it into steering: :func:`scenarios.drivers.lane_steer`
towards ``centre + offset``, the lane being the one whose centre is nearest the rear axle now. The
law knows nothing of any chart or scenario rule (no speed, no gap, no yielding: it only holds a
lateral position); what the car does along the road, and where it sits in its lane, is learned.
It is an action space, as highway-env's discrete meta-actions or a lane-keeping assist are: a
role that must change lanes (the overtaking egos, b) keeps ``[accel, steer]``.

Both the batched form (the training env, the evaluation, the bench's checkpoint traffic) and the
single-world one (:func:`offset_steer_one`, the bench's float path) compute the same operations in
the same order, so a checkpoint drives the same in both (tested bit for bit).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .drivers import lane_steer, lane_steer_one

__all__ = ["LANE_OFFSET", "MAX_OFFSET", "lane_centres", "offset_steer", "offset_steer_one", "steer_offsets"]

LANE_OFFSET = "lane_offset"  #: the checkpoint's ``action_map`` of the lane-offset action
MAX_OFFSET = 0.8  #: [m] the default bound of the offset (a 1.8 m car in a 4 m lane keeps 0.3 m, overshoot included)


def lane_centres(lanes: Sequence[tuple[float, float]], where: str = "the scenario") -> np.ndarray:
    """The lane centres [m] of a scenario's lane bands; a clear error where it declares none."""
    if not lanes:
        raise ValueError(f"{where} declares no lanes: the lane-offset action needs them (use --lateral steer)")
    return np.asarray([0.5 * (lo + hi) for lo, hi in lanes], dtype=np.float64)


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
