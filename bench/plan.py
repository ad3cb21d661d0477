"""The run plan: one ``tscbench run`` resolved once, before its first episode.

:func:`plan_run` reads a :class:`~bench.config.BenchConfig` (and a sweep) into a frozen
:class:`RunPlan`: the scenario and the role under test, the cells with their validated Params,
the other roles' drivers and the report's description of each, the reward spec and where every
role's terms come from (``meta.reward_spec``), and the parsed controller spec. Every input error
is a :class:`~bench.config.BenchError` raised here, in the calling process, before any episode.

:func:`bench.run.run_bench` builds the plan once and hands it to the runner
(:class:`bench.run.EpisodeRunner`), to the worker processes (:mod:`bench.pool`, pickled) and to
Ray, which only build from it: a worker builds its one scenario core and its controller, and
validates nothing again. Planning builds one core, the first cell's as its runner needs it (the
reward spec is checked on it and ``meta.reward_spec`` reads its term names), and makes the
controller once (a checkpoint is loaded, a Python controller imported: errors reach the user);
:class:`Built` hands both to the first runner in this process, so a run with ``--workers 1``
builds one core in all (with ``--lockstep K`` that core is ``K`` worlds wide, :func:`lockstep_width`,
and the lockstep runner steps it) (``scripts/count_run_resolution.py`` counts them, ``tests/test_run_plan.py``
pins the counts). ``tscbench falsify --lockstep K`` plans its configuration ``min(K, popsize)`` wide
(:class:`bench.falsify.evaluator.Runners`), and ``tscbench stress`` runs every behaviour on the core
of one plan (:func:`with_controller`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from bench.config import BenchConfig, BenchError, check_controller_spec, make_controller, other_drivers, scenario_role

__all__ = ["Built", "Cell", "RunPlan", "build_core", "lockstep_width", "plan_run", "with_controller"]


@dataclass(frozen=True)
class Cell:
    """One cell of a run: its configuration (a sweep's cell, or the run's own) and its checked Params."""

    cfg: BenchConfig
    params: Any


@dataclass(frozen=True)
class RunPlan:
    """A bench run resolved once (see the module docstring); :meth:`cell` is the plan of one cell.

    Pickled by the scenario's id (a worker looks the class up in its own registry)."""

    cfg: BenchConfig  # the run's configuration (a cell's plan: the cell's)
    sc: Any  # the Scenario subclass
    role: str  # the role under test, as the scenario spells it
    cells: tuple[Cell, ...]
    drivers: Mapping[str, Any]  # the other roles' drivers (checkpoints with their shields, or scripted)
    described: Mapping[str, str]  # role -> the report's description of its driver
    reward: Any  # bench.reward.BenchReward: the spec and each role's source
    reward_meta: Mapping[str, Any]  # report.json's meta.reward_spec
    controller: Any  # the parsed controller spec (scenarios.controller_spec.ControllerSpec)
    sweep: Mapping[str, tuple] = field(default_factory=dict)
    width: int = 1  # worlds per scenario core: --lockstep K runs K episodes in one core (lockstep_width)

    @property
    def params(self) -> Any:
        """The first cell's Params (a cell's plan: its own)."""
        return self.cells[0].params

    def cell(self, c: int) -> RunPlan:
        """The plan of cell ``c`` alone (what a runner of its episodes reads)."""
        cell = self.cells[c]
        return replace(self, cfg=cell.cfg, cells=(cell,))

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["sc"] = self.sc.id
        return state

    def __setstate__(self, state: dict) -> None:
        import scenarios

        self.__dict__.update({**state, "sc": scenarios.get(state["sc"])})


@dataclass
class Built:
    """What planning built that the first runner in this process takes over: the first cell's
    scenario core and the controller under test (either None: the runner builds its own)."""

    core: Any = None
    controller: Any = None

    def take(self) -> tuple[Any, Any]:
        """The core and the controller, once (a second call gives None, None)."""
        out = (self.core, self.controller)
        self.core = self.controller = None
        return out

    def close(self) -> None:
        """Close the controller if nobody took it (the episodes run elsewhere)."""
        _, controller = self.take()
        if controller is not None:
            controller.close()


def lockstep_width(cfg: BenchConfig) -> int:
    """How many worlds one scenario core of ``cfg``'s episodes holds: ``--lockstep K`` runs
    ``min(K, episodes)`` episodes at once in one batched core (:mod:`bench.lockstep`) when they run
    in this process (``--workers 1``, no Ray) and there are several; else 1."""
    if cfg.lockstep > 1 and cfg.workers <= 1 and cfg.ray is None and cfg.episodes > 1:
        return min(int(cfg.lockstep), int(cfg.episodes))
    return 1


def build_core(plan: RunPlan, reward: Any = None) -> Any:
    """The scenario core of a one-cell plan's episodes, ``plan.width`` worlds (``reward``: default
    the plan's spec). A batched core's drivers compute each world as a one-world core would, bit for
    bit (:func:`bench.lockstep.row_exact`)."""
    import scenarios

    drivers = dict(plan.drivers)
    if plan.width > 1:
        from bench.lockstep import row_exact

        drivers = {r: row_exact(d) for r, d in drivers.items()}
    return scenarios.ScenarioCore(plan.sc, plan.width, plan.params, drivers=drivers, external=(plan.role,),
                                  reward=plan.reward.spec if reward is None else reward)


def plan_run(cfg: BenchConfig, sweep: Mapping[str, Sequence[Any]] | None = None, width: int = 1) -> tuple[RunPlan, Built]:
    """The plan of ``cfg`` (with ``sweep``: parameter -> values, run as cells, :mod:`bench.sweep`),
    and what planning built (:class:`Built`). Raises BenchError on any bad input. ``width``: the
    worlds of each core (:func:`lockstep_width`; the core planning builds is the first runner's)."""
    from bench.sweep import cell_configs

    sc, role = scenario_role(cfg)
    spec = check_controller_spec(cfg.controller, load=False)  # made once, below
    sweep = {k: tuple(v) for k, v in (sweep or {}).items()}
    cells = tuple(Cell(c, _cell_params(c, sc, bool(sweep))) for c in cell_configs(cfg, sweep))
    drivers, described = other_drivers(cfg, sc, role)
    plan = RunPlan(cfg, sc, role, cells, drivers, described, None, {}, spec, sweep, int(width))
    reward, core = _reward_and_core(plan)
    plan = replace(plan, reward=reward, reward_meta=reward.as_meta(core))
    controller = make_controller(spec, cfg.scenario, role, cfg.step_timeout)
    return plan, Built(core, controller)


def with_controller(plan: RunPlan, controller: str) -> RunPlan:
    """``plan`` with another controller under test (``tscbench stress``'s behaviours): the same
    scenario, traffic, Params and reward, so its runners can share the core planning built (the
    controller under test does not shape a core)."""
    spec = check_controller_spec(controller, load=False)
    cells = tuple(replace(c, cfg=replace(c.cfg, controller=controller)) for c in plan.cells)
    return replace(plan, cfg=replace(plan.cfg, controller=controller), cells=cells, controller=spec)


def _cell_params(cell: BenchConfig, sc: Any, swept: bool) -> Any:
    """A cell's Params, checked once (ranges, the episode's size); a sweep's error names the cell."""
    from bench.config import scenario_params

    try:
        return scenario_params(cell, sc)
    except BenchError as exc:
        if swept:
            raise BenchError(f"--param cell {cell.cell} ({cell.params}): {exc}") from None
        raise


def _reward_and_core(plan: RunPlan) -> tuple[Any, Any]:
    """The run's reward (resolved once: :func:`bench.reward.resolve_reward`) and the first cell's
    core, built with it; a given ``--reward-spec`` is checked on that core (a plain core only when
    the spec cannot build one, for the message that names the place in the text)."""
    import scenarios
    from agents.reward_option import RewardOptionError, parse_reward_option
    from bench.reward import resolve_reward

    cfg, core, check = plan.cfg, None, None
    first = plan.cell(0)
    if cfg.reward_spec is not None:
        try:
            core = check = build_core(first, parse_reward_option(cfg.reward_spec))
        except (RewardOptionError, ValueError):  # resolve_reward says what is wrong with it
            check = scenarios.ScenarioCore(plan.sc, 1, first.params)
    reward = resolve_reward(cfg, plan.sc, plan.role, check)
    if core is None:
        try:
            core = build_core(replace(first, reward=reward))
        except ValueError as exc:  # a checkpoint's terms this scenario version cannot compute
            raise BenchError(f"reward spec {reward.spec.to_text()!r}: {exc}") from None
    return reward, core
