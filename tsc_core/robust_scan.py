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

__all__ = ["INF", "SCAN_BLOCK", "prefix_low", "prefix_scan", "sliding_min", "window_node", "window_transfer"]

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
    n = len(m)
    if k <= 0:
        return np.full(n + 1, INF)
    total = k + n + 1
    mp = np.concatenate([np.full(k, INF), m, np.full((-total) % k + 1, INF)]).reshape(-1, k)
    suf = np.minimum.accumulate(mp[:, ::-1], axis=1)[:, ::-1].ravel()
    pre = np.minimum.accumulate(mp, axis=1).ravel()
    return np.minimum(suf[: n + 1], pre[k - 1 : k + n])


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
