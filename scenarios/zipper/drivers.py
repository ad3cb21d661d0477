"""The zipper's scripted drivers: a and c keep the right lane behind their leaders, b merges (or not).

Batched and stateless like every driver of :mod:`scenarios.drivers` (whose building blocks,
:func:`~scenarios.drivers.idm` and :func:`~scenarios.drivers.lane_steer`, they use), each with its
single-world ``act_one`` (the same action of world 0 on Python floats, bit for bit; None where a
value is not finite or huge, and the core then calls ``act_batch``); the zipper
declares them with :mod:`scenarios.zipper.reactive` (``reactive``) and
:mod:`scenarios.zipper.training` (``wide``) in ``ZipperScenario.drivers`` (table in
:mod:`scenarios.zipper`).
"""

from __future__ import annotations

import numpy as np

from ..controllers import WorldView
from ..drivers import (
    LEFT,
    RIGHT,
    Driver,
    IDMParams,
    idm,
    idm_for,
    idm_one,
    lane_steer,
    lane_steer_one,
    leader,
    leader_one,
    same_lane,
    stack_actions,
    world_floats,
)

__all__ = ["ZipperA", "ZipperB", "ZipperC"]

_IDM = IDMParams()  # the default IDM of a and c (towards 15 m/s, T = 1.5 s)


def _works(world: WorldView) -> float:
    return float(world.regions["works"].attribute("x_min"))


class ZipperA(Driver):
    """a: keeps the right lane, IDM behind its lane leader towards ``v0``."""

    def __init__(self, p: IDMParams = _IDM) -> None:
        self.p = p

    def act_batch(self, world: WorldView, role: str) -> np.ndarray:
        i = world.role_index[role]
        gap, vl = leader(world, i, same_lane(world, i))
        p = idm_for(world, role, self.p)
        accel = idm(world.v[:, i], p.v0, gap, world.v[:, i] - vl, p)
        return stack_actions(accel, lane_steer(world, i, RIGHT))

    def act_one(self, world: WorldView, role: str, state: list) -> tuple[float, float] | None:
        """World 0's :meth:`act_batch` on floats (see the module docstring)."""
        f = world_floats(world, role, state, self.p)
        if f is None:
            return None
        x, y, h, v, length, (v0, T) = f
        i = world.role_index[role]
        side = y[i] > 0
        gap, vl = leader_one(x, length, v, i, [(yj > 0) == side for yj in y])
        vi = v[i]
        return idm_one(vi, v0, T, gap, vi - vl, self.p), lane_steer_one(y[i], h[i], vi, RIGHT)


class ZipperC(Driver):
    """c: keeps the right lane; ``yields``: b counts as a leader while it is ahead of c."""

    def __init__(self, yields: bool = True, p: IDMParams = _IDM) -> None:
        self.yields, self.p = yields, p

    def act_batch(self, world: WorldView, role: str) -> np.ndarray:
        i = world.role_index[role]
        cand = same_lane(world, i)
        if self.yields:
            cand[:, world.role_index["b"]] = True
        gap, vl = leader(world, i, cand)
        p = idm_for(world, role, self.p)
        accel = idm(world.v[:, i], p.v0, gap, world.v[:, i] - vl, p)
        return stack_actions(accel, lane_steer(world, i, RIGHT))

    def act_one(self, world: WorldView, role: str, state: list) -> tuple[float, float] | None:
        """World 0's :meth:`act_batch` on floats (see the module docstring)."""
        f = world_floats(world, role, state, self.p)
        if f is None:
            return None
        x, y, h, v, length, (v0, T) = f
        i = world.role_index[role]
        side = y[i] > 0
        cand = [(yj > 0) == side for yj in y]
        if self.yields:
            cand[world.role_index["b"]] = True
        gap, vl = leader_one(x, length, v, i, cand)
        vi = v[i]
        return idm_one(vi, v0, T, gap, vi - vl, self.p), lane_steer_one(y[i], h[i], vi, RIGHT)


class ZipperB(Driver):
    """b on the left lane. ``mode``: "compliant" | "late" | "never" | "cut_in".

    compliant: follows a (IDM, a counts as leader in either lane); in the last ``merge_zone`` m
    before the works it merges once the right-lane gaps to the vehicles ahead and behind exceed
    ``5 + 0.3 v`` m; while no gap is open it stops before a line ``stop_before`` m ahead of the works.
    Once its rear axle is right of the centre line it stays on the right lane.
    """

    def __init__(self, mode: str = "compliant", merge_zone: float = 100.0, stop_before: float = 25.0) -> None:
        self.mode, self.merge_zone, self.stop_before = mode, merge_zone, stop_before
        self.p = IDMParams(v0=28.0, a=3.0) if mode == "cut_in" else IDMParams()

    def act_batch(self, world: WorldView, role: str) -> np.ndarray:
        i, a = world.role_index[role], world.role_index["a"]
        x, v = world.x[:, i], world.v[:, i]
        works = _works(world)
        right = world.y < 0
        merged = world.y[:, i] < 0
        if self.mode == "never":
            want = np.zeros_like(merged)
        elif self.mode == "late":
            want = merged | (x > works)
        elif self.mode == "cut_in":
            gap_a = x - world.x[:, a] - 0.5 * (world.length[:, i] + world.length[:, a])
            want = merged | (gap_a > 6.0)
        else:
            dx = world.x - x[:, None]
            half = 0.5 * (world.length + world.length[:, i : i + 1])
            others = right.copy()
            others[:, i] = False
            ahead = np.where(others & (dx > 0), dx - half, np.inf).min(axis=1)
            behind = np.where(others & (dx <= 0), -dx - half, np.inf).min(axis=1)
            need = 5.0 + 0.3 * v
            want = merged | ((x > works - self.merge_zone) & (ahead > need) & (behind > need))
        # longitudinal
        if self.mode == "cut_in":
            cand = np.where(merged[:, None], right, False)
        elif self.mode == "never":
            cand = np.zeros_like(right)
        else:
            cand = np.where(merged[:, None], right, False)
            cand[:, a] = True
        gap, vl = leader(world, i, cand)
        accel = idm(v, self.p.v0, gap, v - vl, self.p)
        if self.mode == "compliant":
            stop_gap = works - self.stop_before - (x + 0.5 * world.length[:, i] + 1.4)
            stop = idm(v, self.p.v0, np.where(want, np.inf, stop_gap), v, self.p)
            accel = np.minimum(accel, stop)
        return stack_actions(accel, lane_steer(world, i, np.where(want, RIGHT, LEFT)))


    def act_one(self, world: WorldView, role: str, state: list) -> tuple[float, float] | None:
        """World 0's :meth:`act_batch` on floats (see the module docstring); every mode."""
        p = self.p
        f = world_floats(world, role, state, p)  # (b's IDM reads no behaviour parameters: p's v0, T)
        if f is None:
            return None
        x, y, h, v, length, _ = f
        i, a = world.role_index[role], world.role_index["a"]
        xi, vi, li = x[i], v[i], length[i]
        works = _works(world)
        right = [yj < 0 for yj in y]
        merged = y[i] < 0
        mode = self.mode
        if mode == "never":
            want = False
        elif mode == "late":
            want = merged or xi > works
        elif mode == "cut_in":
            want = merged or xi - x[a] - 0.5 * (li + length[a]) > 6.0
        else:
            ahead = behind = np.inf
            for j, r in enumerate(right):
                if r and j != i:
                    dx = x[j] - xi
                    half = 0.5 * (length[j] + li)
                    if dx > 0:
                        g = dx - half
                        ahead = g if g < ahead else ahead
                    else:
                        g = -dx - half
                        behind = g if g < behind else behind
            need = 5.0 + 0.3 * vi
            want = merged or (xi > works - self.merge_zone and ahead > need and behind > need)
        if mode == "never":
            cand = [False] * len(x)
        else:
            cand = right if merged else [False] * len(x)
            if mode != "cut_in":
                cand = list(cand)
                cand[a] = True
        gap, vl = leader_one(x, length, v, i, cand)
        accel = idm_one(vi, p.v0, p.T, gap, vi - vl, p)
        if mode == "compliant":
            stop_gap = works - self.stop_before - (xi + 0.5 * li + 1.4)
            stop = idm_one(vi, p.v0, p.T, np.inf if want else stop_gap, vi, p)
            accel = accel if accel <= stop else stop  # np.minimum: the first on ties
        return accel, lane_steer_one(y[i], h[i], vi, RIGHT if want else LEFT)
