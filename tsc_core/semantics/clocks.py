"""Durations as clocks: the lazy automaton of a chart with duration bounds, rate independent.

This module owns how duration bounds are *stepped*; :mod:`tsc_core.semantics.terms` owns the terms (its
clock leaf ``CLK``), :mod:`tsc_core.semantics.automata` their normal form (the clocked merge rules),
:mod:`tsc_core.semantics.lazy` the automaton of charts without durations, :mod:`tsc_core.semantics.search` the searches.

A node with ``min_duration`` / ``max_duration`` is the leaf ``p{lo,hi}`` (``lo..hi`` samples of
``p``). Unrolled into sample counts, every sample of an open obligation is a new term, so the
number of automaton states grows with the sample rate (a 2 s bound is 20 states at 10 Hz, 200
at 100 Hz). Here a leaf, once entered, becomes a *clock leaf*: its counts are ``c - x[r]`` for a
clock register ``r`` that counts the samples since the leaf was entered, and the term itself
does not change while the clock runs. Copies of one obligation entered at different samples
are merged (the union of overlapping count intervals takes the oldest clock for ``lo`` and the
youngest for ``hi``), so a state holds a set of possible elapsed times as a union of intervals
and an open obligation is one term whatever the rate. A copy not entered yet (a plain leaf, its
counts constants) merges with entered ones the same way, so the terms written with concrete counts
(``terms[s]``) are exactly the table's state for the same word, in the same normal form.

- A **symbolic state** is a tuple of such terms, registers numbered by age (0 the oldest). Its
  transition by a letter depends on the letter's bits it reads and on comparisons of register
  values with the chart's constants (e.g. "has ``x[r]`` reached ``lo``?"). The derivative is
  computed once under a :class:`tsc_core.semantics.automata.ClockContext` that records every comparison
  made; the result (next symbolic state, which old register each new one continues) is reused
  for every valuation with the same outcomes.
- A **configuration** is a symbolic state plus its register values (samples, exact integers).
  :class:`ClockedAutomaton` numbers configurations with plain integers and offers the interface
  of :class:`tsc_core.semantics.lazy.Automaton` (``step``, ``accept``, ``front``, ``terms``; ``run`` and
  ``run_states`` are the loops of :class:`tsc_core.semantics.lazy.Explored` that both share), so the online
  monitor, :class:`tsc_core.semantics.lazy.LazyTable`, the batched MonitorBank and the offline checks use it
  unchanged. A new configuration costs a dictionary lookup and some
  integer comparisons, not a derivative; ``n_symbolic`` (the symbolic states) does not grow with
  the sample rate.
- ``terms[s]`` is the configuration written back with concrete counts (built on demand): the
  searches of :class:`tsc_core.semantics.search.Search` ("can it still hold", progress distance) run on it.

Durations are measured in samples exactly as before (a segment of ``k`` samples lasts
``k * dt``, :func:`tsc_core.syntax.charts.duration_samples`): the registers count samples, so the
verdicts are the same as with unrolled counts, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from . import automata as A
from . import terms as T
from .lazy import MAX_STATES, Automaton, Explored, term_facts
from .search import Blame, no_blame

#: Most configurations (symbolic state + register values) one clocked automaton may create.
MAX_CONFIGS = 2_000_000


def is_timed(terms: Sequence[T.Term]) -> bool:
    """Does any term carry a duration bound (a count other than ``p+`` / ``p*``)?"""
    return any(t.timed for t in terms)


def automaton(
    terms: Sequence[T.Term], n_bits: int, memo: dict | None = None, max_states: int = MAX_STATES,
    blame: Blame = no_blame, what: str = "the automaton",
) -> Automaton | ClockedAutomaton:
    """The lazy automaton of ``terms``: clocked when a duration bound occurs, plain otherwise."""
    cls = ClockedAutomaton if is_timed(terms) else Automaton
    return cls(terms, n_bits, memo, max_states, blame, what)


def _derive(t: T.Term, letter: int, new: int, ctx: A.ClockContext, memo: dict, local: dict) -> T.Term:
    """The derivative of a term with clock leaves; registers are read from ``ctx.x`` (after the
    step), ``new`` is the register of the leaves entered by this letter."""
    if not t.timed:
        return A.derive(t, letter, memo)
    letter &= t.front
    key = (t, letter)
    hit = local.get(key)
    if hit is not None:
        return hit
    k = t.kind
    if k == T.LEAF or k == T.CLK:
        bit = t.args[0]
        if not letter >> bit & 1:
            r = T.E_EMPTY
        else:
            (cl, rl), (ch, rh) = A.counts(t)
            if rl < 0 and cl > 0:  # a count that had not started starts on the new register (x[new] = 1)
                rl = new
            if rh < 0 and ch != math.inf:
                rh = new
            if rl >= 0 and ctx.le((cl, rl), (0, -1)):
                cl, rl = 0, -1  # lo reached: nullable from now on
            if rh >= 0 and ctx.le((ch, rh), (0, -1)):
                r = T.E_EPS  # hi reached: no further letter
            else:
                r = T.clk(bit, cl, rl, ch, rh)
    elif k == T.CAT:
        a, b = t.args
        r = T.cat(_derive(a, letter, new, ctx, memo, local), b)
        if a.nullable:
            r = A.alt((r, _derive(b, letter, new, ctx, memo, local)))
    elif k == T.OR:
        r = A.alt([_derive(x, letter, new, ctx, memo, local) for x in t.args[0]])
    elif k == T.AND:
        r = A.inter([_derive(x, letter, new, ctx, memo, local) for x in t.args[0]])
    elif k == T.NOT:
        r = T.compl(_derive(t.args[0], letter, new, ctx, memo, local))
    else:  # pragma: no cover - untimed kinds are handled above
        raise AssertionError(k)
    local[key] = r
    return r


def _rename(t: T.Term, to: dict[int, int], memo: dict) -> T.Term:
    """The same term with registers renumbered (an order-preserving map: no normalisation changes)."""
    if not t.regs:
        return t
    hit = memo.get(t)
    if hit is not None:
        return hit
    k = t.kind
    if k == T.CLK:
        bit, cl, rl, ch, rh = t.args
        args = (bit, cl, to[rl] if rl >= 0 else -1, ch, to[rh] if rh >= 0 else -1)
    elif k == T.CAT:
        args = (_rename(t.args[0], to, memo), _rename(t.args[1], to, memo))
    elif k in (T.OR, T.AND):
        args = (frozenset(_rename(x, to, memo) for x in t.args[0]),)
    else:
        args = (_rename(t.args[0], to, memo),)
    r = T.make_term(k, args, t.nullable, t.mask)
    memo[t] = r
    return r


def concrete(t: T.Term, x: Sequence[int], memo: dict) -> T.Term:
    """The term with every clock leaf written as the plain counted leaf it stands for."""
    if not t.regs:
        return t
    hit = memo.get(t)
    if hit is not None:
        return hit
    k = t.kind
    if k == T.CLK:
        bit, cl, rl, ch, rh = t.args
        r = T.leaf(bit, cl - x[rl] if rl >= 0 else cl, (None if ch == math.inf else ch) if rh < 0 else ch - x[rh])
    elif k == T.CAT:
        r = T.cat(concrete(t.args[0], x, memo), concrete(t.args[1], x, memo))
    elif k == T.OR:
        r = A.alt([concrete(c, x, memo) for c in t.args[0]])
    elif k == T.AND:
        r = A.inter([concrete(c, x, memo) for c in t.args[0]])
    else:
        r = T.compl(concrete(t.args[0], x, memo))
    memo[t] = r
    return r


class _Concrete:
    """``terms[s]`` of a clocked automaton: configuration ``s`` with concrete counts, on demand."""

    def __init__(self, auto: ClockedAutomaton) -> None:
        self.auto = auto
        self._cache: dict[int, tuple] = {}

    def __len__(self) -> int:
        return self.auto.n_states

    def __getitem__(self, s: int) -> tuple:
        hit = self._cache.get(s)
        if hit is None:
            auto = self.auto
            memo: dict = {}
            x = auto.values[s]
            hit = tuple(concrete(t, x, memo) for t in auto.symbolic[auto.skel[s]])
            self._cache[s] = hit
        return hit


class ClockedAutomaton(Explored):
    """The automaton of a tuple of terms with duration bounds, on clocks (see the module doc).

    States are configurations (a symbolic state and its register values), numbered from 0 (the
    initial one) in the order they are reached; ``n_symbolic`` counts the symbolic states.
    ``max_states`` bounds the symbolic states, :data:`MAX_CONFIGS` the configurations.
    """

    clocked = True

    def __init__(
        self, terms: Sequence[T.Term], n_bits: int, memo: dict | None = None, max_states: int = MAX_STATES,
        blame: Blame = no_blame, what: str = "the automaton",
    ) -> None:
        self.n_bits = n_bits
        self.memo = {} if memo is None else memo
        self.max_states = max_states
        self.max_configs = MAX_CONFIGS
        self.blame = blame
        self.what = what
        self.symbolic: list[tuple] = []  # symbolic state -> its terms
        self._sym_index: dict[tuple, int] = {}
        self._sym_accept: list[tuple[bool, ...]] = []
        self._sym_front: list[int] = []
        self._trans: dict[tuple[int, int], list[tuple]] = {}  # (symbolic, key) -> [(guards, next, regmap)]
        self._index: dict[tuple, int] = {}
        self.skel: list[int] = []  # configuration -> symbolic state
        self.values: list[tuple[int, ...]] = []  # configuration -> register values (oldest first)
        self.rows: list[dict[int, int]] = []
        self.accept: list[tuple[bool, ...]] = []
        self.front: list[int] = []
        self.terms = _Concrete(self)
        self._config(self._symbolic(tuple(terms)), ())

    @property
    def n_states(self) -> int:
        return len(self.skel)

    @property
    def n_symbolic(self) -> int:
        return len(self.symbolic)

    def _symbolic(self, terms: tuple) -> int:
        k = self._sym_index.get(terms)
        if k is None:
            k = len(self.symbolic)
            if k >= self.max_states:
                raise A.TooLargeError(
                    f"{self.what} exceeds {self.max_states} symbolic states (the budget max_states); responsible:"
                    f" {self.blame(terms)}"
                )
            self._sym_index[terms] = k
            self.symbolic.append(terms)
            accept, front = term_facts(terms)
            self._sym_accept.append(accept)
            self._sym_front.append(front)
        return k

    def _config(self, sym: int, values: tuple[int, ...]) -> int:
        key = (sym, values)
        k = self._index.get(key)
        if k is None:
            k = len(self.skel)
            if k >= self.max_configs:
                raise A.TooLargeError(
                    f"{self.what} exceeds {self.max_configs} clock configurations (the budget MAX_CONFIGS);"
                    f" responsible: {self.blame(self.symbolic[sym])}"
                )
            self._index[key] = k
            self.skel.append(sym)
            self.values.append(values)
            self.rows.append({})
            self.accept.append(self._sym_accept[sym])
            self.front.append(self._sym_front[sym])
        return k

    def _transition(self, sym: int, key: int, x: list[int]) -> tuple[int, tuple[int, ...]]:
        entries = self._trans.setdefault((sym, key), [])
        for guards, nxt, regmap in entries:
            if A.guards_hold(guards, x):
                return nxt, regmap
        new = len(x) - 1
        ctx = A.ClockContext(x)
        local: dict = {}
        A.CLOCK[0] = ctx
        try:
            terms = tuple(_derive(t, key, new, ctx, self.memo, local) for t in self.symbolic[sym])
        finally:
            A.CLOCK[0] = None
        used = 0
        for t in terms:
            used |= t.regs
        regmap = tuple(r for r in range(len(x)) if used >> r & 1)
        if regmap != tuple(range(len(regmap))):
            to = {r: j for j, r in enumerate(regmap)}
            memo: dict = {}
            terms = tuple(_rename(t, to, memo) for t in terms)
        nxt = self._symbolic(terms)
        entries.append((tuple(ctx.guards.items()), nxt, regmap))
        return nxt, regmap

    def step(self, s: int, letter: int) -> int:
        key = letter & self.front[s]
        row = self.rows[s]
        nxt = row.get(key)
        if nxt is None:
            x = [v + 1 for v in self.values[s]]
            x.append(1)
            sym, regmap = self._transition(self.skel[s], key, x)
            nxt = self._config(sym, tuple(x[r] for r in regmap))
            row[key] = nxt
        return nxt
