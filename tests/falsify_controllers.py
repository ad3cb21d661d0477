"""Vehicles B with a failure corner, for the falsification tests and ``scripts/falsify_compare.py``
(``--controller tests/falsify_controllers.py:CornerB``).

Written from docs/protocol.md's in-process interface alone (``reset(info)``, ``act(observation,
info)``, ``info["state"]``). Each reads its own start (x, v) at reset, keeps the left lane while
it closes up to a spot ``5 + g`` m (rear axles) behind A, merges there (once within 0.5 m, or after 8 s) and follows A
at that distance. ``g`` is a function of the start point only:

- the *corner*: B's start x in [59, 60] m and start speed in [14.6, 15] m/s (0.53 % of the
  declared space's b.x x b.v, U[45, 60] x U[10, 15]): ``g = -0.3``, so B ends 4.7 m behind A and
  breaks the rule's queue atom ``b.x < a.x - 5`` (by 0.3 m; the bumpers stay 0.2 m apart);
- elsewhere ``g > 0`` grows with the distance from the corner: ``CornerB``: ``g = 0.3 + 12 d``,
  smooth; ``RuggedB``: ``g = 0.3 + 12 d + 1.5 (1 - cos(2 pi x / 1.5) cos(2 pi v / 0.5)) / 2``, an
  egg-crate of local minima (spacing 1.5 m x 0.5 m/s) over the same slope, where
  ``d = max((59 - x) / 15, (14.6 - v) / 5, 0)`` is the distance from the corner in units of the
  declared ranges.

So a B compliant everywhere but in the corner: its rule robustness is dominated by the lane margins
of a and c (about 1.07 m) wherever it complies, while the per-atom robustness of ``b.x < a.x - 5``
is ``g`` (its final margin) and leads a search to the corner.
"""

import math

LEFT, RIGHT = 2.0, -2.0
X_CORNER, V_CORNER = 59.0, 14.6  # the corner: x >= 59 m and v >= 14.6 m/s


def steer_to(me, y_target):
    heading = max(-0.15, min(0.15, 0.12 * (y_target - me["y"])))
    return max(-0.5, min(0.5, 3.0 * (heading - me["heading"])))


def corner_distance(x, v):
    return max((X_CORNER - x) / 15.0, (V_CORNER - v) / 5.0, 0.0)


class CornerB:
    """B that ends ``5 + g`` m behind A, ``g`` smooth in the start point (module docstring)."""

    def gap(self, x, v):
        d = corner_distance(x, v)
        return -0.3 if d == 0.0 else 0.3 + 12.0 * d

    def reset(self, info):
        me = info["state"][info["role"]]
        self.g = self.gap(me["x"], me["v"])
        self.merging = False

    def act(self, observation, info):
        st = info["state"]
        me, a = st[info["role"]], st["a"]
        err = (a["x"] - me["x"]) - (5.0 + self.g)
        if abs(err) < 0.5 or info["t"] >= 8.0:
            self.merging = True
        v_des = a["v"] + max(-5.0, min(5.0, 0.6 * err))
        accel = max(-4.0, min(3.0, 3.0 * (v_des - me["v"])))
        return [accel, steer_to(me, RIGHT if self.merging else LEFT)]


class RuggedB(CornerB):
    """CornerB with an egg-crate of local minima over the slope (module docstring)."""

    def gap(self, x, v):
        d = corner_distance(x, v)
        if d == 0.0:
            return -0.3
        crate = 0.5 * (1.0 - math.cos(2 * math.pi * x / 1.5) * math.cos(2 * math.pi * v / 0.5))
        return 0.3 + 12.0 * d + 1.5 * crate


class SafeB(CornerB):
    """CornerB without the corner (g = 0.3 + 12 d everywhere, d floored at 0.02): never violates."""

    def gap(self, x, v):
        return 0.3 + 12.0 * max(corner_distance(x, v), 0.02)
