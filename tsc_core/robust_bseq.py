"""A duration-bounded window beside a sequence or a negated window, both ends free: robustness from weighted starts.

The single pass (:mod:`tsc_core.robust`) reads a part with both ends free as a transfer ``out[e] =
max_b min(w[b], rob(X, [b, e)))`` from a weight per start. Stop 36 left to the bisection
``concurrent(B, seq(X, Y))`` with ``B`` a window with duration bounds (a node with bounds, or a
concurrency of nodes and ``true`` with one at least) and ``X``, ``Y`` windows without bounds
(``concurrent(B, seq(N, concurrent(N, N)))``, ``concurrent(B, seq(true, true))``: the most
frequent blocking shapes of ``tests/count_robust_refused.py`` then). ``B``'s bound ``lo..hi``
(samples) is on the whole interval, so it does not spread over the cuts as an unbounded window does
(:func:`tsc_core.robust_nnf.distribute`). Its margins do: ``min(B's margins on [b, e))`` is the min
over the segments of any cut, so with ``x = min(b_m, X's margins)`` and ``y = min(b_m, Y's
margins)`` (``b_m`` the min of ``B``'s nodes' margins, ``+inf`` for ``true``)::

    rob(concurrent(B, seq(X, Y)), [b, e)) = max_{b < m < e} min(x[b:m], y[m:e])  if lo <= e - b <= hi, else -inf

As matrices (the max-min semiring: ``(A B)[p, r] = max_q min(A[p, q], B[q, r])``), on three states
``0`` (not started), ``1`` (in ``X``), ``2`` (in ``Y``), sample ``i`` with start weight ``w[i]`` is
the upper-triangular ``M_i`` with ``M[0, 0] = +inf``, ``M[0, 1] = min(w[i], x[i])``, ``M[1, 1] =
x[i]``, ``M[1, 2] = M[2, 2] = y[i]`` and ``-inf`` elsewhere; the product over the samples ``[s, t]``
holds in ``[0, 1]`` the best start in ``[s, t]`` still in ``X`` at ``t``, in ``[0, 2]`` the best start
and cut with ``Y`` from the cut through ``t``, in ``[1, 2]`` the best ``X* Y+`` over ``[s, t]``. The
starts of ``e`` are ``[e - hi, e - lo]``, the ``D = hi - lo + 1`` samples ending at ``e - lo``, and
after them come the ``L = lo - 1`` samples ``[e - lo + 1, e)`` where no start is admitted. So with
``E`` the product over the window of starts and ``F`` the product over the last ``L`` samples (the
identity for ``L = 0``), each a sliding window of fixed length::

    out[e] = max(min(E[0, 1], F[1, 2]), min(E[0, 2], F[2, 2]))

(the cut after ``e - lo``, or before it). Both windows are van Herk / Gil-Werman: in blocks of
their length, a window is the suffix product of one block times the prefix product of the next, so
two products per sample whatever the length. Every entry of a block's prefix (suffix) products is
a running minimum, a running maximum, or a clamp scan (``p12[j] = clip(p12[j - 1], min(m12[j],
p11[j - 1]), m22[j])``: :func:`tsc_core.robust_scan.scan_low_rows`); the independent scans of one
block size go in one call, three calls in all, so the work per sample does not depend on the
sample rate. As the node transfer, only the samples from the first start that weighs more than
``-inf`` to the last end it can reach are read. Every step is a min or a max of the input floats:
the reference's value exactly (and the bisection's).

:func:`bounded_transfer` takes any such upper-triangular matrices (``M01 <= M11``, ``M02 <= M22``,
``M12 <= M22``), which also covers **windows beside one** ``not V`` (:func:`notwin_split`), ``V`` a
window, a bound on either (``concurrent(not B, N)``, ``concurrent(B, not N)``). With ``a`` the
windows' margins (their min) and ``q = -V``'s, the value on ``[b, e)`` is ``-inf`` outside the
windows' bounds, ``min a[b:e]`` inside them but outside ``V``'s (``-rob(V) = +inf`` there), and
``min(min a[b:e], max q[b:e])`` inside both. So the transfer is the max of node transfers over at
most two ranges of lengths (:func:`lengths`) and, on the lengths inside both bounds, the "hit"
automaton of :func:`hit_transfer`: state 1 before the sample that reads ``q``, state 2 from it on,
``M01 = min(w, a)``, ``M02 = min(w, a, q)`` (the hit at the start), ``M11 = M22 = a``, ``M12 =
min(a, q)``; the best run takes the largest ``q``. Online, :class:`BSeqStream` keeps both windows
on two stacks each (amortised two 5-entry products per sample), for either automaton. A sequence of
three or more parts beside the bound, and windows beside a sequence and one ``not V``
(:func:`seqnot_split`, ``concurrent(seq(A, B), not (C for 2 s))``), are the same sliding products
of a longer upper-triangular automaton (:mod:`tsc_core.robust_chain`, stop 38; the lengths outside
``V``'s bounds as here). Not covered (left to the bisection): a sequence with bounded or negated parts.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np

from .robust_chain import block_rows, chain_transfer, rev_acc, shift_rows
from .robust_nnf import free_window, is_window
from .robust_scan import INF, scan_low_rows
from .syntax import charts as C

__all__ = ["BSeqStream", "bounded_transfer", "bseq_ok", "bseq_run", "bseq_split", "bseq_transfer", "hit_transfer",
           "lengths", "notwin_split", "seqnot_split"]


def bseq_split(x) -> tuple[tuple, C.Seq] | None:
    """``(windows, seq(X1..Xk))`` if ``x`` is a concurrency of windows, one at least with a duration
    bound, and one sequence (``k >= 2``; ``k >= 3``: :mod:`tsc_core.robust_chain`) of windows without
    bounds; else None."""
    if not isinstance(x, C.Concurrent):
        return None
    wins = tuple(p for p in x.parts if is_window(p))
    rest = [p for p in x.parts if not is_window(p)]
    if len(rest) != 1 or all(free_window(p) for p in wins):  # no bound: the max-min automaton's
        return None
    s = rest[0]
    ok = isinstance(s, C.Seq) and len(s.parts) >= 2 and all(free_window(p) for p in s.parts)
    return (wins, s) if ok else None


def notwin_split(x) -> tuple[tuple, C.BasicChart] | None:
    """``(windows, V)`` if ``x`` is a concurrency of windows (a node among them) and one ``not V``, ``V``
    a window, with a duration bound somewhere (else the max-min automaton's); else None."""
    if not isinstance(x, C.Concurrent):
        return None
    wins = tuple(p for p in x.parts if is_window(p))
    rest = [p for p in x.parts if not is_window(p)]
    if len(rest) != 1 or not isinstance(rest[0], C.Not) or not is_window(rest[0].part):
        return None
    if all(free_window(p) for p in (*wins, rest[0].part)) or not any(True for _ in C.iter_nodes(C.Concurrent(wins))):
        return None
    return wins, rest[0].part


def seqnot_split(x) -> tuple[tuple, C.Seq, C.BasicChart] | None:
    """``(windows, seq(X1..Xk), V)`` if ``x`` is a concurrency of windows (none or more), one sequence
    (``k >= 2``) of windows without bounds and one ``not V``, ``V`` a window, with a duration bound on
    a window or on ``V`` (else the max-min automaton's); else None (:mod:`tsc_core.robust_chain`)."""
    if not isinstance(x, C.Concurrent):
        return None
    wins = tuple(p for p in x.parts if is_window(p))
    seqs = [p for p in x.parts if isinstance(p, C.Seq)]
    nots = [p for p in x.parts if isinstance(p, C.Not) and is_window(p.part)]
    if len(seqs) != 1 or len(nots) != 1 or len(wins) + 2 != len(x.parts):
        return None
    s, v = seqs[0], nots[0].part
    if len(s.parts) < 2 or not all(free_window(p) for p in s.parts) or all(free_window(p) for p in (*wins, v)):
        return None
    return wins, s, v


def bseq_ok(x) -> bool:
    """Is ``x`` what :func:`bseq_run` reads (:func:`bseq_split`, :func:`notwin_split` or :func:`seqnot_split`)?"""
    return bseq_split(x) is not None or notwin_split(x) is not None or seqnot_split(x) is not None


def lengths(lo1: int, hi1: int | None, lo2: int, hi2: int | None) -> tuple[list, tuple | None]:
    """The lengths in ``lo1..hi1`` outside ``lo2..hi2`` (at most two ranges) and those inside (None: none)."""
    out = []
    top = lo2 - 1 if hi1 is None else min(hi1, lo2 - 1)
    if top >= lo1:
        out.append((lo1, top))
    if hi2 is not None and (hi1 is None or max(lo1, hi2 + 1) <= hi1):
        out.append((max(lo1, hi2 + 1), hi1))
    lo, hi = max(lo1, lo2), (hi1 if hi2 is None else hi2 if hi1 is None else min(hi1, hi2))
    return out, ((lo, hi) if hi is None or hi >= lo else None)


def _scans(pairs: list) -> list:
    """:func:`tsc_core.robust_scan.scan_low_rows` of each ``(L, H)`` pair (same shape), in one call."""
    r = len(pairs[0][0])
    out = scan_low_rows(np.concatenate([p[0] for p in pairs]), np.concatenate([p[1] for p in pairs]))
    return [out[i * r : (i + 1) * r] for i in range(len(pairs))]


def _products(A01, A02, A11, A12, A22) -> tuple[dict, dict]:
    """Per row (block), the entries of the prefix products (``M_start .. M_j``) and the suffix
    products (``M_i .. M_end``) of the per-sample matrices (entries ``A01`` ... ``A22``, with
    ``A01 <= A11``, ``A02 <= A22``, ``A12 <= A22``); ``A01`` None: no starts, only ``11``, ``12``, ``22``."""
    p11, p22 = np.minimum.accumulate(A11, axis=1), np.minimum.accumulate(A22, axis=1)
    s11, s22 = rev_acc(np.minimum, A11), rev_acc(np.minimum, A22)
    s22n = shift_rows(s22, INF, -1)
    low = np.minimum(A12, s22n)  # s12[i] = max(min(s12[i + 1], A11[i]), min(A12[i], s22[i + 1])): a clamp, reversed
    pairs = [(np.minimum(A12, shift_rows(p11, INF)), A22), (low[:, ::-1], np.maximum(A11, low)[:, ::-1])]
    if A01 is not None:
        pairs.append((A01, A11))
    got = _scans(pairs)
    pre, suf = {"11": p11, "22": p22, "12": got[0]}, {"11": s11, "22": s22, "12": got[1][:, ::-1]}
    if A01 is not None:
        pre["01"] = p01 = got[2]
        low = np.minimum(shift_rows(p01, -INF), A12)
        pre["02"] = _scans([(low if A02 is None else np.maximum(low, A02), A22)])[0]
        suf["01"] = rev_acc(np.maximum, np.minimum(A01, shift_rows(s11, INF, -1)))
        two = np.minimum(A01, shift_rows(suf["12"], -INF, -1))
        suf["02"] = rev_acc(np.maximum, two if A02 is None else np.maximum(two, np.minimum(A02, s22n)))
    return {k: v.ravel() for k, v in pre.items()}, {k: v.ravel() for k, v in suf.items()}


def bounded_transfer(m01, m02, m11, m12, m22, lo: int, hi: int | None) -> np.ndarray:
    """``out[e]``, ``e = 0..n``: the best run from a start ``b`` with ``lo <= e - b <= hi`` (``hi`` None:
    no upper bound) to state 2 after ``e - 1``, of the per-sample matrices with entries ``m01`` (the
    start's weight in), ``m02`` (None: ``-inf``), ``m11``, ``m12``, ``m22`` (the module doc)."""
    n = len(m11)
    out = np.full(n + 1, -INF)
    live = np.flatnonzero(m01 > -INF if m02 is None else (m01 > -INF) | (m02 > -INF))
    if hi is not None and hi < lo or lo > n or not len(live):
        return out
    b0, end = int(live[0]), (n if hi is None else min(n, int(live[-1]) + hi))
    if b0 > 0 or end < n:  # only the samples from the first start that weighs to the last end it reaches matter
        if end - b0 >= lo:
            cut = (None if a is None else a[b0:end] for a in (m01, m02, m11, m12, m22))
            out[b0 : end + 1] = bounded_transfer(*cut, lo, hi)
        return out
    k = n - lo + 1  # the ends e = lo .. n; t = e - lo the window of starts' last sample
    D = k if hi is None else min(hi - lo + 1, k)
    pre, suf = _products(*(None if a is None else block_rows(a[:k], D, f) for a, f in
                           ((m01, -INF), (m02, -INF), (m11, INF), (m12, INF), (m22, INF))))
    E01, E02 = pre["01"][:k].copy(), pre["02"][:k].copy()
    if k > D:  # t = D .. k - 1: the suffix from s = t - D + 1 times the prefix to t (unless s starts a block)
        s, t = slice(1, k - D + 1), slice(D, k)
        a01 = np.minimum(suf["01"][s], pre["11"][t])
        a02 = np.maximum(np.minimum(suf["01"][s], pre["12"][t]), np.minimum(suf["02"][s], pre["22"][t]))
        a01[D - 1 :: D] = a02[D - 1 :: D] = -INF
        np.maximum(E01[D:], a01, out=E01[D:])
        np.maximum(E02[D:], a02, out=E02[D:])
    L = lo - 1
    if L == 0:
        out[lo:] = E02
        return out
    pre, suf = _products(None, None, *(block_rows(a[1:], L, INF) for a in (m11, m12, m22)))  # position j: sample j + 1
    u, v = slice(0, k), slice(L - 1, L - 1 + k)  # the window [t + 1, t + lo): suffix at t, prefix at t + L - 1
    F12 = np.maximum(np.minimum(suf["11"][u], pre["12"][v]), np.minimum(suf["12"][u], pre["22"][v]))
    F22 = np.minimum(suf["22"][u], pre["22"][v])
    F12[::L], F22[::L] = pre["12"][L - 1 :: L][: len(F12[::L])], pre["22"][L - 1 :: L][: len(F22[::L])]
    out[lo:] = np.maximum(np.minimum(E01, F12), np.minimum(E02, F22))
    return out


def bseq_transfer(w: np.ndarray, x: np.ndarray, y: np.ndarray, lo: int, hi: int | None) -> np.ndarray:
    """``out[e] = max_b min(w[b], max_{b < m < e} min(x[b:m], y[m:e]))`` over the starts with ``lo <= e
    - b <= hi`` (``hi`` None: no upper bound), for ``e = 0..n`` (``-inf`` where there is none)."""
    return bounded_transfer(np.minimum(w, x), None, x, y, y, lo, hi)


def hit_transfer(w: np.ndarray, a: np.ndarray, q: np.ndarray, lo: int, hi: int | None) -> np.ndarray:
    """``out[e] = max_b min(w[b], min a[b:e], max q[b:e])`` over the starts with ``lo <= e - b <= hi``."""
    aq = np.minimum(a, q)
    wa = np.minimum(w, a)
    return bounded_transfer(wa, np.minimum(wa, q), a, aq, a, lo, hi)


def bseq_run(rp, x, w: np.ndarray) -> np.ndarray:
    """The transfer of the chart ``x`` (:func:`bseq_ok` holds) from the weights ``w``; ``rp``: the
    :class:`tsc_core.robust.RobustPass` (its ``window``: margins or None for ``true``, lo, hi; ``node``)."""
    split = bseq_split(x)
    inf = np.full(len(w), INF)
    if split is None and seqnot_split(x) is not None:  # windows, a sequence and not V: by the lengths again
        wins, s, v = seqnot_split(x)
        bm, lo1, hi1 = rp.window(C.Concurrent(wins))
        vm, lo2, hi2 = rp.window(v)
        xs = [inf if m is None else m for m, _, _ in map(rp.window, s.parts)]
        xs = xs if bm is None else [np.minimum(m, bm) for m in xs]
        outside, inside = lengths(lo1, hi1, lo2, hi2)
        outs = [bseq_transfer(w, *xs, lo, hi) if len(xs) == 2 else chain_transfer(w, xs, lo, hi) for lo, hi in outside]
        if inside is not None:
            outs.append(chain_transfer(w, xs, *inside, q=-inf if vm is None else -vm))
        return np.maximum.reduce(outs) if outs else np.full(len(w) + 1, -INF)
    if split is None:  # bounded windows beside not V: by the lengths outside V's bounds and inside
        wins, v = notwin_split(x)
        bm, lo1, hi1 = rp.window(wins[0] if len(wins) == 1 else C.Concurrent(wins))
        vm, lo2, hi2 = rp.window(v)
        outside, inside = lengths(lo1, hi1, lo2, hi2)
        outs = [rp.node(bm, lo, hi, w) for lo, hi in outside]
        if inside is not None:
            outs.append(hit_transfer(w, inf if bm is None else bm, -inf if vm is None else -vm, *inside))
        return np.maximum.reduce(outs) if outs else np.full(len(w) + 1, -INF)
    wins, s = split
    bm, lo, hi = rp.window(wins[0] if len(wins) == 1 else C.Concurrent(wins))
    xs = [inf if m is None else m for m, _, _ in map(rp.window, s.parts)]
    if bm is not None:
        xs = [np.minimum(m, bm) for m in xs]
    if len(xs) == 2:
        return bseq_transfer(w, *xs, lo, hi)
    return chain_transfer(w, xs, lo, hi)


# ---------------------------------------------------------------------------------------------
# Online: the two windows on two stacks each

_ID = (-INF, -INF, INF, -INF, INF)  # (m01, m02, m11, m12, m22) of the identity


def _mul(a: tuple, b: tuple) -> tuple:
    """``a`` then ``b`` (the max-min product of the module doc's upper-triangular matrices)."""
    a01, a02, a11, a12, a22 = a
    b01, b02, b11, b12, b22 = b
    return (max(min(a01, b11), b01), max(b02, min(a01, b12), min(a02, b22)), min(a11, b11),
            max(min(a11, b12), min(a12, b22)), min(a22, b22))


class _Slide:
    """The product of the last ``cap`` elements pushed (None: all of them), amortised O(1)."""

    def __init__(self, cap: int | None) -> None:
        self.cap, self.front, self.items, self.back = cap, [], [], _ID

    def push(self, f: tuple) -> None:
        self.items.append(f)
        self.back = _mul(self.back, f)
        if self.cap is not None and len(self.front) + len(self.items) > self.cap:
            if not self.front:  # the suffix products of the items, the oldest last
                acc = _ID
                for g in reversed(self.items):
                    self.front.append(acc := _mul(g, acc))
                self.items, self.back = [], _ID
            self.front.pop()

    def value(self) -> tuple:
        return _mul(self.front[-1], self.back) if self.front else self.back


class BSeqStream:
    """:func:`bseq_transfer` one sample at a time (for :class:`tsc_core.robust_online.OnlineRobustness`):
    ``step(w, m)`` takes the weight of the start at this sample and the views' margins (bit order)
    and returns ``out`` at the next end. ``jb``: the bounded windows' view indices (bounds ``lo..hi``),
    ``jx`` / ``jy``: those of ``X`` and ``Y`` (empty for ``true``). ``hit``: :func:`hit_transfer`
    instead, ``jx`` the negated window's (``q = -min`` of their margins; ``-inf`` if empty)."""

    def __init__(self, lo: int, hi: int | None, jb: Sequence[int], jx: Sequence[int], jy: Sequence[int] = (),
                 hit: bool = False) -> None:
        self.lo, self.hi, self.jb, self.jx, self.jy, self.hit = lo, hi, list(jb), list(jx), list(jy), hit
        self.starts = _Slide(None if hi is None else hi - lo + 1)
        self.tail, self.delay = _Slide(lo - 1), deque(maxlen=lo)

    def step(self, w: float, m) -> float:
        if self.hi is not None and self.hi < self.lo:
            return -INF
        b = min([m[j] for j in self.jb], default=INF)
        if self.hit:
            q = -min([m[j] for j in self.jx]) if self.jx else -INF
            wb, bq = min(w, b), min(b, q)
            f = (wb, min(wb, q), b, bq, b)
        else:
            x = min(min([m[j] for j in self.jx], default=INF), b)
            y = min(min([m[j] for j in self.jy], default=INF), b)
            f = (min(w, x), -INF, x, y, y)
        self.delay.append(f)  # the last lo samples: the oldest is e - lo, the newest start admitted
        if self.lo > 1:
            self.tail.push(f)  # the last lo - 1 samples, where no start is admitted
        if len(self.delay) < self.lo:
            return -INF
        self.starts.push(self.delay[0])
        E, F = self.starts.value(), self.tail.value()
        return max(min(E[0], F[3]), min(E[1], F[4]))
