"""A duration-bounded window beside a sequence of unbounded windows, and windows beside such a sequence and a ``not V``:
sliding products of an upper-triangular max-min automaton.

:mod:`tsc_core.robust_bseq` (stop 37) reads ``concurrent(B, seq(X, Y))`` with ``B`` a window with
duration bounds ``lo..hi`` (samples) and ``X``, ``Y`` windows without bounds as sliding max-min
products of 3-state upper-triangular matrices. This module (stop 38) writes the same out for any
upper-triangular automaton (:func:`auto_transfer`) and uses it for two (:func:`chain_edges`):

- ``concurrent(B, seq(X1, ..., Xk))``, each ``Xj`` a window without bounds (``concurrent(B, seq(true,
  N, N))``). With ``x_j = min(b_m, Xj's margins)`` (``b_m`` the min of ``B``'s nodes' margins,
  ``+inf`` for ``true``), the value on ``[b, e)`` is ``max over b = m0 < ... < mk = e of min_j
  min(x_j[m(j-1):m(j)])`` if ``lo <= e - b <= hi``, else ``-inf``. On the ``k + 1`` states ``0``
  (not started), ``j`` (in ``Xj``), sample ``i`` with start weight ``w[i]`` is the bidiagonal
  matrix with diagonal ``+inf``, ``x_j[i]`` and superdiagonal (entry ``[j - 1, j]``) ``min(w[i],
  x_1[i])``, ``x_j[i]``, ``-inf`` elsewhere.
- ``concurrent(W.., seq(X1..Xk), not V)`` on the lengths inside both the windows' and ``V``'s bounds
  (:func:`tsc_core.robust_bseq.seqnot_split` reads the others as the sequence alone): the chain
  times the "hit" of ``q = -V``'s margins, states ``0`` and ``(j, h)`` (``2 j - 1 + h``; ``h``: the
  sample whose ``q`` counts read yet), the last ``(k, 1)``: ``2 k + 1`` states.

A product over samples ``[s, t]`` holds in ``[0, j]`` the best start in ``[s, t]`` with the run in
state ``j`` at ``t``, in ``[p, r]`` the best run from ``p`` to ``r``. As stop 37: ``E`` the product
over the ``D = hi - lo + 1`` samples of admitted starts ending at ``t = e - lo``, ``F`` the product
over the ``L = lo - 1`` samples after it (no start admitted, states ``1..``), both sliding windows
of fixed length, and ``out[e] = max_j min(E[0, j], F[j, f])`` (``f`` the final state; the run is in
``j`` at ``e - lo``). Each window is van Herk / Gil-Werman: in blocks of its length, the suffix
product of one block times the prefix product of the next. A prefix product's diagonal entry is a
running minimum, and for ``r > i``::

    P[i, r](t) = max(min(P[i, r](t - 1), M[r, r](t)), max_{q < r} min(P[i, q](t - 1), M[q, r](t)))

a clamp scan (``clip(v, L, H)`` with ``L`` the second term, ``H = max(M[r, r], L)``,
:func:`tsc_core.robust_scan.scan_low_rows`) reading entries of smaller distance ``q - i``; the
suffix products (``S[p, r](i) = max(min(M[p, p], S[p, r](i + 1)), max_{q > p} min(M[p, q](i), S[q,
r](i + 1)))``) are the same clamp reversed. So the entries of one distance ``r - i``, prefix and
suffix, go into one scan call: ``s - 1`` calls for ``E`` and ``s - 2`` for ``F`` on ``s`` states,
``O(s^2)`` entries per sample, whatever the sample rate. Only min and max of the input floats: the
reference's value exactly. As the node transfer, only the samples from the first start that weighs
more than ``-inf`` to the last end it reaches are read.

Online, :class:`ChainStream` keeps both windows on two stacks each: pushing a sample multiplies the
kept product by the sample's sparse matrix (``O(s * edges)``), the value reads row 0 of ``E`` and
the last column of ``F`` (``O(s^2)`` each), amortised whatever the bound.

Not covered: a sequence with a bounded or negated part, and two ``not``s beside a sequence.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np

from .robust_scan import INF, scan_low_rows

__all__ = ["ChainStream", "auto_transfer", "block_rows", "chain_edges", "chain_transfer", "rev_acc", "shift_rows"]


def block_rows(a: np.ndarray, D: int, fill: float) -> np.ndarray:
    """``a`` in rows (blocks) of ``D``, the last one padded with ``fill``."""
    pad = (-len(a)) % D
    return (np.concatenate([a, np.full(pad, fill)]) if pad else a).reshape(-1, D)


def shift_rows(a: np.ndarray, fill: float, step: int = 1) -> np.ndarray:
    """Per row, the entry before (``step`` 1; ``fill`` first) or after (``step`` -1; ``fill`` last)."""
    out = np.empty_like(a)
    if step == 1:
        out[:, 0], out[:, 1:] = fill, a[:, :-1]
    else:
        out[:, -1], out[:, :-1] = fill, a[:, 1:]
    return out


def rev_acc(f, a: np.ndarray) -> np.ndarray:
    """The running ``f`` (``np.minimum`` / ``np.maximum``) per row from the row's end."""
    return f.accumulate(a[:, ::-1], axis=1)[:, ::-1]


def _scan_pairs(pairs: list) -> list:
    """:func:`tsc_core.robust_scan.scan_low_rows` of each ``(L, H)`` pair (same shape), in one call."""
    r = len(pairs[0][0])
    got = scan_low_rows(np.concatenate([p[0] for p in pairs]), np.concatenate([p[1] for p in pairs]))
    return [got[i * r : (i + 1) * r] for i in range(len(pairs))]


def _triangles(M: dict, s: int, first: int) -> tuple[dict, dict]:
    """Per row (block), the prefix products ``pre[(i, r)]`` and suffix products ``suf[(i, r)]`` of the
    upper-triangular per-sample matrices ``M[(q, r)]`` (absent: ``-inf``), on the states ``first .. s - 1``;
    an absent product entry is ``-inf`` throughout. Entries of one distance ``r - i`` in one scan call."""
    preds = {r: [q for q in range(first, r) if (q, r) in M] for r in range(s)}
    succs = {p: [q for q in range(p + 1, s) if (p, q) in M] for p in range(s)}
    pre = {(i, i): np.minimum.accumulate(M[(i, i)], axis=1) for i in range(first, s)}
    suf = {(i, i): rev_acc(np.minimum, M[(i, i)]) for i in range(first, s)}
    for d in range(1, s - first):
        pairs, keys = [], []
        for i in range(first, s - d):
            r = i + d
            terms = [np.minimum(M[(q, r)], shift_rows(pre[(i, q)], INF if q == i else -INF))
                     for q in preds[r] if (i, q) in pre]
            if terms:
                low = np.maximum.reduce(terms) if len(terms) > 1 else terms[0]
                pairs.append((low, np.maximum(M[(r, r)], low)))
                keys.append((pre, i, r, False))
            terms = [np.minimum(M[(i, q)], shift_rows(suf[(q, r)], INF if q == r else -INF, -1))
                     for q in succs[i] if q <= r and (q, r) in suf]
            if terms:
                low = np.maximum.reduce(terms) if len(terms) > 1 else terms[0]
                pairs.append((low[:, ::-1], np.maximum(M[(i, i)], low)[:, ::-1]))
                keys.append((suf, i, r, True))
        if pairs:
            for (into, i, r, back), v in zip(keys, _scan_pairs(pairs)):
                into[(i, r)] = v[:, ::-1] if back else v
    return pre, suf


def auto_transfer(edges: dict, s: int, lo: int, hi: int | None) -> np.ndarray:
    """``out[e]``, ``e = 0..n``: the best run from a start ``b`` with ``lo <= e - b <= hi`` (``hi`` None:
    no upper bound) from state 0 to state ``s - 1`` after ``e - 1``, of the upper-triangular per-sample
    max-min matrices with entries ``edges[(q, r)]`` (arrays, ``q <= r``, absent: ``-inf``; ``(0, 0)``
    is ``+inf`` and not given; ``(0, r)`` carry the start's weight; ``(r, r)`` given for ``r >= 1``):
    the module doc, for any such automaton."""
    f = s - 1
    n = len(edges[(f, f)])
    out = np.full(n + 1, -INF)
    starts = [a for (q, _), a in edges.items() if q == 0]
    live = np.flatnonzero(np.maximum.reduce(starts) > -INF) if starts else []
    if hi is not None and hi < lo or lo > n or not len(live):
        return out
    b0, end = int(live[0]), (n if hi is None else min(n, int(live[-1]) + hi))
    if b0 > 0 or end < n:  # only the samples from the first start that weighs to the last end it reaches matter
        if end - b0 >= lo:
            out[b0 : end + 1] = auto_transfer({k: a[b0:end] for k, a in edges.items()}, s, lo, hi)
        return out
    m = n - lo + 1  # the ends e = lo .. n; t = e - lo the window of starts' last sample
    D = m if hi is None else min(hi - lo + 1, m)
    M = {k: block_rows(a[:m], D, -INF if k[0] == 0 else INF) for k, a in edges.items()}
    M[(0, 0)] = np.full_like(M[(f, f)], INF)
    pre, suf = _triangles(M, s, 0)
    E = {j: pre[(0, j)].ravel()[:m].copy() for j in range(1, s) if (0, j) in pre}  # E[j]: E[0, j]
    if m > D:  # t = D .. m - 1: the suffix from s = t - D + 1 times the prefix to t (unless s starts a block)
        a, t = slice(1, m - D + 1), slice(D, m)
        for j in E:
            terms = [np.minimum(suf[(0, q)].ravel()[a], pre[(q, j)].ravel()[t]) for q in range(1, j + 1)
                     if (0, q) in suf and (q, j) in pre]
            if terms:
                ej = np.maximum.reduce(terms)
                ej[D - 1 :: D] = -INF
                np.maximum(E[j][D:], ej, out=E[j][D:])
    L = lo - 1
    if L == 0:
        if f in E:
            out[lo:] = E[f]
        return out
    M = {k: block_rows(a[1:], L, INF) for k, a in edges.items() if k[0] > 0}  # position i: sample i + 1
    pre, suf = _triangles(M, s, 1)
    u, v = slice(0, m), slice(L - 1, L - 1 + m)  # the window [t + 1, t + lo): suffix at t, prefix at t + L - 1
    best = np.full(m, -INF)
    for j in E:
        terms = [np.minimum(suf[(j, q)].ravel()[u], pre[(q, f)].ravel()[v]) for q in range(j, s)
                 if (j, q) in suf and (q, f) in pre]
        if (j, f) not in pre or not terms:
            continue
        fj = np.maximum.reduce(terms)
        whole = pre[(j, f)].ravel()[L - 1 :: L]
        fj[::L] = whole[: len(fj[::L])]
        np.maximum(best, np.minimum(E[j], fj), out=best)
    out[lo:] = best
    return out


def chain_edges(w, xs: Sequence, q=None) -> dict:
    """The edges of ``seq(X1..Xk)`` (``xs`` the parts' margins, the bound's min'ed in) from the weights
    ``w`` (arrays, or floats for one sample): states ``0``, ``j``. With ``q`` (``-V``'s margins): the
    product with the hit of ``not V``, states ``0`` and ``(j, h)`` as ``2 j - 1 + h`` (``h``: the
    sample of the largest ``q`` read), the last ``(k, 1)``."""
    mn = np.minimum if isinstance(w, np.ndarray) else min
    k = len(xs)
    if q is None:
        out = {(0, 1): mn(w, xs[0])}
        for j in range(1, k + 1):
            out[(j, j)] = xs[j - 1]
            if j > 1:
                out[(j - 1, j)] = xs[j - 1]
        return out
    wa = mn(w, xs[0])
    out = {(0, 1): wa, (0, 2): mn(wa, q)}
    for j in range(1, k + 1):
        a, n0, n1 = xs[j - 1], 2 * j - 1, 2 * j
        aq = mn(a, q)
        out[(n0, n0)], out[(n0, n1)], out[(n1, n1)] = a, aq, a
        if j > 1:
            p0, p1 = n0 - 2, n1 - 2
            out[(p0, n0)], out[(p0, n1)], out[(p1, n1)] = a, aq, a
    return out


def chain_transfer(w: np.ndarray, xs: Sequence[np.ndarray], lo: int, hi: int | None, q=None) -> np.ndarray:
    """``out[e] = max_b min(w[b], max over cuts of min_j min(xs[j] on its segment))`` over the starts with
    ``lo <= e - b <= hi``; with ``q``: also ``min(.., max q[b:e])`` (:func:`chain_edges`)."""
    return auto_transfer(chain_edges(w, xs, q), len(xs) + 1 if q is None else 2 * len(xs) + 1, lo, hi)


# ---------------------------------------------------------------------------------------------
# Online: the two windows on two stacks each


class _Slide:
    """The product of the last ``cap`` per-sample matrices pushed (None: all of them), amortised; the
    matrices are ``s x s`` lists (rows ``first..s - 1`` read), a sample the values of the fixed edges
    ``(q, r)`` (``edges``, in order)."""

    def __init__(self, cap: int | None, s: int, first: int, edges: Sequence[tuple[int, int]]) -> None:
        self.cap, self.s, self.first = cap, s, first
        self.rows = [[(q, r, i) for i, (q, r) in enumerate(edges) if q >= p] for p in range(s)]  # P times M
        self.left = [(p, q, i) for i, (p, q) in enumerate(edges) if p >= first]  # M times S
        self.front: list = []  # suffix products of the items, the oldest last
        self.items: list = []
        self.back = self._id()

    def _id(self) -> list:
        return [[INF if r == p else -INF for r in range(self.s)] for p in range(self.s)]

    def _times(self, P: list, f: tuple) -> list:
        out = [[-INF] * self.s for _ in range(self.s)]
        for p in range(self.first, self.s):
            row, new = P[p], out[p]
            for q, r, i in self.rows[p]:
                x = row[q]
                v = f[i]
                if v < x:
                    x = v
                if x > new[r]:
                    new[r] = x
        return out

    def _before(self, f: tuple, S: list) -> list:
        out = [[-INF] * self.s for _ in range(self.s)]
        s = self.s
        for p, q, i in self.left:
            row, new, v = S[q], out[p], f[i]
            for r in range(q, s):
                x = row[r]
                if v < x:
                    x = v
                if x > new[r]:
                    new[r] = x
        return out

    def push(self, f: tuple) -> None:
        self.items.append(f)
        self.back = self._times(self.back, f)
        if self.cap is not None and len(self.front) + len(self.items) > self.cap:
            if not self.front:
                acc = self._id()
                for g in reversed(self.items):
                    self.front.append(acc := self._before(g, acc))
                self.items, self.back = [], self._id()
            self.front.pop()

    def row(self, p: int) -> list:
        if not self.front:
            return self.back[p]
        F, B, out = self.front[-1][p], self.back, [-INF] * self.s
        for q in range(p, self.s):
            fq, Bq = F[q], B[q]
            for r in range(q, self.s):
                x = Bq[r] if Bq[r] < fq else fq
                if x > out[r]:
                    out[r] = x
        return out

    def column(self, r: int) -> list:
        B = self.back
        if not self.front:
            return [B[p][r] for p in range(self.s)]
        F, out = self.front[-1], [-INF] * self.s
        for p in range(self.first, self.s):
            Fp, best = F[p], -INF
            for q in range(p, r + 1):
                x = Fp[q] if Fp[q] < B[q][r] else B[q][r]
                if x > best:
                    best = x
            out[p] = best
        return out


class ChainStream:
    """:func:`chain_transfer` of ``concurrent(B, seq(X1..Xk))`` (``jv`` None) or of ``concurrent(B,
    seq(X1..Xk), not V)`` on the lengths inside both bounds one sample at a time (for
    :class:`tsc_core.robust_online.OnlineRobustness`): ``step(w, m)`` takes the weight of the start at
    this sample and the views' margins (bit order) and returns ``out`` at the next end. ``jb``: the
    bounded windows' view indices (bounds ``lo..hi``), ``js``: those of each ``Xj`` (empty for ``true``),
    ``jv``: ``V``'s (``q = -min``; ``-inf`` for ``true``)."""

    def __init__(self, lo: int, hi: int | None, jb: Sequence[int], js: Sequence[Sequence[int]],
                 jv: Sequence[int] | None = None) -> None:
        self.lo, self.hi, self.jb, self.js = lo, hi, list(jb), [list(j) for j in js]
        self.jv = None if jv is None else list(jv)
        self.s = len(js) + 1 if jv is None else 2 * len(js) + 1
        edges = [(0, 0), *chain_edges(0.0, [0.0] * len(js), None if jv is None else 0.0)]  # the dict's order
        self.starts = _Slide(None if hi is None else hi - lo + 1, self.s, 0, edges)
        self.tail, self.delay = _Slide(lo - 1, self.s, 1, edges), deque(maxlen=lo)

    def step(self, w: float, m) -> float:
        if self.hi is not None and self.hi < self.lo:
            return -INF
        b = min([m[j] for j in self.jb], default=INF)
        xs = [min(min([m[j] for j in js], default=INF), b) for js in self.js]
        q = None if self.jv is None else (-min([m[j] for j in self.jv]) if self.jv else -INF)
        f = (INF, *chain_edges(w, xs, q).values())
        self.delay.append(f)  # the last lo samples: the oldest is e - lo, the newest start admitted
        if self.lo > 1:
            self.tail.push(f)  # the last lo - 1 samples, where no start is admitted (the tail reads no edge from 0)
        if len(self.delay) < self.lo:
            return -INF
        self.starts.push(self.delay[0])
        E, last = self.starts.row(0), self.s - 1
        if self.lo == 1:
            return E[last]
        F = self.tail.column(last)
        best = -INF
        for j in range(1, self.s):
            x = E[j] if E[j] < F[j] else F[j]
            if x > best:
                best = x
        return best
