"""``overtaking_oncoming_v0``: overtake Other only when the oncoming car is not impeded (StVO sec. 5(2)).

The seed paper's future work (sec. 4.6: "we have only trained an agent to overtake, who has not
learned to react to oncoming traffic"): the two-lane road of ``overtaking_v0`` with a third car
on the left lane that drives towards -x.

=========  ==========================================================================
agents     ``ego`` (Other and the oncoming car are scripted, or handed to ``controllers``)
vehicles   ``ego``, ``other``, ``oncoming`` (kinematic bicycles, L = 2.8 m, 4.5 m x 1.8 m)
action     Box float32 ``[accel, steer]``: accel in [-6, 3] m/s^2, steer in [-0.5, 0.5] rad
charts     ``overtaking`` (Fig. 1, the script: A -> B -> C -> D -> E) and
           ``overtaking_oncoming_rule`` (premise-consequence: whenever Ego's footprint is on the
           left lane, the oncoming car is more than 25 m + 3 s x the closing speed ahead, or past);
           monitored beside them ``overtaking_lanes`` (Fig. 1 with the lanes of Ego's footprint)
reward     ``overtaking`` (Eq. 3 with ``reward_mode="paper"``, else progress), the rule
           (progress reward: 1 while kept, -1 once broken), ``collision``, ``offroad``
rules      ``overtaking`` and ``overtaking_oncoming_rule`` (a success completes both)
=========  ==========================================================================

Road: right lane y in (-4, 0), left lane y in (0, 4); positions are rear-axle centres.

Spawn (per world, from its generator; always seven uniform draws, so worlds stay aligned): Ego
and Other as in ``overtaking_v0`` (Ego at x ~ U[0, 20] m, y ~ U[-2.5, -1.5] m, heading ~
U[-0.05, 0.05] rad, v ~ U[5, 15] m/s; Other at ``x_other``, y = -2, heading 0, ``other_speed``).
The oncoming car: with probability ``no_oncoming`` there is none, and the car is parked on the
left lane 150 m behind the origin (x = -150 m, v = 0, behind Ego for the whole episode: the rule
holds there and nothing else notices it); otherwise it starts at x ~ U[``oncoming_x_min``,
``oncoming_x_max``] m, y ~ 2 + U[-0.3, 0.3] m, heading exactly pi, speed ``oncoming_speed``.
With the defaults (Other parked at 100 m, oncoming at 15 m/s from 150-600 m) a scripted
overtake at 12 m/s that starts at once keeps the rule only when the oncoming car starts beyond
about 490 m; otherwise Ego has to wait behind Other until the oncoming car has passed.

Observation of ``ego`` (``obs_dedupe="atoms"``): the margins of the distinct atoms of both
charts (the Fig. 1 atoms of ``overtaking_v0``, then ``overlaps(ego, left_lane)``, ``oncoming.x -
ego.x > 25 + 3 (ego.v + oncoming.v)`` and ``oncoming.x - ego.x < -2``), then ``ego.heading``
[rad], ``ego.v`` [m/s]; names via ``ScenarioCore.observation_names("ego")``. Bound: |margin| <=
``obs_range`` (2000 m by default: the oncoming car drives away behind Ego at up to 45 m/s).

Termination: collision, off the road, an observation outside its box; truncation after
``episode_time`` (60 s by default: waiting for the oncoming car takes up to ~30 s).

Params (:class:`OvertakingOncomingParams`): ``other_speed`` [m/s] in [0, 30], ``x_other`` [m] in
[60, 500], ``oncoming_speed`` [m/s] in [0, 30], ``oncoming_x_min`` <= ``oncoming_x_max`` [m] in
[0, 1500], ``no_oncoming`` (probability) in [0, 1], ``other_speed_spread`` and ``oncoming_speed_spread``
[m/s] (default 0; ``s > 0``: that car's speed is drawn per world from ``U[speed, speed + s]`` and
kept, a training distribution; each sum at most 30 m/s), plus the shared :class:`scenarios.declaration.Params`.

Scripted drivers (``OvertakingOncomingScenario.drivers``: :mod:`scenarios.overtaking_oncoming.drivers`;
``impatient`` and Other's ``compliant`` are those of :mod:`scenarios.overtaking.drivers`):

=========  ===============  ===============================================================
role       name             behaviour
=========  ===============  ===============================================================
ego        compliant        the overtaking_v0 driver, but it pulls out only once the oncoming
                            car has passed or is far enough for the whole manoeuvre (predicted
                            at its target speed, with a 10 m reserve); else it waits behind
                            Other at the pull-out point (satisfies both charts)
ego        impatient        the overtaking_v0 driver: pulls out 45 m behind Other regardless
                            (violates the rule whenever the oncoming car is near)
ego        never_rejoins    waits like ``compliant`` but stays on the left lane (violates Fig. 1)
other      compliant        keeps the right lane centre at ``other_speed``
oncoming   compliant        drives straight on at its spawn speed (no reaction: an impeded
                            oncoming car is the rule's violation, not its problem)
=========  ===============  ===============================================================

Version history: v0 — first version. v0 (issue 21) — the monitored chart ``overtaking_lanes``
(``overtaking_v0``'s Fig. 1 with the lanes read from Ego's footprint) added; the charts above, the
default reward terms and the observation unchanged. v0 (stop 32) — ``other_speed_spread`` and
``oncoming_speed_spread`` added (default 0: every episode as before, bit for bit). v0 (stop 40) — the
monitored charts ``overtaking_oncoming_clear`` (the rule's consequence as a one-view invariant, payable
as a cost), ``overtaking_lane_ego`` (Ego's axle within 0.5 m of a lane centre) and ``overtaking_pace_ego``
(keep pace unless Other is close ahead in the lane and the oncoming car still to come) added; the
charts above, the default reward terms and the observation unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..declaration import Params, ParamsError, Scenario
from ..drivers import LEFT
from ..overtaking import other_speed_param
from ..overtaking.drivers import LaneKeeper, Overtaker
from ..space import Param, ParameterSpace
from .drivers import OncomingCar, PatientOvertaker

__all__ = ["OncomingCar", "OvertakingOncomingParams", "OvertakingOncomingScenario", "PatientOvertaker"]

#: Where the car of a world without oncoming traffic is parked: x [m] (behind Ego), y [m].
ABSENT_X, ABSENT_Y = -150.0, LEFT


@dataclass(frozen=True)
class OvertakingOncomingParams(Params):
    """Other (``other_speed`` [m/s], ``x_other`` [m]) and the oncoming car (see the module docstring)."""

    other_speed: float = 0.0
    x_other: float = 100.0
    other_speed_spread: float = 0.0
    oncoming_speed: float = 15.0
    oncoming_speed_spread: float = 0.0
    oncoming_x_min: float = 150.0
    oncoming_x_max: float = 600.0
    no_oncoming: float = 0.2
    episode_time: float = 60.0
    obs_range: float = 2000.0

    def validate(self) -> None:
        super().validate()
        self._range("other_speed", 0.0, 30.0)
        self._range("x_other", 60.0, 500.0)
        self._range("oncoming_speed", 0.0, 30.0)
        for name in ("other_speed", "oncoming_speed"):
            self._range(f"{name}_spread", 0.0, 30.0)
            total = getattr(self, name) + getattr(self, f"{name}_spread")
            if total > 30.0:
                raise ParamsError(f"{type(self).__name__}: {name} + {name}_spread = {total!r} exceeds 30 m/s")
        self._range("oncoming_x_min", 0.0, 1500.0)
        self._range("oncoming_x_max", 0.0, 1500.0)
        self._range("no_oncoming", 0.0, 1.0)
        if self.oncoming_x_min > self.oncoming_x_max:
            raise ParamsError(
                f"{type(self).__name__}.oncoming_x_min = {self.oncoming_x_min!r} exceeds "
                f"oncoming_x_max = {self.oncoming_x_max!r}"
            )


class OvertakingOncomingScenario(Scenario):
    id = "overtaking_oncoming_v0"
    params_cls = OvertakingOncomingParams
    roles = ("ego", "other", "oncoming")
    agent_roles = ("ego",)
    role_under_test = "ego"
    drivers = {
        "ego": {
            "compliant": PatientOvertaker(),
            "impatient": Overtaker(),
            "never_rejoins": PatientOvertaker(rejoin=None),
        },
        "other": {"compliant": LaneKeeper()},
        "oncoming": {"compliant": OncomingCar()},
    }
    default_drivers = {"other": "compliant", "oncoming": "compliant"}
    reward_charts = {"ego": ("overtaking", "overtaking_oncoming_rule")}
    rule_charts = ("overtaking", "overtaking_oncoming_rule")

    # overtaking_lanes, overtaking_oncoming_clear (the rule's consequence as a one-view chart, payable as a cost;
    # stop 40), overtaking_lane_ego / overtaking_pace_ego (near a lane centre, keep pace; stop 40): monitored and
    # payable by a reward spec; not in the default terms or the observation
    chart_paths = {"overtaking": "overtaking", "overtaking_oncoming_rule": "overtaking_oncoming_rule",
                   "overtaking_lanes": "overtaking_lanes", "overtaking_oncoming_clear": "overtaking_oncoming_clear",
                   "overtaking_lane_ego": "overtaking_lane_ego", "overtaking_pace_ego": "overtaking_pace_ego"}

    @classmethod
    def parked(cls, point, params) -> tuple[str, ...]:
        """Other at 0 m/s and the car of a world without oncoming traffic (parked behind Ego), or one
        spawned at 0 m/s, stand by design (their drivers keep their speed): not phantom stops."""
        out = ("other",) if float(point.get("other.v", 1.0)) == 0.0 else ()
        if int(point.get("oncoming.present", 1)) == 0 or float(point.get("oncoming.v", 1.0)) == 0.0:
            out += ("oncoming",)
        return out

    @classmethod
    def space(cls, params: OvertakingOncomingParams) -> ParameterSpace:
        """Seven draws in the first version's order: Ego's four, whether the oncoming car is there,
        its x and its y (drawn even when it is absent, so worlds stay aligned)."""
        p = params
        return ParameterSpace(cls.id, (
            Param.uniform("ego.x", "m", 0.0, 20.0, doc="Ego's initial x (rear axle)"),
            Param.uniform("ego.y", "m", -2.5, 1.0, doc="Ego's initial y (right lane centre +- 0.5)"),
            Param.uniform("ego.heading", "rad", -0.05, 0.1, doc="Ego's initial heading"),
            Param.uniform("ego.v", "m/s", 5.0, 10.0, doc="Ego's initial speed"),
            Param.fixed("other.x", "m", p.x_other, doc="Other's initial x (= --param x_other)"),
            Param.fixed("other.y", "m", -2.0, doc="Other's initial y (right lane centre)"),
            Param.fixed("other.heading", "rad", 0.0, doc="Other's initial heading"),
            other_speed_param(p),
            Param.choice("oncoming.present", "", (0, 1), (p.no_oncoming, 1.0 - p.no_oncoming),
                         doc=f"1: an oncoming car; 0: none (parked at x = {ABSENT_X:g} m, behind Ego)"),
            Param.uniform("oncoming.x", "m", p.oncoming_x_min, p.oncoming_x_max - p.oncoming_x_min,
                          doc="the oncoming car's initial x"),
            Param.uniform("oncoming.y", "m", LEFT - 0.3, 0.6, doc="the oncoming car's initial y (left lane centre +- 0.3)"),
            Param.fixed("oncoming.heading", "rad", float(np.pi), doc="the oncoming car's heading (towards -x)"),
            Param.uniform("oncoming.v", "m/s", p.oncoming_speed, p.oncoming_speed_spread,
                          doc="the oncoming car's speed, U[oncoming_speed, oncoming_speed + oncoming_speed_spread]")
            if p.oncoming_speed_spread > 0.0 else
            Param.fixed("oncoming.v", "m/s", p.oncoming_speed, doc="the oncoming car's speed (= --param oncoming_speed)"),
            Param.fixed("episode_time", "s", p.episode_time, kind="param", doc="truncation time (a Params field)"),
        ))

    @classmethod
    def spawn_at(cls, point, params: OvertakingOncomingParams) -> np.ndarray:
        rows = [[point[f"{r}.{f}"] for f in ("x", "y", "heading", "v")] for r in ("ego", "other")]
        if point["oncoming.present"] == 0:
            rows.append([ABSENT_X, ABSENT_Y, np.pi, 0.0])
        else:
            rows.append([point[f"oncoming.{f}"] for f in ("x", "y", "heading", "v")])
        return np.array(rows, dtype=float)
