"""Premise-consequence charts online with a duration-bounded consequence beside a future other
than ``true`` (:class:`BoundedPC`, for :class:`tsc_core.robust_online.OnlineRobustness`): a window,
or (issue 26 stop 32) the negation of one.

The running value of ``(H, F, W)`` after ``n`` samples is ``-max_m min(h[m], rob(F, [m, n)),
-rob(W, [m, n)))``, ``h`` the history's running value, ``F`` a future the max-min automata of
:mod:`tsc_core.robust_nfa` cover and ``W`` a window (a node with duration bounds ``lo..hi``
samples, ``true``, or a concurrency of them: one margin, the min of its nodes'). ``-rob(W, [m,
n))`` is ``+inf`` while the age ``n - m`` is outside ``lo..hi`` and ``N(m, n) = max(-v[m:n])``
inside, so the starts fall into three bands by age: younger than ``lo`` and older than ``hi``
(each gives the future's value from it), and within the bounds (the future's value with ``N``).

Per start two vectors over the future's automaton states (and a weight entry), ``B0`` (the best
run's value) and ``B1`` (its min with ``N``), follow one max-min linear map per sample: a state
``t`` reads ``x_t`` and takes the best of its predecessors, and ``B1`` also takes ``B0``'s
predecessors cut by this sample's ``-v``. Max-min maps distribute over max, so a band's value is
the map applied to the max of its members: each band is a queue of starts on two stacks whose
front keeps the maps' product since it was filled (:class:`_Band`). A start moves from band to
band as it ages, one per sample at most, so the work per sample is a few products of matrices of
the automaton's size, whatever the sample rate. Every entry is a min or a max of the input
margins, so the value is exact.

A negated window ``not W`` as the consequence (``negated``): ``-rob(not W, [m, n)) = rob(W, [m,
n))`` is ``-inf`` outside the bounds and ``min(v[m:n])`` within, so only the band within the
bounds counts, and there the future's value with the window's running minimum: ``B1`` is then a
second copy of the automaton whose states read ``min(x_t, v)`` from the start's weight (no
``B0 -> B1`` entries), and the starts older than the upper bound are dropped.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .robust import _window_like
from .robust_nfa import build, nfa_ok
from .robust_scan import INF
from .syntax import charts as C

__all__ = ["BoundedPC", "bounded_ok"]


_MAX = np.maximum.reduce  # the ufunc's own reduce: no ndarray.max wrapper per call


def _mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Max-min product: ``(A B)[i, j] = max_k min(A[i, k], B[k, j])``."""
    return _MAX(np.minimum(A[:, :, None], B[None, :, :]), axis=1)


def _mv(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    return _MAX(np.minimum(A, v), axis=1)


class _Band:
    """Starts whose vectors all follow the same maps, oldest out first. ``push`` a start's vector
    now, ``apply`` this sample's map to every member, ``pop`` the oldest's vector now, ``value``
    the max over the members. The back stack keeps its members' max (mapped eagerly) and the
    pushes and maps in order; the front, filled from the back when it runs empty, keeps each
    member's vector at that time, the running maxima of the younger ones, and the product of the
    maps since."""

    def __init__(self, d: int, keep: bool = True) -> None:
        self.d, self.keep = d, keep  # keep=False: nothing is popped (the pushes and maps are not kept)
        self.back: list = []  # vectors (1-D) and maps (2-D) in order
        self.back_max = np.full(d, -INF)
        self.back_n = 0
        self.front: list[np.ndarray] = []  # the oldest last
        self.front_max: list[np.ndarray] = []  # [j]: the max of front[0..j]
        self.P: np.ndarray | None = None  # the maps since the front was filled (None: none)

    def __len__(self) -> int:
        return self.back_n + len(self.front)

    def push(self, v: np.ndarray) -> None:
        if self.keep:
            self.back.append(v)
        np.maximum(self.back_max, v, out=self.back_max)
        self.back_n += 1

    def apply(self, A: np.ndarray) -> None:
        if self.back_n:
            if self.keep:
                self.back.append(A)
            self.back_max = _mv(A, self.back_max)
        if self.front:
            self.P = A if self.P is None else _mm(A, self.P)

    def pop(self) -> np.ndarray:
        assert self.keep, "a band that keeps nothing pops nothing"
        if not self.front:
            Q, vs = None, []
            for item in reversed(self.back):
                if item.ndim == 2:
                    Q = item if Q is None else _mm(Q, item)
                else:
                    vs.append(item if Q is None else _mv(Q, item))
            self.front = vs  # newest first, the oldest last
            self.front_max = list(np.maximum.accumulate(np.array(vs), axis=0))
            self.back, self.back_max, self.back_n, self.P = [], np.full(self.d, -INF), 0, None
        v = self.front.pop()
        self.front_max.pop()
        return v if self.P is None else _mv(self.P, v)

    def value(self) -> np.ndarray:
        out = self.back_max
        if self.front:
            f = self.front_max[-1] if self.P is None else _mv(self.P, self.front_max[-1])
            out = np.maximum(out, f)
        return out


class BoundedPC:
    """The running robustness of ``(H, F, W)`` as the module doc says: ``F`` a future that
    :func:`tsc_core.robust_nfa.nfa_ok` accepts, ``W`` a window of bounds ``lo..hi`` samples (``hi``
    None: no upper bound) whose margin is the min over the views ``js`` (none: ``true``);
    ``history``: the history's stream, read forward; ``negated``: the consequence is ``not W``."""

    def __init__(self, history, future, lo: int, hi: int | None, js: list[int], index: Mapping[str, int],
                 negated: bool = False) -> None:
        self.history, self.h, self.negated = history, -INF, negated
        a = build(future)
        S = self.S = len(a.names)
        self.reads = [[index[nm] for nm in ns] for ns in a.names]
        self.js = js
        self.d = d = 2 * (S + 1)  # B0 over the states and the weight entry S, then B1 likewise
        r0, c0, t0 = [], [], []  # B0 -> B0 and B1 -> B1 (value x_t); B0 -> B1 (value min(x_t, q))
        for s, t in set(a.trans) | {(S, t) for t in a.init} | {(t, t) for t in range(S)}:
            r0.append(t)
            c0.append(s)
            t0.append(t)
        r0, c0, t0 = np.array(r0), np.array(c0), np.array(t0)
        self.i00 = (r0, c0)
        self.i11 = (r0 + S + 1, c0 + S + 1)
        self.i01 = (r0 + S + 1, c0)
        self.t0 = t0
        self.final0 = np.array(a.final)
        self.final1 = self.final0 + S + 1
        self.cap_young = lo - 1
        self.cap_within = 0 if hi is not None and hi < lo else None if hi is None else hi - lo + 1
        self.young, self.within = _Band(d), _Band(d, keep=self.cap_within is not None)  # no hi: none leaves
        self.old = np.full(d, -INF)

    def _map(self, m) -> np.ndarray:
        x = np.array([min([m[j] for j in ns], default=INF) for ns in self.reads])
        v = min([m[j] for j in self.js], default=INF)
        A = np.full((self.d, self.d), -INF)
        xt = x[self.t0]
        A[self.i00] = xt
        if self.negated:  # B1: the automaton reading min(x_t, v) from the start (rob(W) within the bounds)
            A[self.i11] = np.minimum(xt, v)
        else:  # B1: B0 cut by the largest -v since it entered (-rob(W) within the bounds)
            A[self.i11] = xt
            A[self.i01] = np.minimum(xt, -v)
        return A

    def step(self, w: float, m) -> float:
        """One sample (``w`` is unused: the starts are weighted by the history)."""
        A = self._map(m)
        v = np.full(self.d, -INF)
        v[self.S] = self.h  # the start at this sample, before it reads it
        if self.negated:
            v[2 * self.S + 1] = self.h
        self.young.push(v)
        self.young.apply(A)
        self.within.apply(A)
        if not self.negated:  # negated: a start outside the bounds gives -inf, so the old are dropped
            self.old = _mv(A, self.old)
        while len(self.young) > self.cap_young:  # aged lo: into the bounds
            u = self.young.pop()
            if self.cap_within == 0:
                if not self.negated:
                    np.maximum(self.old, u, out=self.old)
            else:
                self.within.push(u)
        while self.cap_within and len(self.within) > self.cap_within:  # past hi
            u = self.within.pop()
            if not self.negated:
                np.maximum(self.old, u, out=self.old)
        g = _MAX(self.within.value()[self.final1])
        if not self.negated:
            g = max(g, _MAX(np.maximum(self.young.value(), self.old)[self.final0]))
        self.h = self.history.step(INF, m)
        return -float(g)


def bounded_ok(chart) -> bool:
    """Is ``chart`` a premise-consequence chart for :class:`BoundedPC`: the future an automaton
    (:func:`tsc_core.robust_nfa.nfa_ok`), the consequence a window (a node with any bounds,
    ``true``, or a concurrency of them) or the negation of one? (The history is the caller's to
    check.)"""
    if not isinstance(chart, C.PremiseConsequence) or not nfa_ok(chart.future):
        return False
    x = chart.consequence
    return _window_like(x.part if isinstance(x, C.Not) else x)
