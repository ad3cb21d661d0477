"""Searches over a chart's derivatives: how far a term is from nullable, and who a refused budget blames.

:mod:`tsc_core.semantics.lazy` explores a chart's automaton; this module answers the questions asked of its
states without enumerating the alphabet (see :mod:`tsc_core.semantics.lazy`'s module doc for why the searches
fix the bits that occur under one polarity and branch only on the mixed ones):

- :class:`Search`: the fewest further letters after which a term is nullable (``inf``: never), by
  breadth-first search over derivatives, memoised per term, with a shortest such word. Its work
  is counted in terms its derivatives combine (:data:`tsc_core.semantics.automata.WORK`) and bounded by
  :data:`MAX_SEARCH`; the views it may branch on at one state by :data:`MAX_MIXED_BITS`.
- :data:`Blame` functions name what a refused budget is due to (:class:`tsc_core.semantics.automata.TooLargeError`):
  :func:`duration_blame` the node whose duration counters are open most often, :func:`no_blame`
  just "the chart". The lazy and the clocked automata and the searches share them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence

from . import automata as A
from . import terms as T

__all__ = ["INF", "MAX_MIXED_BITS", "MAX_SEARCH", "Blame", "Search", "bits_of", "duration_blame", "leaves", "no_blame"]

#: Most work one "can it still hold / how far to the target" search may do (see :meth:`Search.cost`).
MAX_SEARCH = 100_000
#: Most views occurring under both polarities that a search branches on at one state.
MAX_MIXED_BITS = 12

INF = math.inf

#: Names what a too-large state (its terms) is due to, for the message of a refused budget.
Blame = Callable[[Iterable[T.Term]], str]


def no_blame(terms: Iterable[T.Term]) -> str:
    return "the chart"


def bits_of(mask: int) -> list[int]:
    out, b = [], 0
    while mask:
        if mask & 1:
            out.append(b)
        mask >>= 1
        b += 1
    return out


def leaves(terms: Iterable[T.Term], limit: int = 100_000) -> list[T.Term]:
    """The leaf occurrences of some terms (shared subterms once), at most ``limit`` nodes visited."""
    out, seen, stack = [], set(), list(terms)
    while stack and len(seen) < limit:
        t = stack.pop()
        if id(t) in seen:
            continue
        seen.add(id(t))
        if t.kind in (T.LEAF, T.CLK):
            out.append(t)
        elif t.kind == T.CAT:
            stack.extend(t.args)
        elif t.kind in (T.OR, T.AND):
            stack.extend(t.args[0])
        elif t.kind == T.NOT:
            stack.append(t.args[0])
    return out


class Search:
    """Fewest further letters after which a term is nullable, memoised per term (see module doc)."""

    def __init__(self, memo: dict, max_nodes: int = MAX_SEARCH, max_mixed: int = MAX_MIXED_BITS,
                 blame: Blame = no_blame, names: Sequence[str] = ()) -> None:
        self.names = tuple(names)
        self.memo = memo
        self.max_nodes = max_nodes
        self.max_mixed = max_mixed
        self.blame = blame
        self.dist: dict[T.Term, float] = {T.E_EMPTY: INF}
        self._branched: dict[int, int] = {}  # mixed-bit masks branched on -> how often (for the blame)

    def successors(self, u: T.Term) -> set[T.Term]:
        """Derivatives of ``u`` by the letters that can be best: only the mixed bits branch."""
        return set(self.moves(u).values())

    def cost(self, u: T.Term) -> int:
        """A lower bound of the work of expanding ``u``: the derivatives :meth:`moves` computes (2 to
        the number of mixed bits; raises beyond ``max_mixed``). The search's work is the number of
        terms its derivatives combine (:data:`tsc_core.semantics.automata.WORK`), so the budget bounds time."""
        mixed = u.front & u.pos & u.neg
        m = mixed.bit_count()
        if m > self.max_mixed:
            self.moves(u)
        if mixed:
            self._branched[mixed] = self._branched.get(mixed, 0) + 1
        return 1 << m

    def _search_blame(self, g: T.Term) -> str:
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

    def moves(self, u: T.Term) -> dict[int, T.Term]:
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

    def word(self, g: T.Term) -> list[int] | None:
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

    def distance(self, g: T.Term) -> float:
        hit = self.dist.get(g)
        if hit is not None:
            return hit
        dist = self.dist
        parent: dict[T.Term, T.Term | None] = {g: None}
        frontier, depth, best, best_node, work0 = [g], 0, INF, None, A.WORK[0]
        while frontier and depth < best:
            nxt: list[T.Term] = []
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


def duration_blame(names: Sequence[str], nodes: dict, dt: float | None) -> Blame:
    """A :data:`Blame` naming the node of the bit most responsible for a too-large state.

    ``names[bit]`` is the node name of a letter bit; ``nodes`` maps names to their Node (with
    duration bounds). A node with a duration bound whose counter occurs most often is named with
    its bound in seconds and samples; without durations, the node occurring in most positions.
    """

    def blame(terms: Iterable[T.Term]) -> str:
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
