"""The RSS safety layer (shield) of the deployed traffic: a driver wrapper, batched.

``ShieldedDriver(driver)`` passes the wrapped driver's action through, except where the bumper
gap to the car ahead in the follower's own lane band (:func:`scenarios.follower.lane_leaders`,
the definitions of :mod:`scenarios.safety`) is below the RSS safe distance: there the
acceleration becomes the RSS proper response (:func:`scenarios.follower.rss_brake`: at least
4 m/s^2 of braking, 6 m/s^2 where that is too late); the steering is never touched. It is derived
from the same rule as the safe-distance charts ``zipper_safe_a`` / ``zipper_safe_c``.
``interventions`` counts, per world batch, the decisions it changed (``reset_counts`` clears).

A checkpoint declares it in ``meta.json`` as ``config.deployment = {"shield": "rss"}``;
:func:`deploy` wraps a :class:`agents.policy_drivers.PolicyDriver` accordingly (the bench, the
evaluations of :mod:`agents.shipped` and ``scripts/traffic_eval.py`` use it).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from scenarios.follower import lane_leaders, rss_brake
from tsc_core.geometry import footprint_corners

__all__ = ["ShieldedDriver", "deploy", "shield_of"]

SHIELDS = ("rss",)


class ShieldedDriver:
    """``driver`` with the RSS shield on its acceleration (see the module docstring)."""

    def __init__(self, driver: Any, lanes: tuple[tuple[float, float], ...] = ((-4.0, 0.0), (0.0, 4.0))) -> None:
        self.driver, self.lanes = driver, lanes
        self.name = f"shield:rss({getattr(driver, 'name', type(driver).__name__)})"
        self.interventions = 0
        self.decisions = 0

    def reset_batch(self, core: Any, role: str, mask: np.ndarray) -> None:
        if hasattr(self.driver, "reset_batch"):
            self.driver.reset_batch(core, role, mask)

    def reset_counts(self) -> None:
        self.interventions = self.decisions = 0

    def act_batch(self, core: Any, role: str) -> np.ndarray:
        act = np.array(self.driver.act_batch(core, role), dtype=np.float64)
        i = core.role_index[role]
        c = footprint_corners(core.x, core.y, core.heading, core.length, core.width, 2.8)
        gap, j, _, _ = lane_leaders(c[..., 0], c[..., 1], core.y, [i], self.lanes)
        gap, j = gap[:, 0], j[:, 0]
        vl = core.v[np.arange(len(j)), np.maximum(j, 0)]
        accel, hit = rss_brake(gap, core.v[:, i], vl, act[:, 0])
        self.interventions += int(np.count_nonzero(hit & (accel < act[:, 0])))  # the action was replaced
        self.decisions += len(hit)
        act[:, 0] = accel
        return act


def shield_of(meta: Any) -> str | None:
    """The shield a checkpoint's metadata declares (``config.deployment.shield``), or None."""
    dep = (getattr(meta, "config", None) or {}).get("deployment") or {}
    name = dep.get("shield")
    if name is not None and name not in SHIELDS:
        raise ValueError(f"checkpoint for {meta.role}: unknown shield {name!r} in config.deployment (known: rss)")
    return name


def deploy(driver: Any, meta: Any, use_shield: bool = True) -> Any:
    """The driver as the checkpoint declares it deployed (wrapped in its shield, if any)."""
    if use_shield and shield_of(meta) == "rss":
        return ShieldedDriver(driver)
    return driver
