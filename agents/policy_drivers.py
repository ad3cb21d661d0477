"""Batched drivers backed by agents: a trained policy (:class:`PolicyDriver`) and a mixture
(:class:`MixDriver`, the ``mix:`` spec of :mod:`agents.controller_specs`).

The scripted drivers live in :mod:`scenarios.drivers` (no torch, declared by each scenario); these
are the ones that need a checkpoint. A driver has ``act_batch(core, role) -> (B, 2)`` (and optionally ``reset_batch(core, role,
mask)``), the interface of :mod:`scenarios.drivers`, so a checkpoint can drive A and C in the
bench or be a frozen partner while another role trains.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from scenarios.lateral import LATERAL_MAPS, action_centres, offset_steer, offset_steer_one

from .policy import NumpyPolicy


class OffsetSteering:
    """The lateral law of a lane-offset or road-position checkpoint (:mod:`scenarios.lateral`): the
    policy's ``[accel, offset]`` becomes ``[accel, steer]`` by the tracking law on the car's own state,
    the offset measured from the nearest of the action map's centres (the lane centres, or the road's
    middle). One law for :class:`PolicyDriver` (batched and single-world) and the ``checkpoint:``
    controller of ``tscbench run`` (:mod:`agents.controller_specs`)."""

    def __init__(self, scenario: Any, action_map: str, where: str) -> None:
        self.centres = action_centres(scenario, action_map, where)
        self._centre_list = self.centres.tolist()

    def steer(self, core: Any, role: str, act: np.ndarray) -> np.ndarray:
        """In place: the offsets in ``act[:, 1]`` (B,) of ``role``'s car turned into steering [rad]."""
        act[:, 1] = offset_steer(core, core.role_index[role], act[:, 1], self.centres)
        return act

    def steer_one(self, act: Any, y: float, heading: float, v: float) -> tuple[float, float]:
        """One car's ``(accel, offset)`` as ``(accel, steer)`` on Python floats (the same nearest centre
        and law as :meth:`steer`)."""
        return act[0], offset_steer_one(y, heading, v, float(act[1]), self._centre_list)


class PolicyDriver:
    """A deterministic trained policy as a batched driver (numpy forward pass).

    A checkpoint with the lane-offset action (``action_map == "lane_offset"``, :mod:`scenarios.lateral`)
    (or the road-position action, ``"road_position"``) outputs ``[accel, offset]``; the driver turns the
    offset into steering by the tracking law on the car's own state (:class:`OffsetSteering`), so the
    core always gets ``[accel, steer]``."""

    def __init__(self, policy: NumpyPolicy, name: str = "policy") -> None:
        self.policy = policy
        self.name = name
        self.lane_offset = policy.meta.action_map in LATERAL_MAPS.values()
        self._law: OffsetSteering | None = None

    def law(self, core: Any) -> OffsetSteering:
        """The lateral law on ``core``'s scenario (made on first use)."""
        if self._law is None:
            self._law = OffsetSteering(core.scenario, self.policy.meta.action_map, core.scenario.id)
        return self._law

    def act_batch(self, core: Any, role: str) -> np.ndarray:
        act = self.policy.act(core.obs[role])
        if self.lane_offset:
            self.law(core).steer(core, role, act)
        return act

    def act_one(self, core: Any, role: str, state: list) -> tuple[float, float] | None:
        """World 0's :meth:`act_batch` (``B = 1``) as floats: :meth:`NumpyPolicy.act_one` on the
        ``(1, n_obs)`` observation, bit for bit :meth:`NumpyPolicy.act`'s; None where the policy has
        no single-world path (then the core calls :meth:`act_batch`)."""
        act = self.policy.act_one(core.obs[role])
        if act is None or not self.lane_offset:
            return act
        i = core.role_index[role]
        _, y, heading, v = state
        return self.law(core).steer_one(act, y[i], heading[i], v[i])


class MixDriver:
    """Per world, one of several drivers picked at each reset, plus optional action noise.

    ``weights`` give the pick probabilities; ``noise`` is the standard deviation of Gaussian
    perturbations added to the chosen action ([m/s^2, rad]), redrawn every step; a world's
    picks and noise come from its own generator seeded by ``seed`` and the world index.
    """

    def __init__(
        self,
        drivers: Sequence[Any],
        weights: Sequence[float] | None = None,
        noise: tuple[float, float] = (0.0, 0.0),
        seed: int = 0,
    ) -> None:
        self.drivers = list(drivers)
        w = np.ones(len(self.drivers)) if weights is None else np.asarray(weights, dtype=float)
        self.p = w / w.sum()
        self.noise = np.asarray(noise, dtype=float)
        self.seed = seed
        self.choice: np.ndarray | None = None
        self.rng: np.random.Generator | None = None

    def reset_batch(self, core: Any, role: str, mask: np.ndarray) -> None:
        B = core.batch_size
        if self.choice is None:
            self.choice = np.zeros(B, dtype=np.int64)
            self.rng = np.random.default_rng(self.seed)
        worlds = np.flatnonzero(mask)
        self.choice[worlds] = self.rng.choice(len(self.drivers), size=len(worlds), p=self.p)
        for d in self.drivers:
            if hasattr(d, "reset_batch"):
                d.reset_batch(core, role, mask)

    def act_batch(self, core: Any, role: str) -> np.ndarray:
        acts = np.stack([d.act_batch(core, role) for d in self.drivers], axis=0)  # (k, B, 2)
        out = acts[self.choice, np.arange(core.batch_size)]
        if self.noise.any():
            out = out + self.rng.normal(0.0, 1.0, out.shape) * self.noise
        return out
