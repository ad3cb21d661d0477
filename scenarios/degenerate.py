"""Degenerate behaviours: scripted drivers that do not do the job, for any scenario and role.

``tscbench reward-check`` (:mod:`bench.reward_check`) asks what a reward spec pays for these,
next to what it pays for the scenario's compliant drivers: a reward that pays standing still
(nearly) as well as driving teaches standing still. They act through the vehicle action every
driver gives (``[accel m/s^2, steer rad]``) within the vehicle limits (``world.limits`` on a
:class:`~scenarios.base.ScenarioCore`, :data:`scenarios.sim.DEFAULT_LIMITS` on a plain
:class:`~scenarios.controllers.WorldView`), and know nothing of the scenario beyond the road's
direction (x, as every scenario declares its road by its y band, ``Scenario.road``):

========  ===================================================================================
name      behaviour
========  ===================================================================================
stand     brakes at the vehicle's largest deceleration until it stands, then stays
crawl     a P controller on the speed towards ``CRAWL_SPEED`` (2 m/s)
throttle  the largest acceleration, all the time
random    uniform random actions over the whole action box, drawn per decision from a
          generator seeded by ``seed`` (per world batch, restarted at every full reset)
offroad   steers towards the nearer road edge and beyond it (heading up to ``OFFROAD_HEADING``
          off the road's direction), speed kept (at least ``OFFROAD_MIN_SPEED``)
========  ===================================================================================

stand, crawl and throttle hold the road's direction (the one of 0 and pi nearer the car's
heading: an oncoming car keeps coming), so they stay in their lane. Every one of them is a
driver spec too (``a=stand``, ``b=offroad`` ...: :func:`scenarios.controller_spec.make_driver`
falls back on :data:`GENERIC` for a name the scenario does not declare for the role).
Stateless except ``random``, which keeps its generator per world batch like
:class:`scenarios.zipper.training.WideB`.
"""

from __future__ import annotations

import numpy as np

from .drivers import Driver
from .sim import DEFAULT_LIMITS, WHEELBASE

__all__ = ["CRAWL_SPEED", "GENERIC", "Crawl", "Offroad", "Stand", "Throttle", "UniformRandom", "hold_road_heading"]

CRAWL_SPEED = 2.0  #: [m/s]
OFFROAD_HEADING = 0.3  #: [rad] the largest heading off the road's direction while leaving it
OFFROAD_MIN_SPEED = 5.0  #: [m/s]
_K_HEADING = 3.0  #: heading error -> yaw rate [1/s] (as scenarios.drivers.lane_steer)
_K_SPEED = 1.0  #: speed error -> acceleration [1/s]


def _limits(world):
    return getattr(world, "limits", None) or DEFAULT_LIMITS


def _steer_to(world, i: int, heading_target) -> np.ndarray:
    """Steering [rad] (B,) that turns vehicle ``i`` towards ``heading_target`` [rad] (bicycle model)."""
    err = np.angle(np.exp(1j * (heading_target - world.heading[:, i])))  # wrapped into (-pi, pi]
    return np.arctan(WHEELBASE * _K_HEADING * err / np.maximum(world.v[:, i], 1.0))


def _road_direction(world, i: int) -> np.ndarray:
    """0 or pi (B,): the road's direction nearer the heading of vehicle ``i``."""
    return np.where(np.cos(world.heading[:, i]) >= 0.0, 0.0, np.pi)


def hold_road_heading(world, i: int) -> np.ndarray:
    """Steering [rad] (B,) that keeps vehicle ``i`` on the road's direction (so in its lane)."""
    return _steer_to(world, i, _road_direction(world, i))


def _out(accel, steer) -> np.ndarray:
    return np.stack([np.broadcast_to(accel, np.shape(steer)), steer], axis=-1).astype(np.float64)


class Stand(Driver):
    """Brakes at ``a_min`` until the car stands (the sim keeps ``v >= v_min``), then 0."""

    def act_batch(self, world, role: str) -> np.ndarray:
        i = world.role_index[role]
        lim = _limits(world)
        accel = np.where(world.v[:, i] > lim.v_min, lim.a_min, 0.0)
        return _out(accel, hold_road_heading(world, i))


class Crawl(Driver):
    """Towards ``speed`` [m/s] (default :data:`CRAWL_SPEED`) with a P controller on the speed."""

    def __init__(self, speed: float = CRAWL_SPEED) -> None:
        self.speed = speed

    def act_batch(self, world, role: str) -> np.ndarray:
        i = world.role_index[role]
        lim = _limits(world)
        accel = np.clip(_K_SPEED * (self.speed - world.v[:, i]), lim.a_min, lim.a_max)
        return _out(accel, hold_road_heading(world, i))


class Throttle(Driver):
    """Full throttle: ``a_max`` at every decision."""

    def act_batch(self, world, role: str) -> np.ndarray:
        i = world.role_index[role]
        return _out(np.full(len(world.t), _limits(world).a_max), hold_road_heading(world, i))


class Offroad(Driver):
    """Leaves the road: heads ``OFFROAD_HEADING`` off the road's direction towards the nearer edge."""

    def __init__(self, road: tuple[float, float] | None = None) -> None:
        self.road = road

    def act_batch(self, world, role: str) -> np.ndarray:
        i = world.role_index[role]
        road = self.road or getattr(getattr(world, "scenario", None), "road", None) or (-4.0, 4.0)
        y = world.y[:, i]
        up = (road[1] - y) <= (y - road[0])  # the upper edge is the nearer one
        forward = _road_direction(world, i)
        # turning left (+) moves a car driving along +x up, one driving along -x down
        left = np.where(forward == 0.0, up, ~up)
        target = forward + np.where(left, OFFROAD_HEADING, -OFFROAD_HEADING)
        lim = _limits(world)
        accel = np.clip(_K_SPEED * (OFFROAD_MIN_SPEED - world.v[:, i]), 0.0, lim.a_max)
        return _out(accel, _steer_to(world, i, target))


class UniformRandom(Driver):
    """Uniform random ``[accel, steer]`` over ``[a_min, a_max] x [-delta_max, delta_max]``, per decision.

    The generator is seeded by ``seed`` and restarted at every full reset of a world batch
    (``reset_batch`` with every world), so the same seed gives the same actions."""

    def __init__(self, seed: int = 0) -> None:
        self.seed = int(seed)
        self._rng: dict[int, np.random.Generator] = {}  # per world batch (core)

    def reset_batch(self, world, role: str, mask: np.ndarray) -> None:
        if np.all(mask) or id(world) not in self._rng:
            self._rng[id(world)] = np.random.default_rng([self.seed, 23])

    def act_batch(self, world, role: str) -> np.ndarray:
        rng = self._rng.get(id(world))
        if rng is None:  # a world that was never reset through reset_batch (a per-episode controller)
            rng = self._rng[id(world)] = np.random.default_rng([self.seed, 23])
        lim = _limits(world)
        u = rng.uniform(-1.0, 1.0, size=(len(world.t), 2))
        lo = np.array([lim.a_min, -lim.delta_max])
        hi = np.array([lim.a_max, lim.delta_max])
        return lo + (u + 1.0) * 0.5 * (hi - lo)


def generic(seed: int = 0) -> dict[str, Driver]:
    """A fresh set of the degenerate drivers (``random`` seeded by ``seed``), by name."""
    return {"stand": Stand(), "crawl": Crawl(), "throttle": Throttle(), "random": UniformRandom(seed),
            "offroad": Offroad()}


GENERIC: dict[str, Driver] = generic()
"""The degenerate drivers by name (``random`` with seed 0): every role's fallback driver names."""
