"""The batched scenario core: ``B`` worlds of one scenario stepped together (:class:`ScenarioCore`).

A scenario is a small declaration (:mod:`scenarios.declaration`: a :class:`Scenario` subclass:
roles, chart files, reward charts per role, spawn distribution, a frozen :class:`Params`
subclass). :class:`ScenarioCore` owns the loop for ``B`` worlds at once (a leading batch axis on
every array, no Python loop over worlds or vehicles in a step): dynamics (:mod:`scenarios.sim`),
collisions, leaving the road, blocked areas, one exact DFA monitor per chart
(:class:`tsc_core.semantics.bank.MonitorBank`, letters from :class:`tsc_core.evaluation.letters.Letters`), named
reward terms per role, observations per role, termination and truncation. A single world
(``B = 1``) steps through :class:`scenarios.single_world.SingleWorld` (the glue on Python floats, the
outputs built on first read) and :mod:`scenarios.lean`. The PettingZoo env (the
core with ``B = 1``) is :class:`scenarios.parallel_env.TscParallelEnv`; the compiled charts per
scenario class and sample period are cached by :mod:`scenarios.bundle`. Importing this module does
not load pettingzoo (and this module does not name the env: the env imports the core, not back).

Time. The simulation steps by ``dt`` [s] (a *sim step*); a *decision* (one step of the core or
env, one policy action) applies its action for ``action_repeat`` sim steps. Charts are sampled
once per decision (the trace's sample period is
``dt * action_repeat``), at reset (sample 0) and after every step; collisions, leaving the road
and blocked areas are checked at the same samples. An episode is truncated after
``round(episode_time / (dt * action_repeat))`` decisions (2000 at the paper's 40 s, 0.02 s).

Rewards per role (:mod:`scenarios.reward_terms`, selected by the core's ``reward``
:class:`~scenarios.reward_spec.RewardSpec`; the defaults described here): one named term per reward
chart of the role, plus safety terms, summed explicitly. A spec can pay progress terms as their
change with a robustness bonus, or replace a role's chart terms by terms on any chart (bonuses,
weights, Eq. 3 pay); every term is in ``terms`` and the infos. A default chart term is Eq. 3 of the seed paper (``tsc_core.evaluation.rewards.paper_reward``, memoryless)
for a chart that is a sequence of nodes when ``reward_mode == "paper"``, and otherwise the monitor's
progress reward (``tsc_core.evaluation.rewards.progress_reward``; always for premise-consequence charts). Chart
terms are paid on every ``reward_period``-th decision (the paper: every 5th) and are 0 on the other
steps. Safety terms are paid on the step the event happens (and that step ends the episode):
``collision`` (``-collision_penalty``), ``offroad`` (``-offroad_penalty``), and where the scenario
has blocked areas ``blocked_area`` (``-blocked_penalty``).

Observation per role (seed sec. 4.4): the margin of every distinct comparison or geometric atom of
the role's reward charts, then the role's own heading [rad] and speed [m/s] (and, for the roles in
``Scenario.followers``, the follower features of :mod:`scenarios.follower`), as float32. With
``obs_dedupe = "atoms"`` atoms whose margins are equal or opposite (``ego.y < 0`` and ``0 < ego.y``)
appear once; with ``"quantities"`` atoms that measure the same linear quantity up to a constant
and sign appear once (``other.x - ego.x > 50`` and ``other.x - ego.x < -50``). Names come from
:meth:`ScenarioCore.observation_names`, e.g. ``"margin[(other.x - ego.x) > 50]"``, ``"ego.heading"``.

Termination (per world, for all roles at once): a collision, a footprint leaving the road, a
footprint in a blocked area (``terminate_on_blocked``), an observation leaving its box (margins
beyond ``+-obs_range`` [m], heading beyond ``+-pi``, speed outside the vehicle limits; the returned
observation is clipped into the box), or, with ``end_when_decided``, every reward chart of the
agents either violated for good or holding on ``[0, now]``.

Letters: see :mod:`tsc_core.evaluation.letters` (a handful of numpy calls for all letters of all charts).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tsc_core import Status
from tsc_core.evaluation.geometry import axis_aligned_box
from tsc_core.evaluation.letters import BoxOverlap as _BoxOverlap
from tsc_core.evaluation.letters_one import Fallbacks
from tsc_core.semantics.bank import MonitorBank

from .bundle import bundle as _bundle
from .declaration import Params, ParamsError, Scenario
from .lean import LeanStep
from .observation_layout import FIELDS as _FIELDS
from .observation_layout import observation_layout
from .reward_spec import ChartTerm, RewardSpec
from .reward_terms import RewardTerms
from .sample import PolyOverlap as _PolyOverlap
from .sample import Scratch as _Scratch
from .sample import compute as _compute_sample
from .sample import reduce_last as _reduce_last
from .sim import DEFAULT_LIMITS, WHEELBASE, BatchState, VehicleLimits, step_inplace
from .single_world import SingleWorld

__all__ = ["MonitorBank", "Params", "ParamsError", "Scenario", "ScenarioCore", "StepResult"]



# ---------------------------------------------------------------------------------------------
# The batched core

@dataclass
class StepResult:
    """What :meth:`ScenarioCore.step` returns; arrays have the batch axis first.

    ``obs[role]`` (B, d) float32, ``reward[role]`` (B,), ``terms[role][name]`` (B,),
    ``terminated`` / ``truncated`` (B,) bool (for every role of the world).
    """

    obs: dict[str, np.ndarray]
    reward: dict[str, np.ndarray]
    terms: dict[str, dict[str, np.ndarray]]
    terminated: np.ndarray
    truncated: np.ndarray


class ScenarioCore(SingleWorld):
    """``B`` worlds of one scenario, stepped together (a single world: :class:`scenarios.single_world.SingleWorld`).

    Args:
        scenario: the Scenario subclass.
        batch_size: ``B``.
        params: its Params (default: the defaults).
        drivers: role -> scripted batched driver (a name in ``scenario.drivers[role]`` or an object with
            ``act_batch(core, role) -> (B, 2)``); roles not in ``agent_roles`` get their default.
        external: roles whose actions ``step`` receives, in order (default: the agent roles
            without a driver).
        lean: step a single world on the lean path (:mod:`scenarios.lean`; equal results, fewer
            numpy calls); None: when ``batch_size == 1``.
        reward: a :class:`~scenarios.reward_spec.RewardSpec` or its text (default: the scenario's
            chart terms per ``params.reward_mode``).

    Attributes (arrays are views of live buffers; copy what you keep):
        roles, external, drivers, params, batch_size, dt (one decision [s]: params.dt * action_repeat), max_steps (decisions)
        state: BatchState (B, N); x, y, heading, v, length, width: (B, N) [m, rad, m/s]
        t: (B,) time [s]; steps: (B,) decisions since reset
        collision, offroad, blocked: (B, N) bool at the last sample; out_of_bounds (B,)
        chart_names; monitors: MonitorBank (status (B, C) etc.); margins (B, n_atoms); view_values
        obs, reward, terms, terminated, truncated: the last step's outputs
    """

    def __init__(
        self,
        scenario: type[Scenario],
        batch_size: int = 1,
        params: Params | None = None,
        drivers: Mapping[str, Any] | None = None,
        external: Sequence[str] | None = None,
        limits: VehicleLimits = DEFAULT_LIMITS,
        lean: bool | None = None,
        reward: RewardSpec | str | None = None,
    ) -> None:
        from .drivers import lookup, single_world_path

        if not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
            raise ValueError(f"batch_size must be a positive int, got {batch_size!r}")
        self.scenario = scenario
        self.params = params if params is not None else scenario.params_cls()
        if not isinstance(self.params, scenario.params_cls):
            raise ParamsError(f"{scenario.id} needs {scenario.params_cls.__name__}, got {type(self.params).__name__}")
        self.batch_size = B = int(batch_size)
        self.roles = tuple(scenario.roles)
        self.role_index = {r: i for i, r in enumerate(self.roles)}
        N = len(self.roles)
        self.limits = limits
        drivers = dict(drivers or {})
        for r in drivers:
            if r not in self.role_index:
                raise ValueError(f"unknown role {r!r} for {scenario.id} (roles: {', '.join(self.roles)})")
        if external is None:
            external = [r for r in scenario.agent_roles if r not in drivers]
        self.external = tuple(external)
        for r in self.roles:
            if r not in self.external and r not in drivers:
                if r in scenario.default_drivers:
                    drivers[r] = scenario.default_drivers[r]
                else:
                    raise ValueError(f"role {r!r} of {scenario.id} needs a driver or must be external")
        self.drivers = {}
        for r, d in drivers.items():
            if r in self.external:
                raise ValueError(f"role {r!r} is both external and driven")
            if isinstance(d, str):
                d = lookup(scenario, r, d)
            if not hasattr(d, "act_batch"):
                raise TypeError(f"driver for {r!r} must have act_batch(core, role)")
            self.drivers[r] = d
        self._ext_idx = np.array([self.role_index[r] for r in self.external], dtype=np.intp)

        p = self.params
        self.dt = p.step_dt
        self.max_steps = p.max_steps
        b = self._bundle = _bundle(scenario, p.step_dt, p)
        self.chart_names = b.names
        self.chart_index = {n: i for i, n in enumerate(b.names)}
        self.compiled = dict(zip(b.names, b.compiled))
        self.regions = b.regions
        self.monitors = MonitorBank(b.compiled, B, b.tabulated)

        # state buffer (B, 7, N): BatchState fields are views into it
        self._buf = np.zeros((B, len(_FIELDS), N))
        self.state = BatchState.zeros(B, N)
        for k, f in enumerate(_FIELDS):
            setattr(self.state, f, self._buf[:, k, :])
        ln, wd, wb = scenario.vehicle_size
        self._buf[:, 4], self._buf[:, 5], self._buf[:, 6] = ln, wd, wb
        self._flat = self._buf.reshape(B, -1)
        self.signals = {f"{r}.{f}": self._buf[:, k, i] for k, f in enumerate(_FIELDS) for i, r in enumerate(self.roles)}
        self._act = np.zeros((B, N, 2))
        self.t = np.zeros(B)
        self.steps = np.zeros(B, dtype=np.int64)
        self._rngs = [np.random.default_rng() for _ in range(B)]
        self.points: list[dict] = [{} for _ in range(B)]  # each world's point of the declared space (reset)
        from .space import space_of

        self._behaviour_names = [q.name for q in space_of(scenario, self.params).of_kind("behaviour")]
        self.behaviour: dict[str, np.ndarray] = {}  # "ROLE.v0" -> (B,) behaviour parameters set in some world (NaN: not set)
        self._blocked_polys = [b.regions[n].vertices for n in scenario.blocked_regions]
        self._blocked_fns = []
        for poly in self._blocked_polys:
            box = axis_aligned_box(poly)
            self._blocked_fns.append(_BoxOverlap(box) if box is not None else _PolyOverlap(poly))
        i, j = np.triu_indices(N, k=1)
        self._pairs = (i, j)
        self._upper = np.triu(np.ones((N, N), dtype=bool), k=1)
        self._radius = 0.5 * math.hypot(ln, wd)
        self._near_gap = 2 * self._radius + 2 * WHEELBASE  # rear axles: centres lie wheelbase/2 ahead
        self._accel, self._steer = self._act[:, :, 0], self._act[:, :, 1]
        n_ext = len(self.external)
        self._act_shape = (B, n_ext, 2)
        self._ext_slice = slice(0, n_ext) if list(self._ext_idx) == list(range(n_ext)) else None
        self._ext_view = self._act[:, self._ext_slice] if self._ext_slice is not None else None
        self._driver_list = [(r, self.role_index[r], d) for r, d in self.drivers.items()]
        self._reset_drivers = [(r, d) for r, d in self.drivers.items() if hasattr(d, "reset_batch")]
        self._driver_one = [(r, i, d, single_world_path(d)) for r, i, d in self._driver_list]
        self._state_view = self._buf[0, :4]

        self._build_rewards(reward)
        self._build_observations()
        self._S = _Scratch(B, N, len(b.letters.atoms), len(self._obs_all), self._n_extra)
        if lean and B != 1:
            raise ValueError(f"the lean path steps one world, got batch_size={B}")
        #: times the B = 1 scalar mirror handed work to the batched code, by reason (always empty
        #: on the batched path; see :class:`tsc_core.evaluation.letters_one.Fallbacks`)
        self.fallbacks = Fallbacks()
        self._lean = LeanStep(self) if (B == 1 if lean is None else lean) else None
        self._lists: tuple | None = None  # its term values and rewards of world 0
        self._memo: dict[tuple, tuple] = {}  # the single-world step's (SingleWorld._sample_one)
        self._world_key: tuple | None = None
        F = self._S.F  # (3, B, N) live flags
        self._F0 = F[:, 0].reshape(-1) if B == 1 else None  # world 0's, flat (a view)
        assert self._F0 is None or np.shares_memory(self._F0, F)
        self.collision, self.offroad, self.blocked = F[0], F[1], F[2]
        self.out_of_bounds = self._S.oob
        self.margins = self._S.M[:, : len(b.letters.atoms)]
        self.letters = np.zeros((B, len(b.names)), dtype=np.int64)
        self.view_values = np.zeros((B, len(b.letters.views)), dtype=bool)
        self._obs_arr = np.zeros((B, len(self._obs_all)), dtype=np.float32)
        self._sampled = False
        self._pending = False  # the single-world step's outputs not built yet (_outputs)
        self.terminated = np.zeros(B, dtype=bool)
        self.truncated = np.zeros(B, dtype=bool)
        self._obs: dict[str, np.ndarray] | None = {}
        self.reward: dict[str, np.ndarray] = {}
        self.terms: dict[str, dict[str, np.ndarray]] = {}

    # -- declaration-derived tables ---------------------------------------------------------------

    def _build_rewards(self, reward: RewardSpec | str | None) -> None:
        self._rt = RewardTerms(self, reward)  # scenarios.reward_terms: layout and values of every term
        self._term_layout = self._rt.layout
        self._names_by_role = [(r, self._rt.term_names(r)) for r in self.roles]
        self._n_terms = self._rt.n_terms
        self._n_flags = 3 if self.params.terminate_on_blocked else 2
        self._decide_cols = {r: [self.chart_index[n] for n in self.scenario.reward_charts.get(r, ())] for r in self.roles}

    @property
    def reward_spec(self) -> RewardSpec:
        """The :class:`~scenarios.reward_spec.RewardSpec` that selects the chart reward terms."""
        return self._rt.spec

    def chart_terms(self, role: str) -> tuple[ChartTerm, ...]:
        """The chart reward terms of ``role`` as computed (its spec's, or the defaults), in order."""
        return self._rt.chart_terms[role]

    def term_names(self, role: str) -> tuple[str, ...]:
        """Reward term names of a role: its chart terms (named by chart; a chart's second term
        ``chart#2``), then the safety terms."""
        return self._rt.term_names(role)

    def _build_observations(self) -> None:
        lay = self.observation_layout = observation_layout(self.scenario, self.roles, self.compiled, self._bundle.letters,
                                                           self.params, self.limits)
        self._followers, self._n_extra = lay.followers, lay.n_extra
        self._obs_names, self._obs_all, self._obs_lo, self._obs_hi, self._obs_slices = (
            lay.names, lay.columns, lay.low, lay.high, lay.slices)

    def observation_names(self, role: str) -> tuple[str, ...]:
        """Names of the observation entries of a role, in order."""
        return self._obs_names[role]

    def observation_bounds(self, role: str) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) float32 of a role's observation box."""
        sl = self._obs_slices[role]
        return self._obs_lo[sl].astype(np.float32), self._obs_hi[sl].astype(np.float32)

    def term_rows(self, role: str) -> slice:
        """The rows of ``role``'s reward terms in :attr:`term_values` (in :meth:`term_names` order)."""
        rows = [row for _, row in self._term_layout[role]]
        assert rows == list(range(rows[0], rows[0] + len(rows)))
        return slice(rows[0], rows[0] + len(rows))

    @property
    def atoms(self) -> tuple:
        """The atoms of all charts, in the column order of :attr:`margins` and :attr:`atom_values`."""
        return self._bundle.letters.atoms

    @property
    def atom_values(self) -> np.ndarray:
        """``(B, n_atoms)`` bool: every atom's value at the last sample (a live buffer; columns: :attr:`atoms`)."""
        return self._S.values

    @property
    def flags(self) -> np.ndarray:
        """``(3, B, N)`` bool at the last sample: collision, offroad, blocked (a live buffer)."""
        return self._S.F

    # -- world view for drivers -------------------------------------------------------------------

    @property
    def x(self) -> np.ndarray:
        return self.state.x

    @property
    def y(self) -> np.ndarray:
        return self.state.y

    @property
    def heading(self) -> np.ndarray:
        return self.state.heading

    @property
    def v(self) -> np.ndarray:
        return self.state.v

    @property
    def length(self) -> np.ndarray:
        return self.state.length

    @property
    def width(self) -> np.ndarray:
        return self.state.width

    # -- reset / step -----------------------------------------------------------------------------

    def reset(self, seed: int | Sequence[int] | None = None, mask: np.ndarray | None = None,
              at: Mapping[str, Any] | None = None) -> dict[str, np.ndarray]:
        """Respawn all worlds (or those in ``mask``); returns the observations of all worlds.

        ``seed``: an int seeds world ``b`` with ``seed + b`` (so world 0 of a batch equals a
        ``B = 1`` run with the same seed); a sequence gives one seed per reset world; None keeps
        each world's generator running. ``at``: values of the scenario's declared parameter space
        (:mod:`scenarios.space`) that replace the drawn ones in every reset world (the draws still
        happen). Each world's point is in :attr:`points` (``behaviour`` parameters also in
        :attr:`behaviour`, which the scripted IDM drivers read).
        """
        self._ahead = None  # (SingleWorld.drive_ahead's actions: of the state before the reset)
        B = self.batch_size
        self._pending = False
        if mask is None:
            sel, worlds, every = None, range(B), slice(None)
        else:
            sel = np.asarray(mask, dtype=bool).reshape(B)
            worlds = every = np.flatnonzero(sel)
        if seed is not None:
            if isinstance(seed, (int, np.integer)):
                seeds = [int(seed) + int(w) for w in worlds]
            else:
                seeds = [int(s) for s in seed]
                if len(seeds) != len(worlds):
                    raise ValueError(f"got {len(seeds)} seeds for {len(worlds)} worlds")
            for w, s in zip(worlds, seeds):
                self._rngs[w] = np.random.default_rng(s)
        from .space import spawn_point

        for w in worlds:
            self.points[w], init = spawn_point(self.scenario, self._rngs[w], self.params, at)
            self._buf[w, :4, :] = init.T
        self._set_behaviour()
        self.t[every] = 0.0
        self.steps[every] = 0
        if self._reset_drivers:
            mask_all = np.ones(B, dtype=bool) if sel is None else sel
            for r, d in self._reset_drivers:
                d.reset_batch(self, r, mask_all)
        self.monitors.reset(sel)
        self._sample(sel)
        self._rt.reset(self, sel)
        zero = np.zeros(B)
        self.terms = {r: dict.fromkeys(names, zero) for r, names in self._names_by_role}
        self.reward = dict.fromkeys(self.roles, zero)
        self._term_values = np.zeros((self._n_terms, B))
        self._reward_values = np.zeros((len(self.roles), B))
        self._lists = self._world_key = None
        self.terminated = np.zeros(B, dtype=bool)
        self.truncated = np.zeros(B, dtype=bool)
        return self.obs

    def _set_behaviour(self) -> None:
        """:attr:`behaviour` from the worlds' points (empty when no world sets one: drivers keep their own)."""
        names = [k for k in self._behaviour_names if any(k in pt for pt in self.points)]
        self.behaviour = {k: np.array([float(pt.get(k, np.nan)) for pt in self.points]) for k in names}

    def step(self, actions: np.ndarray | None = None) -> StepResult:
        """Advance every world by one decision (action_repeat sim steps). ``actions``: (B, len(external), 2) [m/s^2, rad]."""
        if self._lean is not None:  # a single world (set to None, the batched code runs)
            self._step_one(actions)
            return StepResult(self.obs, self.reward, self.terms, self.terminated, self.truncated)
        self._pending = False
        act = self._act
        if self._ext_idx.size:
            self._write_actions(actions)
        for r, i, d in self._driver_list:
            act[:, i] = d.act_batch(self, r)
        p = self.params
        for _ in range(p.action_repeat):
            step_inplace(self.state, self._accel, self._steer, p.dt, self.limits)
        self.steps += 1
        np.multiply(self.steps, self.dt, out=self.t)
        self._sample(None)
        self._rewards()
        F = self._S.F
        done = self.out_of_bounds.copy()
        for k in range(self._n_flags):
            done |= _reduce_last(np.logical_or, F[k], self._S.any_n)
        if p.end_when_decided:
            done |= self._decided()
        self.terminated = done
        trunc = self.steps >= self.max_steps
        trunc &= ~done
        self.truncated = trunc
        return StepResult(self.obs, self.reward, self.terms, done, trunc)

    def _sample(self, mask: np.ndarray | None) -> None:
        """Evaluate the current sample: safety flags, atoms, letters, monitors, observations.

        With ``mask`` (a masked reset) only the worlds in it are evaluated (the others' state has
        not changed since their last sample) and only their monitors step.
        """
        if mask is None or not self._sampled:
            view_values, letters, obs = self._compute(self._buf, self._S)
            self.view_values, self.letters = view_values, letters
            self._sampled = True
        else:
            idx = np.flatnonzero(mask)
            if not len(idx):
                return
            sub = _Scratch(len(idx), len(self.roles), self.margins.shape[1], self._obs_arr.shape[1], self._n_extra)
            view_values, letters, obs_sub = self._compute(self._buf[idx], sub)
            S = self._S
            S.F[:, idx] = sub.F
            S.oob[idx] = sub.oob
            S.M[idx] = sub.M
            S.values[idx] = sub.values
            self.view_values[idx] = view_values
            self.letters[idx] = letters
            obs = self._obs_arr.copy()  # the arrays returned before stay as they were
            obs[idx] = obs_sub
        self._obs_arr = obs
        self._obs = None  # self.obs: built on first read
        self.monitors.step(self.letters, mask)

    def _compute(self, buf: np.ndarray, S: _Scratch) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`scenarios.sample.compute` of the worlds in ``buf`` ``(b, 7, N)`` into ``S``."""
        if self._lean is not None and buf is self._buf:
            out = self._lean.compute(S)
            if out is not None:
                return out
        return _compute_sample(self, buf, S)

    def _rewards(self) -> None:
        T, R = self._rt.compute(self)
        self._term_values, self._reward_values = T, R
        self._lists = self._world_key = None
        self.terms = {r: {name: T[row] for name, row in names} for r, names in self._term_layout.items()}
        self.reward = {r: R[k] for k, r in enumerate(self.roles)}

    def _decided(self) -> np.ndarray:
        cols = sorted({c for r in self.external for c in self._decide_cols[r]})
        if not cols:
            return np.zeros(self.batch_size, dtype=bool)
        st = self.monitors.status[:, cols]
        return ((st == Status.VIOLATED) | (st == Status.HOLDS) | (st == Status.SATISFIED)).all(axis=1)

    # -- reporting --------------------------------------------------------------------------------

    def verdicts(self) -> dict[str, np.ndarray]:
        """Verdict per chart of each world's trace so far: "satisfied" | "violated" | "vacuous"."""
        out = {}
        for c, name in enumerate(self.chart_names):
            comp = self.compiled[name]
            acc = comp.accept_of(self.monitors.state[:, c])
            if comp.is_pc:
                v = np.where(acc[:, 1], "violated", np.where(acc[:, 0], "satisfied", "vacuous"))
            else:
                v = np.where(acc[:, 0], "satisfied", "violated")
            out[name] = v
        return out

    def world_state(self, b: int = 0) -> dict[str, dict[str, float]]:
        """``{role: {"x", "y", "heading", "v", "length", "width"}}`` of world ``b`` (floats)."""
        vals = self._buf[b].tolist()
        return {r: {f: vals[k][i] for k, f in enumerate(_FIELDS[:6])} for i, r in enumerate(self.roles)}
