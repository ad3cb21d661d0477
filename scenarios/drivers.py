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
``DRIVERS[scenario_id][role][name]`` and :func:`lookup` read those declarations. A scenario keeps
its own drivers in its package (``scenarios/<name>/drivers.py``: :mod:`scenarios.overtaking.drivers`,
:mod:`scenarios.overtaking_oncoming.drivers`, :mod:`scenarios.zipper.drivers`), with a table of them
in its doc page; this module holds what every scenario shares.

Single-world path: a driver may also define ``act_one(world, role, state) -> (accel, steer) | None``,
the same action of world 0 on Python floats (``state``: the ``x, y, heading, v`` lists of world 0,
one entry per vehicle), with the same floating-point operations in the same order as
:meth:`act_batch` (transcendental functions stay numpy calls); None where it cannot be exact (a
non-finite input, a branch it does not cover), and the core then calls ``act_batch``. The core
uses it at ``B = 1`` only when the class defining ``act_one`` is the one defining ``act_batch`` or
a subclass of it (:func:`single_world_path`), so a subclass that overrides ``act_batch`` alone
keeps the batched path. The overtaking drivers have one
(``tests/test_single_world.py`` compares them with ``act_batch`` bit for bit).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from .controllers import WorldView, world_from_info

__all__ = ["DRIVERS", "Driver", "IDMParams", "idm", "idm_one", "lane_steer", "lane_steer_one", "leader_one", "lookup",
           "single_world_path", "stack_actions", "world_floats"]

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


_SAFE_ONE = 1e100  # idm_one / leader_one: inputs below it (no overflow to nan on the way)


def world_floats(world: WorldView, role: str, state: list, p: IDMParams):
    """``(x, y, heading, v, length, (v0, T))`` of world 0 as Python floats for a driver's ``act_one``:
    the ``state`` lists, the vehicles' lengths and ``p``'s desired speed and time gap for ``role``
    (:func:`idm_for`, world 0's value), or None where floats might not follow numpy bit for bit (a
    non-finite or huge value, a zero desired speed)."""
    x, y, h, v = state
    length = world.length[0].tolist()
    q = idm_for(world, role, p)
    v0, T = (q.v0, q.T) if q is p else (_first(q.v0), _first(q.T))
    tot = abs(v0) + abs(T)
    for a in x + y + h + v + length:
        tot += abs(a)
    if not tot < _SAFE_ONE or v0 == 0.0:  # False for nan and inf too
        return None
    return x, y, h, v, length, (v0, T)


def _first(a) -> float:
    return float(a) if np.ndim(a) == 0 else float(np.asarray(a).reshape(-1)[0])


def leader_one(x: list, length: list, v: list, i: int, candidates: list) -> tuple[float, float]:
    """:func:`leader` of world 0 on finite floats: the first nearest candidate ahead (np.argmin),
    vehicle 0's speed where there is none (the gap is then inf)."""
    xi, li = x[i], length[i]
    best, jb = np.inf, 0
    for j, ok in enumerate(candidates):
        if j != i and ok:
            dx = x[j] - xi
            if dx > 0:
                g = dx - 0.5 * (length[j] + li)
                if g < best:
                    best, jb = g, j
    return best, v[jb]


_P4 = np.empty(1)  # idm_one's (v / v0) ** 4 as the batched path computes it: on a (1,) array


def idm_one(v: float, v0: float, T: float, gap: float, dv: float, p: IDMParams) -> float:
    """:func:`idm` of one vehicle on finite floats (``gap`` may be inf): the same operations in the
    same order (``** 2`` as numpy's square, a product; ``** 4`` by numpy on a one-element array)."""
    u = v * T + v * dv / (2.0 * float(np.sqrt(p.a * p.b)))
    s_star = p.s0 + (u if u > 0.0 else 0.0)  # np.maximum(0.0, u)
    if gap - gap == 0.0:  # finite
        q = s_star / (gap if gap >= 0.1 else 0.1)
        inter = q * q
    else:
        inter = 0.0
    _P4[0] = v / v0
    return clip_one(p.a * (1.0 - float((_P4 ** 4)[0]) - inter), -6.0, 3.0)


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


def stack_actions(accel, steer) -> np.ndarray:
    """The ``(B, 2)`` actions of a driver's accelerations and steering angles, one row per world."""
    return np.stack([accel, steer], axis=-1)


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
