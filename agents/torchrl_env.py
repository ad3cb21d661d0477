"""A native TorchRL environment over the batched scenario core (many worlds per step).

``CoreEnv`` exposes the trained roles of a :class:`scenarios.ScenarioCore` as TorchRL groups:
``(role, "observation")`` (float32, scaled), ``(role, "action")`` (Bounded by the vehicle limits),
``(role, "reward")``; ``done``/``terminated``/``truncated`` are shared per world. Actions are
normalised to [-1, 1]^2 and mapped to [accel, steer] by :func:`agents.policy.to_vehicle_action`
(0 = keep speed, wheels straight). The other roles
are driven inside the core by batched drivers (scripted drivers or frozen policies).

Observations are divided by a fixed per-feature scale (:func:`observation_scale`: 20 m for
longitudinal margins, 2 m for lateral ones, 0.05 rad for heading, 10 m/s for speed) so the networks
see values of order one; ``tscbench train`` raises a feature's scale where the name's leaves it large at
the start (:func:`reset_observation_scales`, ``--obs-scale reset``, the default); the scale is stored
in each checkpoint's metadata.

Rewards: the core's (one engine, :mod:`scenarios.reward_terms`), selected by one
:class:`scenarios.reward_spec.RewardSpec` (``reward=``: a spec or its text). ``(role, "reward")``
is the role's sum of its named terms and ``(role, "reward_terms")`` (float32, in
:meth:`CoreEnv.term_names` order) the terms themselves, the same values the PettingZoo env puts into
``infos[agent]["tsc"]``; training does not change them. The older keyword forms map to a spec:
``progress_delta=True`` (with ``reward_mode="progress"``) pays each progress chart term as the
*change* of the monitor's progress since the last step (a potential-based shaping whose sum over an
episode telescopes to final minus initial progress, see ``tsc_core.evaluation.rewards``), with
``robustness_shaping = w > 0`` adding ``w / d(s_0) * tanh(rho / shaping_scale)`` to the potential
(``rho``: the margin of the views the next progress needs); the level reward pays as long as the
monitor stays in a state, so standing still in an intermediate node earns forever (the failure the
seed paper reports in sec. 4.3). ``chart_rewards`` (role -> :class:`ChartReward` terms, i.e.
:class:`scenarios.reward_spec.ChartTerm`, ``tscbench train --chart-reward``) replaces a role's chart
terms by terms on any of the scenario's charts, e.g. for the zipper a's own branch ``zipper_a`` with
a robustness bonus at a 300 m scale and a hold bonus, plus the whole script ``zipper_script``; the
safety terms stay. ``violated`` sets what a term pays once its chart is violated for good: with -1
(the progress reward's value) and long episodes, leaving the road (one penalty, then nothing) pays
more than driving on at -1 per decision, and agents learn to do exactly that; 0 removes the incentive.

Worlds that end are reset individually (``td["_reset"]``); each world's generator keeps running,
so a run is reproducible from its seed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

import scenarios
from scenarios.drivers import lookup
from scenarios.lateral import LATERAL_MAPS, action_centres, offset_bound, steer_offsets
from scenarios.reward_spec import ChartTerm, RewardSpec

from .curriculum import Stage, stage_values
from .policy import from_vehicle_action, to_vehicle_action

#: A training reward term (the reward spec's :class:`scenarios.reward_spec.ChartTerm`; the old name).
ChartReward = ChartTerm


HEADING_SCALE = 0.05  #: [rad]: lane keeping needs headings of a few hundredths of a radian to be seen


def observation_scale(names: Sequence[str], heading_scale: float = HEADING_SCALE) -> np.ndarray:
    """A fixed scale per observation feature, from its name."""
    out = []
    for n in names:
        if n.endswith(".heading"):
            out.append(heading_scale)
        elif n.endswith(".v"):
            out.append(10.0)
        elif ".x" in n or "distance" in n or n.endswith("_gap"):
            out.append(20.0)
        elif n.endswith("_closing"):
            out.append(5.0)
        else:
            out.append(2.0)
    return np.asarray(out, dtype=np.float64)


#: ``--obs-scale reset``: at the reset the scaled observations lie within +-RESET_BOUND
RESET_BOUND = 16.0


def reset_observation_scales(core: Any, roles: Sequence[str], heading_scale: float = HEADING_SCALE,
                             seed: int = 0) -> dict[str, np.ndarray]:
    """Per role, :func:`observation_scale` raised where the name's scale leaves a feature large at the
    start: ``core`` (a :class:`scenarios.ScenarioCore` of many worlds) is reset once with ``seed``, and
    a feature whose largest ``|value|`` over the worlds exceeds ``RESET_BOUND`` times its name's scale
    gets the power of two that brings it within the bound (``tscbench train --obs-scale reset``, the
    default). The signed distance of a car to a region far ahead (the zipper's
    ``overlaps(c, works)``, about 300 m at the start) is named like a lateral margin (2 m), so it
    reached 150 in the scaled observation and dwarfed every other input; a scenario whose reset
    observations are within the bound (overtaking_v0) keeps the names' scales exactly."""
    first = core.reset(seed=seed)
    out = {}
    for role in roles:
        base = observation_scale(core.observation_names(role), heading_scale)
        obs = np.asarray(first[role], dtype=np.float64)
        big = np.abs(obs).max(axis=0) if obs.size else np.zeros(len(base))
        need = big / RESET_BOUND
        # 2 ** ceil(log2(need)) >= need > base where raised, so the scale never falls below the name's
        out[role] = np.where(need > base, 2.0 ** np.ceil(np.log2(np.maximum(need, 1e-300))), base)
    return out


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
        chart_rewards: Mapping[str, Sequence[ChartReward]] | None = None,
        reward: RewardSpec | str | None = None,
        guide: Mapping[str, Any] | None = None,
        guide_decisions: int = 0,
        guide_noise: tuple[float, float] = (0.1, 0.1),
        max_steer: float | None = None,
        max_brake: float | None = None,
        guide_phase: bool = False,
        heading_scale: float = HEADING_SCALE,
        guide_floor: float = 0.0,
        relabel: bool = False,
        lateral: str = "steer",
        max_offset: float | None = None,
        train_shield: float | None = None,
        obs_scales: Mapping[str, Sequence[float]] | None = None,
        obs_clip: float | None = None,
        curriculum: Sequence[Mapping[str, Any]] = (),
    ) -> None:
        super().__init__(batch_size=torch.Size([num_envs]), device="cpu")
        cls = scenarios.get(scenario_id)
        if reward is None:
            reward = RewardSpec(tuple((r, tuple(ts)) for r, ts in dict(chart_rewards or {}).items()), bool(progress_delta),
                                float(robustness_shaping) if progress_delta else 0.0,
                                float(shaping_scale) if progress_delta else 30.0)
        elif progress_delta or robustness_shaping or chart_rewards:
            raise ValueError("give the reward either as reward=SPEC or by progress_delta/robustness_shaping/chart_rewards")
        self.core = scenarios.ScenarioCore(
            cls, num_envs, cls.params_cls.from_kwargs(**dict(params or {})), drivers=drivers, external=tuple(roles),
            reward=reward,
        )
        self.reward = self.core.reward_spec
        self.roles = tuple(roles)
        self.obs_clip = None if obs_clip is None else float(obs_clip)  # scaled observations clipped to +- this
        # obs_scales: given per role (tscbench train --obs-scale reset computes them once, for the checkpoints too)
        self.scales = {r: (np.asarray(obs_scales[r], dtype=np.float64) if obs_scales and r in obs_scales
                           else observation_scale(self.core.observation_names(r), heading_scale)) for r in self.roles}
        lim = self.core.limits
        steer = lim.delta_max if max_steer is None else float(max_steer)
        if not 0 < steer <= lim.delta_max:
            raise ValueError(f"max_steer must be in (0, {lim.delta_max}] rad, got {max_steer!r}")
        brake = -lim.a_min if max_brake is None else float(max_brake)
        if not 0 < brake <= -lim.a_min:
            raise ValueError(f"max_brake must be in (0, {-lim.a_min}] m/s^2, got {max_brake!r}")
        if lateral not in ("steer", *LATERAL_MAPS):
            raise ValueError(f"lateral must be 'steer', 'lane' or 'road', got {lateral!r}")
        self.lateral = lateral
        self.centres = None
        if lateral in LATERAL_MAPS:  # [accel, offset from the lane centre / the road's middle] (scenarios.lateral)
            if guide:
                raise ValueError(f"the {LATERAL_MAPS[lateral]} action (lateral={lateral!r}) cannot be combined with a guide")
            steer = offset_bound(cls, LATERAL_MAPS[lateral], None if max_offset is None else float(max_offset),
                                 "max_offset", scenario_id)
            self.centres = action_centres(cls, LATERAL_MAPS[lateral], scenario_id)
        self.vehicle_low = np.array([-brake, -steer])  # the trained policies' bounds (within the vehicle's)
        self.vehicle_high = np.array([lim.a_max, steer])
        low = -torch.ones(2)
        high = torch.ones(2)
        B = num_envs
        guided_roles = set(guide or {})
        self.observation_spec = Composite(
            {
                r: Composite(
                    {
                        "observation": Unbounded((B, len(self.scales[r])), dtype=torch.float32),
                        # the role's named reward terms (term_names order), as the PettingZoo infos
                        "reward_terms": Unbounded((B, len(self.core.term_names(r))), dtype=torch.float32),
                        # whether a guide chooses this role's next action (kept with each transition)
                        **({"guided": Categorical(2, (B, 1), dtype=torch.bool)} if r in guided_roles else {}),
                        # relabel: the guide's (noise-free) action in this state, whoever acts (DAgger labels)
                        **({"expert": Bounded(low.expand(B, 2), high.expand(B, 2), (B, 2), dtype=torch.float32)}
                           if relabel and r in guided_roles else {}),
                    },
                    shape=(B,),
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
        self._term_rows = {r: self.core.term_rows(r) for r in self.roles}
        # guided exploration: a scripted driver acts for a trained role in a share of the worlds
        self.guide = {}
        for r, d in dict(guide or {}).items():
            if r not in self.roles:
                raise ValueError(f"guide for {r!r}: not a trained role ({', '.join(self.roles)})")
            self.guide[r] = lookup(scenario_id, r, d) if isinstance(d, str) else d
        self.guide_decisions = int(guide_decisions)
        self.guide_phase = bool(guide_phase)
        if not 0.0 <= guide_floor <= 1.0:
            raise ValueError(f"guide_floor must be in [0, 1], got {guide_floor!r}")
        self.guide_floor = float(guide_floor)
        self.guide_noise = np.asarray(guide_noise, dtype=np.float64)
        if relabel and not self.guide:
            raise ValueError("relabel needs a guide (the driver that labels the states)")
        self.relabel = bool(relabel)
        self._expert: dict[str, np.ndarray] = {}  # relabel: the guides' actions in the current state
        # the RSS shield in the training loop (agents.training_shield): executes its braking where the policy
        # broke the safe distance, pays -train_shield per intervention; the buffer keeps the policy's action
        self.shield = None
        if train_shield is not None:
            from .training_shield import TrainingShield

            self.shield = TrainingShield(self.core, self.roles, float(train_shield))
        self._decisions = 0
        # --curriculum (agents.curriculum): parameters of the spawn that move with the sim steps collected so far
        self.curriculum = tuple(Stage(**dict(c)) for c in curriculum)
        self._guided = np.zeros(num_envs, dtype=bool)
        self._guide_rng = np.random.default_rng([seed, 7])

    def guide_share(self) -> float:
        """Share of the worlds (re)started now that a guide drives: 1 -> 0 linearly over ``guide_decisions``
        (``guide_phase``: 1 during the first ``guide_decisions``, then falling linearly to 0 over twice
        as many; never below ``guide_floor``; worlds guided at a reset stay guided until their episode
        ends)."""
        if not self.guide or self.guide_decisions <= 0:
            return 0.0
        if self.guide_phase:  # every world guided during the phase, then 1 -> 0 over twice its length
            share = min(1.0, max(0.0, 1.5 - 0.5 * self._decisions / self.guide_decisions))
        else:
            share = max(0.0, 1.0 - self._decisions / self.guide_decisions)
        return max(share, self.guide_floor)

    def term_names(self, role: str) -> tuple[str, ...]:
        """Names of ``(role, "reward_terms")``'s columns (the core's reward terms of the role)."""
        return self.core.term_names(role)

    def _obs_td(self) -> dict:
        out = {}
        terms = self.core.term_values
        for r in self.roles:
            o = self.core.obs[r] / self.scales[r]
            if self.obs_clip is not None:
                o = np.clip(o, -self.obs_clip, self.obs_clip)
            out[r] = {"observation": torch.as_tensor(o, dtype=torch.float32),
                      "reward_terms": torch.as_tensor(terms[self._term_rows[r]].T, dtype=torch.float32)}
            if r in self.guide:
                out[r]["guided"] = torch.as_tensor(self._guided.copy()).reshape(-1, 1)
                if self.relabel:
                    self._expert[r] = self._guide_action(r)
                    out[r]["expert"] = torch.as_tensor(self._expert[r], dtype=torch.float32)
        return out

    def _guide_action(self, r: str) -> np.ndarray:
        """The guide's normalised action for role ``r`` in the current state of every world (in [-1, 1]:
        :func:`from_vehicle_action` clips to the policies' bounds first)."""
        return from_vehicle_action(self.guide[r].act_batch(self.core, r), self.vehicle_low, self.vehicle_high)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict["_reset"].reshape(-1).numpy()
        if self.curriculum:  # the worlds (re)started now spawn with the stages' current values
            now = stage_values(self.curriculum, self._decisions * self.core.params.action_repeat)
            if any(getattr(self.core.params, k) != v for k, v in now.items()):
                self.core.params = dataclasses.replace(self.core.params, **now)
        if not self._seeded:
            self.core.reset(seed=self._seed)
            self._seeded = True
        else:
            self.core.reset(mask=mask)
        if self.guide:
            fresh = np.ones(self.batch_size[0], dtype=bool) if mask is None else mask
            self._guided = np.where(fresh, self._guide_rng.random(len(fresh)) < self.guide_share(), self._guided)
        B = self.batch_size[0]
        done = torch.zeros(B, 1, dtype=torch.bool)
        return TensorDict(
            {**self._obs_td(), "done": done, "terminated": done.clone(), "truncated": done.clone()},
            batch_size=self.batch_size,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        u = np.stack([tensordict[r, "action"].numpy() for r in self.roles], axis=1).astype(np.float64)
        self._decisions += self.batch_size[0]
        if self.guide and self._guided.any():
            for k, r in enumerate(self.roles):
                if r in self.guide:
                    # relabel: already computed with the observation of this very state
                    g = self._expert[r] if self.relabel else self._guide_action(r)
                    g = np.clip(g + self._guide_rng.normal(size=g.shape) * self.guide_noise, -1.0, 1.0)
                    u[:, k] = np.where(self._guided[:, None], g, u[:, k])
                    # the replay buffer keeps the action that was applied (off-policy data)
                    tensordict[r, "action"].copy_(torch.as_tensor(u[:, k], dtype=torch.float32))
        act = to_vehicle_action(u, self.vehicle_low, self.vehicle_high)
        if self.centres is not None:  # the offsets [m] to steering by the tracking law
            steer_offsets(self.core, act, self.roles, range(len(self.roles)), self.centres)
        hits = self.shield.apply(act) if self.shield is not None else None
        res = self.core.step(act)
        term = torch.as_tensor(res.terminated).reshape(-1, 1)
        trunc = torch.as_tensor(res.truncated).reshape(-1, 1)
        out = self._obs_td()
        for k, r in enumerate(self.roles):  # the core's reward: the sum of the role's named terms
            rew = res.reward[r] if hits is None else self.shield.penalised(res.reward[r], hits, k)
            out[r]["reward"] = torch.as_tensor(rew, dtype=torch.float32).reshape(-1, 1)
        return TensorDict(
            {**out, "done": term | trunc, "terminated": term, "truncated": trunc}, batch_size=self.batch_size
        )

    def _set_seed(self, seed: int | None) -> None:
        self._seed = 0 if seed is None else int(seed)
        self._seeded = False
