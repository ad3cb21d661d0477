"""Exact monitors: online (batched), offline with witnesses, and robustness.

Semantics (the contract, ``docs/design.md`` sec. 2): a trace is samples ``0..n-1``; a basic chart's
verdict is whether it holds on ``[0, n)``; a premise-consequence chart (H, F, C) is *violated*
iff some switching point ``m`` has H on ``[0, m)``, F on ``[m, n)`` and C not on ``[m, n)``,
*vacuous* iff ``seq(H, F)`` does not hold on ``[0, n)``, and *satisfied* otherwise.

A compiled chart (:mod:`tsc_core.semantics.compiled`) is one DFA over letters (view valuations) whose state
tracks, for a basic chart, the chart's language, and for a premise-consequence chart the three
languages

- ``premise`` = H·F (the premise holds on ``[0, now]``),
- ``violated`` = H·(F ∩ ¬C) (the rule is violated on ``[0, now]``),
- ``history`` = H·Σ* (the history has held on some prefix: the premise is active).

The DFA is explored lazily (:mod:`tsc_core.semantics.lazy`): offline checks build transitions only for the
letters a trace shows; small charts also get the full table, which the online monitor steps with
one lookup per sample (larger ones: a vectorised lookup of the cells seen so far). After each
sample it knows whether the chart holds on ``[0, now]``, whether some continuation can still make
it hold (pending) or none can (violated for good); the latter is over *all* letters, i.e. it does
not assume which view valuations are physically possible (a memoised search, not a table sweep).

Robustness: a node's robustness on ``[b, e)`` is the minimum over its samples of the view's
margin (``-inf`` if its duration bound fails), ``seq`` takes the max over switching points of the
min of its parts, ``choice`` max, ``concurrent`` min, ``not`` minus; a premise-consequence chart
has ``-max_m min(rob(H,[0,m)), rob(F,[m,n)), -rob(C,[m,n)))``. It is computed exactly, without
enumerating switching points: ``rob >= r`` iff the chart holds on the trace whose positively
occurring nodes are true where their margin is ``>= r`` and whose negatively occurring nodes are
true where their margin is ``> -r``; a bisection over the finitely many candidate values (the
margins and their negations) finds the largest such ``r``. :func:`robustness` is that bisection, kept
as the reference and the fallback; the offline checks compute the same value in one pass over the
trace (:mod:`tsc_core.robust`, whose module doc states exactly what the value is and what equality
with the bisection means), and ``OnlineMonitor(..., robustness=True)`` keeps it running.

The satisfying segmentation an offline check reports is found by :mod:`tsc_core.semantics.witness`.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..robust import robustness_value
from ..robust_online import OnlineRobustness
from ..status import Status
from ..syntax.charts import PremiseConsequence
from ..syntax.views import Evaluator
from .compiled import CompiledChart, compile_chart, pack_letters
from .witness import Segment, Witness

_VIOLATED = int(Status.VIOLATED)  # a plain int: an enum member's attribute lookup costs per sample

__all__ = [
    "CheckResult",
    "CompiledChart",
    "OnlineMonitor",
    "Status",
    "check_trace",
    "check_views",
    "compile_chart",
    "final_states",
    "pack_letters",
    "robustness",
    "verdict_of_state",
    "verdicts_batch",
]


# ---------------------------------------------------------------------------------------------
# Online monitoring


class OnlineMonitor:
    """Steps a batch of traces through a compiled chart, one sample at a time.

    The monitor's state is ``state`` (one ``int32`` per trace) plus bookkeeping arrays
    (``samples``, ``first_violation``, ``first_switch``): all plain arrays, copyable with
    :meth:`get_state` / :meth:`set_state`, resettable per trace with :meth:`reset`.
    """

    def __init__(self, compiled: CompiledChart, batch_size: int = 1, robustness: bool = False) -> None:
        self.compiled = compiled
        self.batch_size = batch_size
        # running robustness per trace (tsc_core.robust_online.OnlineRobustness: basic charts read forward,
        # premise-consequence charts of robust_online.online_pc_supported)
        self._robust = [OnlineRobustness(compiled) for _ in range(batch_size)] if robustness else None
        table = compiled.table
        self._table = None if table is None else table.table  # small chart: the full table
        self._lazy = compiled.lazy_table if table is None else None  # else: seen cells, built on demand
        self._history = table.accept[:, 2] if compiled.is_pc and table is not None else None
        self.state = np.zeros(batch_size, dtype=np.int32)
        self.samples = np.zeros(batch_size, dtype=np.int64)
        self.first_violation = np.full(batch_size, -1, dtype=np.int64)
        self.first_switch = np.full(batch_size, -1, dtype=np.int64)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Reset all traces, or those where ``mask`` is true."""
        sel = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        self.state[sel] = 0
        self.samples[sel] = 0
        self.first_violation[sel] = -1
        self.first_switch[sel] = -1
        if self._robust is not None:
            for b in np.flatnonzero(np.broadcast_to(True if mask is None else mask, (self.batch_size,))):
                self._robust[b].reset()

    def get_state(self) -> dict[str, np.ndarray]:
        out = {k: getattr(self, k).copy() for k in ("state", "samples", "first_violation", "first_switch")}
        if self._robust is not None:
            out["robust"] = copy.deepcopy(self._robust)
        return out

    def set_state(self, saved: Mapping[str, np.ndarray]) -> None:
        for k, v in saved.items():
            if k == "robust":
                self._robust = copy.deepcopy(v)
            else:
                getattr(self, k)[...] = v

    def step_letters(self, letters: np.ndarray) -> np.ndarray:
        """Advance every trace by one sample given its letter; returns the new Status codes."""
        c = self.compiled
        if self._table is not None:
            self.state = self._table[self.state, letters]
            status = c.status[self.state]
        else:
            if np.shape(letters) != self.state.shape:
                letters = np.broadcast_to(letters, self.state.shape)
            self.state = self._lazy.step(self.state, letters)
            status = c.states.status_array(self.state)
        idx = self.samples
        newly = (status == _VIOLATED) & (self.first_violation < 0)
        self.first_violation[newly] = idx[newly]
        if c.is_pc:
            history = self._history[self.state] if self._history is not None else c.states.history_array(self.state)
            seen = history & (self.first_switch < 0)
            self.first_switch[seen] = idx[seen] + 1
        self.samples = idx + 1
        return status

    def step(self, signals: Mapping[str, np.ndarray]) -> np.ndarray:
        """Advance by one sample given the signals (arrays of shape ``(batch,)``); with
        ``robustness=True`` the running robustness too (from the same evaluation of the views)."""
        if self._robust is None:
            return self.step_letters(self.compiled.letters(signals))
        values, margins = self.compiled.view_values(signals)
        rows = np.stack([np.broadcast_to(np.asarray(m, dtype=float), (self.batch_size,)) for m in margins], axis=1) \
            if margins else np.zeros((self.batch_size, 0))
        for b, r in enumerate(self._robust):
            r.step(rows[b].tolist())
        letters = pack_letters(values) if values else np.zeros((), dtype=np.uint8)
        return self.step_letters(np.broadcast_to(letters, (self.batch_size,)))

    @property
    def robustness(self) -> np.ndarray:
        """(batch,) running robustness of [0, now] (``-inf`` before the first sample); needs
        ``OnlineMonitor(..., robustness=True)``. Equal to the offline value of each prefix."""
        if self._robust is None:
            raise ValueError("this OnlineMonitor does not track robustness: create it with robustness=True")
        return np.array([r.value for r in self._robust])

    @property
    def holds(self) -> np.ndarray:
        """Holds on [0, now] (premise-consequence: not violated on [0, now])."""
        return self.compiled.holds_of(self.state)

    @property
    def can_hold(self) -> np.ndarray:
        return self.compiled.can_hold_of(self.state)

    @property
    def violated(self) -> np.ndarray:
        """Violated for good: no continuation can satisfy the chart."""
        return ~self.compiled.can_hold_of(self.state)

    @property
    def status(self) -> np.ndarray:
        return self.compiled.status_of(self.state)

    @property
    def distance(self) -> np.ndarray:
        """Fewest further samples to the progress target (see :mod:`tsc_core.evaluation.rewards`)."""
        return self.compiled.distance_of(self.state)


# ---------------------------------------------------------------------------------------------
# Offline checks


def run_states(table: list[list[int]], letters: list[int], start: int = 0) -> list[int]:
    """States after each letter, stepping a Python-list table (fast for one trace)."""
    s, out = start, []
    for a in letters:
        s = table[s][a]
        out.append(s)
    return out


def verdicts_batch(compiled: CompiledChart, letters: np.ndarray) -> np.ndarray:
    """Final DFA state per trace for letters of shape (B, n): one table lookup per sample.

    Steps all traces at once along time on the flattened table, in place (a chart without a full
    table: on the lazy automaton, in its numbering).
    """
    if not compiled.uses_table:
        letters = np.asarray(letters, dtype=np.int64)
        if letters.shape[0] <= 4:
            return np.array([compiled.auto.run(row.tolist()) for row in letters], dtype=np.int32)
        lazy, state = compiled.lazy_table, np.zeros(letters.shape[0], dtype=np.int32)
        for i in range(letters.shape[1]):
            state = lazy.step(state, letters[:, i])
        return state
    n_letters = compiled.dfa.table.shape[1]
    if letters.shape[0] <= 4:  # a few traces: scalar stepping on Python lists is faster
        table = compiled.table_list
        return np.array([run_states(table, row.tolist())[-1] for row in letters], dtype=np.int32)
    flat = compiled.row_offsets  # table[s, a] * n_letters, flattened: state kept as its row offset
    by_time = np.ascontiguousarray(letters.T, dtype=np.int64)
    offset = np.zeros(letters.shape[0], dtype=np.int64)
    index = np.empty(letters.shape[0], dtype=np.int64)
    for i in range(by_time.shape[0]):
        np.add(offset, by_time[i], out=index)
        np.take(flat, index, out=offset)
    return (offset // n_letters).astype(np.int32)


def final_states(compiled: CompiledChart, signals: Mapping[str, np.ndarray], chunk: int = 256) -> np.ndarray:
    """Final DFA state per trace for signals of shape (B, n), evaluated in time chunks.

    Views, letters and DFA steps run on ``chunk`` samples at a time, so the working set stays
    in cache; the result equals ``verdicts_batch(compiled, compiled.letters(signals))``.
    """
    arrays = {k: np.asarray(v) for k, v in signals.items()}
    shape = np.broadcast_shapes(*(a.shape for a in arrays.values()))
    if len(shape) != 2:
        raise ValueError(f"signals must have shape (batch, samples), got {shape}")
    batch, n = shape
    arrays = {k: np.broadcast_to(a, shape) for k, a in arrays.items()}
    if not compiled.uses_table:
        lazy, state = compiled.lazy_table, np.zeros(batch, dtype=np.int32)
        for start in range(0, n, chunk):
            part = {k: a[:, start : start + chunk] for k, a in arrays.items()}
            packed = np.broadcast_to(compiled.letters(part), (batch, min(chunk, n - start)))
            for i in range(packed.shape[1]):
                state = lazy.step(state, packed[:, i])
        return state
    use_atoms = compiled.atom_offsets is not None
    n_letters = (1 << len(compiled.atoms)) if use_atoms else compiled.dfa.table.shape[1]
    flat = compiled.atom_offsets if use_atoms else compiled.row_offsets
    offset = np.zeros(batch, dtype=np.int64)
    index = np.empty(batch, dtype=np.int64)
    for start in range(0, n, chunk):
        part = {k: a[:, start : start + chunk] for k, a in arrays.items()}
        width = min(chunk, n - start)
        if use_atoms:
            ev = Evaluator(compiled.board, part)
            packed = pack_letters([ev.atom_value(a) for a in compiled.atoms])
        else:
            packed = compiled.letters(part)
        packed = np.broadcast_to(packed, (batch, width))
        for i in range(packed.shape[1]):  # strided columns stay in cache within a chunk
            np.add(offset, packed[:, i], out=index)
            np.take(flat, index, out=offset)
    return (offset // n_letters).astype(np.int32)


def verdict_of_state(compiled: CompiledChart, state: int) -> str:
    """The verdict of a trace that ended in ``state`` (numbered as ``compiled.uses_table`` says)."""
    return _verdict(compiled.is_pc, compiled.accept_of(state))


def _verdict(is_pc: bool, acc) -> str:
    if is_pc:
        if acc[1]:
            return "violated"
        return "satisfied" if acc[0] else "vacuous"
    return "satisfied" if acc[0] else "violated"


def robustness(compiled: CompiledChart, margins: list[np.ndarray]) -> float | np.ndarray:
    """Exact robustness of the whole trace(s) ``[0, n)`` from per-view margins (bit order), by
    bisection over thresholds: the reference for :func:`tsc_core.robust.robustness_value`.

    ``margins[j]`` has shape ``(n,)`` or ``(B, n)``; returns a float or an array of shape (B,).
    """
    _, bits = compiled.robustness_term()
    auto = compiled.rob_auto
    marg = np.stack([np.asarray(m, dtype=float) for m in margins], axis=-2)  # (..., k, n)
    single = marg.ndim == 2
    if single:
        marg = marg[None]
    B, _, n = marg.shape
    if bits:
        rho = np.stack([marg[:, v, :] * (1 if pol > 0 else -1) for v, pol in bits], axis=1)  # (B, kb, n)
        cand = np.concatenate([rho.reshape(B, -1), np.full((B, 2), -np.inf), np.full((B, 2), np.inf)], axis=1)
    else:
        cand = np.tile(np.array([-np.inf, np.inf]), (B, 1))
    cand = np.sort(cand, axis=1)
    pols = np.array([pol for _, pol in bits])[None, :, None] if bits else None
    raw = np.stack([marg[:, v, :] for v, _ in bits], axis=1) if bits else None

    def holds_at(r: np.ndarray) -> np.ndarray:
        if not bits:
            letters = np.zeros((B, n), dtype=np.int64)
        else:
            rr = r[:, None, None]
            truth = np.where(pols > 0, raw >= rr, raw > -rr)
            letters = (truth.astype(np.int64) << np.arange(len(bits))[None, :, None]).sum(axis=1)
        if B <= 4 or len(bits) > 32:  # a few traces: scalar stepping on the lazy automaton's rows
            return np.array([auto.accept[auto.run(row)][0] for row in letters.tolist()], dtype=bool)
        lazy, state = compiled.rob_table, np.zeros(B, dtype=np.int32)
        for i in range(n):
            state = lazy.step(state, letters[:, i])
        return np.array(auto.accept, dtype=bool)[state, 0]

    lo = np.zeros(B, dtype=np.int64)  # invariant: answer index in [lo, hi]; -1 means none
    hi = np.full(B, cand.shape[1] - 1, dtype=np.int64)
    best = np.full(B, -np.inf)
    rows = np.arange(B)
    while True:
        active = lo <= hi
        if not active.any():
            break
        mid = (lo + hi) // 2
        ok = holds_at(cand[rows, np.minimum(mid, cand.shape[1] - 1)])
        best = np.where(active & ok, cand[rows, np.minimum(mid, cand.shape[1] - 1)], best)
        lo = np.where(active & ok, mid + 1, lo)
        hi = np.where(active & ~ok, mid - 1, hi)
    return float(best[0]) if single else best


@dataclass
class CheckResult:
    """The offline verdict of one chart on one trace."""

    chart: str
    verdict: str  # satisfied | violated | vacuous
    robustness: float
    segments: list[dict]  # one satisfying segmentation (premise-consequence: of H, F and C)
    switching_points: list[float]  # premise-consequence: times m with H on [0,m) and F on [m,n)
    first_violation: float | None  # time at which the chart became violated for good
    cause: str | None
    timeline: dict[str, list[tuple[float, float]]]  # node -> intervals where its view held
    status: np.ndarray = field(repr=False)  # per-sample Status codes

    def as_dict(self) -> dict:
        return {
            "chart": self.chart,
            "verdict": self.verdict,
            "robustness": _json_float(self.robustness),
            "segments": self.segments,
            "switching_points": self.switching_points,
            "first_violation": self.first_violation,
            "cause": self.cause,
            "timeline": {k: [list(iv) for iv in v] for k, v in self.timeline.items()},
        }


def _json_float(x: float) -> float | str:
    if np.isinf(x):
        return "inf" if x > 0 else "-inf"
    return float(x)


def end_times(times: np.ndarray, dt: float | None) -> np.ndarray:
    """Sample times extended by the end of the last sample's step (t_n = t_{n-1} + dt)."""
    times = np.asarray(times, dtype=float)
    if dt is None:
        dt = float(np.median(np.diff(times))) if len(times) > 1 else 0.0
    return np.append(times, times[-1] + dt)


def check_trace(
    compiled: CompiledChart, signals: Mapping[str, np.ndarray], times: np.ndarray, dt: float | None = None
) -> CheckResult:
    """Check one recorded trace (signals of shape (n,)) against a compiled chart."""
    values, margins = compiled.view_values(signals)
    return check_views(compiled, values, margins, times, dt)


def check_views(
    compiled: CompiledChart,
    values: list[np.ndarray],
    margins: list[np.ndarray],
    times: np.ndarray,
    dt: float | None = None,
    letters: np.ndarray | None = None,
) -> CheckResult:
    """:func:`check_trace` from the views' values and margins per sample (bit order, each of shape
    (n,) or a scalar), e.g. those an online run already computed (:mod:`tsc_core.evaluation.recorded`);
    ``letters`` (n,): the packed view values when already known (they must agree with ``values``)."""
    n = len(times)
    values = [np.broadcast_to(np.asarray(v, dtype=bool), (n,)) for v in values]
    margins = [np.broadcast_to(np.asarray(m, dtype=float), (n,)) for m in margins]
    if letters is not None:
        letters = np.asarray(letters).reshape(n).tolist()
    else:
        letters = pack_letters(values).tolist() if values else [0] * n
    auto, info = compiled.auto, compiled.states  # the lazy automaton, whatever the chart's size
    states = auto.run_states(letters)
    tt = end_times(times, dt if dt is not None else compiled.dt)
    status = info.status_run(states)
    final = states[-1]
    verdict = _verdict(compiled.is_pc, auto.accept[final])
    rob = robustness_value(compiled, margins, robustness) if margins else (np.inf if info.holds(final) else -np.inf)

    first_violation, cause = None, None
    bad = np.flatnonzero(status == Status.VIOLATED)
    if len(bad):
        i = int(bad[0])
        first_violation = float(tt[i])
        prev = states[i - 1] if i > 0 else 0
        front = auto.front[prev]
        parts = []
        for j, name in enumerate(compiled.node_names):
            if front >> j & 1:
                parts.append(f"{name} ({'holds' if values[j][i] else 'fails'}: {compiled.views[j].text})")
        expected = "; ".join(parts) if parts else "no node in progress"
        cause = f"at t={tt[i]:.3f} s no continuation can satisfy {compiled.name}; in progress: {expected}"
    elif verdict == "violated":  # never violated for good: the trace ended while still pending
        front = auto.front[final]
        names = [n for j, n in enumerate(compiled.node_names) if front >> j & 1]
        cause = (
            f"the trace ends at t={tt[n]:.3f} s before {compiled.name} is complete (still pending);"
            f" in progress: {', '.join(names) if names else 'none'}"
        )

    w = Witness(compiled, letters)
    segments: list[Segment] = []
    switching: list[float] = []
    chart = compiled.chart
    if isinstance(chart, PremiseConsequence):
        hist_end = w.holds_from(chart.history, 0, n)  # [m-1] -> H on [0, m)
        fut = w.holds_to(chart.future, n)  # [m] -> F on [m, n)
        ms = [m for m in range(1, n) if hist_end[m - 1] and fut[m]]
        switching = [float(tt[m]) for m in ms]
        if ms:
            cons = w.holds_to(chart.consequence, n)
            bad_ms = [m for m in ms if not cons[m]]
            m = bad_ms[0] if bad_ms else ms[0]
            segments = w.find(chart.history, 0, m) + w.find(chart.future, m, n)
            if not bad_ms:
                segments += w.find(chart.consequence, m, n)
    elif verdict == "satisfied":
        segments = w.find(chart, 0, n)

    timeline: dict[str, list[tuple[float, float]]] = {}
    for j, name in enumerate(compiled.node_names):
        v = values[j]
        edges = np.flatnonzero(np.diff(np.concatenate([[False], v, [False]]).astype(np.int8)))
        timeline[name] = [(float(tt[a]), float(tt[b])) for a, b in zip(edges[::2], edges[1::2])]

    return CheckResult(
        compiled.name,
        verdict,
        float(rob),
        [s.as_dict(tt) for s in segments],
        switching,
        first_violation,
        cause,
        timeline,
        status,
    )
