"""A native TorchRL environment over the batched scenario core (many worlds per step).

``CoreEnv`` exposes the trained roles of a :class:`scenarios.ScenarioCore` as TorchRL groups:
``(role, "observation")`` (float32, scaled), ``(role, "action")`` (Bounded by the vehicle limits),
``(role, "reward")``; ``done``/``terminated``/``truncated`` are shared per world. Actions are
normalised to [-1, 1]^2 and mapped to [accel, steer] by :func:`agents.policy.to_vehicle_action`
(0 = keep speed, wheels straight). The other roles
are driven inside the core by batched drivers (scripted drivers or frozen policies).

Observations are divided by a fixed per-feature scale (:func:`observation_scale`: 20 m for
longitudinal margins, 2 m for lateral ones, 1 rad for heading, 10 m/s for speed) so the networks
see values of order one; the scale is stored in each checkpoint's metadata.

Reward shaping for training (``progress_delta=True``, used with ``reward_mode="progress"``): each
progress chart term is replaced by the *change* of the monitor's progress value since the last
step (a potential-based shaping whose sum over an episode telescopes to final minus initial
progress, see ``tsc_core.rewards``). The level reward pays as long as the monitor stays in a
state, so standing still in an intermediate node earns forever (the failure the seed paper reports
in sec. 4.3); the change pays only for progress the monitor accepts, and a fall to violated-for-good
costs the whole progress at once. With ``robustness_shaping = w > 0`` the potential also carries
``w / d(s_0) * tanh(rho / scale)`` (``tsc_core.rewards.progress_reward``), where ``rho`` is the margin
of the views the next progress needs: a dense signal for approaching the next node (e.g. how far
Ego still is behind Other while on the left lane), bounded below one progress stage.

Worlds that end are reset individually (``td["_reset"]``); each world's generator keeps running,
so a run is reproducible from its seed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

import scenarios

from .policy import to_vehicle_action


def observation_scale(names: Sequence[str]) -> np.ndarray:
    """A fixed scale per observation feature, from its name."""
    out = []
    for n in names:
        if n.endswith(".heading"):
            out.append(1.0)
        elif n.endswith(".v"):
            out.append(10.0)
        elif ".x" in n or "distance" in n:
            out.append(20.0)
        else:
            out.append(2.0)
    return np.asarray(out, dtype=np.float64)


class CoreEnv(EnvBase):
    """TorchRL env of ``num_envs`` worlds; ``roles`` are trained, ``drivers`` drive the rest."""

    def __init__(
        self,
        scenario_id: str,
        num_envs: int,
        roles: Sequence[str],
        drivers: Mapping[str, Any] | None = None,
        params: Mapping[str, Any] | None = None,
        seed: int = 0,
        progress_delta: bool = False,
        robustness_shaping: float = 0.0,
        shaping_scale: float = 10.0,
    ) -> None:
        super().__init__(batch_size=torch.Size([num_envs]), device="cpu")
        cls = scenarios.get(scenario_id)
        self.core = scenarios.ScenarioCore(
            cls, num_envs, cls.params_cls.from_kwargs(**dict(params or {})), drivers=drivers, external=tuple(roles)
        )
        self.roles = tuple(roles)
        self.scales = {r: observation_scale(self.core.observation_names(r)) for r in self.roles}
        lim = self.core.limits
        self.vehicle_low = np.array([lim.a_min, -lim.delta_max])
        self.vehicle_high = np.array([lim.a_max, lim.delta_max])
        low = -torch.ones(2)
        high = torch.ones(2)
        B = num_envs
        self.observation_spec = Composite(
            {
                r: Composite(
                    {"observation": Unbounded((B, len(self.scales[r])), dtype=torch.float32)}, shape=(B,)
                )
                for r in self.roles
            },
            shape=(B,),
        )
        self.action_spec = Composite(
            {
                r: Composite({"action": Bounded(low.expand(B, 2), high.expand(B, 2), (B, 2), dtype=torch.float32)}, shape=(B,))
                for r in self.roles
            },
            shape=(B,),
        )
        self.reward_spec = Composite(
            {r: Composite({"reward": Unbounded((B, 1), dtype=torch.float32)}, shape=(B,)) for r in self.roles},
            shape=(B,),
        )
        self.done_spec = Composite(
            {k: Categorical(2, (B, 1), dtype=torch.bool) for k in ("done", "terminated", "truncated")}, shape=(B,)
        )
        self._seed = seed
        self._seeded = False
        self._delta: dict[str, list[tuple[str, int, Any]]] = {r: [] for r in self.roles}
        if progress_delta:
            from tsc_core.rewards import progress_table

            mode = self.core.params.reward_mode
            for r in self.roles:
                for name in self.core.scenario.reward_charts.get(r, ()):
                    comp = self.core.compiled[name]
                    if mode == "progress" or comp.is_pc:
                        self._delta[r].append((name, self.core.chart_index[name], progress_table(comp)))
        self._level: dict[tuple[str, str], np.ndarray] = {}
        self._shaping = (float(robustness_shaping), float(shaping_scale))

    def _obs_td(self) -> dict:
        out = {}
        for r in self.roles:
            o = self.core.obs[r] / self.scales[r]
            out[r] = {"observation": torch.as_tensor(o, dtype=torch.float32)}
        return out

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict["_reset"].reshape(-1).numpy()
        if not self._seeded:
            self.core.reset(seed=self._seed)
            self._seeded = True
        else:
            self.core.reset(mask=mask)
        self._update_levels(mask)
        B = self.batch_size[0]
        done = torch.zeros(B, 1, dtype=torch.bool)
        return TensorDict(
            {**self._obs_td(), "done": done, "terminated": done.clone(), "truncated": done.clone()},
            batch_size=self.batch_size,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        u = np.stack([tensordict[r, "action"].numpy() for r in self.roles], axis=1).astype(np.float64)
        res = self.core.step(to_vehicle_action(u, self.vehicle_low, self.vehicle_high))
        term = torch.as_tensor(res.terminated).reshape(-1, 1)
        trunc = torch.as_tensor(res.truncated).reshape(-1, 1)
        out = self._obs_td()
        before = dict(self._level)
        if before:
            self._update_levels(None)
        for r in self.roles:
            reward = res.reward[r]
            if self._delta[r]:
                reward = reward.copy()
                for name, _, _ in self._delta[r]:
                    reward += (self._level[r, name] - before[r, name]) - res.terms[r][name]
            out[r]["reward"] = torch.as_tensor(reward, dtype=torch.float32).reshape(-1, 1)
        return TensorDict(
            {**out, "done": term | trunc, "terminated": term, "truncated": trunc}, batch_size=self.batch_size
        )

    def _update_levels(self, mask: np.ndarray | None) -> None:
        """Progress value of every delta-shaped chart from the monitors' current states."""
        from tsc_core.rewards import progress_reward

        state = self.core.monitors.state
        weight, scale = self._shaping
        margins: dict[str, list] = {}
        for r, items in self._delta.items():
            for name, c, table in items:
                if weight:
                    if name not in margins:
                        margins[name] = self.core.compiled[name].view_values(self.core.signals)[1]
                    level = progress_reward(self.core.compiled[name], table, state[:, c], margins[name], weight, scale)
                else:
                    level = table.value[state[:, c]]
                if mask is None or (r, name) not in self._level:
                    self._level[r, name] = level
                else:
                    self._level[r, name] = np.where(mask, level, self._level[r, name])

    def _set_seed(self, seed: int | None) -> None:
        self._seed = 0 if seed is None else int(seed)
        self._seeded = False
