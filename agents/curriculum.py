"""``tscbench train --curriculum NAME=START@FROM-TO``: a scenario parameter of the training worlds that moves.

The training worlds spawn with ``NAME = START`` until ``FROM`` sim steps (summed over the parallel worlds,
as ``--steps`` counts them), then with a value moved linearly to the run's own value of ``NAME`` (``--param``
or the scenario default) at ``TO`` sim steps, and with the run's value after that. Only the spawn of a world
reads the value: a world keeps the parameters it was (re)started with until its episode ends. The
evaluations, the reward check and ``meta.json``'s ``scenario_params`` use the run's values (what the agent
is for); ``meta.json``'s ``config.curriculum`` records each stage.

What may move: the scenario's own fields of type float (its ``Params`` subclass, not the shared
:class:`scenarios.declaration.Params`, whose fields fix the episode's length, the observation box or the
reward's penalties), e.g. ``overtaking_oncoming_v0``'s ``no_oncoming`` (a share of worlds without an oncoming
car: the ego can learn to pass before it must learn to wait) or ``overtaking_v0``'s ``other_speed_spread``.
A curriculum changes the environment, not the teacher (DESIGN.md sec. 8): no driver acts for the trained role.

With collector worker processes each worker moves the value by its own worlds' steps (as ``--guide-steps``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["Stage", "parse_curriculum", "stage_values"]


@dataclass(frozen=True)
class Stage:
    """``name`` starts at ``start`` and reaches ``target`` (the run's value) between ``begin`` and ``end``
    [sim steps, summed over the worlds]."""

    name: str
    start: float
    target: float
    begin: int
    end: int

    def value(self, sim_steps: int) -> float:
        if sim_steps <= self.begin:
            return self.start
        if sim_steps >= self.end:
            return self.target
        return self.start + (self.target - self.start) * ((sim_steps - self.begin) / (self.end - self.begin))

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _movable(params_cls: type) -> dict[str, Any]:
    """The scenario's own float fields: name -> default."""
    from scenarios.declaration import Params

    shared = {f.name for f in dataclasses.fields(Params)}
    out = {}
    for f in dataclasses.fields(params_cls):
        if f.name in shared:
            continue
        default = f.default
        if isinstance(default, float) and not isinstance(default, bool):
            out[f.name] = default
    return out


def parse_curriculum(items: Sequence[str] | None, scenario: Any, params: Mapping[str, Any],
                     steps: int) -> tuple[Stage, ...]:
    """``--curriculum`` items for ``scenario`` -> stages; a ValueError names the item and what is wrong.

    ``params``: the run's scenario parameters (``--param`` over the training defaults); ``steps``: ``--steps``.
    Each stage's start and target (and so every value between: the scenarios' checks are ranges) must make
    valid parameters together with the other stages' starts."""
    import scenarios

    movable = _movable(scenario.params_cls)
    stages: list[Stage] = []
    for item in items or []:
        where = f"--curriculum {item!r}"
        name, sep, rest = str(item).partition("=")
        start_text, at, span = rest.partition("@")
        name = name.strip()
        if not sep or not name or not at:
            raise ValueError(f"{where}: expected NAME=START@FROM-TO (sim steps), e.g. no_oncoming=1@0-150000")
        if name not in movable:
            names = ", ".join(sorted(movable)) or "none"
            raise ValueError(f"{where}: {name!r} is not a float parameter of {scenario.id} that a curriculum may move"
                             f" (the scenario's own: {names})")
        if any(s.name == name for s in stages):
            raise ValueError(f"{where}: {name!r} has a stage already")
        try:
            start = float(start_text)
        except ValueError:
            raise ValueError(f"{where}: START {start_text!r} is not a number") from None
        if not math.isfinite(start):
            raise ValueError(f"{where}: START must be finite, got {start_text!r}")
        lo_text, dash, hi_text = span.partition("-")
        try:
            begin, end = (int(lo_text), int(hi_text)) if dash else (0, int(lo_text))
        except ValueError:
            raise ValueError(f"{where}: FROM-TO must be whole sim-step counts, got {span!r}") from None
        if not 0 <= begin < end <= steps:
            raise ValueError(f"{where}: need 0 <= FROM < TO <= --steps ({steps}), got {begin}-{end}")
        target = float(params.get(name, movable[name]))
        stages.append(Stage(name, start, target, begin, end))
    if stages:
        first = {**params, **{s.name: s.start for s in stages}}
        try:
            p0 = scenario.params_cls.from_kwargs(**first)
            p1 = scenario.params_cls.from_kwargs(**params)
        except (scenarios.ParamsError, TypeError) as exc:
            raise ValueError(f"--curriculum: the starting values are not valid parameters: {exc}") from None
        if scenario.charts_key(p0) != scenario.charts_key(p1):  # the monitors are compiled once per core
            raise ValueError(f"--curriculum: {', '.join(s.name for s in stages)} moves a chart region of {scenario.id};"
                             " only parameters of the spawn and the drivers may move")
    return tuple(stages)


def stage_values(stages: Sequence[Stage], sim_steps: int) -> dict[str, float]:
    """Each stage's value after ``sim_steps`` [summed over the worlds]."""
    return {s.name: s.value(sim_steps) for s in stages}
