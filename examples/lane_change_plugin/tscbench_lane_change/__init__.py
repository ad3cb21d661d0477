"""``lane_change_v0``: a scenario plugin with no scripted driver (the walk-through of docs/new-scenario.md).

One car (``car``, the only role, an agent) starts on the left lane of a two-lane road (x ~ U[0, 20] m,
y ~ U[1.5, 2.5] m, heading 0, at ``speed``) and must be wholly on the right lane before its rear axle
passes x = 120 m, then stay on it past the goal line at x = 200 m (chart ``lane_change``:
CHANGE -> RIGHT -> ARRIVED). Nobody wrote a driver that does this: ``drivers`` is empty, so
``tscbench reward-check`` has no scripted reference and a trained checkpoint is handed to it with
``--candidate``. Registered through the entry point ``lane_change_v0`` of the group
``tscbench.scenarios`` (pyproject.toml): after ``pip install`` every tscbench command finds it.

Params: ``speed`` [m/s] in [1, 30] (the start speed, 12), ``episode_time`` 20 s (the car needs
about 15 s to the goal line at 12 m/s). Actions, observation, rewards and termination are the
shared core's (docs/scenarios.md): [accel m/s^2, steer rad]; one margin per atom of the chart plus
heading and speed; the chart's reward terms and the safety terms; off the road ends the episode.
"""

from __future__ import annotations

from dataclasses import dataclass

from scenarios import Params, Scenario
from scenarios.space import Param, ParameterSpace

__all__ = ["LaneChangeParams", "LaneChangeScenario"]


@dataclass(frozen=True)
class LaneChangeParams(Params):
    """``speed`` [m/s] in [1, 30]: the car's start speed."""

    speed: float = 12.0
    episode_time: float = 20.0

    def validate(self) -> None:
        super().validate()
        self._range("speed", 1.0, 30.0)


class LaneChangeScenario(Scenario):
    id = "lane_change_v0"
    params_cls = LaneChangeParams
    roles = ("car",)
    agent_roles = ("car",)
    role_under_test = "car"
    drivers: dict = {}  # no scripted driver: the chart is the only teacher
    reward_charts = {"car": ("lane_change",)}
    rule_charts = ("lane_change",)

    chart_paths = {"lane_change": "lane_change.yaml"}  # beside this module

    @classmethod
    def space(cls, params: LaneChangeParams) -> ParameterSpace:
        """x ~ U[0, 20] m, y ~ U[1.5, 2.5] m (two draws, in this order), heading 0, speed ``params.speed``."""
        return ParameterSpace(cls.id, (
            Param.uniform("car.x", "m", 0.0, 20.0, doc="the car's initial x (rear axle)"),
            Param.uniform("car.y", "m", 1.5, 1.0, doc="the car's initial y (left lane centre +- 0.5)"),
            Param.fixed("car.heading", "rad", 0.0, doc="the car's initial heading"),
            Param.fixed("car.v", "m/s", params.speed, doc="the car's initial speed (= --param speed)"),
            Param.fixed("episode_time", "s", params.episode_time, kind="param", doc="truncation time"),
        ))
