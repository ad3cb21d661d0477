"""The overtaking scenarios' scripted drivers: Other's lane keeper and Ego's overtaker.

Batched and stateless like every driver of :mod:`scenarios.drivers`, each with a single-world
``act_one`` (``tests/test_single_world.py`` compares it with ``act_batch`` bit for bit).
``overtaking_v0`` declares them (table in :mod:`scenarios.overtaking`);
``overtaking_oncoming_v0`` reuses both (:mod:`scenarios.overtaking_oncoming`).
"""

from __future__ import annotations

import numpy as np

from ..controllers import WorldView
from ..drivers import _HUGE_SUM, LEFT, RIGHT, Driver, lane_steer, stack_actions

__all__ = ["LaneKeeper", "Overtaker"]


class LaneKeeper(Driver):
    """Keeps the right lane centre at ``params.other_speed`` [m/s] (a P controller on speed); with
    ``params.other_speed_spread > 0`` (each world spawns Other at its own speed) at its spawn speed
    (no acceleration: the bicycle keeps its speed)."""

    def act_batch(self, world: WorldView, role: str) -> np.ndarray:
        i = world.role_index[role]
        if float(getattr(world.params, "other_speed_spread", 0.0)) > 0.0:
            return stack_actions(np.zeros(len(world.x)), lane_steer(world, i, RIGHT))
        target = float(getattr(world.params, "other_speed", 0.0))
        accel = np.clip(2.0 * (target - world.v[:, i]), -6.0, 3.0)
        return stack_actions(accel, lane_steer(world, i, RIGHT))

    def act_one(self, world: WorldView, role: str, state: list) -> tuple[float, float] | None:
        # finite(), clip_one() and lane_steer_one(y, h, v, RIGHT) inline (the same operations)
        i = world.role_index[role]
        target = float(getattr(world.params, "other_speed", 0.0))
        y, h, v = state[1][i], state[2][i], state[3][i]
        if not abs(target) + abs(y) + abs(h) + abs(v) < _HUGE_SUM:
            return None
        a = 2.0 * (target - v)
        a = -6.0 if a < -6.0 else (3.0 if a > 3.0 else a)
        if float(getattr(world.params, "other_speed_spread", 0.0)) > 0.0:
            a = 0.0
        hc = -0.12 * (y - RIGHT)
        hc = -0.15 if hc < -0.15 else (0.15 if hc > 0.15 else hc)
        return a, float(np.arctan(2.8 * (3.0 * (hc - h)) / (v if v > 1.0 else 1.0)))


class Overtaker(Driver):
    """Ego: pull out ``pull_out`` m behind Other, rejoin ``rejoin`` m ahead (never if ``rejoin`` is None).

    Speed target ``max(12, other.v + 8)`` [m/s].
    """

    def __init__(self, pull_out: float = 45.0, rejoin: float | None = 60.0) -> None:
        self.pull_out, self.rejoin = pull_out, rejoin

    def act_batch(self, world: WorldView, role: str) -> np.ndarray:
        i, o = world.role_index[role], world.role_index["other"]
        ahead = world.x[:, o] - world.x[:, i]  # Other's lead [m]
        passing = ahead < self.pull_out
        if self.rejoin is not None:
            passing &= -ahead < self.rejoin
        y_target = np.where(passing, LEFT, RIGHT)
        v_target = np.maximum(12.0, world.v[:, o] + 8.0)
        accel = np.clip(1.0 * (v_target - world.v[:, i]), -3.0, 2.0)
        return stack_actions(accel, lane_steer(world, i, y_target))

    def act_one(self, world: WorldView, role: str, state: list) -> tuple[float, float] | None:
        # finite(), clip_one() and lane_steer_one() inline (the same operations)
        i, o = world.role_index[role], world.role_index["other"]
        x, y, h, v = state
        xo, xi, yi, hi, vi, vo = x[o], x[i], y[i], h[i], v[i], v[o]
        if not abs(xo) + abs(xi) + abs(yi) + abs(hi) + abs(vi) + abs(vo) < _HUGE_SUM:
            return None
        ahead = xo - xi
        passing = ahead < self.pull_out
        if self.rejoin is not None:
            passing = passing and -ahead < self.rejoin
        v_o = vo + 8.0
        v_target = v_o if v_o > 12.0 else 12.0
        a = 1.0 * (v_target - vi)
        a = -3.0 if a < -3.0 else (2.0 if a > 2.0 else a)
        hc = -0.12 * (yi - (LEFT if passing else RIGHT))
        hc = -0.15 if hc < -0.15 else (0.15 if hc > 0.15 else hc)
        return a, float(np.arctan(2.8 * (3.0 * (hc - hi)) / (vi if vi > 1.0 else 1.0)))
