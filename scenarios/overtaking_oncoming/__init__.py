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
           left lane, the oncoming car is more than 25 m + 3 s x the closing speed ahead, or past)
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
[0, 1500], ``no_oncoming`` (probability) in [0, 1], plus the shared :class:`scenarios.declaration.Params`.

Scripted drivers (``OvertakingOncomingScenario.drivers``):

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

Version history: v0 — first version.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tsc_core import ChartFile, load, shipped_chart

from ..controllers import WorldView
from ..declaration import Params, ParamsError, Scenario
from ..drivers import (
    LEFT,
    RIGHT,
    Driver,
    IDMParams,
    LaneKeeper,
    Overtaker,
    clip_one,
    finite,
    idm,
    lane_steer,
    lane_steer_one,
)
from ..space import Param, ParameterSpace

__all__ = ["OncomingCar", "OvertakingOncomingParams", "OvertakingOncomingScenario", "PatientOvertaker"]

#: Where the car of a world without oncoming traffic is parked: x [m] (behind Ego), y [m].
ABSENT_X, ABSENT_Y = -150.0, LEFT


@dataclass(frozen=True)
class OvertakingOncomingParams(Params):
    """Other (``other_speed`` [m/s], ``x_other`` [m]) and the oncoming car (see the module docstring)."""

    other_speed: float = 0.0
    x_other: float = 100.0
    oncoming_speed: float = 15.0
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
        self._range("oncoming_x_min", 0.0, 1500.0)
        self._range("oncoming_x_max", 0.0, 1500.0)
        self._range("no_oncoming", 0.0, 1.0)
        if self.oncoming_x_min > self.oncoming_x_max:
            raise ParamsError(
                f"{type(self).__name__}.oncoming_x_min = {self.oncoming_x_min!r} exceeds "
                f"oncoming_x_max = {self.oncoming_x_max!r}"
            )


class OncomingCar(Driver):
    """Drives straight on: no acceleration, no steering (keeps its spawn speed and heading pi)."""

    def act_batch(self, world: WorldView, role: str) -> np.ndarray:
        return np.zeros((len(world.x), 2))

    def act_one(self, world: WorldView, role: str, state: list) -> tuple[float, float]:
        return 0.0, 0.0


class PatientOvertaker(Driver):
    """Ego: the ``overtaking_v0`` overtaker that waits for the oncoming car (see the module docstring).

    It goes when the oncoming car is past (``d < -5`` m) or when, predicted at constant speeds
    (its own at the target ``max(12, other.v + 8)`` m/s, after the time lost accelerating to it),
    the oncoming car is still more than the rule's safe distance plus ``reserve`` m ahead at the
    moment Ego is back on the right lane (``rejoin + 15`` m past Other). Once its rear axle is
    above y = -1.2 m (it has begun to pull out) it carries on. Otherwise it brakes (IDM) for a
    stop point ``pull_out`` m behind Other on the right lane.
    """

    def __init__(self, pull_out: float = 45.0, rejoin: float | None = 60.0, reserve: float = 10.0) -> None:
        self.pull_out, self.rejoin, self.reserve = pull_out, rejoin, reserve

    def act_batch(self, world: WorldView, role: str) -> np.ndarray:
        idx = world.role_index
        i, o, c = idx[role], idx["other"], idx["oncoming"]
        x, v = world.x[:, i], world.v[:, i]
        ahead = world.x[:, o] - x  # Other's lead [m]
        d = world.x[:, c] - x  # the oncoming car's lead [m]
        v_other, v_on = world.v[:, o], world.v[:, c]
        v_t = np.maximum(12.0, v_other + 8.0)
        back = (60.0 if self.rejoin is None else self.rejoin) + 15.0  # back on the right lane [m past Other]
        t_end = (ahead + back) / np.maximum(v_t - v_other, 1.0) + np.maximum(v_t - v, 0.0) / 2.0 + 1.0
        travel = ahead + back + v_other * t_end
        d_end = d - travel - v_on * t_end
        far = d_end > 25.0 + 3.0 * (v_t + v_on) + self.reserve
        go = (d < -5.0) | far | (world.y[:, i] > -1.2)
        passing = go & (ahead < self.pull_out)
        if self.rejoin is not None:
            passing &= -ahead < self.rejoin
        accel = np.clip(1.0 * (v_t - v), -3.0, 2.0)
        wait = ~go & (ahead > 0)
        p = IDMParams(v0=12.0)
        stop = idm(v, p.v0, ahead - self.pull_out, v - v_other, p)
        accel = np.where(wait, np.minimum(accel, stop), accel)
        return np.stack([accel, lane_steer(world, i, np.where(passing, LEFT, RIGHT))], axis=-1)

    def act_one(self, world: WorldView, role: str, state: list) -> tuple[float, float] | None:
        """:meth:`act_batch` of world 0 on floats; None while it waits (the IDM stop stays batched)."""
        idx = world.role_index
        i, o, c = idx[role], idx["other"], idx["oncoming"]
        X, Y, H, V = state
        x, v, y = X[i], V[i], Y[i]
        v_other, v_on = V[o], V[c]
        if not finite(x, v, y, H[i], X[o], X[c], v_other, v_on):
            return None
        ahead = X[o] - x
        d = X[c] - x
        v_t = v_other + 8.0
        v_t = v_t if v_t > 12.0 else 12.0
        back = (60.0 if self.rejoin is None else self.rejoin) + 15.0
        rel = v_t - v_other
        lag = v_t - v
        t_end = (ahead + back) / (rel if rel > 1.0 else 1.0) + (lag if lag > 0.0 else 0.0) / 2.0 + 1.0
        travel = ahead + back + v_other * t_end
        d_end = d - travel - v_on * t_end
        far = d_end > 25.0 + 3.0 * (v_t + v_on) + self.reserve
        go = d < -5.0 or far or y > -1.2
        if not go and ahead > 0:
            return None
        passing = go and ahead < self.pull_out
        if self.rejoin is not None:
            passing = passing and -ahead < self.rejoin
        return clip_one(1.0 * (v_t - v), -3.0, 2.0), lane_steer_one(y, H[i], v, LEFT if passing else RIGHT)


_FILES: dict[str, ChartFile] = {}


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

    @classmethod
    def chart_files(cls) -> dict[str, ChartFile]:
        if not _FILES:
            _FILES["overtaking"] = load(shipped_chart("overtaking"))
            _FILES["overtaking_oncoming_rule"] = load(shipped_chart("overtaking_oncoming_rule"))
        return dict(_FILES)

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
            Param.fixed("other.v", "m/s", p.other_speed, doc="Other's initial speed (= --param other_speed, which its driver keeps)"),
            Param.choice("oncoming.present", "", (0, 1), (p.no_oncoming, 1.0 - p.no_oncoming),
                         doc=f"1: an oncoming car; 0: none (parked at x = {ABSENT_X:g} m, behind Ego)"),
            Param.uniform("oncoming.x", "m", p.oncoming_x_min, p.oncoming_x_max - p.oncoming_x_min,
                          doc="the oncoming car's initial x"),
            Param.uniform("oncoming.y", "m", LEFT - 0.3, 0.6, doc="the oncoming car's initial y (left lane centre +- 0.3)"),
            Param.fixed("oncoming.heading", "rad", float(np.pi), doc="the oncoming car's heading (towards -x)"),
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
