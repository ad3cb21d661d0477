"""The PettingZoo ``ParallelEnv`` of a scenario: the batched core with ``B = 1``.

Owns the PettingZoo API of one world (:class:`TscParallelEnv`): agents, observation and action
spaces, controllers for roles that leave ``agents``, the ``infos[agent]["tsc"]`` dicts (reward
terms, chart statuses, safety flags), rendering. Reads the core only through its public
accessors (:meth:`scenarios.base.ScenarioCore.term_rows`, ``term_values``, ``reward_values``,
``flags``, ``monitors``, ``world_key``: the info dicts of a step are kept per key and copied).
Importing this module loads pettingzoo and gymnasium; :mod:`scenarios.base` and
:mod:`scenarios.sim` do not.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

from tsc_core import Status

from .base import ScenarioCore
from .declaration import Scenario

__all__ = ["TscParallelEnv"]


#: Status member per integer code, for the info dicts.
_STATUS_BY_CODE = {int(st): st for st in Status}
#: Most (chart states, flags) whose info templates an env keeps (then it starts afresh).
_INFO_CACHE = 4096


class TscParallelEnv(ParallelEnv):
    """PettingZoo ``ParallelEnv`` of a scenario (one world). See the scenario module for its page.

    ``controllers``: role -> a driver name (driven inside the core, fast), a Controller
    (``reset(info)``/``act(observation, info)``), a batched driver or a plain callable. Those roles
    leave ``agents``. ``infos[agent]["tsc"]`` is a flat dict with keys fixed from reset on:
    ``reward/<term>``, ``<chart>/status`` (a :class:`tsc_core.Status` member, e.g. ``Status.ACTIVE``;
    an IntEnum, so it equals its code; the flat layout keeps the plain int), ``<chart>/holds`` and ``<chart>/can_hold``
    (0/1) for every chart of the scenario, ``collision``, ``offroad``, [``blocked_area``],
    ``out_of_bounds`` (0/1, the agent's own vehicle; out of bounds for the world) and ``t`` [s].
    ``info_layout="flat"`` puts the same values at the top level as ``infos[agent]["tsc/<key>"]``:
    TorchRL's PettingZooWrapper needs every info value to be a number (a nested dict fails).
    ``reward``: a :class:`scenarios.reward_spec.RewardSpec` or its text (default: the scenario's
    chart terms); every term it selects, bonuses included, is a ``reward/<term>`` entry.
    """

    metadata = {"render_modes": ["rgb_array"], "is_parallelizable": True, "render_fps": 25}

    def __init__(
        self,
        scenario: type[Scenario],
        render_mode: str | None = None,
        controllers: Mapping[str, Any] | None = None,
        info_layout: str = "nested",
        reward: Any = None,
        **params: Any,
    ) -> None:
        from gymnasium import spaces

        from .controllers import as_controller

        self.scenario = scenario
        self.metadata = dict(self.metadata, name=scenario.id)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        if info_layout not in ("nested", "flat"):
            raise ValueError(f"info_layout must be 'nested' or 'flat', got {info_layout!r}")
        self.info_layout = info_layout
        self.params = scenario.params_cls.from_kwargs(**params)
        controllers = dict(controllers or {})
        for r in controllers:
            if r not in scenario.roles:
                raise ValueError(f"unknown role {r!r} for {scenario.id} (roles: {', '.join(scenario.roles)})")
        core_drivers = {r: c for r, c in controllers.items() if isinstance(c, str)}
        self._controllers = {r: as_controller(c) for r, c in controllers.items() if not isinstance(c, str)}
        self.possible_agents = [r for r in scenario.agent_roles if r not in controllers]
        external = self.possible_agents + list(self._controllers)
        self.core = ScenarioCore(scenario, 1, self.params, drivers=core_drivers, external=external, reward=reward)
        self.agents: list[str] = []
        lim = self.core.limits
        act_space = spaces.Box(
            np.array([lim.a_min, -lim.delta_max], dtype=np.float32),
            np.array([lim.a_max, lim.delta_max], dtype=np.float32),
            dtype=np.float32,
        )
        self.action_spaces = {r: act_space for r in self.possible_agents}
        self.observation_spaces = {}
        for r in self.possible_agents:
            lo, hi = self.core.observation_bounds(r)
            self.observation_spaces[r] = spaces.Box(lo, hi, dtype=np.float32)
        own = self.core.action_buffer()  # the core's action rows, written in place
        self._actions = own if own is not None else np.zeros((1, len(external), 2))
        self._action_row = self._actions[0]  # (a view)
        self._info_keys = {r: self._keys(r) for r in self.possible_agents}
        self._n_flag_keys = 3 if scenario.blocked_regions else 2
        self._info_rows = {}
        for r in self.possible_agents:
            rows = self.core.term_rows(r)
            self._info_rows[r] = (self.core.role_index[r], rows.start, rows.stop)
        if info_layout == "flat":
            self._info_keys = {r: [f"tsc/{k}" for k in ks] for r, ks in self._info_keys.items()}
        self._info_cache: dict[tuple, dict] = {}
        self._step_infos: dict[tuple, dict] = {}  # the core's world_key -> per agent, the filled dict
        self._t_key = "tsc/t" if info_layout == "flat" else "t"
        self._term_keys = {r: self._info_keys[r][: hi - lo] for r, (_, lo, hi) in self._info_rows.items()}
        self._slots = list(enumerate(self.possible_agents))
        self._reward_rows = [(r, self.core.role_index[r]) for r in self.possible_agents]
        self._false = dict.fromkeys(self.possible_agents, False)  # (only copied)
        self._done = True
        self._renderer = None

    def observation_space(self, agent: str):
        return self.observation_spaces[agent]

    def action_space(self, agent: str):
        return self.action_spaces[agent]

    def observation_names(self, agent: str) -> tuple[str, ...]:
        return self.core.observation_names(agent)

    # -- infos ------------------------------------------------------------------------------------

    def _keys(self, r: str) -> list[str]:
        keys = [f"reward/{t}" for t in self.core.term_names(r)]
        for n in self.core.chart_names:
            keys += [f"{n}/status", f"{n}/holds", f"{n}/can_hold"]
        keys += ["collision", "offroad"] + (["blocked_area"] if self.scenario.blocked_regions else [])
        return keys + ["out_of_bounds", "t"]

    def _templates(self) -> dict[str, dict]:
        """Per agent, an info dict with this sample's chart, flag and out-of-bounds entries (its
        reward terms and time are set per step), cached per (chart states, flags, out of bounds):
        those entries are a pure function of them. The templates are only copied, never handed out."""
        core = self.core
        m, F = core.monitors, core.flags
        key = (m.state.tobytes(), F.tobytes(), core.out_of_bounds.item())
        tmpl = self._info_cache.get(key)
        if tmpl is None:
            F = F[: self._n_flag_keys, 0]
            charts = m.info_table[m.global_states()[0]].ravel().tolist()
            if self.info_layout != "flat":  # named statuses (Status is an IntEnum: still == the int)
                charts[0::3] = [_STATUS_BY_CODE[c] for c in charts[0::3]]
            flags = F.tolist()  # per flag, per vehicle
            oob = int(key[2])
            tmpl = {}
            for r in self.possible_agents:
                i, lo, hi = self._info_rows[r]
                tmpl[r] = dict(zip(self._info_keys[r], [0.0] * (hi - lo) + charts + [int(f[i]) for f in flags] + [oob, 0.0]))
            if len(self._info_cache) >= _INFO_CACHE:
                self._info_cache.clear()
            self._info_cache[key] = tmpl
        return tmpl

    def _infos(self, terms: Sequence[float] | None = None) -> dict[str, dict]:
        """The infos of the current sample (``terms``: the core's :meth:`world_values` terms).

        After a step whose :meth:`~scenarios.single_world.SingleWorld.world_key` is not None every
        entry but the time is a function of that key: per key the agents' dicts are kept (at most
        ``_INFO_CACHE`` keys) and only copied, with the time set."""
        core = self.core
        key = None if terms is None else core.world_key()
        t = float(core.t.item())
        t_key = self._t_key
        flat = self.info_layout == "flat"
        if key is not None:  # kept per key: copied
            full = self._step_infos.get(key)
            if full is None:
                if len(self._step_infos) >= _INFO_CACHE:
                    self._step_infos.clear()
                full = self._step_infos[key] = self._filled(terms)
            fresh = False
        else:  # made for this sample only
            full = self._filled(core.world_values()[0] if terms is None else terms)
            fresh = True
        out = {}
        for r in self.agents:
            d = full[r] if fresh else full[r].copy()
            d[t_key] = t
            out[r] = d if flat else {"tsc": d}
        return out

    def _filled(self, terms: Sequence[float]) -> dict[str, dict]:
        """Per agent, the current sample's info dict with its reward terms (the time left at 0.0)."""
        tmpl = self._templates()
        full = {}
        for r in self.possible_agents:
            _, lo, hi = self._info_rows[r]
            d = full[r] = tmpl[r].copy()
            d.update(zip(self._term_keys[r], terms[lo:hi]))
        return full

    def controller_info(self, role: str) -> dict:
        """The info dict a Controller of ``role`` receives (see scenarios.controllers)."""
        core = self.core
        return {
            "t": float(core.t[0]),
            "role": role,
            "dt": core.dt,
            "roles": core.roles,
            "state": core.world_state(0),
            "regions": core.regions,
            "params": self.params,
        }

    # -- API --------------------------------------------------------------------------------------

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs = self.core.reset(seed=seed)
        self.agents = list(self.possible_agents)
        self._done = False
        for r, c in self._controllers.items():
            c.reset(self.controller_info(r))
        return {r: obs[r][0].copy() for r in self.agents}, self._infos()

    def step(self, actions: Mapping[str, np.ndarray]):
        if self._done:
            raise RuntimeError("the episode has ended: call reset()")
        row = self._action_row
        try:
            for k, r in self._slots:
                row[k] = actions[r]
        except KeyError:
            missing = next((r for _, r in self._slots if r not in actions), None)
            if missing is None:
                raise
            raise KeyError(f"missing action for agent {missing!r}") from None
        core = self.core
        if self._controllers:
            n = len(self.possible_agents)
            for k, (r, c) in enumerate(self._controllers.items()):
                row[n + k] = c.act(core.observation(r), self.controller_info(r))
        term, trunc = core.step_world(self._actions)
        agents = self.agents
        obs = core.observations(agents)
        terms, rewards = core.world_values(copy=False)  # read here only
        infos = self._infos(terms)
        if agents == self.possible_agents:  # (every agent: the dicts from templates)
            rew = {r: rewards[i] for r, i in self._reward_rows}
            terms = self._false.copy() if not term else dict.fromkeys(agents, True)
            truncs = self._false.copy() if not trunc else dict.fromkeys(agents, True)
        else:
            idx = core.role_index
            rew = {r: rewards[idx[r]] for r in agents}
            terms = dict.fromkeys(agents, term)
            truncs = dict.fromkeys(agents, trunc)
        if term or trunc:
            self.agents = []
            self._done = True
        return obs, rew, terms, truncs, infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self.render_frame()

    def render_frame(self) -> np.ndarray:
        """A top-down RGB frame (needs scenarios.render and matplotlib)."""
        try:
            from .render import TopDownRenderer
        except ImportError as exc:  # pragma: no cover - depends on the installation
            raise RuntimeError(f"rgb_array rendering needs scenarios.render and matplotlib: {exc}") from None
        if self._renderer is None:
            self._renderer = TopDownRenderer()
        st = self.core.world_state(0)
        vehicles = [dict(st[r], name=r) for r in self.core.roles]
        title = f"{self.scenario.id}  t = {self.core.t[0]:.2f} s"
        return self._renderer.render(self.core.regions, vehicles, labels=self.current_nodes(), title=title)

    def current_nodes(self) -> dict[str, str]:
        """Per role, the node(s) of its first reward chart in progress whose view holds now (``A2``,
        ``B1``; all nodes in progress if none holds), ``done`` once the chart holds and ``violated``
        once it cannot hold any more."""
        core, out = self.core, {}
        for r in core.roles:
            charts = self.scenario.reward_charts.get(r, ())
            if not charts:
                continue
            name = charts[0]
            comp, c = core.compiled[name], core.chart_index[name]
            state = int(core.monitors.state[0, c])
            if not comp.can_hold_of(state):
                out[r] = f"{name}: violated"
            elif comp.holds_of(state):
                out[r] = f"{name}: done"
            else:
                front = comp.front_of(state)
                values, _ = comp.view_values({k: v[:1] for k, v in core.signals.items()})
                nodes = [n for j, n in enumerate(comp.node_names) if front >> j & 1]
                holding = [n for j, n in enumerate(comp.node_names) if front >> j & 1 and bool(values[j][0])]
                out[r] = "|".join(holding or nodes) or name
        return out

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
