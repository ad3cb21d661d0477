"""Full tables for charts the monitors would step lazily: explore over the letters a state can produce.

Owns :func:`feasible_letters` and :func:`tabulate`. A chart with many views has no full table
(``CompiledChart.uses_table`` is False: the table over all ``2**k`` letters is too large), so
:class:`tsc_core.semantics.bank.MonitorBank` would step it on its lazy automaton, at several times the cost
of a table lookup. But most of the ``2**k`` letters cannot occur: views are built from comparison
atoms over the same few state variables (``a.x + 4 < works.x_min`` and ``a.x + 4 >= works.x_min``
never hold together). :func:`feasible_letters` computes which letters some real-valued state can
produce: the chart's linear atoms of difference form (``x_p - x_q`` or ``x_p`` against a constant,
up to a common factor) are grouped into independent groups of shared variables, every truth
assignment of a group is checked for consistency as a system of difference constraints (strict and
non-strict; a cycle of negative weight, or of weight 0 through a strict edge, refutes it), and all
other atoms count as free. :func:`tabulate` explores the chart's lazy automaton from every state
it has over these letters (a breadth-first closure; ``Automaton.step``, so states keep the lazy
numbering and every ``CompiledChart.*_of`` accessor still applies), and returns a ``(S, 2**k)``
table in which every cell the automaton knows is filled (a cell is known when its ``letter &
front`` key has been derived) and the others are -1, with per-state status, holds and can_hold.

Exactness does not depend on the feasibility analysis: a letter it missed (float rounding at a
boundary, an atom it could not analyse) meets a -1 cell, and the bank then derives it on the lazy
automaton (and, should that lead to a state beyond the table, steps the chart lazily from then on).
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .compiled import CompiledChart

__all__ = ["MAX_CELLS", "MAX_GROUP_ATOMS", "MAX_LETTERS", "Tabulated", "consistent", "feasible_letters", "tabulate"]

#: Most atoms of one group of shared variables whose assignments are enumerated (others: free).
MAX_GROUP_ATOMS = 16
#: Most atom assignments (product over the groups) turned into letters; beyond it: no table.
MAX_LETTERS = 1 << 18
#: Most (state, letter) cells a tabulation may derive; beyond it: no table.
MAX_CELLS = 1 << 18
#: Most states a table may have.
MAX_STATES = 4096


@dataclass(frozen=True)
class Tabulated:
    """A chart's automaton tabulated over its feasible letters (states in the lazy numbering).

    ``table`` ``(S, 2**k)`` int32 (-1: not derived), ``status`` / ``holds`` / ``can_hold`` ``(S,)``,
    ``letters``: the feasible letters it was explored over.
    """

    table: np.ndarray
    status: np.ndarray
    holds: np.ndarray
    can_hold: np.ndarray
    letters: np.ndarray

    @property
    def n_states(self) -> int:
        return self.table.shape[0]


def _difference(w: np.ndarray, c: float):
    """``(p, q, k)`` with ``margin / |s| = x_p - x_q + k`` (q or p = -1 for the constant 0), or None."""
    nz = np.flatnonzero(w)
    if len(nz) == 1:
        s = w[nz[0]]
        return (int(nz[0]), -1, c / s) if s > 0 else (-1, int(nz[0]), c / -s)
    if len(nz) == 2 and w[nz[0]] == -w[nz[1]]:
        s = w[nz[0]]
        p, q = (int(nz[0]), int(nz[1])) if s > 0 else (int(nz[1]), int(nz[0]))
        return p, q, c / abs(s)
    return None


def consistent(n: int, edges: Sequence[tuple[int, int, float, bool]]) -> bool:
    """Do ``x_u - x_v < k`` (strict) / ``<= k`` constraints over nodes ``0..n-1`` have a real solution?"""
    inf = (float("inf"), False)
    d = [[inf] * n for _ in range(n)]
    for i in range(n):
        d[i][i] = (0.0, False)
    for u, v, k, strict in edges:  # x_u - x_v <= k: the path v -> u has weight k
        cur = d[v][u]
        if k < cur[0] or (k == cur[0] and strict and not cur[1]):
            d[v][u] = (k, strict)
    for m in range(n):
        dm = d[m]
        for i in range(n):
            dim = d[i][m]
            if dim[0] == float("inf"):
                continue
            di = d[i]
            for j in range(n):
                dmj = dm[j]
                if dmj[0] == float("inf"):
                    continue
                k, s = dim[0] + dmj[0], dim[1] or dmj[1]
                cur = di[j]
                if k < cur[0] or (k == cur[0] and s and not cur[1]):
                    di[j] = (k, s)
        for i in range(n):
            k, s = d[i][i]
            if k < 0 or (k == 0 and s):
                return False
    return True


def feasible_letters(lt, chart: int) -> np.ndarray | None:
    """Sorted letters of chart ``chart`` of a :class:`tsc_core.evaluation.letters.Letters` that some real
    state can produce (an over-approximation, see the module docstring); None beyond the budgets."""
    views = [lt.views[j] for j in lt.chart_views[chart]]
    atoms = list(dict.fromkeys(a for v in views for a in v.atoms))
    diff, free = {}, []
    for a in atoms:
        form = lt.linear_form.get(a)
        d = None if form is None else _difference(*form)
        if d is None:
            free.append(a)
        else:
            diff[a] = (d, not _strict(lt, a))  # (difference, non-strict)
    # groups of atoms sharing variables (union-find over the buffer columns)
    parent: dict[int, int] = {}

    def find(u: int) -> int:
        while parent.setdefault(u, u) != u:
            u = parent[u]
        return u

    for (p, q, _), _ns in diff.values():
        cols = [c for c in (p, q) if c >= 0]
        for c in cols[1:]:
            parent[find(c)] = find(cols[0])
    groups: dict[int, list] = {}
    for a, ((p, q, _), _ns) in diff.items():
        groups.setdefault(find(p if p >= 0 else q), []).append(a)
    parts = []  # per group: (atoms, feasible assignments (m, len(atoms)) bool)
    for members in groups.values():
        if len(members) > MAX_GROUP_ATOMS:
            free += members
            continue
        cols = sorted({c for a in members for c in diff[a][0][:2] if c >= 0})
        node = {c: i + 1 for i, c in enumerate(cols)}
        node[-1] = 0
        ok = []
        for bits in itertools.product((False, True), repeat=len(members)):
            edges = []
            for a, val in zip(members, bits):
                (p, q, k), non_strict = diff[a]
                # the atom is x_p - x_q + k > 0 (>= 0 when non-strict): x_q - x_p < k (<= k)
                if val:
                    edges.append((node[q], node[p], k, not non_strict))
                else:  # x_q - x_p >= k (> k): x_p - x_q <= -k (< -k)
                    edges.append((node[p], node[q], -k, non_strict))
            if consistent(len(cols) + 1, edges):
                ok.append(bits)
        parts.append((members, np.array(ok, dtype=bool).reshape(-1, len(members))))
    for a in free:
        parts.append(([a], np.array([[False], [True]])))
    total = 1
    for _, ok in parts:
        total *= len(ok)
    if total > MAX_LETTERS:
        return None
    values = np.zeros((total, len(lt.atoms)), dtype=bool)
    rep = total
    for members, ok in parts:  # the product of the groups' assignments, as in itertools.product
        rep //= len(ok)
        cols = [lt.atom_index[a] for a in members]
        values[:, cols] = np.tile(np.repeat(ok, rep, axis=0), (total // (rep * len(ok)), 1))
    _, letters = lt.views_letters(values)
    return np.unique(letters[:, chart])


def _strict(lt, atom) -> bool:
    i = lt.atom_index[atom]
    return bool(lt._strict[i]) if i < lt.n_cmp else True


def tabulate(compiled: CompiledChart, letters: np.ndarray) -> Tabulated | None:
    """Explore ``compiled``'s lazy automaton over ``letters`` from every state it has; None when
    the closure exceeds :data:`MAX_STATES` states or :data:`MAX_CELLS` derived cells, or when the
    automaton keeps clocks (durations on clocks, :mod:`tsc_core.semantics.clocks`)."""
    auto = compiled.auto
    if getattr(auto, "clocked", False) or not hasattr(auto, "rows"):
        return None  # durations on clocks: a state is not a finite row of letters
    k = len(compiled.views)
    todo = deque(range(auto.n_states))
    seen = set(todo)
    cells = 0
    alphabet = letters.tolist()
    while todo:
        s = todo.popleft()
        keys = {a & auto.front[s] for a in alphabet}
        cells += len(keys)
        if cells > MAX_CELLS:
            return None
        for key in keys:
            n = auto.step(s, key)
            if n not in seen:
                if len(seen) >= MAX_STATES:
                    return None
                seen.add(n)
                todo.append(n)
    S = auto.n_states
    all_letters = np.arange(1 << k, dtype=np.int64)
    table = np.full((S, 1 << k), -1, dtype=np.int32)
    for s in range(S):
        row = auto.rows[s]
        keys = (all_letters & auto.front[s]).tolist()
        table[s] = [row.get(key, -1) for key in keys]
    states = np.arange(S)
    return Tabulated(
        table,
        compiled.status_of(states).astype(np.int64),
        compiled.holds_of(states).astype(bool),
        compiled.can_hold_of(states).astype(bool),
        letters,
    )
