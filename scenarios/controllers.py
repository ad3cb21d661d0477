"""The controller protocol (observation in, action out) and world snapshots for scripted drivers.

No torch here: scripted controllers, recorded policies and learned ones (wrapped by ``agents``)
all speak this protocol, so a scenario runs without the RL stack.

Per-episode protocol (attach with ``scenarios.make(..., controllers={"b": ctrl})``)::

    class Controller(Protocol):
        def reset(self, info: dict) -> None: ...
        def act(self, observation: np.ndarray, info: dict) -> np.ndarray: ...   # [accel m/s^2, steer rad]

``info`` holds at least ``"t"`` [s], ``"role"``, ``"dt"`` [s] (one decision: ``action_repeat`` sim steps), ``"roles"`` (all
vehicle names in order), ``"state"`` = ``{entity: {"x", "y", "heading", "v", "length", "width"}}``
(floats, SI units), ``"regions"`` = ``{name: tsc_core.syntax.world.Region}`` and ``"params"`` (the
scenario's frozen Params). ``observation`` is the role's observation (see
``ScenarioCore.observation_names``).

Batched scripted drivers (:mod:`scenarios.drivers`) instead implement
``act_batch(world, role) -> (B, 2)`` on a :class:`WorldView` (the :class:`~scenarios.base.ScenarioCore`
itself is one); :func:`world_from_info` turns a controller ``info`` into a ``B = 1`` world so the
same code drives a PettingZoo episode.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


class ControllerSpecError(ValueError):
    """A controller spec cannot be used: the message names the spec and what is wrong (raised by
    :mod:`scenarios.controller_spec` and the controllers it builds, :mod:`scenarios.exec_controller`
    and :mod:`scenarios.python_controller`)."""

__all__ = ["CallableController", "Controller", "ControllerSpecError", "WorldView", "as_controller", "world_from_info"]


@runtime_checkable
class Controller(Protocol):
    """Drives one role for one episode at a time."""

    def reset(self, info: dict) -> None: ...

    def act(self, observation: np.ndarray, info: dict) -> np.ndarray: ...


class CallableController:
    """Adapter: a plain ``f(observation, info) -> action`` (or ``f(observation)``) as a Controller."""

    def __init__(self, fn: Callable[..., Any], pass_info: bool = True) -> None:
        self.fn = fn
        self.pass_info = pass_info

    def reset(self, info: dict) -> None:
        return None

    def act(self, observation: np.ndarray, info: dict) -> np.ndarray:
        out = self.fn(observation, info) if self.pass_info else self.fn(observation)
        return np.asarray(out, dtype=np.float64).reshape(2)


def as_controller(obj: Any) -> Controller:
    """A Controller as is, a batched driver (has ``act_batch``) or a callable, as a Controller."""
    if hasattr(obj, "act_batch") and hasattr(obj, "as_controller"):
        return obj.as_controller()
    if isinstance(obj, Controller):
        return obj
    if callable(obj):
        return CallableController(obj)
    raise TypeError(f"{obj!r} is neither a Controller (reset/act), a driver (act_batch) nor a callable")


@dataclass
class WorldView:
    """What a batched driver reads: vehicle arrays ``(B, N)`` [m, rad, m/s], time ``t`` (B,) [s].

    ``role_index`` maps a role to its column, ``regions`` names static regions, ``params`` is the
    scenario's Params. :class:`scenarios.base.ScenarioCore` has the same attributes.
    """

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    v: np.ndarray
    length: np.ndarray
    width: np.ndarray
    t: np.ndarray
    role_index: Mapping[str, int]
    regions: Mapping[str, Any]
    params: Any


def world_from_info(info: Mapping[str, Any]) -> WorldView:
    """A ``B = 1`` :class:`WorldView` from a controller ``info`` dict."""
    roles = list(info["roles"])
    st = info["state"]

    def col(attr: str) -> np.ndarray:
        return np.array([[float(st[r][attr]) for r in roles]])

    return WorldView(
        x=col("x"),
        y=col("y"),
        heading=col("heading"),
        v=col("v"),
        length=col("length"),
        width=col("width"),
        t=np.array([float(info["t"])]),
        role_index={r: i for i, r in enumerate(roles)},
        regions=info["regions"],
        params=info.get("params"),
    )
