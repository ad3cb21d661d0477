"""The RSS shield in the training loop (``tscbench train --train-shield PENALTY``, issue 21 item 2).

Before each decision is simulated, every trained role that is one of the scenario's followers
(``Scenario.followers``: a and c of the zipper) gets the deployed shield's rule
(:func:`agents.shield.rss_response`, the function :class:`agents.shield.ShieldedDriver` applies, with
its default lane bands and no standstill gap, batched over the worlds and the followers): where the
bumper gap to the car ahead in its lane band is below the RSS safe distance, its acceleration becomes
the RSS proper response (:func:`scenarios.follower.rss_brake`) where that brakes harder than the
policy asked. The steering is never touched. Each decision the shield changed costs the role ``penalty``
(subtracted from its reward, on top of the chart terms).

What the replay buffer keeps: the **policy's own action**, not the executed one. Stored with the
executed action, the penalty would land on the shield's braking and teach the actor to avoid
braking; stored with its own action, the transition says "this action, here, needed the shield
and cost the penalty", which is what the policy must learn to avoid. So the shield keeps the
collisions out of training while the penalty teaches the policy to keep the distance itself; the
bench's ``--no-shield`` runs measure whether it did (docs/results.md, issue 21).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .shield import LANES, rss_response

__all__ = ["TrainingShield"]


class TrainingShield:
    """The shield on the trained followers' accelerations of a batched core (module docstring)."""

    def __init__(self, core: Any, roles: Sequence[str], penalty: float) -> None:
        if not (np.isfinite(penalty) and penalty >= 0.0):
            raise ValueError(f"train_shield: the penalty per intervention must be a finite number >= 0, got {penalty!r}")
        followers = tuple(getattr(core.scenario, "followers", ()) or ())
        self.slots = [(k, core.role_index[r]) for k, r in enumerate(roles) if r in followers]
        if not self.slots:
            raise ValueError(f"train_shield: none of the trained roles ({', '.join(roles)}) is a follower of "
                             f"{core.scenario.id} (followers: {', '.join(followers) or 'none'})")
        self.core, self.penalty = core, float(penalty)
        self.interventions = np.zeros(len(roles), dtype=np.int64)  # decisions changed, per trained role
        self.decisions = 0

    def apply(self, act: np.ndarray) -> np.ndarray:
        """Shield ``act`` ``(B, len(roles), 2)`` [m/s^2, rad] in place; returns the ``(B, len(roles))``
        mask of the decisions it changed."""
        hits = np.zeros(act.shape[:2], dtype=bool)
        ks = [k for k, _ in self.slots]
        proposed = act[:, ks, 0]
        accel, changed = rss_response(self.core, [i for _, i in self.slots], proposed, LANES)
        act[:, ks, 0] = np.where(changed, accel, proposed)
        hits[:, ks] = changed
        self.interventions[ks] += changed.sum(axis=0)
        self.decisions += len(changed)
        return hits

    def penalised(self, reward: np.ndarray, hits: np.ndarray, k: int) -> np.ndarray:
        """Role ``k``'s reward less the penalty where its decision was changed."""
        return np.asarray(reward, dtype=np.float64) - self.penalty * hits[:, k]
