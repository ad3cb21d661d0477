"""Staged rewards derived from charts.

Two modes, both vectorized over a batch:

``paper`` (seed paper Eq. 3), for a chart that is a sequence of k invariant nodes
``N_1 -> ... -> N_k``: memoryless, from the views at the current sample only::

    R = (i - 1) / (k - 1)   for the largest i whose view holds now,   R = -1 if none holds.

For the overtaking chart (k = 5) this is exactly Eq. 3: E 1, D 0.75, C 0.5, B 0.25, A 0, else -1.
Being memoryless it can pay for traces the monitor rejects (e.g. passing Other without ever
using the left lane reaches D and E directly).

``progress``, for any chart (choice, concurrency, negation and premise-consequence included):
a function of the online monitor's DFA state, i.e. of the whole trace so far::

    R = -1                      if the chart is violated for good (no continuation can satisfy it)
    R = 1 - d(s) / d(s_0)       otherwise, clipped to [0, 1],

where ``d(s)`` is the fewest further samples that lead the monitor from state ``s`` to its
target (the chart holds on [0, now]; for a premise-consequence chart: the premise holds and the
rule is not violated) and ``s_0`` the initial state. So R = 1 exactly when the target is reached,
and reward rises only through states the monitor accepts as progress.

Optional robustness shaping (``shaping > 0``) adds ``shaping / d(s_0) * tanh(rho / scale)``, where
``rho`` is the smallest current margin among the views that every progress-making next sample
needs; its size is below one progress stage, so shaping never outranks real progress.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..semantics.monitor import CompiledChart
from ..syntax.charts import Node, Seq


class RewardError(ValueError):
    pass


def paper_stage_values(compiled: CompiledChart) -> tuple[np.ndarray, np.ndarray]:
    """For a sequence of nodes: bit index and stage value (i-1)/(k-1) of each node, in order."""
    chart = compiled.chart
    if not (isinstance(chart, Seq) and all(isinstance(p, Node) for p in chart.parts) and len(chart.parts) >= 2):
        raise RewardError(
            f"{compiled.name}: the paper's reward (Eq. 3) is defined for a sequence of at least two nodes;"
            " use the progress reward for this chart"
        )
    k = len(chart.parts)
    bits = np.array([compiled.node_names.index(p.name) for p in chart.parts])
    return bits, np.arange(k) / (k - 1)


def paper_reward(compiled: CompiledChart, view_values: list[np.ndarray]) -> np.ndarray:
    """Eq. 3 from the current views (bit order, each an array of the batch shape)."""
    bits, stage = paper_stage_values(compiled)
    out = np.full(np.shape(view_values[0]), -1.0)
    for b, value in zip(bits, stage):  # later nodes overwrite earlier ones
        out = np.where(view_values[b], value, out)
    return out


@dataclass(frozen=True, eq=False)
class ProgressTable:
    """Per-DFA-state progress values and the views needed to progress."""

    value: np.ndarray  # (S,) in {-1} U [0, 1]  (indexable by states; on demand without a full table)
    needed: np.ndarray  # (S,) bit mask of views every progress-making letter has true
    stage: float  # 1 / d(s_0)


def progress_values(compiled: CompiledChart, states: np.ndarray) -> np.ndarray:
    """The progress reward (no shaping) for monitor states, on either path: on the lazy one the
    distances come from the memoised shortest-continuation search (:mod:`tsc_core.semantics.lazy`), so no
    table of all letters is built. Equals ``progress_table(compiled).value[states]`` on small charts."""
    d0 = float(compiled.distance_of(np.zeros(1, dtype=np.int64))[0])
    d0 = d0 if np.isfinite(d0) and d0 > 0 else 1.0
    d = compiled.distance_of(np.asarray(states))
    can = compiled.can_hold_of(np.asarray(states))
    value = np.where(can, np.clip(1.0 - d / d0, 0.0, 1.0), -1.0)
    return np.where(np.isfinite(d) | ~can, value, 0.0)


class OnDemand:
    """``values[states]`` computed per state when first asked for (charts without a full table)."""

    def __init__(self, fn, dtype) -> None:
        self.fn, self.dtype, self.memo = fn, dtype, {}

    def __getitem__(self, states) -> np.ndarray:
        states = np.asarray(states)
        flat = states.ravel().tolist()
        for s in set(flat) - self.memo.keys():
            self.memo[s] = self.fn(s)
        return np.array([self.memo[s] for s in flat], dtype=self.dtype).reshape(states.shape)

    def at(self, s: int):
        """``values[s]`` of one state as a Python scalar (the same value ``self[[s]][0]`` gives)."""
        v = self.memo.get(s)
        if v is None:
            v = self.memo[s] = self.fn(s)
        return self.dtype(v).item()


MAX_NEEDED_BITS = 12


def _lazy_needed(compiled: CompiledChart, s: int) -> int:
    """Bits every letter that brings state ``s`` closer to the target has true (lazy path)."""
    auto, info = compiled.auto, compiled.states
    front = [b for b in range(len(compiled.node_names)) if auto.front[s] >> b & 1]
    if len(front) > MAX_NEEDED_BITS:
        raise RewardError(
            f"{compiled.name}: robustness shaping needs the letters of {len(front)} nodes in progress at once"
            f" (at most {MAX_NEEDED_BITS}); use the progress reward without shaping"
        )
    d, out, any_ = info.distance(s), -1, False
    for m in range(1 << len(front)):
        letter = sum(1 << b for j, b in enumerate(front) if m >> j & 1)
        if info.distance(auto.step(s, letter)) < d:
            out &= letter
            any_ = True
    return out & ((1 << len(compiled.node_names)) - 1) if any_ else 0


def progress_table(compiled: CompiledChart) -> ProgressTable:
    """Per-state progress values: arrays over the full table for small charts, else values computed
    per state on demand from the lazy automaton's searches (same numbers, see :func:`progress_values`)."""
    if not compiled.uses_table:
        d0 = compiled.states.distance(0)
        d0 = d0 if np.isfinite(d0) and d0 > 0 else 1.0
        value = OnDemand(lambda s: float(progress_values(compiled, np.array([s]))[0]), np.float64)
        return ProgressTable(value, OnDemand(lambda s: _lazy_needed(compiled, s), np.int64), 1.0 / d0)
    d = compiled.distance
    d0 = d[0] if np.isfinite(d[0]) and d[0] > 0 else 1.0
    value = np.where(compiled.can_hold, np.clip(1.0 - d / d0, 0.0, 1.0), -1.0)
    value = np.where(np.isfinite(d) | ~compiled.can_hold, value, 0.0)
    table = compiled.dfa.table
    improving = d[table] < d[:, None]  # (S, L)
    letters = np.arange(table.shape[1], dtype=np.int64)
    full = (1 << compiled.dfa.n_bits) - 1
    needed = np.array(
        [np.bitwise_and.reduce(letters[row]) if row.any() else 0 for row in improving], dtype=np.int64
    ) & full
    return ProgressTable(value, needed, 1.0 / d0)


def progress_reward(
    compiled: CompiledChart,
    table: ProgressTable,
    state: np.ndarray,
    margins: list[np.ndarray] | None = None,
    shaping: float = 0.0,
    scale: float = 1.0,
) -> np.ndarray:
    """Progress reward for monitor states ``state``; with ``shaping``, margins are needed."""
    r = table.value[state]
    if shaping and margins is not None:
        need = table.needed[state]
        rho = np.full(np.shape(state), np.inf)
        for j, m in enumerate(margins):
            rho = np.where(need >> j & 1, np.minimum(rho, m), rho)
        bonus = np.where(np.isfinite(rho), np.tanh(rho / scale), 0.0)
        r = np.where(r >= 0, r + shaping * table.stage * bonus, r)
    return r
