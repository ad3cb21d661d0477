"""Exact monitors: online (batched), offline with witnesses, and robustness.

Semantics (the contract, ``DESIGN.md`` sec. 2): a trace is samples ``0..n-1``; a basic chart's
verdict is whether it holds on ``[0, n)``; a premise-consequence chart (H, F, C) is *violated*
iff some switching point ``m`` has H on ``[0, m)``, F on ``[m, n)`` and C not on ``[m, n)``,
*vacuous* iff ``seq(H, F)`` does not hold on ``[0, n)``, and *satisfied* otherwise.

A compiled chart is one DFA over letters (view valuations) whose state tracks, for a basic chart,
the chart's language, and for a premise-consequence chart the three languages

- ``premise`` = H·F (the premise holds on ``[0, now]``),
- ``violated`` = H·(F ∩ ¬C) (the rule is violated on ``[0, now]``),
- ``history`` = H·Σ* (the history has held on some prefix: the premise is active).

The online monitor keeps one ``int32`` state per trace and steps a whole batch with one table
lookup. After each sample it knows whether the chart holds on ``[0, now]``, whether some
continuation can still make it hold (pending) or none can (violated for good); the latter is
co-reachability in the DFA over *all* letters, i.e. it does not assume which view valuations
are physically possible.

Robustness: a node's robustness on ``[b, e)`` is the minimum over its samples of the view's
margin (``-inf`` if its duration bound fails), ``seq`` takes the max over switching points of the
min of its parts, ``choice`` max, ``concurrent`` min, ``not`` minus; a premise-consequence chart
has ``-max_m min(rob(H,[0,m)), rob(F,[m,n)), -rob(C,[m,n)))``. It is computed exactly, without
enumerating switching points: ``rob >= r`` iff the chart holds on the trace whose positively
occurring nodes are true where their margin is ``>= r`` and whose negatively occurring nodes are
true where their margin is ``> -r``; a bisection over the finitely many candidate values (the
margins and their negations) finds the largest such ``r``.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from . import automata as A
from .charts import (
    BasicChart,
    Chart,
    Choice,
    Concurrent,
    Node,
    Not,
    PremiseConsequence,
    Seq,
    TrueChart,
    duration_samples,
    label,
    node_views,
)
from .views import Evaluator, View, parse_view
from .world import BulletinBoard


class Status(enum.IntEnum):
    """Per-trace monitor status after a sample."""

    VIOLATED = 0  #: no continuation can satisfy the chart any more (violated for good)
    PENDING = 1  #: basic chart: does not hold on [0, now], some continuation can make it hold
    HOLDS = 2  #: basic chart: holds on [0, now]
    VACUOUS = 3  #: premise-consequence: the history has not been seen (no obligation yet)
    ACTIVE = 4  #: premise-consequence: history seen, the consequence is still open
    SATISFIED = 5  #: premise-consequence: premise holds on [0, now] and so does the consequence


def _to_term(c: BasicChart, bit_of: Callable[[str, int], int], pol: int, rev: bool, dt: float | None) -> A.Term:
    if isinstance(c, Node):
        lo, hi = duration_samples(c, dt)
        return A.leaf(bit_of(c.name, pol), lo, hi)
    if isinstance(c, TrueChart):
        return A.PLUS
    if isinstance(c, Not):
        return A.inter((A.compl(_to_term(c.part, bit_of, -pol, rev, dt)), A.PLUS))
    parts = [_to_term(p, bit_of, pol, rev, dt) for p in c.parts]
    if isinstance(c, Choice):
        return A.alt(parts)
    if isinstance(c, Concurrent):
        return A.inter(parts)
    if rev:
        parts = parts[::-1]
    out = parts[-1]
    for p in reversed(parts[:-1]):
        out = A.cat(p, out)
    return out


def _pc_terms(c: PremiseConsequence, bit_of, rev: bool, dt) -> tuple[A.Term, A.Term, A.Term]:
    h = _to_term(c.history, bit_of, 1, rev, dt)
    f = _to_term(c.future, bit_of, 1, rev, dt)
    cc = _to_term(c.consequence, bit_of, 1, rev, dt)
    fv = A.inter((f, A.compl(cc), A.PLUS))
    if rev:
        return A.cat(f, h), A.cat(fv, h), A.cat(A.E_ALL, h)
    return A.cat(h, f), A.cat(h, fv), A.cat(h, A.E_ALL)


#: Beyond this many states the robustness automaton is explored lazily, per trace.
ROB_MAX_STATES = 4096


@dataclass(eq=False)
class CompiledChart:
    """A chart bound to its bulletin board and compiled for a sample period ``dt`` [s].

    Build with :func:`compile_chart`. Holds only immutable tables; monitor state lives in
    :class:`OnlineMonitor` (or is a local of the offline functions).
    """

    name: str
    chart: Chart
    board: BulletinBoard
    dt: float | None
    node_names: tuple[str, ...]  # bit j of a letter is the view of node_names[j]
    views: tuple[View, ...]
    dfa: A.DFA
    is_pc: bool
    holds: np.ndarray = field(init=False)  # (S,) holds on [0, now] (PC: not violated)
    can_hold: np.ndarray = field(init=False)  # (S,) co-reachable from holds
    status: np.ndarray = field(init=False)  # (S,) Status codes
    target: np.ndarray = field(init=False)  # (S,) the progress target (basic: holds; PC: satisfied)
    distance: np.ndarray = field(init=False)  # (S,) fewest further samples to reach target
    table_list: list = field(init=False, repr=False)  # the table as Python lists (scalar stepping)
    atoms: tuple = field(init=False, repr=False)  # distinct atoms of all views
    atom_offsets: np.ndarray | None = field(init=False, repr=False)  # DFA over atom letters
    row_offsets: np.ndarray = field(init=False, repr=False)  # flattened table * n_letters
    _sub: dict = field(default_factory=dict, init=False, repr=False)
    _rob: A.DFA | A.LazyDFA | None = field(default=None, init=False, repr=False)
    _rob_term: A.Term | None = field(default=None, init=False, repr=False)
    _rob_bits: list = field(default_factory=list, init=False, repr=False)
    _rob_table_list: list | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        acc = self.dfa.accept
        if self.is_pc:
            premise, violated, history = acc[:, 0], acc[:, 1], acc[:, 2]
            self.holds = ~violated
            self.can_hold = self.dfa.coreachable(self.holds)
            satisfied = premise & ~violated
            status = np.where(history, Status.ACTIVE, Status.VACUOUS)
            status = np.where(satisfied, Status.SATISFIED, status)
            self.target = satisfied
        else:
            self.holds = acc[:, 0].copy()
            self.can_hold = self.dfa.coreachable(self.holds)
            status = np.where(self.holds, Status.HOLDS, Status.PENDING)
            self.target = self.holds
        self.status = np.where(self.can_hold, status, Status.VIOLATED).astype(np.int8)
        self.distance = self.dfa.distance(self.target)
        self.table_list = self.dfa.table.tolist()
        self.row_offsets = (self.dfa.table.astype(np.int64) * self.dfa.table.shape[1]).ravel()
        self.atoms, self.atom_offsets = self._atom_alphabet()

    def _atom_alphabet(self, max_atoms: int = 10) -> tuple[tuple, np.ndarray | None]:
        """The same DFA over *atom* valuations (each view is a boolean function of its atoms).

        With few distinct atoms, a batch is checked by packing atom values directly, skipping the
        per-sample and/or of the views: ``atom_offsets[s * 2**k + a]`` is the next state's row
        offset for atom letter ``a``.
        """
        atoms: list = list(dict.fromkeys(a for v in self.views for a in v.atoms))  # linear, first-seen order
        if len(atoms) > max_atoms:
            return tuple(atoms), None
        patterns = np.arange(1 << len(atoms), dtype=np.int64)
        cache = {a: (patterns >> k & 1).astype(bool) for k, a in enumerate(atoms)}
        lut = pack_letters([v.values({}, None, cache) for v in self.views]).astype(np.int64)
        lut = np.broadcast_to(lut, patterns.shape)
        table = self.dfa.table[:, lut].astype(np.int64)
        return tuple(atoms), (table * len(patterns)).ravel()

    # -- letters -------------------------------------------------------------------------------

    def view_values(self, signals: Mapping[str, np.ndarray]) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Per node view (bit order): boolean value and margin arrays."""
        ev = Evaluator(self.board, signals)
        cache: dict = {}
        values, margins = [], []
        for v in self.views:
            b, m = v.evaluate(signals, ev, cache)
            values.append(b)
            margins.append(m)
        return values, margins

    def letters(self, signals: Mapping[str, np.ndarray]) -> np.ndarray:
        """The letter (view valuation bits) of every sample, same shape as the signals."""
        ev = Evaluator(self.board, signals)
        cache: dict = {}
        return pack_letters([v.values(signals, ev, cache) for v in self.views])

    # -- sub-automata (witnesses, switching points) --------------------------------------------

    def bit_of(self, name: str, pol: int = 1) -> int:
        return self.node_names.index(name)

    def sub_dfa(self, c: BasicChart, reverse: bool) -> tuple[list[list[int]], list[bool]]:
        """Forward (or reversed) DFA of a sub-chart, as Python lists for scalar stepping."""
        key = (c, reverse)
        hit = self._sub.get(key)
        if hit is None:
            d = A.compile_dfa((_to_term(c, self.bit_of, 1, reverse, self.dt),), self.dfa.n_bits)
            hit = (d.table.tolist(), d.accept[:, 0].tolist())
            self._sub[key] = hit
        return hit[0], hit[1]

    def robustness_term(self) -> tuple[A.Term, list[tuple[int, int]]]:
        """The robustness language over polarity-split bits; bits[j] = (view index, polarity)."""
        if self._rob_term is None:
            bits: list[tuple[int, int]] = []

            def bit_of(name: str, pol: int) -> int:
                key = (self.node_names.index(name), pol)
                if key not in bits:
                    bits.append(key)
                return bits.index(key)

            if self.is_pc:
                c = self.chart
                h = _to_term(c.history, bit_of, -1, False, self.dt)
                f = _to_term(c.future, bit_of, -1, False, self.dt)
                cc = _to_term(c.consequence, bit_of, 1, False, self.dt)
                term = A.compl(A.cat(h, A.inter((f, A.compl(cc), A.PLUS))))
            else:
                term = _to_term(self.chart, bit_of, 1, False, self.dt)
            self._rob_term = term
            self._rob_bits = bits
        return self._rob_term, self._rob_bits

    def robustness_dfa(self) -> tuple[A.DFA | A.LazyDFA, list[tuple[int, int]]]:
        """DFA over polarity-split bits; bits[j] = (view index, polarity).

        The full table when it has at most ``ROB_MAX_STATES`` states, else a :class:`A.LazyDFA`
        (the polarity split can make the table much larger than the chart's own DFA).
        """
        if self._rob is None:
            term, bits = self.robustness_term()
            try:
                self._rob = A.compile_dfa((term,), len(bits), max_states=ROB_MAX_STATES)
            except A.TooLargeError:
                self._rob = A.LazyDFA((term,), len(bits))
        return self._rob, self._rob_bits


def compile_chart(
    chart: Chart,
    board: BulletinBoard,
    dt: float | None = None,
    name: str = "chart",
    views: Mapping[str, View] | None = None,
) -> CompiledChart:
    """Bind a chart to a bulletin board and compile it (``dt`` needed for duration bounds)."""
    texts = node_views(chart)
    names = tuple(texts)
    parsed = tuple((views or {}).get(n) or parse_view(texts[n], board) for n in names)
    bit = {n: i for i, n in enumerate(names)}

    def bit_of(n: str, pol: int) -> int:
        return bit[n]

    if isinstance(chart, PremiseConsequence):
        terms = _pc_terms(chart, bit_of, False, dt)
    else:
        terms = (_to_term(chart, bit_of, 1, False, dt),)
    dfa = A.compile_dfa(terms, len(names))
    return CompiledChart(name, chart, board, dt, names, parsed, dfa, isinstance(chart, PremiseConsequence))


def pack_letters(values: list[np.ndarray]) -> np.ndarray:
    """Pack per-view boolean arrays into integer letters (bit j = values[j]).

    The dtype is the smallest unsigned type that holds the bits (uint8 up to 8 views).
    """
    dtype = np.uint8 if len(values) <= 8 else (np.uint16 if len(values) <= 16 else np.uint32)
    if not values:
        return np.zeros((), dtype=dtype)
    shape = np.broadcast_shapes(*(np.shape(v) for v in values))
    out = np.zeros(shape, dtype=dtype)
    tmp = np.empty(shape, dtype=np.uint8)
    for j, v in enumerate(values):
        bits = np.asarray(v, dtype=bool).view(np.uint8)  # 0/1 bytes, no copy
        if j == 0:
            out |= bits
        elif j < 8:
            np.left_shift(bits, j, out=tmp)
            out |= tmp
        else:
            out |= bits.astype(dtype) << j
    return out


# ---------------------------------------------------------------------------------------------
# Online monitoring


class OnlineMonitor:
    """Steps a batch of traces through a compiled chart, one sample at a time.

    The monitor's state is ``state`` (one ``int32`` per trace) plus bookkeeping arrays
    (``samples``, ``first_violation``, ``first_switch``): all plain arrays, copyable with
    :meth:`get_state` / :meth:`set_state`, resettable per trace with :meth:`reset`.
    """

    def __init__(self, compiled: CompiledChart, batch_size: int = 1) -> None:
        self.compiled = compiled
        self.batch_size = batch_size
        self._table = compiled.dfa.table
        self._history = compiled.dfa.accept[:, 2] if compiled.is_pc else None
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

    def get_state(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k).copy() for k in ("state", "samples", "first_violation", "first_switch")}

    def set_state(self, saved: Mapping[str, np.ndarray]) -> None:
        for k, v in saved.items():
            getattr(self, k)[...] = v

    def step_letters(self, letters: np.ndarray) -> np.ndarray:
        """Advance every trace by one sample given its letter; returns the new Status codes."""
        self.state = self._table[self.state, letters]
        c = self.compiled
        status = c.status[self.state]
        idx = self.samples
        newly = (status == Status.VIOLATED) & (self.first_violation < 0)
        self.first_violation[newly] = idx[newly]
        if self._history is not None:
            seen = self._history[self.state] & (self.first_switch < 0)
            self.first_switch[seen] = idx[seen] + 1
        self.samples = idx + 1
        return status

    def step(self, signals: Mapping[str, np.ndarray]) -> np.ndarray:
        """Advance by one sample given the signals (arrays of shape ``(batch,)``)."""
        return self.step_letters(self.compiled.letters(signals))

    @property
    def holds(self) -> np.ndarray:
        """Holds on [0, now] (premise-consequence: not violated on [0, now])."""
        return self.compiled.holds[self.state]

    @property
    def can_hold(self) -> np.ndarray:
        return self.compiled.can_hold[self.state]

    @property
    def violated(self) -> np.ndarray:
        """Violated for good: no continuation can satisfy the chart."""
        return ~self.compiled.can_hold[self.state]

    @property
    def status(self) -> np.ndarray:
        return self.compiled.status[self.state]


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

    Steps all traces at once along time on the flattened table, in place.
    """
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
    acc = compiled.dfa.accept[state]
    if compiled.is_pc:
        if acc[1]:
            return "violated"
        return "satisfied" if acc[0] else "vacuous"
    return "satisfied" if acc[0] else "violated"


def robustness(compiled: CompiledChart, margins: list[np.ndarray]) -> float | np.ndarray:
    """Exact robustness of the whole trace(s) ``[0, n)`` from per-view margins (bit order).

    ``margins[j]`` has shape ``(n,)`` or ``(B, n)``; returns a float or an array of shape (B,).
    """
    dfa, bits = compiled.robustness_dfa()
    marg = np.stack([np.asarray(m, dtype=float) for m in margins], axis=-2)  # (..., k, n)
    single = marg.ndim == 2
    if single:
        marg = marg[None]
    B, _, n = marg.shape
    lazy = isinstance(dfa, A.LazyDFA)
    if not lazy:
        table = dfa.table
        accept = dfa.accept[:, 0]
        table_list = compiled._rob_table_list or table.tolist()
        compiled._rob_table_list = table_list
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
        if lazy:  # the full table is too large: explore only the states these traces reach
            return np.array([dfa.accept[dfa.run(row)][0] for row in letters.tolist()], dtype=bool)
        if B <= 4:  # scalar stepping on Python lists is faster for a few traces
            final = [run_states(table_list, row)[-1] for row in letters.tolist()]
            return accept[np.asarray(final, dtype=np.int64)]
        state = np.zeros(B, dtype=np.int32)
        for i in range(n):
            state = table[state, letters[:, i]]
        return accept[state]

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
class Segment:
    node: str
    start_index: int
    end_index: int  # exclusive

    def as_dict(self, times: np.ndarray) -> dict:
        return {
            "node": self.node,
            "start": float(times[self.start_index]),
            "end": float(times[self.end_index]),
            "start_index": self.start_index,
            "end_index": self.end_index,
        }


class _Witness:
    """Finds one satisfying segmentation using forward and reversed sub-automata.

    At each sequence it takes the latest switching point, so every part lasts as long as the
    rest of the chart allows (a reading close to how people describe a maneuver).
    """

    def __init__(self, compiled: CompiledChart, letters: list[int]) -> None:
        self.c = compiled
        self.letters = letters

    def holds_from(self, sub: BasicChart, b: int, e_max: int) -> list[bool]:
        """out[k] = sub holds on [b, b + k + 1) for k < e_max - b."""
        table, acc = self.c.sub_dfa(sub, reverse=False)
        return [acc[s] for s in run_states(table, self.letters[b:e_max])]

    def holds_to(self, sub: BasicChart, e: int) -> list[bool]:
        """out[b] = sub holds on [b, e) for b < e."""
        table, acc = self.c.sub_dfa(sub, reverse=True)
        states = run_states(table, self.letters[:e][::-1])
        return [acc[s] for s in states][::-1]

    def holds(self, sub: BasicChart, b: int, e: int) -> bool:
        return self.holds_from(sub, b, e)[-1]

    def find(self, sub: BasicChart, b: int, e: int) -> list[Segment]:
        if isinstance(sub, Node):
            return [Segment(sub.name, b, e)]
        if isinstance(sub, (TrueChart, Not)):
            return [Segment(label(sub), b, e)]
        if isinstance(sub, Choice):
            for p in sub.parts:
                if self.holds(p, b, e):
                    return self.find(p, b, e)
            raise AssertionError("choice: no part holds")
        if isinstance(sub, Concurrent):
            out: list[Segment] = []
            for p in sub.parts:
                out.extend(self.find(p, b, e))
            return out
        assert isinstance(sub, Seq)
        if len(sub.parts) == 1:
            return self.find(sub.parts[0], b, e)
        first, rest = sub.parts[0], Seq(sub.parts[1:])
        fwd = self.holds_from(first, b, e)
        bwd = self.holds_to(rest, e)
        for m in range(e - 1, b, -1):  # the latest switching point: each part as long as it can
            if fwd[m - b - 1] and bwd[m]:
                return self.find(first, b, m) + self.find(rest, m, e)
        raise AssertionError("seq: no switching point")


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
    n = len(times)
    values = [np.broadcast_to(np.asarray(v, dtype=bool), (n,)) for v in values]
    margins = [np.broadcast_to(np.asarray(m, dtype=float), (n,)) for m in margins]
    letters = pack_letters(values).tolist() if values else [0] * n
    states = run_states(compiled.table_list, letters)
    tt = end_times(times, dt if dt is not None else compiled.dt)
    status = compiled.status[np.asarray(states)]
    final = states[-1]
    verdict = verdict_of_state(compiled, final)
    rob = robustness(compiled, margins) if margins else (np.inf if compiled.holds[final] else -np.inf)

    first_violation, cause = None, None
    bad = np.flatnonzero(status == Status.VIOLATED)
    if len(bad):
        i = int(bad[0])
        first_violation = float(tt[i])
        prev = states[i - 1] if i > 0 else 0
        front = int(compiled.dfa.front[prev])
        parts = []
        for j, name in enumerate(compiled.node_names):
            if front >> j & 1:
                parts.append(f"{name} ({'holds' if values[j][i] else 'fails'}: {compiled.views[j].text})")
        expected = "; ".join(parts) if parts else "no node in progress"
        cause = f"at t={tt[i]:.3f} s no continuation can satisfy {compiled.name}; in progress: {expected}"
    elif verdict == "violated":  # never violated for good: the trace ended while still pending
        front = int(compiled.dfa.front[final])
        names = [n for j, n in enumerate(compiled.node_names) if front >> j & 1]
        cause = (
            f"the trace ends at t={tt[n]:.3f} s before {compiled.name} is complete (still pending);"
            f" in progress: {', '.join(names) if names else 'none'}"
        )

    w = _Witness(compiled, letters)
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
