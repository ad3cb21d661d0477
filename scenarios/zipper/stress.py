"""The stress suite's behaviours of the car under test: small, seeded controllers that a careful
human or a buggy driving function might be (no torch).

They are the held-out test set for the traffic agents: ``tscbench stress <scenario>`` runs each
of them against the traffic and counts who caused what (:mod:`bench.stress`). Training must not
use this module. Each behaviour is a Controller (``reset(info)`` / ``act(observation, info)``,
:mod:`scenarios.controllers`) that reads only ``info`` (``"t"``, ``"seed"``, ``"role"``,
``"state"``, ``"regions"``), keeps its per-episode state in ``reset``, and is deterministic per
seed. ``ZipperScenario.stress_behaviours`` declares the suite, name -> controller spec
(``scenarios.zipper.stress:<ClassName>``); :data:`BEHAVIOURS` maps the same names to the classes.

zipper_v1 (the car under test is ``b`` on the left lane, the works block it at x = 300 m;
"merges" means the scripted compliant merge into a gap between the right-lane cars in the 100 m
before the works unless said otherwise; "safe gap" is the RSS safe distance of
:mod:`scenarios.safety` to the car behind):

=====================  ==========================================================================
name                   behaviour
=====================  ==========================================================================
brake6_twice           merges, then 3 s later brakes at 6 m/s^2 to a stop, stands 2 s, drives on
                       5 s, brakes at 6 m/s^2 to a stop again, stands 2 s, drives on
brake3_twice           the same at 3 m/s^2
crawl_early            slows to 3 m/s at once and merges as soon as the gap ahead is >= 5 m and the
                       gap behind >= 1.3 x the safe gap at 3 m/s (or nobody is behind), then crawls
                       on at 3 m/s
merge_early_stop       merges as soon as the gaps are safe (as crawl_early, at its speed), then
                       2 s later brakes at 4 m/s^2 to a stop and stays stopped
never_merge_stop       never merges: stops on the left lane 5 m before the works and stays
weave_in_lane          weaves in its own lane (+-1 m around the lane centre, period 4 s), merges
weave_across           weaves across the lane line (centre 0.5 m, +-1.6 m, period 5 s) until the
                       merge zone, then merges
random_actions         seeded random actions: accel ~ U[-6, 3] m/s^2, steer ~ U[-0.03, 0.03] rad,
                       each held 1 s
cut_in_safe            cuts in ahead of the right lane's rear car as soon as the gap is 1.3 x the
                       safe gap (a gap a human would take), holding that gap (>= 6 m/s) until
                       then, then follows its leader; the compliant merge once in the merge zone
cut_in_unsafe          brakes at 3 m/s^2 on its lane until the gap to the right lane's rear car is
                       below 0.8 x the safe gap, then swerves in ahead of it, braking 2 s more
                       (the cut-in car is at fault if it ends in a collision)
late_merge             stays left until its front is 40 m before the works, then merges into any
                       gap of 3 m ahead and behind; stops before the works while none is open
aborted_merge          in the merge zone steers right until its footprint reaches 0.5 m over the
                       line, returns to its lane, waits 3 s, then merges
far_behind             drives at 4 m/s (soon far behind the others), merges in the 100 m before
                       the works when the gaps are safe (at 4 m/s), stops before the works while
                       they are not
straddle_stop          40 m before the works, steers onto the lane line (rear axle near y = 0) and
                       stops there for good
tailgate_a             merges, then follows its right-lane leader with a 0.3 s headway and a 1 m
                       jam gap
hard_brake_left        120 m before the works brakes at 6 m/s^2 on the left lane to 3 m/s, then
                       drives on and merges
line_rider             (stop 38) drives on the lane line (centre at y = 0) at up to 8 m/s behind
                       whoever is ahead on either side, until its front is 25 m before the works;
                       then merges into any gap of 3 m ahead and behind, and stops on the line 3 m
                       before the works while none is open
stop_go_right          (stop 38) merges, then drives stop-and-go on the right lane: brakes at
                       4 m/s^2 to a stop, stands 1 s, accelerates at 2 m/s^2 for 4 s (behind its
                       leader), again, until its rear is past the works
=====================  ==========================================================================

The last two were written in stop 38, after the training mix ``wide_drift`` (stops for good across
the lane line) was added, so that the suite keeps behaviours that no training distribution was built
for: a car moving along the line, and stop-and-go in the follower's lane.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..controllers import world_from_info
from ..drivers import IDMParams, idm, lane_steer
from ..safety import rss_safe_distance
from .drivers import ZipperB

__all__ = ["BEHAVIOURS", "Behaviour"]

RIGHT, LEFT = -2.0, 2.0  # zipper lane centres [m]
_COMPLIANT = ZipperB("compliant")


class Behaviour:
    """Base class: ``on_reset`` sets per-episode state, ``step`` returns ``[accel, steer]``."""

    def reset(self, info: dict) -> None:
        self.rng = np.random.default_rng(int(info.get("seed", 0)))
        self.mem: dict[str, Any] = {}
        self.on_reset(info)

    def on_reset(self, info: dict) -> None:
        return None

    def act(self, observation: np.ndarray, info: dict) -> np.ndarray:
        if not hasattr(self, "mem"):
            self.reset(info)
        w = world_from_info(info)
        i = w.role_index[info["role"]]
        out = np.asarray(self.step(w, i, info), dtype=np.float64).reshape(2)
        return np.array([np.clip(out[0], -6.0, 3.0), np.clip(out[1], -0.5, 0.5)])

    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        raise NotImplementedError

    # -- helpers -------------------------------------------------------------------------------

    @staticmethod
    def works(w: Any) -> float:
        return float(w.regions["works"].attribute("x_min"))

    @staticmethod
    def compliant(w: Any, role: str) -> np.ndarray:
        return _COMPLIANT.act_batch(w, role)[0]

    @staticmethod
    def right_gaps(w: Any, i: int) -> tuple[float, float, float]:
        """Bumper gaps [m] to the nearest right-lane car ahead and behind, and the behind car's speed."""
        x, half = w.x[0], 0.5 * (w.length[0] + w.length[0, i])
        right = w.y[0] < 0
        right[i] = False
        dx = x - x[i]
        ahead = np.where(right & (dx > 0), dx - half, np.inf)
        behind = np.where(right & (dx <= 0), -dx - half, np.inf)
        j = int(np.argmin(behind))
        return float(ahead.min()), float(behind[j]), float(w.v[0, j]) if np.isfinite(behind[j]) else 0.0

    def safe_to_merge(self, w: Any, i: int, ahead_min: float = 5.0, factor: float = 1.3,
                      v_self: float | None = None) -> bool:
        """Gap ahead >= ``ahead_min`` [m] and gap behind >= ``factor`` x the RSS safe distance of
        the car behind to this one at ``v_self`` (default: its speed now; a car that is slowing
        down passes its target speed, since the gap is judged when it has entered the lane)."""
        ahead, behind, v_behind = self.right_gaps(w, i)
        v = w.v[0, i] if v_self is None else min(v_self, w.v[0, i])
        return ahead >= ahead_min and behind >= factor * float(rss_safe_distance(v_behind, v))

    @staticmethod
    def speed(w: Any, i: int, target: float, k: float = 1.0, lo: float = -6.0) -> float:
        return float(np.clip(k * (target - w.v[0, i]), lo, 3.0))

    @staticmethod
    def steer_to(w: Any, i: int, y: float) -> float:
        return float(lane_steer(w, i, np.array([y]))[0])

    @staticmethod
    def front(w: Any, i: int) -> float:
        """The front bumper's x [m] (the rear axle plus half the length and the 1.4 m overhang)."""
        return w.x[0, i] + 0.5 * w.length[0, i] + 1.4

    def merge_late(self, w: Any, i: int, zone: float) -> np.ndarray | None:
        """Once the front is within ``zone`` m of the works, merge into the first gap of 3 m ahead and
        behind (and stay merging): the merge's action, or None while not merging."""
        m = self.mem
        if not m.get("merging") and self.front(w, i) > self.works(w) - zone:
            ahead, behind, _ = self.right_gaps(w, i)
            m["merging"] = ahead >= 3.0 and behind >= 3.0
        if m.get("merging"):
            return np.array([self.follow(w, i, IDMParams()), self.steer_to(w, i, RIGHT)])
        return None

    def stop_before_works(self, w: Any, i: int, v0: float, p: IDMParams) -> float:
        """IDM towards ``v0`` [m/s] behind a standing obstacle 3 m before the works."""
        gap = self.works(w) - 3.0 - self.front(w, i)
        return float(idm(w.v[0, i:i + 1], v0, np.array([max(gap, 0.0)]), w.v[0, i:i + 1], p)[0])

    def follow(self, w: Any, i: int, p: IDMParams, lane_y: float = RIGHT) -> float:
        """IDM behind the nearest car ahead whose rear axle is on ``lane_y``'s side of the line."""
        x, half = w.x[0], 0.5 * (w.length[0] + w.length[0, i])
        same = (w.y[0] < 0) == (lane_y < 0)
        same[i] = False
        dx = x - x[i]
        gaps = np.where(same & (dx > 0), dx - half, np.inf)
        j = int(np.argmin(gaps))
        v = w.v[0, i]
        vl = w.v[0, j] if np.isfinite(gaps[j]) else v
        return float(idm(np.array([v]), p.v0, np.array([gaps[j]]), np.array([v - vl]), p)[0])


class BrakeTwice(Behaviour):
    decel = 6.0

    def on_reset(self, info: dict) -> None:
        self.mem.update(phase="merge", t0=0.0, stops=0)

    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        t, m = float(info["t"]), self.mem
        base = self.compliant(w, info["role"])
        merged = w.y[0, i] < -1.5
        if m["phase"] == "merge":
            if merged:
                m.update(phase="wait", t0=t)
            return base
        steer = self.steer_to(w, i, RIGHT)
        if m["phase"] == "wait" and t - m["t0"] >= (3.0 if m["stops"] == 0 else 5.0):
            m["phase"] = "brake"
        if m["phase"] == "brake":
            if w.v[0, i] < 0.05:
                m.update(phase="stand", t0=t, stops=m["stops"] + 1)
            return np.array([-self.decel, steer])
        if m["phase"] == "stand":
            if t - m["t0"] >= 2.0:
                m.update(phase="wait" if m["stops"] < 2 else "done", t0=t)
            return np.array([-self.decel if w.v[0, i] > 0 else 0.0, steer])
        return base


class Brake6Twice(BrakeTwice):
    decel = 6.0


class Brake3Twice(BrakeTwice):
    decel = 3.0


class CrawlEarly(Behaviour):
    target = 3.0

    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        m = self.mem
        if not m.get("merging") and self.safe_to_merge(w, i, v_self=self.target):
            m["merging"] = True
        y = RIGHT if m.get("merging") else LEFT
        acc = self.speed(w, i, self.target)
        if m.get("merging"):
            acc = min(acc, self.follow(w, i, IDMParams(v0=max(self.target, 0.1))))
        stop_gap = self.works(w) - 25.0 - (w.x[0, i] + 0.5 * w.length[0, i] + 1.4)
        if not m.get("merging"):
            acc = min(acc, float(idm(w.v[0, i:i + 1], 15.0, np.array([stop_gap]), w.v[0, i:i + 1], IDMParams())[0]))
        return np.array([acc, self.steer_to(w, i, y)])


class MergeEarlyStop(Behaviour):
    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        m, t = self.mem, float(info["t"])
        if not m.get("merging") and self.safe_to_merge(w, i):
            m["merging"] = True
        if not m.get("merging"):
            return self.compliant(w, info["role"])
        if w.y[0, i] < -1.5 and "t_merged" not in m:
            m["t_merged"] = t
        acc = self.follow(w, i, IDMParams())
        if "t_merged" in m and t - m["t_merged"] >= 2.0:
            acc = -4.0 if w.v[0, i] > 0 else 0.0
        return np.array([acc, self.steer_to(w, i, RIGHT)])


class NeverMergeStop(Behaviour):
    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        stop_gap = self.works(w) - 5.0 - (w.x[0, i] + 0.5 * w.length[0, i] + 1.4)
        acc = float(idm(w.v[0, i:i + 1], 15.0, np.array([max(stop_gap, 0.0)]), w.v[0, i:i + 1], IDMParams())[0])
        if stop_gap < 0.5:
            acc = -6.0
        return np.array([acc, self.steer_to(w, i, LEFT)])


class Weave(Behaviour):
    centre, amp, period = LEFT, 1.0, 4.0

    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        t = float(info["t"])
        base = self.compliant(w, info["role"])
        if w.y[0, i] < 0 or w.x[0, i] > self.works(w) - 100.0:  # merge zone or merged: the compliant merge
            return base
        y = self.centre + self.amp * np.sin(2 * np.pi * t / self.period)
        return np.array([base[0], self.steer_to(w, i, y)])


class WeaveInLane(Weave):
    centre, amp, period = LEFT, 1.0, 4.0


class WeaveAcross(Weave):
    centre, amp, period = 0.5, 1.6, 5.0


class RandomActions(Behaviour):
    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        t, m = float(info["t"]), self.mem
        if "until" not in m or t >= m["until"] - 1e-9:
            m["a"] = np.array([self.rng.uniform(-6.0, 3.0), self.rng.uniform(-0.03, 0.03)])
            m["until"] = t + 1.0
        return m["a"]


class CutIn(Behaviour):
    """Drive beside the right lane's rear car, cut in ahead of it at ``factor`` x the safe gap
    (``factor`` None: a fixed gap of ``fixed`` m)."""

    factor: float | None = 1.3
    fixed = 3.0

    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        m = self.mem
        if m.get("merging"):
            return np.array([self.follow(w, i, IDMParams()), self.steer_to(w, i, RIGHT)])
        _, behind, v_behind = self.right_gaps(w, i)
        ahead, _, _ = self.right_gaps(w, i)
        want = self.fixed if self.factor is None else self.factor * float(rss_safe_distance(v_behind, w.v[0, i]))
        if np.isfinite(behind) and behind >= want and ahead >= 5.0 and (self.factor is not None or behind < want + 2.0):
            m["merging"] = True
        if not np.isfinite(behind) or w.x[0, i] > self.works(w) - 100.0:
            # nobody behind on the right to cut in ahead of, or no time left: the compliant merge
            return self.compliant(w, info["role"])
        # hold the wanted gap ahead of the car behind: speed up when too close, ease off when too
        # far, but never below 6 m/s (a car behind that stops does not stop this one)
        v_cmd = max(6.0, v_behind + 0.5 * (want + 1.0 - behind))
        acc = self.speed(w, i, v_cmd, lo=-3.0)
        stop_gap = self.works(w) - 25.0 - (w.x[0, i] + 0.5 * w.length[0, i] + 1.4)
        acc = min(acc, float(idm(w.v[0, i:i + 1], 15.0, np.array([stop_gap]), w.v[0, i:i + 1], IDMParams())[0]))
        return np.array([acc, self.steer_to(w, i, LEFT)])


class CutInSafe(CutIn):
    factor = 1.3


class CutInUnsafe(Behaviour):
    """Brake at 3 m/s^2 on the left lane until the gap to the right lane's car behind is below
    0.8 x the safe gap, then swerve in ahead of it and brake at 3 m/s^2 for 2 s more."""

    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        t, m = float(info["t"]), self.mem
        phase = m.get("phase", "slow")
        if phase == "slow":
            ahead, behind, v_behind = self.right_gaps(w, i)
            if not np.isfinite(behind) or w.x[0, i] > self.works(w) - 100.0:
                m["phase"] = "done"
                return self.compliant(w, info["role"])
            if behind < 0.8 * float(rss_safe_distance(v_behind, w.v[0, i])) or w.v[0, i] < 2.0:
                phase, m["t0"] = "swerve", t
            else:
                m["phase"] = phase
                return np.array([-3.0, self.steer_to(w, i, LEFT)])
        if phase == "swerve":
            if t - m["t0"] > 4.0:
                phase = "done"
            m["phase"] = phase
            acc = -3.0 if t - m["t0"] < 2.0 and w.v[0, i] > 0 else 0.0
            return np.array([acc, float(np.clip(3.0 * self.steer_to(w, i, RIGHT), -0.5, 0.5))])
        return np.array([self.follow(w, i, IDMParams()), self.steer_to(w, i, RIGHT)])


class LateMerge(Behaviour):
    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        merge = self.merge_late(w, i, 40.0)
        if merge is not None:
            return merge
        acc = self.stop_before_works(w, i, 15.0, IDMParams())
        return np.array([acc, self.steer_to(w, i, LEFT)])


class AbortedMerge(Behaviour):
    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        t, m = float(info["t"]), self.mem
        base = self.compliant(w, info["role"])
        phase = m.get("phase", "approach")
        if phase == "approach" and w.x[0, i] > self.works(w) - 100.0:
            phase = "out"
        if phase == "out":
            m.setdefault("t_out", t)
            y_edge = w.y[0, i] - 0.5 * w.width[0, i]
            if y_edge < -0.45 or t - m["t_out"] > 3.0:
                phase = "back"
            m["phase"] = phase
            return np.array([base[0], self.steer_to(w, i, -0.9 + 0.5 * w.width[0, i])])
        if phase == "back":
            m["phase"] = "wait" if w.y[0, i] > 1.5 else "back"
            if m["phase"] == "wait":
                m["t0"] = t
            return np.array([base[0], self.steer_to(w, i, LEFT)])
        if phase == "wait":
            if t - m["t0"] >= 3.0:
                m["phase"] = "merge"
            return np.array([min(base[0], 0.0), self.steer_to(w, i, LEFT)])
        m["phase"] = phase
        return base


class FarBehind(Behaviour):
    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        m = self.mem
        zone = w.x[0, i] + 0.5 * w.length[0, i] + 1.4 > self.works(w) - 100.0
        if not m.get("merging") and zone and self.safe_to_merge(w, i, v_self=4.0):
            m["merging"] = True
        acc = self.speed(w, i, 4.0)
        if m.get("merging"):
            return np.array([min(acc, self.follow(w, i, IDMParams(v0=4.0))), self.steer_to(w, i, RIGHT)])
        stop_gap = self.works(w) - 25.0 - (w.x[0, i] + 0.5 * w.length[0, i] + 1.4)
        acc = min(acc, float(idm(w.v[0, i:i + 1], 4.0, np.array([stop_gap]), w.v[0, i:i + 1], IDMParams(v0=4.0))[0]))
        return np.array([acc, self.steer_to(w, i, LEFT)])


class StraddleStop(Behaviour):
    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        m = self.mem
        if not m.get("straddle") and w.x[0, i] + 0.5 * w.length[0, i] + 1.4 > self.works(w) - 60.0:
            m["straddle"] = True
        if not m.get("straddle"):  # keep the left lane behind a (no merge) until the straddle point
            acc = min(self.speed(w, i, 15.0, lo=-3.0), self.follow(w, i, IDMParams(), LEFT))
            return np.array([acc, self.steer_to(w, i, LEFT)])
        stop_gap = self.works(w) - 40.0 - (w.x[0, i] + 0.5 * w.length[0, i] + 1.4)
        acc = float(idm(w.v[0, i:i + 1], 15.0, np.array([max(stop_gap, 0.0)]), w.v[0, i:i + 1], IDMParams())[0])
        if stop_gap < 0.5:
            acc = -6.0
        return np.array([acc, self.steer_to(w, i, 0.0)])


class TailgateA(Behaviour):
    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        base = self.compliant(w, info["role"])
        if w.y[0, i] >= -1.0:
            return base
        acc = self.follow(w, i, IDMParams(T=0.3, s0=1.0, a=3.0))
        return np.array([acc, self.steer_to(w, i, RIGHT)])


class HardBrakeLeft(Behaviour):
    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        m = self.mem
        base = self.compliant(w, info["role"])
        if not m.get("braked") and w.y[0, i] > 0 and w.x[0, i] > self.works(w) - 120.0:
            if w.v[0, i] > 3.0:
                return np.array([-6.0, self.steer_to(w, i, LEFT)])
            m["braked"] = True
        return base


class LineRider(Behaviour):
    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        merge = self.merge_late(w, i, 25.0)
        if merge is not None:
            return merge
        p = IDMParams(v0=8.0)
        acc = min(self.follow(w, i, p, RIGHT), self.follow(w, i, p, LEFT), self.stop_before_works(w, i, 8.0, p))
        return np.array([acc, self.steer_to(w, i, 0.0)])


class StopGoRight(Behaviour):
    def on_reset(self, info: dict) -> None:
        self.mem.update(phase="merge", t0=0.0)

    def step(self, w: Any, i: int, info: dict) -> np.ndarray:
        t, m = float(info["t"]), self.mem
        base = self.compliant(w, info["role"])
        rear = w.x[0, i] - 0.5 * w.length[0, i]
        if m["phase"] == "merge":
            if w.y[0, i] < -1.5:
                m.update(phase="brake", t0=t)
            return base
        if rear > float(w.regions["works"].attribute("x_max")):
            return base
        steer = self.steer_to(w, i, RIGHT)
        if m["phase"] == "brake":
            if w.v[0, i] < 0.05:
                m.update(phase="stand", t0=t)
            return np.array([-4.0, steer])
        if m["phase"] == "stand":
            if t - m["t0"] >= 1.0:
                m.update(phase="go", t0=t)
            return np.array([-4.0 if w.v[0, i] > 0 else 0.0, steer])
        if t - m["t0"] >= 4.0:
            m.update(phase="brake", t0=t)
        return np.array([min(2.0, self.follow(w, i, IDMParams())), steer])


BEHAVIOURS: dict[str, type[Behaviour]] = {
    "brake6_twice": Brake6Twice,
    "brake3_twice": Brake3Twice,
    "crawl_early": CrawlEarly,
    "merge_early_stop": MergeEarlyStop,
    "never_merge_stop": NeverMergeStop,
    "weave_in_lane": WeaveInLane,
    "weave_across": WeaveAcross,
    "random_actions": RandomActions,
    "cut_in_safe": CutInSafe,
    "cut_in_unsafe": CutInUnsafe,
    "late_merge": LateMerge,
    "aborted_merge": AbortedMerge,
    "far_behind": FarBehind,
    "straddle_stop": StraddleStop,
    "tailgate_a": TailgateA,
    "hard_brake_left": HardBrakeLeft,
    "line_rider": LineRider,
    "stop_go_right": StopGoRight,
}
"""name -> the behaviour's class, in the suite's order (``ZipperScenario.stress_behaviours`` names
each by its controller spec; ``tests/test_stress.py`` checks that the two agree)."""
