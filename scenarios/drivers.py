"""Scripted drivers, vectorized over the batch: the compliant and violating behaviours per role.

Every driver implements ``act_batch(world, role) -> (B, 2)`` (``[accel m/s^2, steer rad]``) on a
:class:`scenarios.controllers.WorldView` (a :class:`scenarios.base.ScenarioCore` is one) and is
stateless: its action depends on the current state only, so it runs on any batch and as a
per-episode Controller (``driver.as_controller()``, attach with ``make(..., controllers=...)``).

Building blocks: :func:`lane_steer` (a P controller on the lateral offset that commands a heading,
and a P controller on the heading error turned into a steering angle through the bicycle model)
and :func:`idm` (the Intelligent Driver Model; the leader is the nearest vehicle ahead among
the candidates a driver chooses, gaps are bumper to bumper [m]).

Each scenario declares which drivers it offers (``Scenario.drivers``, role -> name -> driver);
``DRIVERS[scenario_id][role][name]`` and :func:`lookup` read those declarations. The built-in ones:

=============  ====  ===============  ==========================================================
scenario       role  name             behaviour
=============  ====  ===============  ==========================================================
overtaking_v0  ego   compliant        pull out 45 m behind Other, pass on the left lane, rejoin
                                      the right lane 60 m ahead (satisfies Fig. 1)
overtaking_v0  ego   never_rejoins    pulls out and passes but stays on the left lane (violates)
overtaking_v0  other compliant        keeps the right lane centre at ``params.other_speed``
zipper_v0      a     compliant        keeps the right lane, IDM towards 15 m/s
zipper_v0      b     compliant        keeps behind a on the left lane, merges into the gap
                                      between a and c in the 100 m before the works, stops before
                                      the works while no gap is open
zipper_v0      b     late             merges only once its rear axle is past the works start
                                      (drives into the works: NW violated)
zipper_v0      b     never            stays on the left lane (drives into the works)
zipper_v0      b     cut_in           speeds up (IDM towards 28 m/s) and merges ahead of a (order violated)
zipper_v0      c     compliant        keeps the right lane and yields: follows b while b is
                                      ahead of it (opens the gap for b)
zipper_v0      c     closes_gap       ignores b, closes up behind a (T = 0.5 s, towards 20 m/s)
zipper_v0      a, c  reactive         careful traffic (:mod:`scenarios.zipper.reactive`): IDM behind whoever
                                      occupies its lane band ahead, RSS braking, c yields to a moving b
zipper_v0      b     wide             a random B program per world plus random braking, for training
                                      the traffic (:mod:`scenarios.zipper.training`)
=============  ====  ===============  ==========================================================

(``overtaking_oncoming_v0`` keeps its drivers in :mod:`scenarios.overtaking_oncoming`.)

Single-world path: a driver may also define ``act_one(world, role, state) -> (accel, steer) | None``,
the same action of world 0 on Python floats (``state``: the ``x, y, heading, v`` lists of world 0,
one entry per vehicle), with the same floating-point operations in the same order as
:meth:`act_batch` (transcendental functions stay numpy calls); None where it cannot be exact (a
non-finite input, a branch it does not cover), and the core then calls ``act_batch``. The core
uses it at ``B = 1`` only when the class defining ``act_one`` is the one defining ``act_batch`` or
a subclass of it (:func:`single_world_path`), so a subclass that overrides ``act_batch`` alone
keeps the batched path. :class:`LaneKeeper` and :class:`Overtaker` have one
(``tests/test_single_world.py`` compares them with ``act_batch`` bit for bit).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from .controllers import WorldView, world_from_info

__all__ = ["DRIVERS", "Driver", "IDMParams", "LaneKeeper", "Overtaker", "ZipperA", "ZipperB", "ZipperC", "idm",
           "lane_steer", "lane_steer_one", "lookup", "single_world_path"]

RIGHT, LEFT = -2.0, 2.0  # lane centres [m]


def lane_steer(world: WorldView, i: int, y_target, k_y: float = 0.12, max_heading: float = 0.15, k_h: float = 3.0):
    """Steering [rad] (B,) that brings vehicle ``i`` to the lateral position ``y_target`` [m]."""
    heading_cmd = np.clip(-k_y * (world.y[:, i] - y_target), -max_heading, max_heading)
    rate = k_h * (heading_cmd - world.heading[:, i])  # desired yaw rate [rad/s]
    return np.arctan(2.8 * rate / np.maximum(world.v[:, i], 1.0))


def clip_one(a: float, lo: float, hi: float) -> float:
    """``np.clip(a, lo, hi)`` of a finite float with ``lo < hi`` both non-zero (equal on ties)."""
    return lo if a < lo else (hi if a > hi else a)


def lane_steer_one(y: float, heading: float, v: float, y_target: float, k_y: float = 0.12, max_heading: float = 0.15,
                   k_h: float = 3.0) -> float:
    """:func:`lane_steer` of one vehicle on finite Python floats (same operations, same order)."""
    heading_cmd = clip_one(-k_y * (y - y_target), -max_heading, max_heading)
    rate = k_h * (heading_cmd - heading)
    return float(np.arctan(2.8 * rate / (v if v > 1.0 else 1.0)))


_HUGE_SUM = 1e300  # finite(): a sum of absolute values below it


def finite(*vals: float) -> bool:
    """Every value finite (and not huge enough for a sum to overflow)."""
    tot = 0.0
    for a in vals:
        tot += abs(a)
    return tot < _HUGE_SUM


def single_world_path(driver):
    """``driver.act_one`` where the core may use it (see the module docstring), else None."""
    cls = type(driver)
    if getattr(cls, "act_one", None) is None:
        return None
    owner = {name: next(k for k in cls.__mro__ if name in k.__dict__) for name in ("act_batch", "act_one")}
    return driver.act_one if issubclass(owner["act_one"], owner["act_batch"]) else None


@dataclass(frozen=True)
class IDMParams:
    """IDM: desired speed v0 [m/s], time headway T [s], jam gap s0 [m], accel a, comfortable decel b [m/s^2]."""

    v0: float = 15.0
    T: float = 1.5
    s0: float = 2.0
    a: float = 1.5
    b: float = 2.0


def idm_for(world: WorldView, role: str, p: IDMParams) -> IDMParams:
    """``p`` with the desired speed ``v0`` and time gap ``T`` that the worlds' points set for ``role``
    (``world.behaviour["ROLE.v0"]``, ``["ROLE.T"]``: (B,) values, NaN where a world keeps ``p``'s;
    :mod:`scenarios.space`); ``p`` itself when none is set (the same operations as before)."""
    beh = getattr(world, "behaviour", None)
    if not beh:
        return p
    v0, T = beh.get(f"{role}.v0"), beh.get(f"{role}.T")
    if v0 is None and T is None:
        return p
    return IDMParams(v0=p.v0 if v0 is None else np.where(np.isnan(v0), p.v0, v0),
                     T=p.T if T is None else np.where(np.isnan(T), p.T, T), s0=p.s0, a=p.a, b=p.b)


def idm(v, v0, gap, dv, p: IDMParams) -> np.ndarray:
    """IDM acceleration (B,); ``gap`` bumper gap to the leader [m] (inf: none), ``dv`` = v - v_leader."""
    s_star = p.s0 + np.maximum(0.0, v * p.T + v * dv / (2.0 * np.sqrt(p.a * p.b)))
    with np.errstate(divide="ignore", invalid="ignore"):
        inter = np.where(np.isfinite(gap), (s_star / np.maximum(gap, 0.1)) ** 2, 0.0)
    return np.clip(p.a * (1.0 - (v / v0) ** 4 - inter), -6.0, 3.0)


def leader(world: WorldView, i: int, candidates: np.ndarray):
    """Bumper gap [m] and speed of the nearest vehicle ahead of ``i`` among ``candidates`` (B, N)."""
    dx = world.x - world.x[:, i : i + 1]
    gap = dx - 0.5 * (world.length + world.length[:, i : i + 1])
    ok = candidates & (dx > 0)
    ok[:, i] = False
    g = np.where(ok, gap, np.inf)
    j = np.argmin(g, axis=1)
    rows = np.arange(len(j))
    return g[rows, j], world.v[rows, j]


def same_lane(world: WorldView, i: int) -> np.ndarray:
    """(B, N): vehicles whose rear axle is on the same side of the centre line as ``i``."""
    return (world.y > 0) == (world.y[:, i : i + 1] > 0)


class Driver:
    """Base class: subclasses implement :meth:`act_batch`."""

    def act_batch(self, world: WorldView, role: str) -> np.ndarray:
        raise NotImplementedError

    def as_controller(self) -> DriverController:
        return DriverController(self)


class DriverController:
    """A batched driver as a per-episode Controller (``B = 1`` world built from ``info``).

    ``world``: a ``B = 1`` :class:`WorldView` whose values are those ``info`` describes at every
    call (the bench binds its :class:`scenarios.base.ScenarioCore`): then the driver reads it
    directly (its ``act_one`` where it has one, :func:`single_world_path`), without the
    dict -> array round trip of :func:`world_from_info`; the same action bit for bit."""

    def __init__(self, driver: Driver, world: WorldView | None = None) -> None:
        self.driver = driver
        self.world = world
        self._one = single_world_path(driver)

    def reset(self, info: dict) -> None:
        return None

    def act(self, observation: np.ndarray, info: dict) -> np.ndarray:
        w = self.world
        if w is None:
            return self.driver.act_batch(world_from_info(info), info["role"])[0]
        if self._one is not None:
            state = [w.x[0].tolist(), w.y[0].tolist(), w.heading[0].tolist(), w.v[0].tolist()]
            out = self._one(w, info["role"], state)
            if out is not None:
                return np.array(out, dtype=np.float64)
        return self.driver.act_batch(w, info["role"])[0]


def _out(accel, steer) -> np.ndarray:
    return np.stack([accel, steer], axis=-1)


# -- overtaking ------------------------------------------------------------------------------------


class LaneKeeper(Driver):
    """Keeps the right lane centre at ``params.other_speed`` [m/s] (a P controller on speed)."""

    def act_batch(self, world: WorldView, role: str) -> np.ndarray:
        i = world.role_index[role]
        target = float(getattr(world.params, "other_speed", 0.0))
        accel = np.clip(2.0 * (target - world.v[:, i]), -6.0, 3.0)
        return _out(accel, lane_steer(world, i, RIGHT))

    def act_one(self, world: WorldView, role: str, state: list) -> tuple[float, float] | None:
        # finite(), clip_one() and lane_steer_one(y, h, v, RIGHT) inline (the same operations)
        i = world.role_index[role]
        target = float(getattr(world.params, "other_speed", 0.0))
        y, h, v = state[1][i], state[2][i], state[3][i]
        if not abs(target) + abs(y) + abs(h) + abs(v) < _HUGE_SUM:
            return None
        a = 2.0 * (target - v)
        a = -6.0 if a < -6.0 else (3.0 if a > 3.0 else a)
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
        return _out(accel, lane_steer(world, i, y_target))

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


# -- zipper ----------------------------------------------------------------------------------------


def _works(world: WorldView) -> float:
    return float(world.regions["works"].attribute("x_min"))


class ZipperA(Driver):
    """a: keeps the right lane, IDM behind its lane leader towards ``v0``."""

    def __init__(self, p: IDMParams = IDMParams()) -> None:
        self.p = p

    def act_batch(self, world: WorldView, role: str) -> np.ndarray:
        i = world.role_index[role]
        gap, vl = leader(world, i, same_lane(world, i))
        p = idm_for(world, role, self.p)
        accel = idm(world.v[:, i], p.v0, gap, world.v[:, i] - vl, p)
        return _out(accel, lane_steer(world, i, RIGHT))


class ZipperC(Driver):
    """c: keeps the right lane; ``yields``: b counts as a leader while it is ahead of c."""

    def __init__(self, yields: bool = True, p: IDMParams = IDMParams()) -> None:
        self.yields, self.p = yields, p

    def act_batch(self, world: WorldView, role: str) -> np.ndarray:
        i = world.role_index[role]
        cand = same_lane(world, i)
        if self.yields:
            cand[:, world.role_index["b"]] = True
        gap, vl = leader(world, i, cand)
        p = idm_for(world, role, self.p)
        accel = idm(world.v[:, i], p.v0, gap, world.v[:, i] - vl, p)
        return _out(accel, lane_steer(world, i, RIGHT))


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
        return _out(accel, lane_steer(world, i, np.where(want, RIGHT, LEFT)))


class _DriverTable(Mapping):
    """``DRIVERS[scenario_id][role][name]``: a read-only view of the scenarios' declarations."""

    def __getitem__(self, scenario_id: str) -> Mapping[str, Mapping[str, Driver]]:
        from .registry import get

        return get(scenario_id).drivers

    def __iter__(self) -> Iterator[str]:
        from .registry import ids

        return iter(ids())

    def __len__(self) -> int:
        from .registry import ids

        return len(ids())



DRIVERS: Mapping[str, Mapping[str, Mapping[str, Driver]]] = _DriverTable()
"""``DRIVERS[scenario_id][role][name]``: each scenario's declared ``drivers`` (``Scenario.drivers``)."""


def lookup(scenario: str | type, role: str, name: str) -> Driver:
    """The scripted driver ``name`` of ``role`` in a scenario (its id or its class).

    ValueError naming the known ones (or the unknown scenario).
    """
    if isinstance(scenario, str):
        from .registry import get

        try:
            scenario = get(scenario)
        except KeyError as exc:
            raise ValueError(str(exc)) from None
    known = scenario.drivers.get(role, {})
    if name not in known:
        raise ValueError(f"no driver {name!r} for {scenario.id} role {role!r} (known: {', '.join(known)})")
    return known[name]
