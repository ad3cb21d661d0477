"""The TorchRL env's reward path before the reward engine (a test reference, kept verbatim).

``agents/torchrl_env.py`` as of commit d774b80 (before issue 15's reward engine): the env took the
core's reward, subtracted the core's chart terms and added its own ``ChartReward`` terms (delta
shaping, robustness and hold bonuses, paper pay) computed here. ``tests/test_reward_engine.py``
checks that the core's reward terms (:mod:`scenarios.reward_terms`) give the same per-step rewards
on seeded episodes of the shipped training commands. Only the module docstring, the import of
the package-relative helpers and ``last_reward64`` (the float64 reward, kept for the comparison) differ
from the original.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

import scenarios
from agents.policy import from_vehicle_action, to_vehicle_action
from scenarios.drivers import lookup
from tsc_core.evaluation.rewards import ProgressTable, paper_reward, paper_stage_values, progress_reward, progress_table


@dataclass(frozen=True)
class ChartReward:
    """A training reward term of one role: the monitor's progress on ``chart`` (any of the scenario's
    charts), with the robustness bonus ``shaping`` at margin scale ``scale`` [m], times ``weight``,
    paid as its level every decision or (``delta``) as its change since the last decision.

    ``parse("zipper_a@1,100")`` -> chart zipper_a, shaping 1, scale 100; ``"zipper_script"`` -> no
    bonus; a trailing ``:delta`` pays the change; ``*K`` (after the chart name) sets the weight;
    ``~H[,HSCALE]`` adds the hold bonus (``H * tanh(rho / HSCALE)``, rho the margin of the latest node
    whose view holds now; sequence charts only). ``:paper`` pays the seed paper's Eq. 3 of the current
    sample instead (memoryless: for a one-node chart such as ``zipper_safe_c``, 1 at every sample
    whose view holds, else -1), so a safe-distance chart pays for every sample the distance is kept,
    also after an earlier violation (not the chart's fault-free history, which the monitor judges).
    """

    chart: str
    shaping: float = 0.0
    scale: float = 30.0
    weight: float = 1.0
    delta: bool = False
    violated: float = -1.0  #: value once the chart is violated for good (``progress``: -1)
    hold: float = 0.0  #: weight of the robustness of the node whose view holds now (sequence charts)
    hold_scale: float = 1.0  #: margin scale of the hold bonus [m]
    paper: bool = False  #: pay Eq. 3 of the current sample instead (memoryless; sequence charts)

    @classmethod
    def parse(cls, text: str) -> ChartReward:
        form = "CHART[*K][@W[,SCALE]][~H[,HSCALE]][:level|delta]"
        body, _, pay = text.partition(":")
        if pay not in ("", "level", "delta", "paper"):
            raise ValueError(f"chart reward {text!r}: pay mode must be level, delta or paper, got {pay!r}")
        body, _, hold = body.partition("~")
        head, _, bonus = body.partition("@")
        name, _, weight = head.partition("*")
        try:
            w = float(weight) if weight else 1.0
            nums = [float(x) for x in bonus.split(",")] if bonus else []
            hnums = [float(x) for x in hold.split(",")] if hold else []
        except ValueError:
            raise ValueError(f"chart reward {text!r}: weights and scales must be numbers ({form})") from None
        if len(nums) > 2 or len(hnums) > 2 or not name:
            raise ValueError(f"chart reward {text!r}: expected {form}")
        shaping = nums[0] if nums else 0.0
        scale = nums[1] if len(nums) > 1 else 30.0
        h = hnums[0] if hnums else 0.0
        h_scale = hnums[1] if len(hnums) > 1 else 1.0
        if scale <= 0 or h_scale <= 0:
            raise ValueError(f"chart reward {text!r}: scales must be > 0")
        if pay == "paper" and (shaping or h):
            raise ValueError(f"chart reward {text!r}: the paper pay mode takes no bonus (@, ~)")
        return cls(name, shaping, scale, w, pay == "delta", hold=h, hold_scale=h_scale, paper=pay == "paper")


@dataclass(frozen=True)
class _Term:
    """A chart term as the env computes it: its spec, monitor column, progress table, hold bits."""

    spec: ChartReward
    column: int
    table: ProgressTable
    hold_bits: tuple[int, ...]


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
        guide: Mapping[str, Any] | None = None,
        guide_decisions: int = 0,
        guide_noise: tuple[float, float] = (0.1, 0.1),
        max_steer: float | None = None,
        guide_phase: bool = False,
        heading_scale: float = HEADING_SCALE,
        guide_floor: float = 0.0,
        relabel: bool = False,
    ) -> None:
        super().__init__(batch_size=torch.Size([num_envs]), device="cpu")
        cls = scenarios.get(scenario_id)
        self.core = scenarios.ScenarioCore(
            cls, num_envs, cls.params_cls.from_kwargs(**dict(params or {})), drivers=drivers, external=tuple(roles)
        )
        self.roles = tuple(roles)
        self.scales = {r: observation_scale(self.core.observation_names(r), heading_scale) for r in self.roles}
        lim = self.core.limits
        steer = lim.delta_max if max_steer is None else float(max_steer)
        if not 0 < steer <= lim.delta_max:
            raise ValueError(f"max_steer must be in (0, {lim.delta_max}] rad, got {max_steer!r}")
        self.vehicle_low = np.array([lim.a_min, -steer])  # the trained policies' bounds (within the vehicle's)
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
        # per role: the core's chart terms it drops, and the chart terms computed here instead
        self._dropped: dict[str, list[str]] = {r: [] for r in self.roles}
        self._items: dict[str, list[_Term]] = {r: [] for r in self.roles}
        chart_rewards = dict(chart_rewards or {})
        mode = self.core.params.reward_mode
        for r in self.roles:
            core_charts = list(self.core.scenario.reward_charts.get(r, ()))
            if r in chart_rewards:
                self._dropped[r] = core_charts
                specs = list(chart_rewards[r])
            elif progress_delta:
                specs = [ChartReward(n, shaping=robustness_shaping, scale=shaping_scale, delta=True)
                         for n in core_charts if mode == "progress" or self.core.compiled[n].is_pc]
                self._dropped[r] = [s.chart for s in specs]
            else:
                specs = []
            for spec in specs:
                if spec.chart not in self.core.compiled:
                    raise ValueError(f"{scenario_id} has no chart {spec.chart!r} (charts: {', '.join(self.core.compiled)})")
                comp = self.core.compiled[spec.chart]
                # the hold bonus needs a sequence of nodes (raises otherwise): their view bits in order
                bits = tuple(int(b) for b in paper_stage_values(comp)[0]) if spec.hold else ()
                self._items[r].append(_Term(spec, self.core.chart_index[spec.chart], progress_table(comp), bits))
        self._level: dict[tuple[str, int], np.ndarray] = {}
        self.last_reward64: dict[str, np.ndarray] = {}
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
        self._decisions = 0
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

    def _obs_td(self) -> dict:
        out = {}
        for r in self.roles:
            o = self.core.obs[r] / self.scales[r]
            out[r] = {"observation": torch.as_tensor(o, dtype=torch.float32)}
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
        if not self._seeded:
            self.core.reset(seed=self._seed)
            self._seeded = True
        else:
            self.core.reset(mask=mask)
        self._update_levels(mask)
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
        res = self.core.step(to_vehicle_action(u, self.vehicle_low, self.vehicle_high))
        term = torch.as_tensor(res.terminated).reshape(-1, 1)
        trunc = torch.as_tensor(res.truncated).reshape(-1, 1)
        out = self._obs_td()
        before = dict(self._level)
        if self._level:
            self._update_levels(None)
        paid = self.core.steps % self.core.params.reward_period == 0  # the core's payment rule for levels
        for r in self.roles:
            reward = res.reward[r]
            if self._items[r]:
                reward = reward.copy()
                for name in self._dropped[r]:
                    reward -= res.terms[r][name]
                for k, item in enumerate(self._items[r]):
                    level = self._level[r, k]
                    reward += item.spec.weight * (level - before[r, k] if item.spec.delta else level * paid)
            self.last_reward64[r] = np.array(reward, dtype=np.float64)  # the test reads the float64 reward
            out[r]["reward"] = torch.as_tensor(reward, dtype=torch.float32).reshape(-1, 1)
        return TensorDict(
            {**out, "done": term | trunc, "terminated": term, "truncated": trunc}, batch_size=self.batch_size
        )

    def _update_levels(self, mask: np.ndarray | None) -> None:
        """Value of every chart term (progress, bonuses, violated value) from the monitors' states."""
        state = self.core.monitors.state
        views: dict[str, tuple[list, list]] = {}  # chart -> view values and margins, once per step

        def view_values(name: str) -> tuple[list, list]:
            if name not in views:
                views[name] = self.core.compiled[name].view_values(self.core.signals)
            return views[name]

        for r, items in self._items.items():
            for k, term in enumerate(items):
                spec, st = term.spec, state[:, term.column]
                if spec.paper:  # Eq. 3 of this sample, memoryless
                    vals, _ = view_values(spec.chart)
                    B = len(st)
                    if len(vals) == 1:  # one node (Eq. 3 needs two): 1 while it holds, else -1
                        level = np.where(np.broadcast_to(vals[0], (B,)), 1.0, -1.0)
                    else:
                        level = paper_reward(self.core.compiled[spec.chart], [np.broadcast_to(v, (B,)) for v in vals])
                    if mask is None or (r, k) not in self._level:
                        self._level[r, k] = np.asarray(level, dtype=np.float64)
                    else:
                        self._level[r, k] = np.where(mask, level, self._level[r, k])
                    continue
                value = term.table.value[st]
                if spec.shaping:
                    level = progress_reward(self.core.compiled[spec.chart], term.table, st, view_values(spec.chart)[1],
                                            spec.shaping, spec.scale)
                else:
                    level = value
                if spec.hold:  # how robustly the latest node whose view holds now holds
                    vals, mars = view_values(spec.chart)
                    rho = np.full(level.shape, np.nan)
                    for bit in term.hold_bits:
                        rho = np.where(vals[bit], mars[bit], rho)
                    ok = (value >= 0) & np.isfinite(rho)
                    level = level + np.where(ok, spec.hold * np.tanh(np.nan_to_num(rho) / spec.hold_scale), 0.0)
                if spec.violated != -1.0:
                    level = np.where(value < 0, spec.violated, level)
                if mask is None or (r, k) not in self._level:
                    self._level[r, k] = level
                else:
                    self._level[r, k] = np.where(mask, level, self._level[r, k])

    def _set_seed(self, seed: int | None) -> None:
        self._seed = 0 if seed is None else int(seed)
        self._seeded = False
