"""A Gymnasium single-agent view of one role of a scenario.

>>> from scenarios.gym_env import TscGymEnv
>>> env = TscGymEnv("zipper_v1", role="b")            # a and c: the compliant scripted drivers
>>> obs, info = env.reset(seed=0)

The other roles are driven by ``others`` (role -> driver name in ``DRIVERS[id][role]``, a
Controller, or a callable); by default each other agent role gets its scripted ``"compliant"``
driver, and non-agent roles (Other in overtaking) keep their scenario default. Observation,
action, reward and ``info["tsc"]`` are the PettingZoo env's for that role; ``terminated`` and
``truncated`` are the world's. Passes ``gymnasium.utils.env_checker.check_env``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np

from . import get
from .parallel_env import TscParallelEnv

__all__ = ["TscGymEnv"]


class TscGymEnv(gymnasium.Env):
    """Single-agent Gymnasium env of ``role`` in ``scenario_id`` (default: the first agent role)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        scenario_id: str,
        role: str | None = None,
        others: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        **params: Any,
    ) -> None:
        cls = get(scenario_id)
        role = role or cls.agent_roles[0]
        if role not in cls.agent_roles:
            raise ValueError(f"{role!r} is not an agent role of {scenario_id} ({', '.join(cls.agent_roles)})")
        controllers = {r: "compliant" for r in cls.agent_roles if r != role}
        controllers.update(others or {})
        self.role = role
        self.render_mode = render_mode
        self.par = TscParallelEnv(cls, render_mode=render_mode, controllers=controllers, **params)
        self.observation_space = self.par.observation_space(role)
        self.action_space = self.par.action_space(role)
        self.observation_names = self.par.observation_names(role)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31))
        obs, infos = self.par.reset(seed=seed, options=options)
        return obs[self.role], infos[self.role]

    def step(self, action):
        obs, rew, term, trunc, infos = self.par.step({self.role: np.asarray(action, dtype=np.float32)})
        r = self.role
        return obs[r], rew[r], term[r], trunc[r], infos[r]

    def render(self):
        return self.par.render()

    def close(self) -> None:
        self.par.close()
