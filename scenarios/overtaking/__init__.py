"""``overtaking_v0``: Ego overtakes Other on a two-lane road (seed paper Fig. 1, sec. 4).

=========  ==========================================================================
agents     ``ego`` (Other is driven by a scripted lane keeper, or by ``controllers``)
vehicles   ``ego``, ``other`` (kinematic bicycle, L = 2.8 m, 4.5 m x 1.8 m)
action     Box float32 ``[accel, steer]``: accel in [-6, 3] m/s^2, steer in [-0.5, 0.5] rad
chart      ``tsc_core/charts/overtaking.yaml`` (A -> B -> C -> D -> E, Eq. 2); monitored beside it
           ``overtaking_lanes`` (the same sequence with the lanes read from Ego's footprint:
           ``inside(ego, right_lane)``; a reward spec can pay it, ``ego=overtaking_lanes:paper``)
reward     ``overtaking``: Eq. 3 (``reward_mode="paper"``) or the progress reward; ``collision``,
           ``offroad``: -1 on the step it happens; chart term paid every 5th step
rule       ``overtaking`` (the report judges Fig. 1)
=========  ==========================================================================

Road: right lane y in (-4, 0), left lane y in (0, 4); positions are rear-axle centres.

Spawn (per world, from its generator): Other at ``x = x_other`` (default 100 m), ``y = -2``,
heading 0, speed ``other_speed``; Ego at x ~ U[0, 20] m, y ~ U[-2.5, -1.5] m, heading ~ U[-0.05,
0.05] rad, v ~ U[5, 15] m/s, so Ego starts 80-100 m behind Other on the right lane (node A).

Observation of ``ego`` (8 floats, ``obs_dedupe="atoms"``): the margins of the chart's atoms
``(other.x - ego.x) > 50``, ``right_lane.y_min < ego.y``, ``ego.y < right_lane.y_max``,
``(other.x - ego.x) > 0``, ``ego.y < left_lane.y_max``, ``(other.x - ego.x) < -50``, then
``ego.heading`` [rad], ``ego.v`` [m/s] (``(other.x - ego.x) < 0`` and ``left_lane.y_min < ego.y``
are the negations of kept margins). With ``"quantities"``: ``other.x - ego.x``, ``ego.y`` (as a margin
each), heading, speed. See ``ScenarioCore.observation_names("ego")``.

Termination: collision, off the road, an observation outside its box (|margins| <= obs_range =
250 m, |heading| <= pi); truncation after 40 s (2000 steps of 0.02 s).

Params (:class:`OvertakingParams`, plus the shared :class:`scenarios.declaration.Params`):
``other_speed`` [m/s] in [0, 30] (0 = parked, the paper's training case; 10 = its transfer case),
``x_other`` [m] in [60, 500], ``other_speed_spread`` [m/s] (default 0; ``s > 0``: Other's speed is
drawn per world from ``U[other_speed, other_speed + s]`` and kept, a training distribution).

Scripted drivers (``OvertakingScenario.drivers``, :mod:`scenarios.overtaking.drivers`):

=====  ===============  ===============================================================
role   name             behaviour
=====  ===============  ===============================================================
ego    compliant        pull out 45 m behind Other, pass on the left lane, rejoin the
                        right lane 60 m ahead (satisfies Fig. 1)
ego    never_rejoins    pulls out and passes but stays on the left lane (violates)
other  compliant        keeps the right lane centre at ``params.other_speed``
=====  ===============  ===============================================================

Version history: v0 — first version (paper defaults). v0 (issue 21) — the monitored chart
``overtaking_lanes`` added (the chart ``overtaking``, the default reward terms and the
observation unchanged). v0 (stop 32) — ``other_speed_spread`` added (default 0: every episode
as before, bit for bit).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..declaration import Params, ParamsError, Scenario
from ..space import Param, ParameterSpace
from .drivers import LaneKeeper, Overtaker

__all__ = ["OvertakingParams", "OvertakingScenario", "other_speed_param"]


def other_speed_param(params) -> Param:
    """Other's initial speed: ``other_speed``, or with ``other_speed_spread > 0`` a uniform draw."""
    if params.other_speed_spread > 0.0:
        return Param.uniform("other.v", "m/s", params.other_speed, params.other_speed_spread,
                             doc="Other's initial speed, U[other_speed, other_speed + other_speed_spread], which its driver keeps")
    return Param.fixed("other.v", "m/s", params.other_speed,
                       doc="Other's initial speed (= --param other_speed, which its driver keeps)")


@dataclass(frozen=True)
class OvertakingParams(Params):
    """``other_speed`` [m/s] in [0, 30]; ``x_other`` [m] in [60, 500] (Other's start);
    ``other_speed_spread`` [m/s] in [0, 30]: with ``s > 0`` each world spawns Other at
    ``U[other_speed, other_speed + s]`` (at most 30 m/s), which its driver keeps."""

    other_speed: float = 0.0
    x_other: float = 100.0
    other_speed_spread: float = 0.0

    def validate(self) -> None:
        super().validate()
        self._range("other_speed", 0.0, 30.0)
        self._range("x_other", 60.0, 500.0)
        self._range("other_speed_spread", 0.0, 30.0)
        if self.other_speed + self.other_speed_spread > 30.0:
            raise ParamsError(f"{type(self).__name__}: other_speed + other_speed_spread = "
                              f"{self.other_speed + self.other_speed_spread!r} exceeds 30 m/s")


class OvertakingScenario(Scenario):
    id = "overtaking_v0"
    params_cls = OvertakingParams
    roles = ("ego", "other")
    agent_roles = ("ego",)
    drivers = {
        "ego": {"compliant": Overtaker(), "never_rejoins": Overtaker(rejoin=None)},
        "other": {"compliant": LaneKeeper()},
    }
    default_drivers = {"other": "compliant"}
    role_under_test = "ego"
    reward_charts = {"ego": ("overtaking",)}
    rule_charts = ("overtaking",)
    # overtaking_lanes: monitored and payable by a reward spec; not in the default terms or the observation
    chart_paths = {"overtaking": "overtaking", "overtaking_lanes": "overtaking_lanes"}  # tsc_core/charts/

    @classmethod
    def parked(cls, point, params) -> tuple[str, ...]:
        """Other stands by design when it spawns at 0 m/s (its driver keeps that speed): not a phantom stop."""
        return ("other",) if float(point.get("other.v", 1.0)) == 0.0 else ()

    @classmethod
    def space(cls, params: OvertakingParams) -> ParameterSpace:
        """Ego's initial state (four draws, the first version's order); Other's is fixed by the params."""
        return ParameterSpace(cls.id, (
            Param.uniform("ego.x", "m", 0.0, 20.0, doc="Ego's initial x (rear axle)"),
            Param.uniform("ego.y", "m", -2.5, 1.0, doc="Ego's initial y (right lane centre +- 0.5)"),
            Param.uniform("ego.heading", "rad", -0.05, 0.1, doc="Ego's initial heading"),
            Param.uniform("ego.v", "m/s", 5.0, 10.0, doc="Ego's initial speed"),
            Param.fixed("other.x", "m", params.x_other, doc="Other's initial x (= --param x_other)"),
            Param.fixed("other.y", "m", -2.0, doc="Other's initial y (right lane centre)"),
            Param.fixed("other.heading", "rad", 0.0, doc="Other's initial heading"),
            other_speed_param(params),
            Param.fixed("episode_time", "s", params.episode_time, kind="param", doc="truncation time (a Params field)"),
        ))
