"""Monitors without the letter table: lazy determinisation, on-demand searches, batched lookup.

This module owns how a chart's automaton is *explored*; :mod:`tsc_core.automata` owns the terms
and their derivatives, :mod:`tsc_core.monitor` the chart semantics on top.

- :class:`Automaton`: the DFA of a tuple of terms built on the fly (its word-reading loops,
  :class:`Explored`, are shared with the clocked automaton). A state's transitions are
  computed only for the letters that occur, and a row is keyed by ``letter & front`` (the bits the
  state's derivative depends on), so letters that differ only on bits the state does not read
  share one entry. Reading a trace of ``n`` samples creates at most ``n`` new states, whatever the
  number of views ``k`` (no ``2**k`` enumeration anywhere).
- :class:`Search`: the fewest further letters after which a term is nullable (``inf``: never),
  by breadth-first search over derivatives, memoised per term. It does not enumerate the
  alphabet: a term's language is upward closed in every bit that occurs only positively (under
  an even number of complements) and downward closed in every bit that occurs only negatively,
  so those bits are fixed to 1 and 0 and only *mixed* bits (a node under both polarities) are
  branched on. For a chart without negation that is one letter per step.
- :class:`ChartStates`: per state of a chart's automaton, holds / can hold / Status / distance
  to the progress target, computed on demand with :class:`Search` and kept in growing arrays.
- :class:`LazyTable`: a batch of traces stepped at once: a dense ``(states, 2**k)`` table filled
  on demand for few views, a sorted array of seen ``(state, letter & front)`` keys with one
  ``searchsorted`` per step otherwise.

Charts with duration bounds are explored on clocks instead (:class:`tsc_core.clocks.ClockedAutomaton`,
the same interface), so their state count does not grow with the sample rate.

Budgets (:data:`MAX_STATES`, :data:`MAX_SEARCH`, :data:`MAX_MIXED_BITS`) are the only limits; when
one is exceeded a :class:`tsc_core.automata.TooLargeError` names the node (and its duration
bound) responsible, or for a search the views it branched on. A search's work is counted in terms
its derivatives combine (deterministic, proportional to its time) and checked before each
expansion, so an explosive search (nested negations) is refused in about a second. A search
refused on a chart that has a full table is answered by the table instead (:class:`ChartStates`,
``table_answer``: the table state with the lazy state's terms, the same answer); it stays refused
only if the chart has no table. The lazy and clocked automata write every state they reach in the
table's normal form (tsc_core.automata: the same merge and absorption rules, for clock leaves
too), so the table state reached by the same word has exactly the lazy state's terms; the
property tests of tests/test_search_fallback.py check that on generated charts.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from . import automata as A

#: Most automaton states one chart may create (main, robustness and sub-chart automata each).
MAX_STATES = 200_000
#: Most work one "can it still hold / how far to the target" search may do (see :meth:`Search.cost`).
MAX_SEARCH = 100_000
#: Most views occurring under both polarities that a search branches on at one state.
MAX_MIXED_BITS = 12
#: Up to this many views a batch is stepped on a dense table of seen (state, letter) cells.
DENSE_MAX_BITS = 10

INF = math.inf



def term_facts(terms: tuple) -> tuple[tuple[bool, ...], int]:
    """A new state's facts from its terms: which terms accept (are nullable) and the bits any of
    them reads (the OR of their fronts). Shared by this module's and tsc_core.clocks' automata."""
    front = 0
    for t in terms:
        front |= t.front
    return tuple(t.nullable for t in terms), front

class Status(enum.IntEnum):
    """Per-trace monitor status after a sample."""

    VIOLATED = 0  #: no continuation can satisfy the chart any more (violated for good)
    PENDING = 1  #: basic chart: does not hold on [0, now], some continuation can make it hold
    HOLDS = 2  #: basic chart: holds on [0, now]
    VACUOUS = 3  #: premise-consequence: the history has not been seen (no obligation yet)
    ACTIVE = 4  #: premise-consequence: history seen, the consequence is still open
    SATISFIED = 5  #: premise-consequence: premise holds on [0, now] and so does the consequence


Blame = Callable[[Iterable[A.Term]], str]
#: (can hold, progress distance) of the state with these terms from a chart's full table, or None
#: (see :meth:`tsc_core.compiled.CompiledChart.table_answer`).
TableAnswer = Callable[[tuple], "tuple[bool, float] | None"]


def no_blame(terms: Iterable[A.Term]) -> str:
    return "the chart"


def bits_of(mask: int) -> list[int]:
    out, b = [], 0
    while mask:
        if mask & 1:
            out.append(b)
        mask >>= 1
        b += 1
    return out


def leaves(terms: Iterable[A.Term], limit: int = 100_000) -> list[A.Term]:
    """The leaf occurrences of some terms (shared subterms once), at most ``limit`` nodes visited."""
    out, seen, stack = [], set(), list(terms)
    while stack and len(seen) < limit:
        t = stack.pop()
        if id(t) in seen:
            continue
        seen.add(id(t))
        if t.kind in (A.LEAF, A.CLK):
            out.append(t)
        elif t.kind == A.CAT:
            stack.extend(t.args)
        elif t.kind in (A.OR, A.AND):
            stack.extend(t.args[0])
        elif t.kind == A.NOT:
            stack.append(t.args[0])
    return out


class Explored:
    """Reading words on an automaton explored on demand: the loops :class:`Automaton` and
    :class:`tsc_core.clocks.ClockedAutomaton` share. A subclass keeps ``rows[s]`` (``letter &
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
        self, terms: Sequence[A.Term], n_bits: int, memo: dict | None = None, max_states: int = MAX_STATES,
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

    clocked = False  #: durations on clocks (tsc_core.clocks.ClockedAutomaton) or not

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


class Search:
    """Fewest further letters after which a term is nullable, memoised per term (see module doc)."""

    def __init__(self, memo: dict, max_nodes: int = MAX_SEARCH, max_mixed: int = MAX_MIXED_BITS,
                 blame: Blame = no_blame, names: Sequence[str] = ()) -> None:
        self.names = tuple(names)
        self.memo = memo
        self.max_nodes = max_nodes
        self.max_mixed = max_mixed
        self.blame = blame
        self.dist: dict[A.Term, float] = {A.E_EMPTY: INF}
        self._branched: dict[int, int] = {}  # mixed-bit masks branched on -> how often (for the blame)

    def successors(self, u: A.Term) -> set[A.Term]:
        """Derivatives of ``u`` by the letters that can be best: only the mixed bits branch."""
        return set(self.moves(u).values())

    def cost(self, u: A.Term) -> int:
        """A lower bound of the work of expanding ``u``: the derivatives :meth:`moves` computes (2 to
        the number of mixed bits; raises beyond ``max_mixed``). The search's work is the number of
        terms its derivatives combine (:data:`tsc_core.automata.WORK`), so the budget bounds time."""
        mixed = u.front & u.pos & u.neg
        m = mixed.bit_count()
        if m > self.max_mixed:
            self.moves(u)
        if mixed:
            self._branched[mixed] = self._branched.get(mixed, 0) + 1
        return 1 << m

    def _search_blame(self, g: A.Term) -> str:
        """The nodes the search branched on most (views occurring both negated and not), else the
        chart's blame."""
        if not self._branched:
            return self.blame([g])
        count: dict[int, int] = {}
        for mask, k in self._branched.items():
            for b in bits_of(mask):
                count[b] = count.get(b, 0) + k
        top = sorted(count, key=lambda b: (-count[b], b))[:6]
        names = ", ".join(repr(self.names[b]) if b < len(self.names) else str(b) for b in top)
        return f"nodes {names} (they occur both negated and not, so the search branches on their values)"

    def moves(self, u: A.Term) -> dict[int, A.Term]:
        """Letter -> derivative for the letters that can be best (see :meth:`successors`)."""
        f = u.front
        base = f & u.pos & ~u.neg
        mixed = bits_of(f & u.pos & u.neg)
        if len(mixed) > self.max_mixed:
            raise A.TooLargeError(
                f"{len(mixed)} views occur both negated and not at one state (at most {self.max_mixed},"
                f" the budget max_mixed): nodes {', '.join(repr(self.names[b]) if b < len(self.names) else str(b) for b in mixed)}"
            )
        out = {}
        for m in range(1 << len(mixed)):
            letter = base
            for j, b in enumerate(mixed):
                if m >> j & 1:
                    letter |= 1 << b
            out[letter] = A.derive(u, letter, self.memo)
        return out

    def word(self, g: A.Term) -> list[int] | None:
        """A shortest continuation (letters) after which ``g`` is nullable, or None."""
        d = self.distance(g)
        if d == INF:
            return None
        out, u = [], g
        while not u.nullable:
            for letter, v in self.moves(u).items():
                if self.distance(v) == d - 1:
                    out.append(letter)
                    u, d = v, d - 1
                    break
            else:  # pragma: no cover - the distances are exact
                raise AssertionError("no successor one step closer")
        return out

    def distance(self, g: A.Term) -> float:
        hit = self.dist.get(g)
        if hit is not None:
            return hit
        dist = self.dist
        parent: dict[A.Term, A.Term | None] = {g: None}
        frontier, depth, best, best_node, work0 = [g], 0, INF, None, A.WORK[0]
        while frontier and depth < best:
            nxt: list[A.Term] = []
            for u in frontier:
                known = dist.get(u)
                if known is not None:
                    if depth + known < best:
                        best, best_node = depth + known, u
                    continue
                if u.nullable:
                    best, best_node = depth, u
                    dist[u] = 0.0
                    break
                expanded = A.WORK[0] - work0 + self.cost(u)  # what was done, and what u will cost
                if expanded > self.max_nodes:
                    raise A.TooLargeError(
                        f"the search for a satisfying continuation exceeds {self.max_nodes} units of work (the"
                        f" budget max_search: terms combined by its derivatives); responsible:"
                        f" {self._search_blame(g)}"
                    )
                for v in self.successors(u):
                    if v not in parent:
                        parent[v] = u
                        nxt.append(v)
            frontier = nxt
            depth += 1
        if best == INF:
            for u in parent:  # everything reachable was explored: nothing reaches the target
                dist[u] = INF
            return INF
        # the parent path from g to best_node is a shortest one: every node on it is exact
        path = []
        u = best_node
        while u is not None:
            path.append(u)
            u = parent[u]
        for i, u in enumerate(reversed(path)):
            dist.setdefault(u, best - i)
        return best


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
    ``(premise, violated, history)`` (see :mod:`tsc_core.monitor`). "Can hold" is whether some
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

    def hold_goal(self, s: int) -> A.Term:
        """The term nullable after exactly the continuations that make the chart hold."""
        t = self.auto.terms[s]
        return A.compl(t[1]) if self.is_pc else t[0]

    def target_goal(self, s: int) -> A.Term:
        """The term nullable after exactly the continuations that reach the progress target."""
        t = self.auto.terms[s]
        return A.inter((t[0], A.compl(t[1]))) if self.is_pc else t[0]

    def _searched(self, s: int, goal: A.Term, which: int) -> float:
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


def duration_blame(names: Sequence[str], nodes: dict, dt: float | None) -> Blame:
    """A :data:`Blame` naming the node of the bit most responsible for a too-large state.

    ``names[bit]`` is the node name of a letter bit; ``nodes`` maps names to their Node (with
    duration bounds). A node with a duration bound whose counter occurs most often is named with
    its bound in seconds and samples; without durations, the node occurring in most positions.
    """

    def blame(terms: Iterable[A.Term]) -> str:
        count: dict[int, int] = {}
        for t in leaves(terms):
            bit = t.args[0]
            count[bit] = count.get(bit, 0) + 1
        if not count:
            return "the chart"

        def timed(bit: int) -> bool:
            n = nodes.get(names[bit])
            return n is not None and (n.min_duration is not None or n.max_duration is not None)

        with_d = [b for b in count if timed(b)]
        if with_d:
            bit = max(with_d, key=lambda b: (count[b], -b))
            n = nodes[names[bit]]
            bounds = ", ".join(
                f"{k} {getattr(n, k)} s = {getattr(n, k) / dt:g} samples at dt = {dt:g} s"
                for k in ("min_duration", "max_duration")
                if getattr(n, k) is not None and dt
            )
            return f"node {names[bit]!r} ({bounds}): {count[bit]} counters of it are open at once"
        bit = max(count, key=lambda b: (count[b], -b))
        return f"node {names[bit]!r}: it is in progress at {count[bit]} positions of the chart at once"

    return blame
