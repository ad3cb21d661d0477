"""The RSS safety layer (shield) of the deployed traffic: a driver wrapper, batched.

``ShieldedDriver(driver)`` passes the wrapped driver's action through, except where the bumper
gap to the car ahead in the follower's own lane band (:func:`scenarios.follower.lane_leaders`,
the definitions of :mod:`scenarios.safety`) is below the RSS safe distance: there the
acceleration becomes the RSS proper response (:func:`scenarios.follower.rss_brake`: at least
4 m/s^2 of braking, 6 m/s^2 where that is too late); the steering is never touched. It is derived
from the same rule as the safe-distance charts ``zipper_safe_a`` / ``zipper_safe_c``.
``interventions`` counts, per world batch, the decisions it changed (``reset_counts`` clears).
The rule itself is :func:`rss_response` (batched over worlds and vehicles), which the training
loop's shield (:mod:`agents.training_shield`) applies too, and its single-world twin
:func:`rss_response_one`.

Single-world path (:meth:`ShieldedDriver.act_one`, which a ``B = 1`` core calls, see
:mod:`scenarios.drivers`): the wrapped driver's ``act_one`` (or its ``act_batch``), then the leader
search and the RSS response on Python floats (:func:`rss_response_one`:
:func:`scenarios.follower.lane_leader_one` in its two parts, the world's footprint extents shared by the followers
of one step, and :func:`scenarios.follower.rss_brake_one`): the same operations in the same order as
:meth:`ShieldedDriver.act_batch`, so bit for bit the same action (``tests/test_shield_one.py``).
Where floats cannot be exact (a non-finite or huge value) the numpy shield runs on the same action;
``fallbacks`` counts those steps.

A checkpoint declares it in ``meta.json`` as ``config.deployment = {"shield": "rss"}``, optionally
with ``"standstill_gap": G`` (metres added to the RSS distance, so that a follower also keeps G m
to a car standing ahead of it, where RSS alone asks for 0.375 m; default 0);
:func:`deploy` wraps a :class:`agents.policy_drivers.PolicyDriver` accordingly (the bench, the
evaluations of :mod:`agents.shipped` and ``experiments/traffic_eval.py`` use it). A run may override
the declaration (:func:`deployed`, ``mode``; ``tscbench run`` / ``tscbench stress`` ``--no-shield``
and ``--shield``, :func:`add_shield_arguments`): ``declared`` (the default) as the checkpoint says,
``off`` the learned policy alone, ``rss`` the RSS shield on every checkpoint (ablations, whose
checkpoints declare none).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from scenarios.drivers import single_world_path
from scenarios.follower import lane_extents_one, lane_leaders, leader_in_lane_one, rss_brake, rss_brake_one
from tsc_core.evaluation.geometry import footprint_corners

__all__ = ["LANES", "SHIELD_MODES", "ShieldedDriver", "add_shield_arguments", "deploy", "deployed", "rss_response",
           "rss_response_one", "shield_of", "standstill_gap_of"]

SHIELDS = ("rss",)
SHIELD_MODES = ("declared", "off", "rss")  # how a run deploys checkpoints: as declared, never, always
LANES = ((-4.0, 0.0), (0.0, 4.0))  # the lane bands [m] of the zipper scenarios: right, left


class ShieldedDriver:
    """``driver`` with the RSS shield on its acceleration (see the module docstring)."""

    def __init__(self, driver: Any, lanes: tuple[tuple[float, float], ...] = LANES,
                 standstill_gap: float = 0.0) -> None:
        if not (isinstance(standstill_gap, (int, float)) and 0.0 <= standstill_gap < float("inf")):
            raise ValueError(f"standstill_gap must be a finite number >= 0, got {standstill_gap!r}")
        self.driver, self.lanes, self.standstill_gap = driver, lanes, float(standstill_gap)
        gap = f", gap {self.standstill_gap:g} m" if self.standstill_gap else ""
        self.name = f"shield:rss({getattr(driver, 'name', type(driver).__name__)}{gap})"
        self.interventions = 0
        self.decisions = 0
        self.fallbacks = 0  # single-world steps that act_one left to act_batch
        self._inner_one = single_world_path(driver)
        self._lane_list = [(float(a), float(b)) for a, b in lanes]

    def reset_batch(self, core: Any, role: str, mask: np.ndarray) -> None:
        if hasattr(self.driver, "reset_batch"):
            self.driver.reset_batch(core, role, mask)

    def reset_counts(self) -> None:
        self.interventions = self.decisions = self.fallbacks = 0

    def act_batch(self, core: Any, role: str) -> np.ndarray:
        return self._shielded(core, role, np.array(self.driver.act_batch(core, role), dtype=np.float64))

    def _shielded(self, core: Any, role: str, act: np.ndarray) -> np.ndarray:
        """The shield on the driver's actions ``act`` (B, 2), in place (numpy, batched)."""
        accel, changed = rss_response(core, [core.role_index[role]], act[:, :1], self.lanes, self.standstill_gap)
        self.interventions += int(np.count_nonzero(changed))  # the action was replaced
        self.decisions += len(changed)
        act[:, 0] = accel[:, 0]
        return act

    def act_one(self, world: Any, role: str, state: list) -> tuple[float, float] | None:
        """World 0's :meth:`act_batch` on Python floats (``state``: the x, y, heading, v lists of
        world 0); where floats could differ from numpy (a non-finite or huge value) the numpy shield
        on the same action (counted in ``fallbacks``). Never None: the driver is asked once."""
        inner = self._inner_one
        act = None if inner is None else inner(world, role, state)
        if act is None:
            act = self.driver.act_batch(world, role)[0].tolist()
        accel, steer = float(act[0]), float(act[1])
        one = rss_response_one(world, world.role_index[role], state, accel, self._lane_list, self.standstill_gap)
        if one is None:  # floats could differ: the numpy shield on this action (the driver is not asked again)
            self.fallbacks += 1
            return tuple(self._shielded(world, role, np.array([[accel, steer]]))[0].tolist())
        out, changed = one
        self.interventions += int(changed)  # the action was replaced
        self.decisions += 1
        return out, steer


def rss_response(core: Any, rows: Sequence[int], accel: np.ndarray, lanes: Sequence[tuple[float, float]] = LANES,
                 standstill_gap: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The RSS shield's rule for the vehicles ``rows`` of a batched core, over all its worlds: the
    bumper gap of each to its leader in its own lane band (:func:`scenarios.follower.lane_leaders` of
    the footprints, wheelbase 2.8 m) and the RSS proper response (:func:`scenarios.follower.rss_brake`,
    ``standstill_gap`` [m] added to the safe distance) to the proposed accelerations ``accel``
    ``(B, len(rows))`` [m/s^2]. Returns ``(response, changed)``, both ``(B, len(rows))``: the proper
    response (``accel`` where the gap is safe), and where it replaced the proposal by harder braking
    (the gap unsafe and ``response < accel``: the decisions a shield counts as changed).

    :class:`ShieldedDriver` executes ``response``; :class:`agents.training_shield.TrainingShield`
    executes it only where ``changed`` (the two differ only where the gap is unsafe and the proposal
    is not above the response: a proposal below ``a_min`` under full braking, which the deployed
    shield raises to ``a_min`` and the dynamics' default limits clip there anyway, or a nan)."""
    c = footprint_corners(core.x, core.y, core.heading, core.length, core.width, 2.8)
    gap, j, _, _ = lane_leaders(c[..., 0], c[..., 1], core.y, rows, lanes)
    v_lead = np.take_along_axis(core.v, np.maximum(j, 0), axis=1)
    response, unsafe = rss_brake(gap, core.v[:, rows], v_lead, accel, standstill_gap=standstill_gap)
    return response, unsafe & (response < accel)


def rss_response_one(world: Any, i: int, state: list, accel: float, lanes: Sequence[tuple[float, float]] = LANES,
                     standstill_gap: float = 0.0) -> tuple[float, bool] | None:
    """:func:`rss_response` of world 0 for the one vehicle ``i`` on Python floats (the single-world
    path; ``state``: the x, y, heading, v lists of world 0): ``(response, changed)``, bit for bit
    :func:`rss_response`'s (the same IEEE operations in the same order). None where floats could
    differ from numpy (a non-finite or huge value): the caller takes :func:`rss_response` then."""
    x, y, h, v = state
    length, width = world.length[0].tolist(), world.width[0].tolist()
    head = world.heading  # cos / sin as footprint_corners takes them: of the (1, N) headings
    key = (head.tobytes(), length, width, lanes)
    hit = EXTENTS_CACHE.get("last")
    if hit is not None and hit[0] is world and hit[1] == key and hit[2] == state:
        total, extents = hit[3], hit[4]  # another follower of the same world and state (A, then C)
    else:
        total = sum(map(abs, x + y + h + v + length + width))
        extents = None
        if total < 1e100:
            cos, sin = np.cos(head).tolist()[0], np.sin(head).tolist()[0]
            extents = lane_extents_one(x, y, cos, sin, length, width, lanes)
        EXTENTS_CACHE["last"] = (world, key, [list(r) for r in state], total, extents)
    if not total + abs(accel) < 1e100:  # False for nan, inf
        return None
    gap, j = leader_in_lane_one(extents, y, i, lanes)
    out, hit_ = rss_brake_one(gap, v[i], v[j if j > 0 else 0], accel, standstill_gap=standstill_gap)
    return out, hit_ and out < accel


#: the last world's footprint extents (:func:`scenarios.follower.lane_extents_one`) that
#: :func:`rss_response_one` computed, with what they are of (the world, its headings, dimensions and
#: lanes, a copy of the state lists; the world is held until the next call): the followers of one
#: world's step share them
EXTENTS_CACHE: dict[str, tuple] = {}


def shield_of(meta: Any) -> str | None:
    """The shield a checkpoint's metadata declares (``config.deployment.shield``), or None."""
    return _declaration(meta)[0]


def standstill_gap_of(meta: Any) -> float:
    """The shield's declared ``config.deployment.standstill_gap`` [m] (0 when none is declared)."""
    return _declaration(meta)[1]


def _declaration(meta: Any) -> tuple[str | None, float]:
    dep = (getattr(meta, "config", None) or {}).get("deployment") or {}
    name = dep.get("shield")
    if name is not None and name not in SHIELDS:
        raise ValueError(f"checkpoint for {meta.role}: unknown shield {name!r} in config.deployment (known: rss)")
    unknown = sorted(set(dep) - {"shield", "standstill_gap"})
    if unknown:
        raise ValueError(f"checkpoint for {meta.role}: unknown key(s) {', '.join(unknown)} in config.deployment"
                         " (known: shield, standstill_gap)")
    gap = dep.get("standstill_gap", 0.0)
    if isinstance(gap, bool) or not isinstance(gap, (int, float)) or not 0.0 <= gap < float("inf"):
        raise ValueError(f"checkpoint for {meta.role}: config.deployment.standstill_gap must be a finite number"
                         f" >= 0 (metres), got {gap!r}")
    if gap and name is None:
        raise ValueError(f"checkpoint for {meta.role}: config.deployment.standstill_gap without a shield")
    return name, float(gap)


def deploy(driver: Any, meta: Any, use_shield: bool = True) -> Any:
    """The driver as the checkpoint declares it deployed (wrapped in its shield, if any)."""
    return deployed(driver, meta, "declared" if use_shield else "off")[0]


def deployed(driver: Any, meta: Any, mode: str = "declared") -> tuple[Any, str | None]:
    """``(driver, shield)``: the driver deployed under ``mode`` (one of :data:`SHIELD_MODES`) and the
    name of the shield it now runs with (None: the learned policy alone). The checkpoint's
    declaration is validated in every mode. Raises ValueError on an unknown mode or shield."""
    if mode not in SHIELD_MODES:
        raise ValueError(f"unknown shield mode {mode!r} (known: {', '.join(SHIELD_MODES)})")
    declared, gap = _declaration(meta)
    if mode == "off" or (mode == "declared" and declared is None):
        return driver, None
    return ShieldedDriver(driver, standstill_gap=gap), "rss" + (f"(gap {gap:g} m)" if gap else "")


def add_shield_arguments(p: Any) -> None:
    """``--no-shield`` / ``--shield`` (exclusive) on an argparse parser; the mode lands in ``shield``."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--no-shield", dest="shield", action="store_const", const="off", default="declared",
                   help="run checkpoint traffic without the shield its meta.json declares, i.e. the learned policy"
                        " alone (default: the declared shield)")
    g.add_argument("--shield", dest="shield", action="store_const", const="rss", default="declared",
                   help="run every checkpoint of the traffic with the RSS shield of agents/shield.py, declared or not"
                        " (default: the declared shield)")
