"""The numpy kernels of the single-pass robustness (:mod:`tsc_core.robust`): the clamp monoid.

A node of a chart read from a weight per start is, per sample, the clamp ``f(y) = min(max(y, l),
h)`` with ``l <= h`` (``l = min(w, m)``, ``h = m``); clamps compose into clamps, so the value of
every prefix is a scan of clamps, and a duration bound of ``lo..hi`` samples is a window of ``hi -
lo + 1`` clamps. This module holds those scans on whole arrays (a blocked Hillis-Steele scan, a
column-wise one across many rows, van Herk / Gil-Werman windows, a sliding minimum) and nothing
of the charts: :mod:`tsc_core.robust` and :mod:`tsc_core.robust_nfa` build on them. Every step is
a min or a max of the input floats, so the values are exact.
"""

from __future__ import annotations

import numpy as np

__all__ = ["INF", "SCAN_BLOCK", "prefix_low", "prefix_scan", "scan_low_rows", "sliding_min", "window_node", "window_not",
           "window_transfer"]

INF = np.inf
#: Block length of the prefix scans (the number of passes per block is its log2).
SCAN_BLOCK = 32


# ---------------------------------------------------------------------------------------------
# The clamp monoid: f(y) = min(max(y, l), h) with l <= h


def _after(l1, h1, l2, h2, need_h: bool = True):
    """(l, h) of ``f2 after f1`` (apply f1 first); ``need_h=False``: h is None."""
    return _clip(l1, l2, h2), (_clip(h1, l2, h2) if need_h else None)


def _clip_fallback(a, lo, hi, out=None):
    out = np.maximum(a, lo, out=out)
    return np.minimum(out, hi, out=out)


#: ``min(max(a, lo), hi)`` in one ufunc call (numpy's clip ufunc; the two-call fallback elsewhere).
_clip = getattr(getattr(getattr(np, "_core", None), "umath", None), "clip", None) or _clip_fallback


def _hs(L: np.ndarray, H: np.ndarray, need_h: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Inclusive scan along axis 1 (Hillis-Steele, log2 of the row length passes): entry j is
    the composition of entries 0..j, entry 0 applied first. ``need_h=False``: only the low ends
    are wanted (the value at ``-inf``), so the last pass skips the high ends."""
    L, H = L.copy(), H.copy()
    k = L.shape[1]
    d = 1
    while d < k:
        l1, h1, l2, h2 = L[:, :-d], H[:, :-d], L[:, d:], H[:, d:]  # new[j] = old[j - d] first, then old[j]
        a = _clip(l1, l2, h2)
        if need_h or 2 * d < k:  # in place: numpy buffers the overlapping operands
            _clip(h1, l2, h2, out=h2)
        L[:, d:] = a
        d *= 2
    return L, H


def _scan(L: np.ndarray, H: np.ndarray, need_h: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Inclusive scan along axis 1 of 2-D clamp arrays, in blocks of :data:`SCAN_BLOCK` (a fixed
    number of passes per block, then one carry per block, scanned the same way): O(1) work per
    element at any row length. ``need_h=False``: the high ends are not returned (None)."""
    rows, k = L.shape
    K = SCAN_BLOCK
    if k <= K:
        lo, hi = _hs(L, H, need_h)
        return lo, (hi if need_h else None)
    pad = (-k) % K
    if pad:
        L = np.concatenate([L, np.full((rows, pad), -INF)], axis=1)
        H = np.concatenate([H, np.full((rows, pad), INF)], axis=1)
    nb = (k + pad) // K
    a, b = _hs(L.reshape(rows * nb, K), H.reshape(rows * nb, K))
    a, b = a.reshape(rows, nb, K), b.reshape(rows, nb, K)
    cl, ch = _scan(a[:, :, -1], b[:, :, -1], need_h)  # the totals of blocks 0..j
    cl = np.concatenate([np.full((rows, 1), -INF), cl[:, :-1]], axis=1)[:, :, None]  # carry into block j
    if need_h:
        ch = np.concatenate([np.full((rows, 1), INF), ch[:, :-1]], axis=1)[:, :, None]
    a, b = _after(cl, ch, a, b, need_h)
    return a.reshape(rows, -1)[:, :k], (b.reshape(rows, -1)[:, :k] if need_h else None)


def prefix_scan(L: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inclusive prefix compositions of a 1-D clamp sequence (entry j: f_j after ... after f_0)."""
    a, b = _scan(L[None], H[None])
    return a[0], b[0]


def prefix_low(L: np.ndarray, H: np.ndarray) -> np.ndarray:
    """The low ends of :func:`prefix_scan` alone (each prefix composition applied to ``-inf``)."""
    return _scan(L[None], H[None], False)[0][0]


def sliding_min(m: np.ndarray, k: int) -> np.ndarray:
    """out[e] = min(m[e - k: e]) for e = 0..n (``+inf`` for k = 0; windows cut at 0).

    Van Herk / Gil-Werman: on the trace padded with ``k`` leading ``+inf`` and cut in blocks of
    ``k``, the window of ``e`` starts at position ``e`` and ends at ``e + k - 1``, in the same
    block or the next: the suffix minimum of its first block and the prefix minimum of its last."""
    return _sliding(m, k, np.minimum, INF)


def _sliding(m: np.ndarray, k: int, op, fill: float) -> np.ndarray:
    """:func:`sliding_min` for the ufunc ``op`` (``np.minimum`` or ``np.maximum``) and its identity ``fill``."""
    n = len(m)
    if k <= 0:
        return np.full(n + 1, fill)
    mp = np.empty(k + n + (-(k + n + 1)) % k + 1)
    mp[:k] = fill
    mp[k : k + n] = m
    mp[k + n :] = fill
    # the suffix aggregates: the blocks of the reversed array accumulated, read back reversed (views)
    suf = op.accumulate(mp[::-1].reshape(-1, k), axis=1).reshape(-1)[::-1]
    pre = op.accumulate(mp.reshape(-1, k), axis=1).reshape(-1)
    return op(suf[: n + 1], pre[k - 1 : k + n])


def _block_low(L: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Per row, the low ends of the prefix compositions (each applied to ``-inf``). With many rows
    (or short ones), one clamp per column across all rows (``D`` calls, each on every row: the
    calls per sample are ``1 / rows``); else the blocked Hillis-Steele scan."""
    rows, D = L.shape
    if D > 32 and rows < 8:
        return _scan(L, H, False)[0]
    y, h = L.T.copy(), H.T  # a contiguous row per column
    for j in range(1, D):
        _clip(y[j - 1], y[j], h[j], out=y[j])
    return y.T


def window_transfer(cl: np.ndarray, m: np.ndarray, D: int) -> np.ndarray:
    """``q[x - 1] = max(min(cl[b], min m[b + 1: x]))`` over the starts ``b`` in ``[x - D, x)``
    (``b >= 0``), for ``x = 1..k``: the node transfer over a window of ``D`` starts, with
    ``cl = min(w, m)``.

    Van Herk / Gil-Werman on blocks of ``D`` starts: the window of ``x`` is the part of the
    block holding ``x - 1`` before ``x`` (the clamps' prefix composition, one scan) and, before
    it, the rest of the previous block, whose best start reaches the block's end with
    ``max(min(cl[b], min m[b: end]))``: a reversed running minimum and a reversed running maximum,
    then the running minimum of ``m`` from the block's start to ``x - 1``."""
    k = len(m)
    pad = (-k) % D
    L = np.concatenate([cl, np.full(pad, -INF)]).reshape(-1, D) if pad else cl.reshape(-1, D)
    H = np.concatenate([m, np.full(pad, INF)]).reshape(-1, D) if pad else m.reshape(-1, D)
    right = _block_low(L, H).ravel()[:k]  # starts from the block's start up to x - 1
    if k <= D:
        return right
    suf = np.minimum.accumulate(H[:, ::-1], axis=1)  # min m[b: block end], reversed
    reach = np.maximum.accumulate(np.minimum(L[:, ::-1], suf), axis=1)[:, ::-1].ravel()
    pre = np.minimum.accumulate(H, axis=1).ravel()  # min m[block start: x]
    left = np.minimum(reach[1 : k - D + 1], pre[D:k])  # x = D + 1 .. k: the start x - D
    np.maximum(right[D:], left, out=right[D:])  # right is a fresh array
    return right


def window_node(w: np.ndarray, m: np.ndarray, lo: int, hi: int | None) -> np.ndarray:
    """``out[e] = max_b min(w[b], min m[b: e])`` over the starts with ``lo <= e - b <= hi``, for
    ``e = 0..k`` (``-inf`` where there is none)."""
    k = len(m)
    out = np.full(k + 1, -INF)
    if lo > k:
        return out
    cl = np.minimum(w, m)
    if hi is None:
        g = prefix_low(cl, m)  # G[x] = g[x - 1]: starts b < x, clamped through x - 1
    else:
        g = window_transfer(cl, m, hi - lo + 1)  # starts b in [x - D, x - 1]
    tail = sliding_min(m, lo - 1)  # min m[e - lo + 1: e]
    np.minimum(g[: k - lo + 1], tail[lo:], out=out[lo:])  # e = lo .. k
    return out


def scan_low_rows(L: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Per row of the 2-D clamp arrays ``(L, H)`` (``L <= H``), the low ends of the prefix
    compositions along axis 1 (entry ``j``: clamps ``0..j`` applied to ``-inf``, entry 0 first).

    Blocks of ``D`` columns: each block's prefix compositions one column at a time across every
    row and block (``2 D`` vectorised clamps on ``rows * k / D`` entries each), the block totals'
    low ends the same way one level up (they are the carries into the next blocks: only the low
    end of a composition applied to ``-inf`` is needed), and one clamp of each carry through its
    block's prefixes. About five operations per entry; ``D`` grows with the row length so that the
    number of numpy calls stays near ``2 sqrt(k)``. The result is a fresh array."""
    rows, k = L.shape
    if k <= 16:
        y = L.T.copy()
        yc, hc = list(y), list(H.T)
        for j in range(1, k):
            _clip(yc[j - 1], yc[j], hc[j], out=yc[j])
        return y.T
    D = 8 if k <= 1024 else 16 if k <= 8192 else 32 if k <= 65536 else 64
    pad = (-k) % D
    if pad:
        L = np.concatenate([L, np.full((rows, pad), -INF)], axis=1)
        H = np.concatenate([H, np.full((rows, pad), INF)], axis=1)
    nb = (k + pad) // D
    lo = L.reshape(rows * nb, D).T.copy()  # (D, rows * nb): column j of every block, contiguous
    hi = H.reshape(rows * nb, D).T.copy()
    lc, hc = list(lo), list(hi)  # the columns as views, made once
    for j in range(1, D):  # hi first, in place; lo then reads the new hi: the same clamp, as
        _clip(hc[j - 1], lc[j], hc[j], out=hc[j])  # clip(a, l, h) = clip(a, l, clip(b, l, h)) for a <= b
        _clip(lc[j - 1], lc[j], hc[j], out=lc[j])
    carry = np.empty((rows, nb))
    carry[:, 0] = -INF
    if nb > 1:
        carry[:, 1:] = scan_low_rows(lo[-1].reshape(rows, nb)[:, :-1], hi[-1].reshape(rows, nb)[:, :-1])
    _clip(carry.reshape(1, rows * nb), lo, hi, out=lo)
    return lo.T.reshape(rows, nb * D)[:, :k]


def _sliding_max(a: np.ndarray, k: int) -> np.ndarray:
    """out[e] = max(a[e - k: e]) for e = 0..n (``-inf`` for k = 0)."""
    return _sliding(a, k, np.maximum, -INF)


def _suffix_max(a: np.ndarray) -> np.ndarray:
    """Per row of the contiguous 2-D ``a``, the running max from the row's end, flattened: the rows of
    the reversed array accumulated and read back reversed (views, no strided accumulate)."""
    return np.maximum.accumulate(a.reshape(-1)[::-1].reshape(a.shape), axis=1).reshape(-1)[::-1]


def _pairs_window(w: np.ndarray, q: np.ndarray, D: int | None) -> np.ndarray:
    """``G[x] = max min(w[b], q[i])`` over the pairs ``x - D < b <= i <= x`` (``b >= 0``; every
    ``b <= x`` for ``D`` None), for ``x = 0..k - 1``: the best start of a window of ``D`` starts
    with the largest ``q`` it has read.

    Van Herk / Gil-Werman on blocks of ``D``: a pair lies in the block of ``x`` (a prefix
    aggregate: running maxima), in the rest of the previous block (a suffix aggregate: the best
    ``min(w[b], max q[b: block end])`` from ``b`` on, reversed running maxima) or across the two
    (the previous block's largest ``w`` from the window's first start, the largest ``q`` of ``x``'s
    block up to ``x``)."""
    k = len(w)
    if D is None or D >= k:
        return np.maximum.accumulate(np.minimum(q, np.maximum.accumulate(w)))
    pad = (-k) % D
    W = np.concatenate([w, np.full(pad, -INF)]).reshape(-1, D)
    Q = np.concatenate([q, np.full(pad, -INF)]).reshape(-1, D)
    pre = np.maximum.accumulate(np.minimum(Q, np.maximum.accumulate(W, axis=1)), axis=1).ravel()[:k]
    qpre = np.maximum.accumulate(Q, axis=1).ravel()[:k]
    qsuf = _suffix_max(Q).reshape(-1, D)
    suf = _suffix_max(np.minimum(W, qsuf))
    wsuf = _suffix_max(W)
    # x = D .. k - 1: the window's first start s = x - D + 1 lies in the previous block unless x
    # ends its block (then the window is x's whole block: the prefix alone)
    left = np.maximum(suf[1 : k - D + 1], np.minimum(wsuf[1 : k - D + 1], qpre[D:]))  # s = 1 .. k - D
    left[D - 1 :: D] = -INF  # s a multiple of D
    np.maximum(pre[D:], left, out=pre[D:])
    return pre


def window_not(w: np.ndarray, q: np.ndarray, lo: int, hi: int | None) -> np.ndarray:
    """``out[e] = max_b min(w[b], -rob(W, [b, e)))`` for ``e = 0..k``, ``W`` a window (a node, or a
    concurrency of nodes and true) of bounds ``lo..hi`` samples and negated margin ``q = -m``:
    ``-rob(W, [b, e))`` is ``+inf`` where ``e - b`` is outside the bounds, else ``max q[b: e]``.

    The starts outside the bounds give their weights: the last ``lo - 1`` (a sliding maximum) and
    those before ``e - hi`` (a running maximum). Those within, ``b`` in ``[e - hi, e - lo]``, give
    the best ``min(w[b], q[i])`` over ``b <= i < e``: a pair ending by ``x = e - lo``
    (:func:`_pairs_window`) or one whose ``i`` lies in the last ``lo - 1`` samples (the window's
    largest weight against their largest ``q``)."""
    k = len(w)
    out = np.full(k + 1, -INF)
    if not k:
        return out
    if hi is not None and hi < lo:  # W never holds: every start gives its weight
        out[1:] = np.maximum.accumulate(w)
        return out
    out[1:] = _sliding_max(w, lo - 1)[1:]  # the starts younger than lo
    if hi is not None and hi + 1 <= k:  # the starts older than hi
        np.maximum(out[hi + 1 :], np.maximum.accumulate(w)[: k - hi], out=out[hi + 1 :])
    if lo <= k:  # e = lo .. k: x = e - lo = 0 .. k - lo
        D = None if hi is None else hi - lo + 1
        g = _pairs_window(w[: k - lo + 1], q[: k - lo + 1], D)
        wmax = np.maximum.accumulate(w[: k - lo + 1]) if D is None else _sliding_max(w, D)[1 : k - lo + 2]
        tail = _sliding_max(q, lo - 1)[lo:]  # max q[e - lo + 1: e]
        np.maximum(out[lo:], np.maximum(g, np.minimum(wmax, tail)), out=out[lo:])
    return out
