"""Scripted *reactive* traffic for the zipper (``zipper_v1`` a and c, driver name ``reactive``).

A careful follower, batched and stateless like every driver of :mod:`scenarios.drivers`:

- **follows whoever occupies its lane band ahead** (the lane of its rear axle; any footprint
  overlapping it by more than ``LANE_OVERLAP``, as :mod:`scenarios.safety`): IDM towards ``v0``
  behind the nearest such car, a merging car included; a car already in the band whose rear axle
  is ahead but whose rear bumper is not yet clear of its front (it merged in alongside) counts as
  a leader at gap 0;
- **RSS proper response** (:func:`scenarios.follower.rss_brake`): whenever the bumper gap to that
  leader is below the RSS safe distance it brakes at least at ``b_min`` (4 m/s^2), at 6 m/s^2
  where even that is too late;
- **yields to b** (``yield_to="b"``, the c driver): while b is ahead of it (rear axles), not in
  its lane band yet and moving (``v > yield_min_v``, 4 m/s), b counts as a leader too, with a jam gap of
  ``yield_gap`` (8 m, more than the compliant b's merge gap of 5 m at standstill), so the zipper
  gap opens; a b that stands (stuck, waiting for good) no longer holds it up;
- **keeps moving** when its way is free: with no leader it drives towards ``v0``.

``DRIVERS["zipper_v1"]["a"]["reactive"]`` and ``["c"]["reactive"]`` are the baselines and the
experts that relabel states in training (``tscbench train ... --guide a=reactive``).
"""

from __future__ import annotations

import numpy as np

from tsc_core.evaluation.geometry import footprint_corners

from ..drivers import RIGHT, Driver, IDMParams, idm, idm_for, lane_steer, stack_actions
from ..follower import rss_brake
from ..safety import DEFAULT_RSS, LANE_OVERLAP, RSS

__all__ = ["ReactiveFollower", "band_leader"]

_IDM = IDMParams()  # the first version's IDM: towards 15 m/s, T = 1.5 s, s0 = 2 m


def band_leader(world, i: int, lane: tuple[float, float] = (-4.0, 0.0)):
    """Bumper gap [m] (``inf``: none; 0 for a car alongside whose rear axle is ahead) and speed of
    the nearest vehicle ahead of ``i`` (rear axle ahead) whose footprint occupies ``lane``."""
    c = footprint_corners(world.x, world.y, world.heading, world.length, world.width, 2.8)
    x_lo, x_hi = c[..., 0].min(-1), c[..., 0].max(-1)
    y_lo, y_hi = c[..., 1].min(-1), c[..., 1].max(-1)
    occ = (np.minimum(y_hi, lane[1]) - np.maximum(y_lo, lane[0])) > LANE_OVERLAP
    gap = x_lo - x_hi[:, i : i + 1]
    cand = occ & ((world.x > world.x[:, i : i + 1]) | (gap > -1e-9))
    cand[:, i] = False
    g = np.where(cand, np.maximum(gap, 0.0), np.inf)
    j = np.argmin(g, axis=1)
    rows = np.arange(len(j))
    best = g[rows, j]
    return best, np.where(np.isfinite(best), world.v[rows, j], 0.0)


class ReactiveFollower(Driver):
    """a / c: IDM behind the lane-band leader, RSS braking, optional yielding (see the module)."""

    def __init__(self, yield_to: str | None = None, p: IDMParams = _IDM, rss: RSS = DEFAULT_RSS,
                 yield_gap: float = 8.0, yield_min_v: float = 4.0) -> None:
        self.yield_to, self.p, self.rss = yield_to, p, rss
        self.yield_gap, self.yield_min_v = yield_gap, yield_min_v

    def act_batch(self, world, role: str) -> np.ndarray:
        i = world.role_index[role]
        v = world.v[:, i]
        gap, vl = band_leader(world, i)
        p = idm_for(world, role, self.p)
        accel = idm(v, p.v0, gap, v - vl, p)
        if self.yield_to is not None:
            k = world.role_index[self.yield_to]
            dx = world.x[:, k] - world.x[:, i]
            in_band = np.isfinite(gap) & (gap < dx)  # k (or someone nearer) already leads in the band
            vk = world.v[:, k]
            yields = (dx > 0) & (vk > self.yield_min_v) & ~in_band
            vgap = dx - 0.5 * (world.length[:, k] + world.length[:, i]) - (self.yield_gap - self.p.s0)
            ya = idm(v, p.v0, np.where(yields, vgap, np.inf), v - vk, p)
            accel = np.minimum(accel, ya)
        accel, _ = rss_brake(gap, v, vl, accel, self.rss)
        return stack_actions(accel, lane_steer(world, i, RIGHT))
