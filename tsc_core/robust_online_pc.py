"""Premise-consequence charts online (:class:`tsc_core.robust_online.OnlineRobustness`): the
negated consequence as a transfer from weighted starts.

The running value of ``(H, F, C)`` after ``now`` is ``-max_m min(h[m], rob(F, [m, now)), -rob(C,
[m, now)))`` over every switching point ``m`` at once, ``h`` the history's running value. Two
streams compute it (:func:`tsc_core.robust_online.online_pc_supported` says which charts):

- with the future ``true``, :class:`PCStream`: ``h`` is the weight of the start at the next
  sample of a transfer of ``-rob(C)`` built from windows (:class:`CoWindow`, :class:`CoTrueThen`,
  :class:`CoThenTrue`: a window's negation is ``+inf`` outside its bounds, else the largest ``-v``
  over its samples, kept per window of starts as a segment aggregate on two stacks);
- with a future the max-min automata of :mod:`tsc_core.robust_nfa` cover, :class:`TrackedPC`:
  the automaton stepped from the weighted starts once per subset of each clause of the negated
  consequence (:func:`neg_clauses`).
"""

from __future__ import annotations

from collections.abc import Mapping

from .robust import _window_like, supported
from .robust_nfa import Neg, build, nfa_ok, unbounded
from .robust_scan import INF
from .syntax import charts as C

__all__ = ["MAX_CLAUSE", "MAX_CLAUSES", "CoFalse", "CoThenTrue", "CoTrueThen", "CoWindow", "PCStream", "TrackedPC",
           "co_ok", "neg_clauses", "tracked_ok"]



def _seg(a: tuple, b: tuple) -> tuple:
    """Two adjacent segments of samples, ``a`` before ``b``, each ``(max w, max q, best)`` where
    ``best`` is the max over pairs ``b <= i`` inside it of ``min(w[b], q[i])``: the segment of both."""
    return (a[0] if a[0] > b[0] else b[0], a[1] if a[1] > b[1] else b[1],
            max(a[2], b[2], a[0] if a[0] < b[1] else b[1]))


_NONE = (-INF, -INF, -INF)


class _SegQueue:
    """The last ``cap`` samples (``w``, ``q``) as one :func:`_seg` aggregate (two stacks: amortised
    O(1) per push); :meth:`push` returns the sample that fell out, if any."""

    def __init__(self, cap: int | None) -> None:
        self.cap = cap
        self.front: list[tuple] = []  # suffix aggregates of the older items, the oldest last
        self.front_items: list[tuple] = []
        self.back_items: list[tuple] = []
        self.back = _NONE

    def __len__(self) -> int:
        return len(self.front_items) + len(self.back_items)

    def push(self, w: float, q: float) -> tuple | None:
        item = (w, q, w if w < q else q)
        self.back_items.append(item)
        self.back = _seg(self.back, item)
        if self.cap is None or len(self) <= self.cap:
            return None
        if not self.front_items:
            acc = _NONE
            for it in reversed(self.back_items):
                acc = _seg(it, acc)
                self.front.append(acc)
            self.front_items = self.back_items[::-1]
            self.back_items, self.back = [], _NONE
        self.front.pop()
        return self.front_items.pop()

    def agg(self) -> tuple:
        return _seg(self.front[-1], self.back) if self.front else self.back


class CoWindow:
    """``out[e] = max_b min(w[b], -rob(X, [b, e)))`` for a window ``X`` (a node, or a concurrency
    of nodes and true: margin ``v``, bounds ``lo..hi``): starts younger than ``lo`` or older than
    ``hi`` give ``w[b]`` (the bound fails, so ``-rob = +inf``), the others the largest
    ``min(w[b], -v[i])`` over their samples ``i`` (two :class:`_SegQueue`: the last ``lo - 1``
    samples, and before them the ``hi - lo + 1`` starts within the bounds)."""

    def __init__(self, lo: int, hi: int | None, js: list[int]) -> None:
        self.js, self.empty = js, hi is not None and hi < lo
        self.young = _SegQueue(lo - 1)
        self.within = _SegQueue(None if hi is None else hi - lo + 1)
        self.old = -INF  # the starts older than hi

    def step(self, w: float, m) -> float:
        js = self.js
        v = INF if not js else m[js[0]] if len(js) == 1 else min(m[j] for j in js)
        if self.empty:  # X never holds: every start gives its weight
            self.old = w if w > self.old else self.old
            return self.old
        out = self.young.push(w, -v)
        if out is not None or self.young.cap == 0:
            gone = self.within.push(*(out[:2] if out is not None else (w, -v)))
            if gone is not None and gone[0] > self.old:
                self.old = gone[0]
        yw, yq, _ = self.young.agg()
        ww, _, best = self.within.agg()
        return max(yw, self.old, best, ww if ww < yq else yq)


class CoTrueThen:
    """Negated ``seq(true, X)``, ``X`` a window: on ``[b, e)`` it is ``-min v[e - lo: e]`` where
    ``b < e - lo`` (the shortest ``X`` at the end is the best cut), else ``+inf``."""

    def __init__(self, lo: int, hi: int | None, js: list[int]) -> None:
        self.js, self.empty = js, hi is not None and hi < lo
        self.last = _SegQueue(lo)  # starts e - lo .. e - 1 (their weights) and the last lo samples
        self.old = -INF

    def step(self, w: float, m) -> float:
        js = self.js
        v = INF if not js else m[js[0]] if len(js) == 1 else min(m[j] for j in js)
        gone = self.last.push(w, -v)
        if self.empty:
            self.old = w if w > self.old else self.old
            return self.old
        if gone is not None and gone[0] > self.old:
            self.old = gone[0]
        yw, yq, _ = self.last.agg()
        return max(yw, self.old if self.old < yq else yq)


class CoThenTrue:
    """Negated ``seq(X, true)``, ``X`` a window: on ``[b, e)`` it is ``-min v[b: b + lo]`` where
    ``b < e - lo`` (the shortest ``X`` at the start is the best cut), else ``+inf``."""

    def __init__(self, lo: int, hi: int | None, js: list[int]) -> None:
        self.js, self.empty = js, hi is not None and hi < lo
        self.last = _SegQueue(lo)
        self.old = -INF

    def step(self, w: float, m) -> float:
        js = self.js
        v = INF if not js else m[js[0]] if len(js) == 1 else min(m[j] for j in js)
        if self.empty:
            self.old = w if w > self.old else self.old
            return self.old
        if len(self.last) == self.last.cap:  # the oldest start b: its lo samples are all here
            b = self.last.front_items[-1] if self.last.front_items else self.last.back_items[0]
            worst = self.last.agg()[1]
            c = b[0] if b[0] < worst else worst
            self.old = c if c > self.old else self.old
        self.last.push(w, -v)
        return max(self.last.agg()[0], self.old)


class CoFalse:
    def step(self, w: float, m) -> float:  # not true: never
        return -INF


def co_ok(x) -> bool:
    """Can :class:`OnlineRobustness` stream ``-rob(x, [b, e))`` from weighted starts?"""
    if isinstance(x, (C.Seq, C.Choice)) and len(x.parts) == 1:
        return co_ok(x.parts[0])
    if _window_like(x):
        return True
    if isinstance(x, C.Concurrent):
        return all(co_ok(p) for p in x.parts)
    if isinstance(x, C.Not):
        return supported(x.part, False)
    if isinstance(x, C.Seq) and len(x.parts) == 2:
        a, b = x.parts
        return isinstance(a, C.TrueChart) and _window_like(b) or _window_like(a) and isinstance(b, C.TrueChart)
    return False



def tracked_ok(chart) -> bool:
    return nfa_ok(chart.future, True) and neg_clauses(chart.consequence) is not None and _tracked_fits(chart)


#: The most clauses, and nodes per clause, of :func:`neg_clauses` the tracked stream keeps.
MAX_CLAUSES, MAX_CLAUSE = 16, 4


def neg_clauses(x) -> list[tuple[frozenset[str], frozenset]] | None:
    """``-rob(x, [m, n))`` as a max over clauses of a min over the clause's nodes of
    ``max(-margin[m:n])`` and over its factors of ``rob(X, [m, n))``, for ``x`` built from nodes
    without duration bounds, ``true`` and ``not X`` (``X`` as :func:`tsc_core.robust_nfa.nfa_ok`
    allows: a factor) by choice (the min of the parts' negations: clauses crossed) and
    concurrency (the max: clauses joined). A clause is ``(nodes, factors)``; ``[]`` is ``-inf``
    (``x`` holds wherever ``true`` does). None outside that fragment or past
    :data:`MAX_CLAUSES` / :data:`MAX_CLAUSE` (nodes per clause)."""
    if isinstance(x, C.TrueChart):
        return []
    if isinstance(x, C.Node):
        return [(frozenset([x.name]), frozenset())] if unbounded(x) else None
    if isinstance(x, C.Not):
        return [(frozenset(), frozenset([x.part]))] if nfa_ok(x.part) else None
    if isinstance(x, C.Seq):
        return neg_clauses(x.parts[0]) if len(x.parts) == 1 else None
    if not isinstance(x, (C.Choice, C.Concurrent)):
        return None
    parts = [neg_clauses(p) for p in x.parts]
    if any(p is None for p in parts):
        return None
    if isinstance(x, C.Concurrent):
        out = [c for p in parts for c in p]
    else:
        out = [(frozenset(), frozenset())]
        for p in parts:
            out = [(a[0] | b[0], a[1] | b[1]) for a in out for b in p]
    out = set(out)  # a clause with more nodes and the same factors is no larger
    out = [c for c in out if not any(d[1] == c[1] and d[0] < c[0] for d in out)]
    out.sort(key=lambda c: (len(c[0]), sorted(c[0]), len(c[1]), repr(sorted(map(repr, c[1])))))
    if len(out) > MAX_CLAUSES or any(len(c[0]) > MAX_CLAUSE for c in out):
        return None
    return out


def _tracked_fits(chart) -> bool:
    """Does each clause's automaton (the future with the clause's factors) fit the state cap?"""
    clauses = neg_clauses(chart.consequence)
    return all(nfa_ok(C.Concurrent((chart.future, *sorted(f, key=repr))), True) for _, f in clauses)


class PCStream:
    """``-max_m min(rob(H, [0, m)), -rob(C, [m, now]))``: the history's running value is the weight
    of the start at the next sample of the negated consequence's transfer."""

    def __init__(self, history, co) -> None:
        self.history, self.co, self.h = history, co, -INF

    def step(self, w: float, m) -> float:
        g = self.co.step(self.h, m)
        self.h = self.history.step(INF, m)
        return -g



class TrackedPC:
    """The running robustness of a premise-consequence chart ``(H, F, C)`` with a future ``F``
    that :func:`nfa_ok` accepts (with ``neg``: a ``not W`` factor, issue 26 stop 35) and a
    consequence whose negation is a max over clauses of a min over
    nodes ``i`` of ``N_i(m, n) = max(-margin_i[m:n])`` (:func:`neg_clauses`):
    ``-max_m min(h[m], rob(F, [m, n)), max_T min_{i in T} N_i(m, n))``, ``h`` the history's running
    value (``history``: its stream, read forward).

    Per clause ``T`` and subset ``U`` of it, and per state ``s`` of ``F``'s automaton, it keeps
    ``B_U[s] = max_m min(h[m], V_m[s], min_{i in U} N_i(m, n))`` (``V_m[s]``: the best run of
    ``F`` from ``m`` now in ``s``; ``B_{}`` is the plain transfer). A sample with margins ``q_i =
    -margin_i`` raises each ``N_i`` to ``max(N_i, q_i)``, and ``min_{i in U} max(N_i, q_i)`` is the
    max over ``U' <= U`` of ``min(min_{i in U'} q_i, min_{i in U - U'} N_i)``, so (min distributes
    over max) ``B_U' = max_{U'} min(min_{U'} q, P_{U - U'})``, ``P`` the automaton step of each
    ``B``; the start at this sample enters through ``B_{}`` alone (its ``N`` are still empty).
    A ``not X`` in the consequence puts ``rob(X, [m, n))`` into its clauses (a factor): it reads the
    same interval as the future from the same start, so the clause's automaton is the product of
    the future's and the factors' (min distributes over max, as for a concurrency).
    Work per sample: ``3 ** |T|`` steps of the automaton per clause, whatever the sample rate.
    """

    def __init__(self, history, future, clauses, index: Mapping[str, int]) -> None:
        self.history, self.h = history, -INF
        self.clauses = []
        for nodes, factors in clauses:
            # the future with the clause's factors: one automaton (a product where there are any)
            part = C.Concurrent((future, *sorted(factors, key=repr))) if factors else future
            a = build(part)
            S = len(a.names)
            # the views each state reads, and its not W factors (stop 35: -min of W's margins)
            names = [[index[nm] for nm in ns if not isinstance(nm, Neg)] for ns in a.names]
            negs = [[[index[k] for k in nm] for nm in ns if isinstance(nm, Neg)] for ns in a.names]
            preds = [[] for _ in range(S)]  # index S: the start at this sample (its weight h)
            for s, t in a.trans:
                preds[t].append(s)
            for t in a.init:
                preds[t].append(S)
            js = [index[nm] for nm in sorted(nodes)]
            full = (1 << len(js)) - 1
            pairs = [[(sub, u ^ sub) for sub in range(u + 1) if sub & u == sub] for u in range(full + 1)]
            B = [[-INF] * (S + 1) for _ in range(full + 1)]  # B[U][s]; B[U][S]: the weight
            self.clauses.append((S, names, negs, preds, list(a.final), js, pairs, B))

    def step(self, w: float, m) -> float:
        """One sample (``w`` is unused: the starts are weighted by the history). Plain floats: the
        automata of a future are small, where numpy's per-call cost would dominate."""
        g = -INF
        for S, names, negs, preds, final, js, pairs, B in self.clauses:
            x = [min([m[j] for j in ns], default=INF) for ns in names]
            for t, gs in enumerate(negs):  # a not W factor of the future: -min of W's margins
                for vs in gs:
                    neg = -min([m[j] for j in vs])
                    x[t] = neg if neg < x[t] else x[t]
            B[0][S] = self.h
            PU = [[min(x[t], max([row[s] for s in preds[t]], default=-INF)) for t in range(S)] for row in B]
            q = [-m[j] for j in js]
            qmin = [min([q[i] for i in range(len(js)) if u >> i & 1], default=INF) for u in range(len(B))]
            for u, row in enumerate(B):
                for t in range(S):
                    best = -INF
                    for sub, rest in pairs[u]:
                        v = qmin[sub] if qmin[sub] < PU[rest][t] else PU[rest][t]
                        best = v if v > best else best
                    row[t] = best
            top = max(B[-1][t] for t in final)
            g = top if top > g else g
        self.h = self.history.step(INF, m)
        return -g
