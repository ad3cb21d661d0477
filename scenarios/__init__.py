"""scenarios: batched multi-vehicle simulations of TSC scenarios, as PettingZoo / Gymnasium envs.

>>> import scenarios
>>> env = scenarios.make("overtaking_v0", other_speed=10.0)          # a PettingZoo ParallelEnv
>>> obs, infos = env.reset(seed=0)
>>> core = scenarios.make_batched("zipper_v1", 1024, drivers={"b": "late"})  # for training

Scenario ids carry a version (bumped when dynamics, charts or rewards change). The registry
(:mod:`scenarios.registry`: :func:`get`, :func:`ids`, :func:`register`, plugins through the
entry-point group ``tscbench.scenarios``; ``docs/scenarios.md`` walks through adding one) holds the
built-in scenarios, registered below. Each scenario is one package whose docstring is its
documentation page and which holds its own drivers (:mod:`scenarios.overtaking`,
:mod:`scenarios.overtaking_oncoming`, :mod:`scenarios.zipper`, with the zipper's reactive traffic,
training mix and stress behaviours); the generic pieces stay here: the declaration base
:mod:`scenarios.declaration`, the batched core :mod:`scenarios.base`, the PettingZoo env
:mod:`scenarios.parallel_env`, the driver building blocks :mod:`scenarios.drivers`, the controller
protocol :mod:`scenarios.controllers`, the Gymnasium view :mod:`scenarios.gym_env`.
No torch here.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from .base import ScenarioCore
from .declaration import Params, ParamsError, Scenario
from .overtaking import OvertakingScenario
from .overtaking_oncoming import OvertakingOncomingScenario
from .registry import REGISTRY, ScenarioPluginError, UnknownScenario, get, ids, register
from .reward_spec import ChartTerm, RewardSpec, RewardSpecError
from .zipper import ZipperScenario

__all__ = ["REGISTRY", "ChartTerm", "Params", "ParamsError", "RewardSpec", "RewardSpecError", "Scenario", "ScenarioCore", "ScenarioPluginError", "TscParallelEnv",
           "UnknownScenario", "get", "ids", "make", "make_batched", "register"]

if TYPE_CHECKING:
    from .parallel_env import TscParallelEnv


def __getattr__(name: str) -> Any:
    """``scenarios.TscParallelEnv``, imported on first use (``import scenarios`` does not load pettingzoo)."""
    if name == "TscParallelEnv":
        from .parallel_env import TscParallelEnv

        return TscParallelEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


for _cls in (OvertakingScenario, OvertakingOncomingScenario, ZipperScenario):
    register(_cls)


def make(
    scenario_id: str,
    render_mode: str | None = None,
    controllers: Mapping[str, Any] | None = None,
    info_layout: str = "nested",
    reward: Any = None,
    **params: Any,
) -> TscParallelEnv:
    """A PettingZoo ParallelEnv; ``controllers`` maps roles to drivers/Controllers (they leave ``agents``).

    ``reward``: a :class:`scenarios.reward_spec.RewardSpec` or its text, e.g.
    ``"a=zipper_a@2,300~0.5,1!0; a=zipper_script!0"`` (default: the scenario's chart terms).

    ``info_layout="flat"`` for TorchRL (``infos[agent]["tsc/<key>"]`` instead of ``infos[agent]["tsc"][key]``).
    """
    from .parallel_env import TscParallelEnv

    return TscParallelEnv(
        get(scenario_id), render_mode=render_mode, controllers=controllers, info_layout=info_layout, reward=reward,
        **params,
    )


def make_batched(
    scenario_id: str, batch_size: int, drivers: Mapping[str, Any] | None = None, reward: Any = None, **params: Any
) -> ScenarioCore:
    """The batched core (``batch_size`` worlds); ``drivers`` maps roles to scripted drivers; ``reward``
    a :class:`scenarios.reward_spec.RewardSpec` or its text."""
    cls = get(scenario_id)
    return ScenarioCore(cls, batch_size, cls.params_cls.from_kwargs(**params), drivers=drivers, reward=reward)
