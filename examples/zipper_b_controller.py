"""Vehicle B of the zipper scenario as an external (``exec:``) controller. Copy me.

    tscbench run zipper_v1 --controller "exec:python examples/zipper_b_controller.py"

Standalone: Python 3 standard library only. It speaks protocol 1 (docs/protocol.md): one
JSON object per line on stdin, one per line on stdout; logs go to stderr.

The road: right lane y in (-4, 0), left lane y in (0, 4). B starts on the left lane between
A (ahead, right lane) and C (behind, right lane). The construction area ``works`` (a box in
hello's ``regions``, e.g. x in [300, 360], y in [0, 4]) closes the left lane. B places itself in the middle of the gap between
A and C, merges into the right lane when both gaps are safe, and then follows A.

Action = [acceleration m/s^2, steering angle rad]; the vehicle is a kinematic bicycle
(wheelbase 2.8 m), positions are rear-axle centres, heading 0 = +x.
"""

import json
import math
import sys

WHEELBASE = 2.8  # [m]
CAR = 4.5  # vehicle length [m]; bumper gap = difference of rear axles - CAR
FRONT = 1.4 + CAR / 2  # rear axle -> front bumper [m]


def box(geometry, default):
    """(x_min, x_max, y_min, y_max) of a region: a dict of bounds (missing ones from
    ``default``) or a list of [x, y] points (or {"polygon": points})."""
    keys = ("x_min", "x_max", "y_min", "y_max")
    if not geometry:
        return default
    if isinstance(geometry, dict) and any(k in geometry for k in keys):
        return tuple(float(geometry.get(k, d)) for k, d in zip(keys, default))
    points = geometry.get("polygon", geometry.get("points")) if isinstance(geometry, dict) else geometry
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    return min(xs), max(xs), min(ys), max(ys)


def clip(value, low, high):
    return max(low, min(high, value))


class ZipperB:
    def __init__(self, hello):
        self.role = hello.get("role", "b")  # our key in each step's state
        regions = hello.get("regions", {})
        inf = float("inf")
        self.works = box(regions.get("works"), (300.0, 360.0, 0.0, 4.0))
        right = box(regions.get("right_lane"), (-inf, inf, -4.0, 0.0))
        left = box(regions.get("left_lane"), (-inf, inf, 0.0, 4.0))
        self.y_right = (right[2] + right[3]) / 2  # lane centres [m]
        self.y_left = (left[2] + left[3]) / 2
        self.right_top = right[3]  # y of the lane line
        self.low = hello.get("action_low", [-6.0, -0.5])
        self.high = hello.get("action_high", [3.0, 0.5])
        self.merging = False

    def reset(self):
        self.merging = False

    def act(self, state):
        me = state[self.role]
        x, y, heading, v = me["x"], me["y"], me["heading"], me["v"]
        # the other vehicles on the right lane: the nearest one ahead (A) and behind (C)
        others = [s for name, s in state.items() if name != self.role and s["y"] < self.right_top]
        ahead = min((s for s in others if s["x"] > x), key=lambda s: s["x"], default=None)
        behind = max((s for s in others if s["x"] <= x), key=lambda s: s["x"], default=None)
        gap_ahead = ahead["x"] - x - CAR if ahead else math.inf  # bumper to bumper [m]
        gap_behind = x - behind["x"] - CAR if behind else math.inf

        # merge once both gaps are safe (2 m plus 0.3 s of the approaching vehicle's speed)
        if not self.merging:
            ok_ahead = gap_ahead > 2.0 + 0.3 * v
            ok_behind = gap_behind > 2.0 + 0.3 * (behind["v"] if behind else 0.0)
            self.merging = ok_ahead and ok_behind

        # longitudinal: before merging, sit in the middle of the gap at its speed;
        # afterwards follow A at a gap of 3 m + 0.6 s (a PD law on gap and speed)
        if self.merging or not (ahead and behind):
            if ahead:
                accel = 0.5 * (gap_ahead - (3.0 + 0.6 * v)) + 1.0 * (ahead["v"] - v)
            else:
                accel = 0.5 * (15.0 - v)  # free road: cruise at 15 m/s
        else:
            x_mid = (ahead["x"] + behind["x"]) / 2
            accel = 0.4 * (x_mid - x) + 1.0 * ((ahead["v"] + behind["v"]) / 2 - v)
        if y + 1.5 > self.right_top:  # still (partly) on the left lane: never enter the works
            room = self.works[0] - (x + FRONT) - 10.0  # aim to stop 10 m before them
            if not self.merging and room < v * v / 4.0:  # less than braking at 2 m/s^2 needs
                accel = min(accel, -v * v / (2.0 * max(room, 0.5)))
            elif self.merging and room < 0.0:  # merging late, close to the works: creep
                accel = min(accel, 0.5 * (1.0 - v))  # at about 1 m/s

        # lateral: steer the heading towards the target lane centre (P on offset, P on heading);
        # at low speed a larger heading, so that B can still merge from (almost) standing
        y_ref = self.y_right if self.merging else self.y_left
        max_heading = clip(3.0 / max(v, 0.1), 0.2, 0.6)
        heading_ref = clip(1.5 / max(v, 5.0) * (y_ref - y), -max_heading, max_heading)
        yaw_rate = 3.0 * (heading_ref - heading)
        steer = math.atan(WHEELBASE * yaw_rate / max(v, 1.0))

        return [clip(accel, self.low[0], self.high[0]), clip(steer, self.low[1], self.high[1])]


def send(message):
    sys.stdout.write(json.dumps(message) + "\n")
    sys.stdout.flush()  # the bench waits for the line: always flush


def main():
    driver = None
    for line in sys.stdin:
        msg = json.loads(line)
        kind = msg.get("type")  # ignore fields and message types we do not know
        if kind == "hello":
            driver = ZipperB(msg)
            send({"type": "ready"})
        elif kind == "reset":
            driver.reset()
        elif kind == "step":
            send({"action": driver.act(msg["state"])})
        elif kind == "end":
            print(f"episode {msg.get('episode')}: {msg.get('verdicts')}", file=sys.stderr)
        elif kind == "close":
            break


if __name__ == "__main__":
    main()
