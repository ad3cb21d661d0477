"""The scripted drivers of ``overtaking_oncoming_v0``: the oncoming car and Ego's patient overtaker.

Batched and stateless like every driver of :mod:`scenarios.drivers`; the scenario declares them
with the ``overtaking_v0`` drivers it reuses (:mod:`scenarios.overtaking.drivers`) in
``OvertakingOncomingScenario.drivers`` (table in :mod:`scenarios.overtaking_oncoming`).
"""

from __future__ import annotations

import numpy as np

from ..controllers import WorldView
from ..drivers import LEFT, RIGHT, Driver, IDMParams, clip_one, finite, idm, lane_steer, lane_steer_one

__all__ = ["OncomingCar", "PatientOvertaker"]


class OncomingCar(Driver):
    """Drives straight on: no acceleration, no steering (keeps its spawn speed and heading pi)."""

    def act_batch(self, world: WorldView, role: str) -> np.ndarray:
        return np.zeros((len(world.x), 2))

    def act_one(self, world: WorldView, role: str, state: list) -> tuple[float, float]:
        return 0.0, 0.0


class PatientOvertaker(Driver):
    """Ego: the ``overtaking_v0`` overtaker that waits for the oncoming car (see the module docstring).

    It goes when the oncoming car is past (``d < -5`` m) or when, predicted at constant speeds
    (its own at the target ``max(12, other.v + 8)`` m/s, after the time lost accelerating to it),
    the oncoming car is still more than the rule's safe distance plus ``reserve`` m ahead at the
    moment Ego is back on the right lane (``rejoin + 15`` m past Other). Once its rear axle is
    above y = -1.2 m (it has begun to pull out) it carries on. Otherwise it brakes (IDM) for a
    stop point ``pull_out`` m behind Other on the right lane.
    """

    def __init__(self, pull_out: float = 45.0, rejoin: float | None = 60.0, reserve: float = 10.0) -> None:
        self.pull_out, self.rejoin, self.reserve = pull_out, rejoin, reserve

    def act_batch(self, world: WorldView, role: str) -> np.ndarray:
        idx = world.role_index
        i, o, c = idx[role], idx["other"], idx["oncoming"]
        x, v = world.x[:, i], world.v[:, i]
        ahead = world.x[:, o] - x  # Other's lead [m]
        d = world.x[:, c] - x  # the oncoming car's lead [m]
        v_other, v_on = world.v[:, o], world.v[:, c]
        v_t = np.maximum(12.0, v_other + 8.0)
        back = (60.0 if self.rejoin is None else self.rejoin) + 15.0  # back on the right lane [m past Other]
        t_end = (ahead + back) / np.maximum(v_t - v_other, 1.0) + np.maximum(v_t - v, 0.0) / 2.0 + 1.0
        travel = ahead + back + v_other * t_end
        d_end = d - travel - v_on * t_end
        far = d_end > 25.0 + 3.0 * (v_t + v_on) + self.reserve
        go = (d < -5.0) | far | (world.y[:, i] > -1.2)
        passing = go & (ahead < self.pull_out)
        if self.rejoin is not None:
            passing &= -ahead < self.rejoin
        accel = np.clip(1.0 * (v_t - v), -3.0, 2.0)
        wait = ~go & (ahead > 0)
        p = IDMParams(v0=12.0)
        stop = idm(v, p.v0, ahead - self.pull_out, v - v_other, p)
        accel = np.where(wait, np.minimum(accel, stop), accel)
        return np.stack([accel, lane_steer(world, i, np.where(passing, LEFT, RIGHT))], axis=-1)

    def act_one(self, world: WorldView, role: str, state: list) -> tuple[float, float] | None:
        """:meth:`act_batch` of world 0 on floats; None while it waits (the IDM stop stays batched)."""
        idx = world.role_index
        i, o, c = idx[role], idx["other"], idx["oncoming"]
        X, Y, H, V = state
        x, v, y = X[i], V[i], Y[i]
        v_other, v_on = V[o], V[c]
        if not finite(x, v, y, H[i], X[o], X[c], v_other, v_on):
            return None
        ahead = X[o] - x
        d = X[c] - x
        v_t = v_other + 8.0
        v_t = v_t if v_t > 12.0 else 12.0
        back = (60.0 if self.rejoin is None else self.rejoin) + 15.0
        rel = v_t - v_other
        lag = v_t - v
        t_end = (ahead + back) / (rel if rel > 1.0 else 1.0) + (lag if lag > 0.0 else 0.0) / 2.0 + 1.0
        travel = ahead + back + v_other * t_end
        d_end = d - travel - v_on * t_end
        far = d_end > 25.0 + 3.0 * (v_t + v_on) + self.reserve
        go = d < -5.0 or far or y > -1.2
        if not go and ahead > 0:
            return None
        passing = go and ahead < self.pull_out
        if self.rejoin is not None:
            passing = passing and -ahead < self.rejoin
        return clip_one(1.0 * (v_t - v), -3.0, 2.0), lane_steer_one(y, H[i], v, LEFT if passing else RIGHT)
