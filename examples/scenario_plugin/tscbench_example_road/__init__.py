"""``example_road_v0``: a scenario plugin for tscbench (the walk-through of docs/scenarios.md).

One car (``car``) on a two-lane road drives from x ~ U[0, 20] m past a goal line at x = 200 m
on the right lane (chart ``example_road``: DRIVE -> ARRIVED). Scripted drivers: ``compliant``
(keeps the right lane centre at 15 m/s) and ``drifts`` (steers onto the left lane: violates).
Registered through the entry point ``example_road_v0`` of the group ``tscbench.scenarios``
(pyproject.toml), so after ``pip install`` it runs with ``tscbench run example_road_v0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenarios import Params, Scenario
from scenarios.drivers import Driver, lane_steer
from scenarios.space import Param, ParameterSpace

__all__ = ["ExampleRoadParams", "ExampleRoadScenario"]


@dataclass(frozen=True)
class ExampleRoadParams(Params):
    """``speed`` [m/s] in [1, 30]: the car's start speed and the drivers' target."""

    speed: float = 15.0
    episode_time: float = 20.0

    def validate(self) -> None:
        super().validate()
        self._range("speed", 1.0, 30.0)


class KeepLane(Driver):
    """Keeps the lane centre ``y`` [m] at ``params.speed``."""

    def __init__(self, y: float) -> None:
        self.y = y

    def act_batch(self, world, role: str) -> np.ndarray:
        i = world.role_index[role]
        accel = np.clip(world.params.speed - world.v[:, i], -3.0, 2.0)
        return np.stack([accel, lane_steer(world, i, self.y)], axis=-1)


class ExampleRoadScenario(Scenario):
    id = "example_road_v0"
    params_cls = ExampleRoadParams
    roles = ("car",)
    agent_roles = ("car",)
    role_under_test = "car"
    drivers = {"car": {"compliant": KeepLane(-2.0), "drifts": KeepLane(2.0)}}
    reward_charts = {"car": ("example_road",)}
    rule_charts = ("example_road",)

    chart_paths = {"example_road": "example_road.yaml"}  # beside this module

    @classmethod
    def space(cls, params: ExampleRoadParams) -> ParameterSpace:
        """The declared parameter space (``tscbench params example_road_v0``); the spawn is its draw:
        x ~ U[0, 20] m, y ~ U[-2.5, -1.5] m (two draws, in this order), heading 0, speed ``params.speed``."""
        return ParameterSpace(cls.id, (
            Param.uniform("car.x", "m", 0.0, 20.0, doc="the car's initial x (rear axle)"),
            Param.uniform("car.y", "m", -2.5, 1.0, doc="the car's initial y (right lane centre +- 0.5)"),
            Param.fixed("car.heading", "rad", 0.0, doc="the car's initial heading"),
            Param.fixed("car.v", "m/s", params.speed, doc="the car's initial speed (= --param speed)"),
            Param.fixed("episode_time", "s", params.episode_time, kind="param", doc="truncation time"),
        ))
