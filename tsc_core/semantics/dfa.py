"""The full table of a chart's automaton: every state by every letter, for small charts.

:func:`compile_dfa` explores the derivatives (:func:`tsc_core.semantics.automata.derive`) of a tuple of terms
breadth first into a :class:`DFA`: a ``(states, 2**n_bits)`` array of next states, which the online
monitor and the batched bank step with one lookup per sample, with per-state acceptance of each
term's language and the bits in progress. A state's row is derived only for the letters that
differ on the bits its terms read and then broadcast to all columns. The table has ``2**n_bits``
columns, so its size is bounded (``max_bits``, ``max_states``, ``max_cells``; beyond them a
:class:`tsc_core.semantics.automata.TooLargeError`); :mod:`tsc_core.semantics.lazy` explores the same automaton on
demand for charts of any size, in the same normal form.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .automata import TooLargeError, derive, front_bits
from .terms import Term

__all__ = ["DFA", "compile_dfa"]


@dataclass(frozen=True, eq=False)
class DFA:
    """A complete DFA over ``2**n_bits`` letters tracking several languages at once.

    ``table[s, letter]`` is the next state; ``accept[s, j]`` says whether the word read so far
    is in language ``j``; ``front[s]`` is a bit mask of the leaves in progress. State 0 is the
    initial state (nothing read).
    """

    table: np.ndarray  # (S, 2**n_bits) int32
    accept: np.ndarray  # (S, m) bool
    front: np.ndarray  # (S,) int64
    n_bits: int
    terms: tuple  # per state, the tuple of terms (for debugging)

    @property
    def n_states(self) -> int:
        return self.table.shape[0]

    def coreachable(self, target: np.ndarray) -> np.ndarray:
        """States from which some (possibly empty) continuation reaches ``target``."""
        co = target.copy()
        while True:
            nxt = co | co[self.table].any(axis=1)
            if (nxt == co).all():
                return co
            co = nxt

    def distance(self, target: np.ndarray) -> np.ndarray:
        """Fewest further letters to reach ``target`` (``inf`` if unreachable)."""
        dist = np.where(target, 0.0, np.inf)
        while True:
            nxt = np.minimum(dist, dist[self.table].min(axis=1) + 1.0)
            if (nxt == dist).all():
                return dist
            dist = nxt


def compile_dfa(
    terms: Sequence[Term], n_bits: int, max_states: int = 20000, max_cells: int | None = None, max_bits: int = 20
) -> DFA:
    """Explore the derivatives of a tuple of terms breadth first into a full DFA table.

    The table has ``2**n_bits`` columns, so this is for small charts only; ``max_cells`` bounds the
    number of derivatives computed (the sum over states of ``2**(bits the state reads)``).
    :mod:`tsc_core.semantics.lazy` builds the same automaton on the fly for any size.
    """
    if n_bits > max_bits:
        raise TooLargeError(f"{n_bits} distinct views: at most {max_bits} for a full table")
    cells = 0
    n_letters = 1 << n_bits
    letters = np.arange(n_letters, dtype=np.int64)
    start = tuple(terms)
    index: dict[tuple, int] = {start: 0}
    order: list[tuple] = [start]
    rows: list[np.ndarray] = []
    memo: dict = {}
    spread_cache: dict[int, tuple[list[int], np.ndarray]] = {}
    i = 0
    while i < len(order):
        state = order[i]
        mask = 0
        for t in state:
            mask |= t.mask
        spread = spread_cache.get(mask)
        if spread is None:
            bits = [b for b in range(n_bits) if mask >> b & 1]
            idx = np.zeros(n_letters, dtype=np.int64)
            for j, b in enumerate(bits):
                idx |= ((letters >> b) & 1) << j
            spread = (bits, idx)
            spread_cache[mask] = spread
        bits, idx = spread
        cells += 1 << len(bits)
        if max_cells is not None and cells > max_cells:
            raise TooLargeError(f"the full table needs more than {max_cells} derivatives")
        targets = np.empty(1 << len(bits), dtype=np.int32)
        for a in range(1 << len(bits)):
            letter = 0
            for j, b in enumerate(bits):
                if a >> j & 1:
                    letter |= 1 << b
            nxt = tuple(derive(t, letter, memo) for t in state)
            k = index.get(nxt)
            if k is None:
                k = len(order)
                if k >= max_states:
                    raise TooLargeError(f"the automaton exceeds {max_states} states")
                index[nxt] = k
                order.append(nxt)
            targets[a] = k
        rows.append(targets[idx])
        i += 1
    table = np.stack(rows).astype(np.int32)
    accept = np.array([[t.nullable for t in s] for s in order], dtype=bool).reshape(len(order), len(terms))
    front = np.array([_front_of(s) for s in order], dtype=np.int64)
    return DFA(table, accept, front, n_bits, tuple(order))


def _front_of(state: tuple) -> int:
    out = 0
    for t in state:
        out |= front_bits(t)
    return out
