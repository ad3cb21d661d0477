"""Scenario declarations: the shared :class:`Params` (frozen, validated) and the :class:`Scenario` base.

Owns what a scenario module declares: its parameters (a frozen :class:`Params` subclass with
units and range checks; an unknown, mistyped or out-of-range value raises :class:`ParamsError`)
and its :class:`Scenario` subclass (roles, chart files, reward and rule charts, drivers, road,
lanes, spawn distribution). No state, no loop: :mod:`scenarios.base` runs a declaration.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from tsc_core import ChartFile, load, shipped_chart

from .sim import LENGTH, WHEELBASE, WIDTH

__all__ = ["Params", "ParamsError", "Scenario"]


# ---------------------------------------------------------------------------------------------
# Params


class ParamsError(ValueError):
    """An unknown, mistyped or out-of-range scenario parameter."""


@dataclass(frozen=True)
class Params:
    """Parameters shared by every scenario (subclasses add their own, with units).

    Attributes:
        dt: simulation step [s], in (0, 0.5].
        action_repeat: sim steps per decision (one policy action), >= 1.
        episode_time: truncation time [s], > 0 (40 s in the paper).
        reward_period: chart reward terms are paid every this many decisions (paper: 5), >= 1.
        reward_mode: "paper" (Eq. 3 for charts that are sequences of nodes) or "progress".
        collision_penalty, offroad_penalty, blocked_penalty: size of the safety terms, >= 0.
        obs_range: observation box half-width for margins [m], > 0; beyond it the episode ends.
        obs_dedupe: "atoms" or "quantities" (see the module docstring).
        end_when_decided: end an episode once every agent's reward chart is decided.
        terminate_on_blocked: a footprint in a blocked area ends the episode.
    """

    dt: float = 0.02
    action_repeat: int = 1
    episode_time: float = 40.0
    reward_period: int = 5
    reward_mode: str = "paper"
    collision_penalty: float = 1.0
    offroad_penalty: float = 1.0
    blocked_penalty: float = 1.0
    obs_range: float = 250.0
    obs_dedupe: str = "atoms"
    end_when_decided: bool = False
    terminate_on_blocked: bool = True

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            default = f.default
            if isinstance(default, bool):
                ok = isinstance(value, (bool, np.bool_))
            elif isinstance(default, int):
                ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
            elif isinstance(default, float):
                ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
                ok = ok and math.isfinite(value)
            else:
                ok = isinstance(value, type(default))
            if not ok:
                kind = "finite float" if isinstance(default, float) and not isinstance(default, bool) else type(default).__name__
                raise ParamsError(f"{type(self).__name__}.{f.name} must be a {kind}, got {value!r}")
        self.validate()

    def validate(self) -> None:
        """Range checks; subclasses extend it (call ``super().validate()``)."""
        self._range("dt", 0.0, 0.5, lo_open=True)
        self._range("action_repeat", 1, 1000)
        self._range("episode_time", 0.0, 1e6, lo_open=True)
        self._range("reward_period", 1, 10**6)
        self._choice("reward_mode", ("paper", "progress"))
        self._choice("obs_dedupe", ("atoms", "quantities"))
        for name in ("collision_penalty", "offroad_penalty", "blocked_penalty"):
            self._range(name, 0.0, 1e6)
        self._range("obs_range", 0.0, 1e6, lo_open=True)
        if self.max_steps < 1:
            raise ParamsError("episode_time must last at least one decision (dt * action_repeat)")

    def _range(self, name: str, lo: float, hi: float, lo_open: bool = False) -> None:
        v = getattr(self, name)
        if v < lo or v > hi or (lo_open and v == lo):
            left = "(" if lo_open else "["
            raise ParamsError(f"{type(self).__name__}.{name} = {v!r} is outside {left}{lo}, {hi}]")

    def _choice(self, name: str, allowed: tuple[str, ...]) -> None:
        v = getattr(self, name)
        if v not in allowed:
            raise ParamsError(f"{type(self).__name__}.{name} = {v!r}: expected one of {', '.join(allowed)}")

    @property
    def step_dt(self) -> float:
        """One decision [s] = dt * action_repeat (the charts' sample period)."""
        return self.dt * self.action_repeat

    @property
    def max_steps(self) -> int:
        """Decisions until truncation."""
        return int(round(self.episode_time / self.step_dt))

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> Params:
        """Build from keyword arguments; an unknown name raises ParamsError listing the known ones."""
        known = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(kwargs) - set(known))
        if unknown:
            raise ParamsError(f"unknown parameter(s) {', '.join(unknown)} for {cls.__name__} (known: {', '.join(known)})")
        return cls(**kwargs)


# ---------------------------------------------------------------------------------------------
# Scenario declaration

_CHART_FILES: dict[type, dict[str, ChartFile]] = {}  # Scenario class -> its chart files (Scenario.chart_files)


def _chart_path(cls: type, name: str, path: str) -> Path:
    """Where the chart ``name`` of ``cls.chart_paths`` is: a shipped stem or a file beside the module."""
    if not isinstance(path, str) or not path:
        raise ValueError(f"{cls.__qualname__}.chart_paths[{name!r}] must be a chart stem or a .yaml path, got {path!r}")
    if not path.endswith((".yaml", ".yml")):
        return shipped_chart(path)
    module = sys.modules.get(cls.__module__)
    where = getattr(module, "__file__", None)
    return Path(where).parent / path if where else Path(path)


class Scenario:
    """A scenario declaration (subclass it; no state, no loop).

    Class attributes:
        id: registry id with version, e.g. ``"zipper_v1"``.
        params_cls: the frozen Params subclass.
        roles: vehicle names (chart entities), in state-column order.
        agent_roles: roles that act through ``step`` by default (the others use ``default_drivers``).
        drivers: role -> {name: scripted driver} (objects with ``act_batch(world, role)``, see
            :mod:`scenarios.drivers`): what ``builtin:NAME``, ``--guide ROLE=NAME`` and
            ``scenarios.drivers.lookup`` find; every role ships ``"compliant"``, the role under
            test also at least one violator.
        default_drivers: role -> name in ``drivers[role]`` for the roles that are not agents.
        role_under_test: the role the bench hands to the controller under test by default.
        reward_charts: role -> names of the charts that give its reward terms.
        rule_charts: names of the charts a compliance report judges (the role under test's rules).
        script_charts: names of charts a report shows beside the rule without judging by them
            (e.g. the scenario's script: a car that merges and then blocks the lane satisfies the
            rule alone).
        road: (y_min, y_max) of the road [m]; a footprint beyond it is off the road.
        blocked_regions: names of chart regions no footprint may overlap.
        lanes: the lane bands ``(y_min, y_max)`` [m] (for the follower observations).
        followers: roles whose observation ends with the follower features of
            :mod:`scenarios.follower` (gaps and closing speeds to the leaders in the own and the
            adjacent lane band, the lateral state of a merging car), after heading and speed.
        stress_behaviours: name -> bench controller spec (``package.module:Class``) of the stress
            suite's behaviours of the role under test (``tscbench stress``): the held-out test set
            for trained traffic, named by spec so that declaring them imports nothing (no training
            code loads them); empty: the scenario has no stress suite.
        training_mixes: role -> names in ``drivers[role]`` of the wide training distributions of
            that role (the other roles are trained against them; ``tscbench reward-check`` checks
            each one as a partner mix).
        keep_probe: ``(n, seed) -> (drivers, points)``: ``n`` validation worlds that ``tscbench train
            --keep traffic+probe`` adds to the traffic rule (issue 21, stop 39): driver specs of the
            roles that are not trained (``{"b": "stand"}``) and one ``--at`` point per world (values of
            the declared parameter space); ``None``: the scenario has none.
    """

    id: ClassVar[str]
    params_cls: ClassVar[type[Params]] = Params
    roles: ClassVar[tuple[str, ...]]
    agent_roles: ClassVar[tuple[str, ...]]
    drivers: ClassVar[Mapping[str, Mapping[str, Any]]] = {}
    default_drivers: ClassVar[Mapping[str, str]] = {}
    role_under_test: ClassVar[str | None] = None
    reward_charts: ClassVar[Mapping[str, tuple[str, ...]]]
    rule_charts: ClassVar[tuple[str, ...]]
    script_charts: ClassVar[tuple[str, ...]] = ()
    road: ClassVar[tuple[float, float]] = (-4.0, 4.0)
    blocked_regions: ClassVar[tuple[str, ...]] = ()
    lanes: ClassVar[tuple[tuple[float, float], ...]] = ()
    followers: ClassVar[tuple[str, ...]] = ()
    vehicle_size: ClassVar[tuple[float, float, float]] = (LENGTH, WIDTH, WHEELBASE)
    stress_behaviours: ClassVar[Mapping[str, str]] = {}
    training_mixes: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    keep_probe: ClassVar[Any] = None

    #: chart name -> its file, in the monitors' order: the stem of a chart shipped with tsc_core
    #: (``"zipper_rule"``: ``tsc_core/charts/zipper_rule.yaml``) or a path ending in ``.yaml`` / ``.yml``,
    #: relative to the folder of the module that declares the scenario (a plugin's own charts)
    chart_paths: ClassVar[Mapping[str, str]] = {}

    @classmethod
    def chart_files(cls) -> dict[str, ChartFile]:
        """Every monitored chart by name: :attr:`chart_paths` loaded, then :meth:`derive_charts`
        (built once per process and class: a class registered under the same id with
        ``replace=True`` gets its own)."""
        hit = _CHART_FILES.get(cls)
        if hit is None:
            hit = _CHART_FILES[cls] = cls.derive_charts({n: load(p) for n, p in cls.chart_file_paths().items()})
        return dict(hit)

    @classmethod
    def chart_file_paths(cls) -> dict[str, Path]:
        """Where each chart of :attr:`chart_paths` is, by name (ValueError for a bad entry)."""
        return {n: _chart_path(cls, n, p) for n, p in cls.chart_paths.items()}

    @classmethod
    def derive_charts(cls, files: dict[str, ChartFile]) -> dict[str, ChartFile]:
        """The chart files made from the loaded ones (:attr:`chart_paths`), in order: ``files``
        itself unless the scenario builds charts from others (the zipper's per-role sequences)."""
        return files

    @classmethod
    def charts_key(cls, params: Params) -> tuple:
        """What of ``params`` changes the chart files (their regions); ``()``: nothing (the default)."""
        return ()

    @classmethod
    def parked(cls, point: Mapping[str, Any], params: Params) -> tuple[str, ...]:
        """The traffic roles that stand still by the scenario's design in the episode of ``point`` (a parked
        car, whose driver keeps a speed of 0): the bench does not count their stops as phantom stops
        (:func:`scenarios.blame.judge_episode`). ``()`` (the default): every traffic stop is judged."""
        return ()

    @classmethod
    def chart_files_for(cls, params: Params) -> dict[str, ChartFile]:
        """The chart files of an episode with ``params`` (:meth:`chart_files` unless
        :meth:`charts_key` says the params move a region)."""
        return cls.chart_files()

    #: ``space(params) -> scenarios.space.ParameterSpace``: the declared logical parameter space (a
    #: classmethod in the subclass); None: the scenario declares only ``spawn`` (its spawn array is the point)
    space: ClassVar[Any] = None

    @classmethod
    def draw_point(cls, rng: np.random.Generator, params: Params, overrides: Mapping[str, Any] | None = None) -> dict:
        """One world's point of the declared space (:meth:`scenarios.space.ParameterSpace.draw`)."""
        return cls.space(params).draw(rng, overrides)

    @classmethod
    def spawn_at(cls, point: Mapping[str, Any], params: Params) -> np.ndarray:
        """The spawn ``(N, 4)`` of a point: ``ROLE.x, ROLE.y, ROLE.heading, ROLE.v`` per role."""
        return np.array([[point[f"{r}.{f}"] for f in ("x", "y", "heading", "v")] for r in cls.roles], dtype=float)

    @classmethod
    def spawn(cls, rng: np.random.Generator, params: Params) -> np.ndarray:
        """Initial ``(N, 4)`` array ``[x, y, heading, v]`` per role for one world (a declared
        space's draw, :meth:`spawn_at` of :meth:`draw_point`; a scenario without one overrides this)."""
        if cls.space is None:
            raise NotImplementedError
        return cls.spawn_at(cls.draw_point(rng, params), params)
