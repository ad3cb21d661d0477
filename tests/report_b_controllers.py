"""Vehicles B for the report tests (``--controller tests/report_b_controllers.py:NAME``).

Written from docs/protocol.md's in-process interface alone: ``act(observation, info)`` with
``info["state"]`` (every vehicle's x, y, heading, v) and ``info["t"]``; action = [acceleration
m/s^2, steering angle rad]. Each breaks the zipper rule in its own way:

- ``Stopper``: keeps the left lane and brakes to a standstill from ``t = 4 s`` (never merges);
- ``CutIn``: speeds up on the left lane and cuts in right in front of A, a car length ahead;
- ``IntoWorks``: keeps the left lane at its speed and drives into the construction area.
"""

import math

LEFT, RIGHT = 2.0, -2.0


def steer_to(me, y_target):
    heading = max(-0.15, min(0.15, 0.12 * (y_target - me["y"])))
    return max(-0.5, min(0.5, 3.0 * (heading - me["heading"])))


class Stopper:
    def act(self, observation, info):
        me = info["state"][info["role"]]
        accel = -4.0 if info["t"] >= 4.0 else 0.0
        if me["v"] <= 0.05 and accel < 0:
            accel = -me["v"] / max(info["dt"], 1e-6)
        return [max(-6.0, accel), steer_to(me, LEFT)]


class CutIn:
    def __init__(self):
        self.merging = False

    def reset(self, info):
        self.merging = False

    def act(self, observation, info):
        st = info["state"]
        me, a = st[info["role"]], st["a"]
        if me["x"] > a["x"] + 1.0:
            self.merging = True
        accel = 2.5 if not self.merging else max(-3.0, min(2.0, a["v"] + 1.0 - me["v"]))
        return [accel, steer_to(me, RIGHT if self.merging else LEFT)]


class IntoWorks:
    def act(self, observation, info):
        me = info["state"][info["role"]]
        return [0.0 if not math.isnan(me["v"]) else 0.0, steer_to(me, LEFT)]
