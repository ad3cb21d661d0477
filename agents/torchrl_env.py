"""A native TorchRL environment over the batched scenario core (many worlds per step).

``CoreEnv`` exposes the trained roles of a :class:`scenarios.ScenarioCore` as TorchRL groups:
``(role, "observation")`` (float32, scaled), ``(role, "action")`` (Bounded by the vehicle limits),
``(role, "reward")``; ``done``/``terminated``/``truncated`` are shared per world. The other roles
are driven inside the core by batched drivers (scripted drivers or frozen policies).

Observations are divided by a fixed per-feature scale (:func:`observation_scale`: 20 m for
longitudinal margins, 2 m for lateral ones, 1 rad for heading, 10 m/s for speed) so the networks
see values of order one; the scale is stored in each checkpoint's metadata.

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
    ) -> None:
        super().__init__(batch_size=torch.Size([num_envs]), device="cpu")
        cls = scenarios.get(scenario_id)
        self.core = scenarios.ScenarioCore(
            cls, num_envs, cls.params_cls.from_kwargs(**dict(params or {})), drivers=drivers, external=tuple(roles)
        )
        self.roles = tuple(roles)
        self.scales = {r: observation_scale(self.core.observation_names(r)) for r in self.roles}
        lim = self.core.limits
        low = torch.tensor([lim.a_min, -lim.delta_max], dtype=torch.float32)
        high = torch.tensor([lim.a_max, lim.delta_max], dtype=torch.float32)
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
        B = self.batch_size[0]
        done = torch.zeros(B, 1, dtype=torch.bool)
        return TensorDict(
            {**self._obs_td(), "done": done, "terminated": done.clone(), "truncated": done.clone()},
            batch_size=self.batch_size,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        acts = np.stack([tensordict[r, "action"].numpy() for r in self.roles], axis=1).astype(np.float64)
        res = self.core.step(acts)
        term = torch.as_tensor(res.terminated).reshape(-1, 1)
        trunc = torch.as_tensor(res.truncated).reshape(-1, 1)
        out = self._obs_td()
        for r in self.roles:
            out[r]["reward"] = torch.as_tensor(res.reward[r], dtype=torch.float32).reshape(-1, 1)
        return TensorDict(
            {**out, "done": term | trunc, "terminated": term, "truncated": trunc}, batch_size=self.batch_size
        )

    def _set_seed(self, seed: int | None) -> None:
        self._seed = 0 if seed is None else int(seed)
        self._seeded = False
