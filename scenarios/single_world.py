"""The single-world step of the scenario core and its outputs (:class:`SingleWorld`, a base of
:class:`scenarios.base.ScenarioCore`).

Owns what a ``B = 1`` core (the PettingZoo env) does around the lean sample
(:mod:`scenarios.lean`): :meth:`SingleWorld.step_world` writes the actions, runs the scripted
drivers' single-world path (``act_one``, :mod:`scenarios.drivers`), the dynamics, the sample, the
monitors, the reward terms on Python floats (:meth:`scenarios.reward_terms.RewardTerms.compute_one`),
time and termination, and returns world 0's (terminated, truncated) as bools. The monitors' step,
the terms and the end by the safety flags are a function of the sample's discrete outcome (monitor
states, letters, flags, whether the step pays): they are memoised per outcome
(:meth:`SingleWorld._sample_one`; :meth:`SingleWorld.world_key` names it, and the PettingZoo env
keeps its info dicts per key). The step's output arrays and
dicts (``obs``, ``reward``, ``terms``, ``term_values``, ``reward_values``, ``terminated``,
``truncated``; the properties here) are built on first read, fresh each step, so results a caller
keeps never alias later steps; :meth:`ScenarioCore.step <scenarios.base.ScenarioCore.step>` at
``B = 1`` is ``step_world`` plus reading them. Every result equals the batched path's bit for bit:
the same floating-point operations in the same order (``tests/test_single_world.py``,
``tests/test_lean_step.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .sim import step_inplace

__all__ = ["SingleWorld"]


class SingleWorld:
    """The single-world step and the lazily built outputs of :class:`~scenarios.base.ScenarioCore`
    (a base class: it uses the core's buffers, drivers, reward terms and lean path)."""

    #: Most keys the single-world step's memo keeps (then it starts afresh); see :meth:`_sample_one`.
    MEMO_MAX = 4096
    #: :meth:`drive_ahead`'s actions for the next step (the world's state list and the leading drivers'
    #: actions), or None; a reset forgets them
    _ahead: tuple | None = None

    def drive_ahead(self) -> None:
        """Ask the traffic's single-world drivers now for the next :meth:`step_world`'s actions (they
        read the state only, not the external roles' actions), so that a caller can do it while it
        waits for an external controller's answer. The drivers are asked in order until the first
        that has no single-world answer (it and the rest are asked at the step, as without this);
        the step uses these answers only while the state is the same. Bit for bit the step's own."""
        if self._lean is None or not self._driver_one or self.batch_size != 1:
            return
        state = self._state_view.tolist()
        outs = []
        for r, _, _, one in self._driver_one:
            out = None if one is None else one(self, r, state)
            if out is None:
                break
            outs.append(out)
        self._ahead = (state, outs)

    @property
    def term_values(self) -> np.ndarray:
        """``(n_terms, B)`` the last step's reward terms of every role (rows: :meth:`term_rows`)."""
        if self._pending:
            self._outputs()
        return self._term_values

    @property
    def reward_values(self) -> np.ndarray:
        """``(len(roles), B)`` the last step's reward of every role (row: ``role_index[role]``)."""
        if self._pending:
            self._outputs()
        return self._reward_values

    # The last step's outputs. A single-world step (step_world) leaves them as Python values and
    # builds these arrays and dicts on first read (fresh ones each step: results kept stay valid).

    @property
    def obs(self) -> dict[str, np.ndarray]:
        """role -> ``(B, d)`` float32 observations of the last sample (views of its fresh array)."""
        o = self._obs
        if o is None:
            obs = self._obs_arr
            o = self._obs = {r: obs[:, sl] for r, sl in self._obs_slices.items()}
        return o

    @obs.setter
    def obs(self, value: dict[str, np.ndarray]) -> None:
        self._obs = value

    def observation(self, role: str, b: int = 0) -> np.ndarray:
        """World ``b``'s last observation of ``role``, ``(d,)`` float32 (a view of that sample's fresh
        array, which later samples do not change)."""
        return self._obs_arr[b, self._obs_slices[role]]

    def action_buffer(self) -> np.ndarray | None:
        """A ``(1, len(external), 2)`` view of the core's own action buffer, or None (a batch, or
        external roles that are not the leading roles): actions written into it and passed to
        :meth:`step_world` as this same array are used in place, without a copy."""
        if self.batch_size != 1 or self._ext_slice is None:
            return None
        return self._ext_view

    def observations(self, roles, b: int = 0) -> dict[str, np.ndarray]:
        """``{role: observation(role, b)}`` for ``roles``, in that order."""
        row, sl = self._obs_arr[b], self._obs_slices
        return {r: row[sl[r]] for r in roles}

    @property
    def terms(self) -> dict[str, dict[str, np.ndarray]]:
        """role -> term name -> ``(B,)`` the last step's reward terms."""
        if self._pending:
            self._outputs()
        return self._terms

    @terms.setter
    def terms(self, value: dict[str, dict[str, np.ndarray]]) -> None:
        self._terms = value

    @property
    def reward(self) -> dict[str, np.ndarray]:
        """role -> ``(B,)`` the last step's reward."""
        if self._pending:
            self._outputs()
        return self._reward

    @reward.setter
    def reward(self, value: dict[str, np.ndarray]) -> None:
        self._reward = value

    @property
    def terminated(self) -> np.ndarray:
        """``(B,)`` bool: the last step ended the episode (every role)."""
        if self._pending:
            self._outputs()
        return self._terminated

    @terminated.setter
    def terminated(self, value: np.ndarray) -> None:
        self._terminated = value

    @property
    def truncated(self) -> np.ndarray:
        """``(B,)`` bool: the last step reached ``max_steps`` without ending the episode."""
        if self._pending:
            self._outputs()
        return self._truncated

    @truncated.setter
    def truncated(self, value: np.ndarray) -> None:
        self._truncated = value

    def _write_actions(self, actions: object) -> None:
        """Check the external roles' actions' shape and write them into the core's action rows."""
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != self._act_shape:
            raise ValueError(f"actions must have shape {self._act_shape}, got {a.shape}")
        if self._ext_slice is not None:
            self._act[:, self._ext_slice] = a
        else:
            self._act[:, self._ext_idx] = a

    def step_world(self, actions: np.ndarray | None = None, sampled: Callable | None = None) -> tuple[bool, bool]:
        """:meth:`step` of a single-world core (``B = 1``), returning world 0's (terminated,
        truncated) as bools; the outputs (:attr:`obs`, :attr:`reward`, :attr:`terms`,
        :attr:`term_values` ...) are read from the core (built on first read, equal to
        :meth:`step`'s). The PettingZoo env advances its world this way.

        ``sampled(terminated, truncated)``: called once the step's sample, observations, monitors
        and end are in, before its reward terms are computed (the bench writes an ``exec:``
        program's next ``step`` there, so the terms are computed while the program thinks). It may
        read the core's state, time and observations, and must change nothing in the core; the
        outputs that need the terms (:attr:`reward`, :attr:`terms`, ...) are not readable yet."""
        if self.batch_size != 1:
            raise ValueError(f"step_world steps a single world, got batch_size={self.batch_size}")
        if self._lean is None:
            res = self.step(actions)  # the batched path
            ends = bool(res.terminated[0]), bool(res.truncated[0])
            if sampled is not None:
                sampled(*ends)
            return ends
        return self._step_one(actions, sampled)

    def _step_one(self, actions: np.ndarray | None, sampled: Callable | None = None) -> tuple[bool, bool]:
        """:meth:`step` of a single world (the lean path), its glue on Python floats: the drivers'
        ``act_one``, the sample (:meth:`_sample_one`), time, termination; the output arrays are left
        to :meth:`_outputs`. Same results bit for bit (``tests/test_single_world.py``). Until the
        step's values are all in, the previous step's outputs stay readable (pending or built), as
        after an exception in the step."""
        act = self._act
        if self._ext_idx.size and actions is not self._ext_view:  # (written in place: no copy)
            self._write_actions(actions)
        if self._driver_one:
            state = self._state_view.tolist()  # x, y, heading, v of world 0
            ahead, self._ahead = self._ahead, None
            outs = ahead[1] if ahead is not None and ahead[0] == state else ()
            for n, (r, i, d, one) in enumerate(self._driver_one):
                if n < len(outs):  # asked by drive_ahead on this state
                    act[0, i] = outs[n]
                    continue
                out = None if one is None else one(self, r, state)
                if out is None:
                    self.fallbacks["driver"] += 1
                    act[:, i] = d.act_batch(self, r)
                else:
                    act[0, i] = out
        p = self.params
        lean = self._lean
        try:
            done = lean.simulate()  # (after all repeats it keeps the new row for the sample)
            for _ in range(p.action_repeat - done):
                step_inplace(self.state, self._accel, self._steer, p.dt, self.limits)
            k = self.steps.item() + 1
            self.steps[0] = k
            self.t[0] = k * self.dt  # as np.multiply(steps, dt): the int converted, then one product
            lists, end, key = self._sample_one(k, sampled)
        finally:
            lean.next_row = None  # only this sample may take it
        self._lists, self._ends, self._world_key = lists, (end, not end and k >= self.max_steps), key
        self._pending = True
        return self._ends

    def _sample_one(self, k: int, sampled: Callable | None = None) -> tuple[tuple, bool, tuple | None]:
        """The sample after single-world step ``k``: :meth:`_compute` (the lean sample), then the
        monitors, the reward terms and the end of the episode by the flags (and ``end_when_decided``).

        Those three are a function of the sample's discrete outcome, the *key*: the monitor bank and
        its states before the step, the letters, the safety flags, out of bounds and whether step
        ``k`` pays the chart terms. They are memoised per key (``_memo``, at most :attr:`MEMO_MAX`
        entries, then emptied): a known key replays the monitor transition
        (:meth:`MonitorBank.advance_one <tsc_core.semantics.bank.MonitorBank.advance_one>`) and returns the
        memoised terms and rewards (tuples: shared by the steps of that key); an unknown one runs :meth:`MonitorBank.step <tsc_core.semantics.bank.MonitorBank.step>` and
        :meth:`RewardTerms.compute_one <scenarios.reward_terms.RewardTerms.compute_one>` and keeps
        their results. Not memoised: the terms where the spec has general terms (margins and levels
        enter them: computed every step), anything while a chart is stepped on its lazy automaton.
        ``sampled``: :meth:`step_world`'s, called with (end, truncated) before the terms are computed.
        Returns (term values and rewards, end by the flags, the key where it determines the terms)."""
        S = self._S
        view_values, letters, obs = self._compute(self._buf, S)
        self.view_values, self.letters = view_values, letters
        self._sampled = True
        self._obs_arr = obs
        self._obs = None  # self.obs: built on first read
        m = self.monitors
        key = (m, m.state.tobytes(), letters.tobytes(), self._F0.tobytes(), S.oob.item(), k % self._rt._period == 0)
        memo = self._memo
        hit = None if m._lazy else memo.get(key)
        if hit is not None:
            row, violated, lists, end = hit
            m.advance_one(row, violated)
            if sampled is not None:
                sampled(end, not end and k >= self.max_steps)
            if lists is not None:
                return lists, end, key
            return self._rt.compute_one(self, S.F[:, 0].tolist()), end, None
        m.step(letters)
        flags = S.F[:, 0].tolist()
        end = key[4]
        for f in flags[: self._n_flags]:
            end = end or True in f
        if self.params.end_when_decided and not end:
            end = bool(self._decided()[0])
        if sampled is not None:
            sampled(end, not end and k >= self.max_steps)
        T, R = self._rt.compute_one(self, flags)  # (after the end: it reads neither the terms nor the rewards)
        if m._lazy:  # (also where this step took a chart beyond its table)
            return (T, R), end, None
        lists = None if self._rt._general else (tuple(T), tuple(R))
        new = m.state.tobytes()
        if len(memo) >= self.MEMO_MAX:
            memo.clear()
        memo[key] = (None if new == key[1] else m.state.copy(), m.violated_one(), lists, end)
        return (T, R) if lists is None else lists, end, None if lists is None else key

    def world_key(self) -> tuple | None:
        """A hashable key of the last single-world step's outcome that determines its monitor
        states, safety flags, out of bounds, reward terms and rewards (equal keys: equal values),
        or None (after a reset, a batched step, general reward terms, lazily stepped charts). The
        PettingZoo env keys its info dicts by it."""
        return self._world_key

    def _outputs(self) -> None:
        """The arrays and dicts of the last single-world step (from its Python values)."""
        T, R = self._lists
        self._term_values = tv = np.array(T)[:, None]
        self._reward_values = rv = np.array(R)[:, None]
        self._terms = {r: {name: tv[row] for name, row in names} for r, names in self._term_layout.items()}
        self._reward = {r: rv[j] for j, r in enumerate(self.roles)}
        self._terminated = np.array([self._ends[0]])
        self._truncated = np.array([self._ends[1]])
        self._pending = False

    def world_values(self, copy: bool = True) -> tuple[Sequence[float], Sequence[float]]:
        """World 0's last reward terms and rewards as lists of floats (rows of :attr:`term_values`
        and :attr:`reward_values`); fresh lists the caller may keep, or with ``copy=False``
        possibly the core's own sequences (lists or the memo's tuples), to read before the next
        step and not to modify."""
        if self._lists is not None:
            return (list(self._lists[0]), list(self._lists[1])) if copy else self._lists
        return self._term_values[:, 0].tolist(), self._reward_values[:, 0].tolist()
