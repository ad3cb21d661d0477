"""A chart bound to its bulletin board and compiled: its terms, one shared lazy automaton, and
(for small charts) the full table.

This module owns :class:`CompiledChart` and :func:`compile_chart`; the monitors that read it live
in :mod:`tsc_core.semantics.monitor`. One compiled chart serves every check: the main automaton, the
robustness automaton and the sub-chart automata of the witnesses share one derivative memo and
keep what they explored, so a second check of the same chart costs no compilation at all.

Two ways to step it, the same states up to numbering:

- the **lazy automaton** (:class:`tsc_core.semantics.lazy.Automaton`, always available): transitions built
  for the letters a trace shows, Status and progress distances by a memoised search; this is what
  :func:`tsc_core.semantics.monitor.check_trace` uses, for every chart size. A chart with duration bounds
  gets a :class:`tsc_core.semantics.clocks.ClockedAutomaton` instead (same interface, states are clock
  configurations, symbolic states independent of the sample rate);
- the **full table** (:attr:`CompiledChart.table`): all ``2**k`` letters per state, built on first
  use when the chart is small (at most :data:`TABLE_MAX_BITS` views and :data:`TABLE_MAX_CELLS`
  derivatives); the batched online monitor and the training env use it where it exists because a
  flat table lookup is the fastest step there is. Its per-state arrays (``holds``, ``can_hold``,
  ``status``, ``target``, ``distance``) are computed over the table. A clock configuration cannot
  be tabulated (its values are unbounded data), so the table of a chart with durations unrolls the
  bounds into sample counts as before; it exists only while that stays small (low rates, short
  bounds), and otherwise the batch is stepped on the clocked lazy automaton.

:attr:`CompiledChart.uses_table` says which numbering the state-valued functions
(:class:`tsc_core.semantics.monitor.OnlineMonitor`, ``verdicts_batch``, ``final_states``) use; the
``*_of(states)`` accessors work in either.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..status import Status
from ..syntax import charts as C
from ..syntax.views import Evaluator, View, parse_view
from ..syntax.world import BulletinBoard
from . import automata as A
from . import clocks as K
from . import dfa as D
from . import lazy as L
from . import terms as T
from .search import Search, duration_blame

#: The full table is built only for charts with at most this many views ...
TABLE_MAX_BITS = 10
#: ... and at most this many states ...
TABLE_MAX_STATES = 20000
#: ... and at most this many derivatives to compute (sum over states of 2**bits read).
TABLE_MAX_CELLS = 1 << 16
#: Most views a chart may have (letters are 64-bit integers).
MAX_VIEWS = 62


class NoTableError(A.TooLargeError, AttributeError):
    """The chart has no full table (too large): its table-valued attributes do not exist.

    An AttributeError too, so ``getattr(compiled, "table_list", None)`` reads as "not available"."""


def _to_term(c: C.BasicChart, bit_of: Callable[[str, int], int], pol: int, rev: bool, dt: float | None) -> T.Term:
    if isinstance(c, C.Node):
        lo, hi = C.duration_samples(c, dt)
        return T.leaf(bit_of(c.name, pol), lo, hi)
    if isinstance(c, C.TrueChart):
        return T.PLUS
    if isinstance(c, C.Not):
        return A.inter((T.compl(_to_term(c.part, bit_of, -pol, rev, dt)), T.PLUS))
    parts = [_to_term(p, bit_of, pol, rev, dt) for p in c.parts]
    if isinstance(c, C.Choice):
        return A.alt(parts)
    if isinstance(c, C.Concurrent):
        return A.inter(parts)
    if rev:
        parts = parts[::-1]
    out = parts[-1]
    for p in reversed(parts[:-1]):
        out = T.cat(p, out)
    return out


def _pc_terms(c: C.PremiseConsequence, bit_of, rev: bool, dt) -> tuple[T.Term, T.Term, T.Term]:
    h = _to_term(c.history, bit_of, 1, rev, dt)
    f = _to_term(c.future, bit_of, 1, rev, dt)
    cc = _to_term(c.consequence, bit_of, 1, rev, dt)
    fv = A.inter((f, T.compl(cc), T.PLUS))
    if rev:
        return T.cat(f, h), T.cat(fv, h), T.cat(T.E_ALL, h)
    return T.cat(h, f), T.cat(h, fv), T.cat(h, T.E_ALL)


def chart_terms(chart: C.Chart, bit_of: Callable[[str, int], int], dt: float | None) -> tuple[T.Term, ...]:
    """The tracked languages: ``(chart,)`` or ``(premise, violated, history)``."""
    if isinstance(chart, C.PremiseConsequence):
        return _pc_terms(chart, bit_of, False, dt)
    return (_to_term(chart, bit_of, 1, False, dt),)


def _table_arrays(dfa: D.DFA, is_pc: bool) -> dict[str, np.ndarray]:
    """Per table state: holds, can hold, Status, progress target and distance (see CompiledChart)."""
    acc = dfa.accept
    if is_pc:
        premise, violated, history = acc[:, 0], acc[:, 1], acc[:, 2]
        holds = ~violated
        can_hold = dfa.coreachable(holds)
        target = premise & ~violated
        status = np.where(history, Status.ACTIVE, Status.VACUOUS)
        status = np.where(target, Status.SATISFIED, status)
    else:
        holds = acc[:, 0].copy()
        can_hold = dfa.coreachable(holds)
        status = np.where(holds, Status.HOLDS, Status.PENDING)
        target = holds
    return {
        "holds": holds,
        "can_hold": can_hold,
        "status": np.where(can_hold, status, Status.VIOLATED).astype(np.int8),
        "target": target,
        "distance": dfa.distance(target),
    }


@dataclass(eq=False)
class CompiledChart:
    """A chart bound to its bulletin board and compiled for a sample period ``dt`` [s].

    Build with :func:`compile_chart`. Monitor state lives in :class:`tsc_core.semantics.monitor.OnlineMonitor`
    (or is a local of the offline functions); what is cached here is derived from the chart alone.
    """

    name: str
    chart: C.Chart
    board: BulletinBoard
    dt: float | None
    node_names: tuple[str, ...]  # bit j of a letter is the view of node_names[j]
    views: tuple[View, ...]
    terms: tuple[T.Term, ...]
    is_pc: bool
    max_states: int = L.MAX_STATES
    memo: dict = field(default_factory=dict, init=False, repr=False)
    _sub: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        nodes = {n.name: n for n in C.iter_nodes(self.chart)}
        self.blame = duration_blame(self.node_names, nodes, self.dt)
        what = f"chart {self.name!r}: the automaton"
        self.auto = K.automaton(self.terms, len(self.node_names), self.memo, self.max_states, self.blame, what)
        self.search = Search(self.memo, blame=self.blame, names=self.node_names)
        self.states = L.ChartStates(self.auto, self.is_pc, self.search, self.table_answer)

    # -- the full table (small charts) ---------------------------------------------------------

    @cached_property
    def full_table(self) -> D.DFA | None:
        """The chart's full DFA table, or None when the chart is too large for one (see module doc).

        :attr:`table` is the one the monitors step (``table = None`` switches them to the lazy
        automaton); the lazy path reads this one only where its search refuses
        (:meth:`table_answer`)."""
        try:
            return D.compile_dfa(
                self.terms, len(self.node_names), TABLE_MAX_STATES, max_cells=TABLE_MAX_CELLS, max_bits=TABLE_MAX_BITS
            )
        except A.TooLargeError:
            return None

    @cached_property
    def table(self) -> D.DFA | None:
        """The full DFA table the monitors step, or None when the chart is too large for one."""
        return self.full_table

    @cached_property
    def _table_index(self) -> dict[tuple, int]:
        return {terms: k for k, terms in enumerate(self.full_table.terms)}

    @cached_property
    def _full_arrays(self) -> dict[str, np.ndarray]:
        return self._arrays if self.table is self.full_table else _table_arrays(self.full_table, self.is_pc)

    def table_answer(self, terms: tuple) -> tuple[bool, float] | None:
        """(can hold, progress distance) of the lazy state with these terms, read off the full
        table: None for a chart without one, or if no table state has exactly these terms.

        The lazy automaton builds the table's states (the same derivatives in the same normal
        form; a clock configuration written with concrete counts is the unrolled state, see
        tsc_core.semantics.automata), so where the lazy search's work budget refuses a small chart the table
        answers it (ChartStates). Should a state ever be written in another normal form it is not
        found: None, and the lazy path keeps its refusal, never an answer of another state
        (tests/test_search_fallback.py checks that every lazy state reached has its twin)."""
        if self.full_table is None:
            return None
        k = self._table_index.get(terms)
        if k is None:
            return None
        arrays = self._full_arrays
        return bool(arrays["can_hold"][k]), float(arrays["distance"][k])

    @property
    def uses_table(self) -> bool:
        return self.table is not None

    @property
    def dfa(self) -> D.DFA:
        """The full table; raises TooLargeError for a chart that has none (use the ``*_of`` accessors)."""
        if self.table is None:
            raise NoTableError(
                f"chart {self.name!r} ({len(self.node_names)} views) has no full table (at most {TABLE_MAX_BITS}"
                f" views and {TABLE_MAX_CELLS} derivatives); it is monitored on the lazy automaton"
            )
        return self.table

    @cached_property
    def _arrays(self) -> dict[str, np.ndarray]:
        return _table_arrays(self.dfa, self.is_pc)

    holds = property(lambda self: self._arrays["holds"], doc="(S,) holds on [0, now] (PC: not violated); table")
    can_hold = property(lambda self: self._arrays["can_hold"], doc="(S,) some continuation holds; table")
    status = property(lambda self: self._arrays["status"], doc="(S,) Status codes; table")
    target = property(lambda self: self._arrays["target"], doc="(S,) the progress target; table")
    distance = property(lambda self: self._arrays["distance"], doc="(S,) samples to the target; table")

    @cached_property
    def table_list(self) -> list:
        return self.dfa.table.tolist()

    @cached_property
    def row_offsets(self) -> np.ndarray:
        return (self.dfa.table.astype(np.int64) * self.dfa.table.shape[1]).ravel()

    @cached_property
    def lazy_table(self) -> L.LazyTable:
        """Batched stepping of the lazy automaton (states numbered as :attr:`auto`)."""
        return L.LazyTable(self.auto)

    @cached_property
    def atoms(self) -> tuple:
        """Distinct atoms of all views."""
        return tuple(dict.fromkeys(a for v in self.views for a in v.atoms))  # linear, first-seen order

    @cached_property
    def atom_offsets(self) -> np.ndarray | None:
        """The table over *atom* valuations (each view is a boolean function of its atoms).

        With few distinct atoms, a batch is checked by packing atom values directly, skipping the
        per-sample and/or of the views: ``atom_offsets[s * 2**k + a]`` is the next state's row
        offset for atom letter ``a``. None without a table or with more than 10 atoms.
        """
        atoms = self.atoms
        if len(atoms) > 10 or self.table is None:
            return None
        patterns = np.arange(1 << len(atoms), dtype=np.int64)
        cache = {a: (patterns >> k & 1).astype(bool) for k, a in enumerate(atoms)}
        lut = pack_letters([v.values({}, None, cache) for v in self.views]).astype(np.int64)
        lut = np.broadcast_to(lut, patterns.shape)
        table = self.dfa.table[:, lut].astype(np.int64)
        return (table * len(patterns)).ravel()

    # -- per-state accessors, in the numbering of the stepping backend ---------------------------

    def accept_of(self, states) -> np.ndarray:
        return self.dfa.accept[states] if self.uses_table else self.states.accept_array(np.asarray(states))

    def status_of(self, states) -> np.ndarray:
        return self.status[states] if self.uses_table else self.states.status_array(np.asarray(states))

    def holds_of(self, states) -> np.ndarray:
        return self.holds[states] if self.uses_table else self.states.holds_array(np.asarray(states))

    def can_hold_of(self, states) -> np.ndarray:
        return self.can_hold[states] if self.uses_table else self.states.can_hold_array(np.asarray(states))

    def distance_of(self, states) -> np.ndarray:
        return self.distance[states] if self.uses_table else self.states.distance_array(np.asarray(states))

    def front_of(self, state: int) -> int:
        """Bit mask of the nodes in progress at a state."""
        return int(self.dfa.front[state]) if self.uses_table else self.auto.front[state]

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

    # -- automata that share the memo: sub-charts (witnesses), robustness -----------------------

    def bit_of(self, name: str, pol: int = 1) -> int:
        return self.node_names.index(name)

    def sub_auto(self, c: C.BasicChart, reverse: bool) -> L.Automaton:
        """The lazy automaton of a sub-chart read forward (or reversed), kept for later checks."""
        key = (c, reverse)
        hit = self._sub.get(key)
        if hit is None:
            term = _to_term(c, self.bit_of, 1, reverse, self.dt)
            what = f"chart {self.name!r}: a sub-chart automaton"
            hit = K.automaton((term,), len(self.node_names), self.memo, self.max_states, self.blame, what)
            self._sub[key] = hit
        return hit

    @cached_property
    def _robustness(self) -> tuple[T.Term, list[tuple[int, int]]]:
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
            term = T.compl(T.cat(h, A.inter((f, T.compl(cc), T.PLUS))))
        else:
            term = _to_term(self.chart, bit_of, 1, False, self.dt)
        return term, bits

    def robustness_term(self) -> tuple[T.Term, list[tuple[int, int]]]:
        """The robustness language over polarity-split bits; bits[j] = (view index, polarity)."""
        return self._robustness

    @cached_property
    def rob_auto(self) -> L.Automaton:
        """The lazy automaton of :meth:`robustness_term`."""
        term, bits = self._robustness
        names = [self.node_names[v] for v, _ in bits]
        nodes = {n.name: n for n in C.iter_nodes(self.chart)}
        what = f"chart {self.name!r}: the robustness automaton"
        return K.automaton((term,), len(bits), self.memo, self.max_states, duration_blame(names, nodes, self.dt), what)

    @cached_property
    def rob_table(self) -> L.LazyTable:
        return L.LazyTable(self.rob_auto)


def compile_chart(
    chart: C.Chart,
    board: BulletinBoard,
    dt: float | None = None,
    name: str = "chart",
    views: Mapping[str, View] | None = None,
    max_states: int | None = None,
) -> CompiledChart:
    """Bind a chart to a bulletin board and compile it (``dt`` needed for duration bounds).

    Cheap for any size: only the terms and the initial state are built; states are explored as
    traces need them, up to ``max_states`` per automaton (default :data:`tsc_core.semantics.lazy.MAX_STATES`).
    """
    texts = C.node_views(chart)
    names = tuple(texts)
    if len(names) > MAX_VIEWS:
        raise A.TooLargeError(f"chart {name!r} has {len(names)} distinct views: at most {MAX_VIEWS} are supported")
    parsed = tuple((views or {}).get(n) or parse_view(texts[n], board) for n in names)
    bit = {n: i for i, n in enumerate(names)}
    terms = chart_terms(chart, lambda n, pol: bit[n], dt)
    return CompiledChart(
        name, chart, board, dt, names, parsed, terms, isinstance(chart, C.PremiseConsequence),
        L.MAX_STATES if max_states is None else max_states,
    )


def pack_letters(values: list[np.ndarray]) -> np.ndarray:
    """Pack per-view boolean arrays into integer letters (bit j = values[j]).

    The dtype is the smallest unsigned type that holds the bits (uint8 up to 8 views).
    """
    n = len(values)
    dtype = np.uint8 if n <= 8 else np.uint16 if n <= 16 else np.uint32 if n <= 32 else np.uint64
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
            out |= bits.astype(dtype) << dtype(j)
    return out


def unpack_letters(letters: np.ndarray, n: int) -> list[np.ndarray]:
    """The inverse of :func:`pack_letters`: ``n`` boolean arrays, ``out[j]`` bit j of ``letters``."""
    letters = np.asarray(letters)
    return [((letters >> j) & 1).astype(bool) for j in range(n)]

