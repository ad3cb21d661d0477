"""Monitors without the letter table: lazy determinisation and batched lookup.

This module owns how a chart's automaton is *explored*; :mod:`tsc_core.semantics.terms` owns the terms,
:mod:`tsc_core.semantics.automata` their normal form and derivatives, :mod:`tsc_core.semantics.monitor` the chart
semantics on top.

- :class:`Automaton`: the DFA of a tuple of terms built on the fly (its word-reading loops,
  :class:`Explored`, are shared with the clocked automaton). A state's transitions are
  computed only for the letters that occur, and a row is keyed by ``letter & front`` (the bits the
  state's derivative depends on), so letters that differ only on bits the state does not read
  share one entry. Reading a trace of ``n`` samples creates at most ``n`` new states, whatever the
  number of views ``k`` (no ``2**k`` enumeration anywhere).
- :class:`tsc_core.semantics.search.Search` (its own module, with the budgets' blame): the fewest further
  letters after which a term is nullable (``inf``: never), by breadth-first search over
  derivatives, memoised per term. It does not enumerate the alphabet: a term's language is
  upward closed in every bit that occurs only positively (under an even number of complements)
  and downward closed in every bit that occurs only negatively, so those bits are fixed to 1 and
  0 and only *mixed* bits (a node under both polarities) are branched on. For a chart without
  negation that is one letter per step.
- :class:`ChartStates`: per state of a chart's automaton, holds / can hold / Status
  (:mod:`tsc_core.status`) / distance to the progress target, computed on demand with the
  search and kept in growing arrays.
- :class:`LazyTable`: a batch of traces stepped at once: a dense ``(states, 2**k)`` table filled
  on demand for few views, a sorted array of seen ``(state, letter & front)`` keys with one
  ``searchsorted`` per step otherwise.

Charts with duration bounds are explored on clocks instead (:class:`tsc_core.semantics.clocks.ClockedAutomaton`,
the same interface), so their state count does not grow with the sample rate.

Budgets (:data:`MAX_STATES`, :data:`tsc_core.semantics.search.MAX_SEARCH`,
:data:`tsc_core.semantics.search.MAX_MIXED_BITS`) are the only limits; when one is exceeded a
:class:`tsc_core.semantics.automata.TooLargeError` names the node (and its duration
bound) responsible, or for a search the views it branched on. A search's work is counted in terms
its derivatives combine (deterministic, proportional to its time) and checked before each
expansion, so an explosive search (nested negations) is refused in about a second. A search
refused on a chart that has a full table is answered by the table instead (:class:`ChartStates`,
``table_answer``: the table state with the lazy state's terms, the same answer); it stays refused
only if the chart has no table. The lazy and clocked automata write every state they reach in the
table's normal form (tsc_core.semantics.automata: the same merge and absorption rules, for clock leaves
too), so the table state reached by the same word has exactly the lazy state's terms; the
property tests of tests/test_search_fallback.py check that on generated charts.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np

from ..status import Status
from . import automata as A
from . import terms as T
from .search import INF, Blame, Search, no_blame

#: Most automaton states one chart may create (main, robustness and sub-chart automata each).
MAX_STATES = 200_000
#: Up to this many views a batch is stepped on a dense table of seen (state, letter) cells.
DENSE_MAX_BITS = 10


def term_facts(terms: tuple) -> tuple[tuple[bool, ...], int]:
    """A new state's facts from its terms: which terms accept (are nullable) and the bits any of
    them reads (the OR of their fronts). Shared by this module's and tsc_core.semantics.clocks' automata."""
    front = 0
    for t in terms:
        front |= t.front
    return tuple(t.nullable for t in terms), front


#: (can hold, progress distance) of the state with these terms from a chart's full table, or None
#: (see :meth:`tsc_core.semantics.compiled.CompiledChart.table_answer`).
TableAnswer = Callable[[tuple], "tuple[bool, float] | None"]


class Explored:
    """Reading words on an automaton explored on demand: the loops :class:`Automaton` and
    :class:`tsc_core.semantics.clocks.ClockedAutomaton` share. A subclass keeps ``rows[s]`` (``letter &
    front[s]`` -> next state, the transitions built so far) and ``front[s]``, and builds a missing
    transition in ``step(s, letter)``."""

    rows: list[dict[int, int]]
    front: list[int]

    def run_states(self, letters: Iterable[int], start: int = 0) -> list[int]:
        """The state after each letter."""
        rows, front, out, s = self.rows, self.front, [], start
        for a in letters:
            nxt = rows[s].get(a & front[s])
            s = self.step(s, a) if nxt is None else nxt
            out.append(s)
        return out

    def run(self, letters: Iterable[int], start: int = 0) -> int:
        """The state after reading ``letters`` from ``start``."""
        rows, front, s = self.rows, self.front, start
        for a in letters:
            nxt = rows[s].get(a & front[s])
            s = self.step(s, a) if nxt is None else nxt
        return s


class Automaton(Explored):
    """The DFA of a tuple of terms, explored on demand; state 0 is the initial state.

    ``terms[s]`` is state ``s``'s tuple of terms, ``accept[s][j]`` whether the word read so far is
    in language ``j`` (``terms[s][j]`` nullable), ``front[s]`` the bits its derivative reads.
    """

    def __init__(
        self, terms: Sequence[T.Term], n_bits: int, memo: dict | None = None, max_states: int = MAX_STATES,
        blame: Blame = no_blame, what: str = "the automaton",
    ) -> None:
        self.n_bits = n_bits
        self.memo = {} if memo is None else memo
        self.max_states = max_states
        self.blame = blame
        self.what = what
        self._index: dict[tuple, int] = {}
        self.terms: list[tuple] = []
        self.rows: list[dict[int, int]] = []
        self.accept: list[tuple[bool, ...]] = []
        self.front: list[int] = []
        self.state(tuple(terms))

    clocked = False  #: durations on clocks (tsc_core.semantics.clocks.ClockedAutomaton) or not

    @property
    def n_states(self) -> int:
        return len(self.terms)

    @property
    def n_symbolic(self) -> int:
        """States up to clock values: here every state (no clocks)."""
        return len(self.terms)

    def state(self, terms: tuple) -> int:
        """The id of a tuple of terms (a new state if it was not seen)."""
        k = self._index.get(terms)
        if k is None:
            k = len(self.terms)
            if k >= self.max_states:
                raise A.TooLargeError(
                    f"{self.what} exceeds {self.max_states} states (the budget max_states); responsible:"
                    f" {self.blame(terms)}"
                )
            self._index[terms] = k
            self.terms.append(terms)
            self.rows.append({})
            accept, front = term_facts(terms)
            self.accept.append(accept)
            self.front.append(front)
        return k

    def step(self, s: int, letter: int) -> int:
        key = letter & self.front[s]
        row = self.rows[s]
        nxt = row.get(key)
        if nxt is None:
            memo = self.memo
            nxt = self.state(tuple(A.derive(t, key, memo) for t in self.terms[s]))
            row[key] = nxt
        return nxt


class _Grow:
    """A 1-d numpy array that grows by doubling, filled with ``fill``."""

    def __init__(self, dtype, fill) -> None:
        self.a = np.full(64, fill, dtype=dtype)
        self.fill = fill

    def ensure(self, n: int) -> np.ndarray:
        if n > len(self.a):
            b = np.full(max(n, 2 * len(self.a)), self.fill, dtype=self.a.dtype)
            b[: len(self.a)] = self.a
            self.a = b
        return self.a


class ChartStates:
    """Holds / can hold / Status / progress distance per state of a chart's automaton.

    A basic chart's automaton tracks one term (the chart); a premise-consequence chart's tracks
    ``(premise, violated, history)`` (see :mod:`tsc_core.semantics.monitor`). "Can hold" is whether some
    continuation, the empty one included, makes the chart hold on ``[0, now]``: the search
    distance of the term (basic) or of the complement of ``violated`` (premise-consequence) is
    finite. The progress target is "holds" (basic) or "premise holds and not violated".
    """

    def __init__(self, auto: Automaton, is_pc: bool, search: Search, table_answer: TableAnswer | None = None) -> None:
        self.auto = auto
        self.is_pc = is_pc
        self.search = search
        self.table_answer = table_answer
        self._table_first = False
        self._status = _Grow(np.int8, -1)
        self._dist = _Grow(np.float64, np.nan)

    def holds(self, s: int) -> bool:
        acc = self.auto.accept[s]
        return not acc[1] if self.is_pc else acc[0]

    def hold_goal(self, s: int) -> T.Term:
        """The term nullable after exactly the continuations that make the chart hold."""
        t = self.auto.terms[s]
        return T.compl(t[1]) if self.is_pc else t[0]

    def target_goal(self, s: int) -> T.Term:
        """The term nullable after exactly the continuations that reach the progress target."""
        t = self.auto.terms[s]
        return A.inter((t[0], T.compl(t[1]))) if self.is_pc else t[0]

    def _searched(self, s: int, goal: T.Term, which: int) -> float:
        """The search distance of ``goal`` (a goal of state ``s``); where the search's work budget
        refuses, the full table's answer (``which``: 0 can hold, 1 distance) if the chart has one.
        Once the table has answered a refusal it is asked first (the same answers, a lookup)."""
        answer = None
        if self._table_first:
            answer = self.table_answer(tuple(self.auto.terms[s]))
        if answer is None:
            try:
                return self.search.distance(goal)
            except A.TooLargeError:
                answer = None if self.table_answer is None else self.table_answer(tuple(self.auto.terms[s]))
                if answer is None:
                    raise
                self._table_first = True
        if which == 0:
            return 0.0 if answer[0] else INF  # only finiteness is read
        return answer[1]

    def can_hold(self, s: int) -> bool:
        return self._searched(s, self.hold_goal(s), 0) < INF

    def distance(self, s: int) -> float:
        """Fewest further samples to reach the progress target (``inf``: unreachable)."""
        d = self._dist.ensure(self.auto.n_states)
        if np.isnan(d[s]):
            d[s] = self._searched(s, self.target_goal(s), 1)
        return float(d[s])

    def status(self, s: int) -> int:
        arr = self._status.ensure(self.auto.n_states)
        v = int(arr[s])
        if v < 0:
            acc = self.auto.accept[s]
            if not self.can_hold(s):
                v = Status.VIOLATED
            elif self.is_pc:
                premise, violated, history = acc
                v = Status.SATISFIED if premise and not violated else (Status.ACTIVE if history else Status.VACUOUS)
            else:
                v = Status.HOLDS if acc[0] else Status.PENDING
            arr[s] = v
        return v

    def status_array(self, states: np.ndarray) -> np.ndarray:
        arr = self._status.a
        if len(arr) < self.auto.n_states:
            arr = self._status.ensure(self.auto.n_states)
        out = arr[states]
        if (out.item() < 0) if out.size == 1 else (out.min(initial=0) < 0):
            for s in np.unique(states[out < 0]).tolist():
                self.status(s)
            out = self._status.a[states]
        return out

    def status_run(self, states: Sequence[int]) -> np.ndarray:
        """The Status after each sample of one run (``states[i]`` after sample ``i``).

        Equals ``status_array(states)``. On a clocked automaton (durations) almost every sample is a
        new configuration, so "can it still hold" is not searched per state: it is absorbing (no
        continuation of a prefix that has none), so it is searched at the last state and, if that
        one is violated for good, the first such sample is found by bisection."""
        states = np.asarray(states, dtype=np.int64)
        if not self.auto.clocked or len(states) == 0:
            return self.status_array(states)
        acc = self.accept_array(states)
        if self.is_pc:
            out = np.where(acc[:, 2], Status.ACTIVE, Status.VACUOUS)
            out = np.where(acc[:, 0] & ~acc[:, 1], Status.SATISFIED, out)
        else:
            out = np.where(acc[:, 0], Status.HOLDS, Status.PENDING)
        out = out.astype(np.int8)
        if not self.can_hold(int(states[-1])):
            lo, hi = 0, len(states) - 1  # the first violated index lies in [lo, hi]
            while lo < hi:
                mid = (lo + hi) // 2
                if self.can_hold(int(states[mid])):
                    lo = mid + 1
                else:
                    hi = mid
            out[lo:] = Status.VIOLATED
        return out

    def accept_array(self, states: np.ndarray) -> np.ndarray:
        """``(..., m)`` bool: the languages the words read so far are in."""
        if getattr(self, "_acc_n", -1) != self.auto.n_states:
            self._acc = np.asarray(self.auto.accept, dtype=bool).reshape(self.auto.n_states, -1)
            self._acc_n = self.auto.n_states
            self._hist = self._acc[:, 2] if self.is_pc else None
        return self._acc[states]

    def history_array(self, states: np.ndarray) -> np.ndarray:
        """Premise-consequence: whether the history has been seen (``accept_array(states)[..., 2]``)."""
        if getattr(self, "_acc_n", -1) != self.auto.n_states:
            self.accept_array(states[:0])
        return self._hist[states]

    def holds_array(self, states: np.ndarray) -> np.ndarray:
        acc = self.accept_array(states)
        return ~acc[..., 1] if self.is_pc else acc[..., 0]

    def can_hold_array(self, states: np.ndarray) -> np.ndarray:
        return self.status_array(states) != Status.VIOLATED

    def distance_array(self, states: np.ndarray) -> np.ndarray:
        states = np.asarray(states)
        return np.array([self.distance(int(s)) for s in states.ravel()], dtype=float).reshape(states.shape)


class LazyTable:
    """Steps a batch of traces through an :class:`Automaton` with vectorised lookups.

    Gives exactly the states of :meth:`Automaton.step`. With at most :data:`DENSE_MAX_BITS` views
    the seen cells live in a dense ``(states, 2**k)`` table (-1: not built yet); with more, in a
    sorted array of keys ``state << k | (letter & front[state])``.
    """

    def __init__(self, auto: Automaton) -> None:
        self.auto = auto
        self.n_bits = auto.n_bits
        self.dense = auto.n_bits <= DENSE_MAX_BITS
        self.keyed = not self.dense and auto.n_bits <= 32
        if self.dense:
            self._tab = np.full((64, 1 << auto.n_bits), -1, dtype=np.int32)
        self._keys = np.zeros(0, dtype=np.int64)
        self._vals = np.zeros(0, dtype=np.int32)
        self._front = _Grow(np.int64, 0)
        self._n_front = 0

    def _fronts(self) -> np.ndarray:
        n = self.auto.n_states
        a = self._front.ensure(n)
        if self._n_front < n:
            a[self._n_front : n] = self.auto.front[self._n_front : n]
            self._n_front = n
        return a

    def step(self, states: np.ndarray, letters: np.ndarray) -> np.ndarray:
        auto = self.auto
        if self.dense:  # the indices need no conversion (any integer type indexes the table)
            nxt = self._tab[states, letters]
            if (nxt.item() < 0) if nxt.size == 1 else (nxt.min(initial=0) < 0):  # one trace: no reduction call
                states, letters = np.asarray(states, dtype=np.int64), np.asarray(letters, dtype=np.int64)
                miss = nxt < 0
                pairs = set(zip(states[miss].tolist(), letters[miss].tolist()))
                for s, a in pairs:
                    t = auto.step(s, a)
                    if auto.n_states > self._tab.shape[0]:
                        grown = np.full((2 * auto.n_states, self._tab.shape[1]), -1, dtype=np.int32)
                        grown[: self._tab.shape[0]] = self._tab
                        self._tab = grown
                    self._tab[s, a] = t
                nxt = self._tab[states, letters]
            return nxt
        states = np.asarray(states, dtype=np.int64)
        letters = np.asarray(letters).astype(np.int64)
        if not self.keyed:  # more than 32 views: one dictionary lookup per trace
            return np.array([auto.step(s, a) for s, a in zip(states.tolist(), letters.tolist())], dtype=np.int32)
        key = (states << self.n_bits) | (letters & self._fronts()[states])
        pos = np.searchsorted(self._keys, key)
        np.minimum(pos, max(len(self._keys) - 1, 0), out=pos)
        hit = self._keys[pos] == key if len(self._keys) else np.zeros(len(key), dtype=bool)
        if not hit.all():
            new = np.unique(key[~hit])
            mask = (1 << self.n_bits) - 1
            vals = [auto.step(int(k) >> self.n_bits, int(k) & mask) for k in new.tolist()]
            keys = np.concatenate([self._keys, new])
            order = np.argsort(keys, kind="stable")
            self._keys = keys[order]
            self._vals = np.concatenate([self._vals, np.asarray(vals, dtype=np.int32)])[order]
            pos = np.searchsorted(self._keys, key)
        return self._vals[pos]
