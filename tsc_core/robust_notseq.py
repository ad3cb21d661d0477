"""``not seq(A, B)`` with both ends free: its robustness from weighted starts in one pass.

The single pass (:mod:`tsc_core.robust`) reads a part with both ends free as a transfer
``out[e] = max_b min(w[b], rob(X, [b, e)))`` from a weight per start. For ``X = not seq(A, B)``
that is ``max_b min(w[b], -max_m min(rob(A, [b, m)), rob(B, [m, e))))``: a max over starts of a
min over the cuts, so neither the starts nor the cuts merge as they do for a sequence (issue 26
stop 35 left it to the bisection). Where ``A`` and ``B`` are windows without duration bounds (a
node without bounds, ``true``, or a concurrency of those; ``a``, ``b`` their margins, the min of
their nodes', ``+inf`` for ``true``; ``qa = -a``, ``qb = -b``) the negation has a closed form.

On one interval ``[b, e)``, and one threshold ``r``, ``-rob(seq(A, B), [b, e)) >= r`` says that every
cut ``b < m < e`` has a sample ``i`` in ``[b, m)`` with ``qa[i] >= r`` or one ``j`` in ``[m, e)``
with ``qb[j] >= r``. Let ``f`` be the first such ``i`` at or after ``b``: the cuts ``m <= f`` leave
``A`` whole, and the hardest of them (the shortest ``B``) is ``m = min(f, e - 1)``. So the
negation holds iff ``e - b = 1`` (no cut), or ``qa[b] >= r`` (``f = b``: no cut leaves ``A``
whole), or ``qb[e - 1] >= r``, or some ``qa[i] >= r`` is followed, at the same sample or later, by
some ``qb[j] >= r``. As values, for ``e - b >= 2`` (``+inf`` for ``e - b = 1``)::

    -rob(seq(A, B), [b, e)) = max(qa[b], qb[e - 1], max_{b <= i <= j < e} min(qa[i], qb[j]))

and every step is a max or a min of the input floats, so this is the reference's value exactly
(and the bisection's). From weighted starts each term is a running maximum (``W`` the running max
of ``w``)::

    out[e] = max(w[e - 1],                            # the one-sample interval
                 max_{b < e} min(w[b], qa[b]),        # A fails at its first sample
                 min(W[e - 1], qb[e - 1]),            # B fails at its last sample
                 max_{j < e} min(qb[j], P[j]))        # A fails, then B: P[j] = max_{i <= j} min(W[i], qa[i])

(the one-sample interval dominates the other terms at ``b = e - 1``, so each may run over every
``b < e``). Four running maxima per part, whatever the sample rate; online (:class:`NotSeqStream`)
four floats. Not covered: ``not seq`` of three or more parts, or of parts with duration bounds
(the hardest cut then depends on the start's age), which stay with the bisection.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .robust_nnf import free_window
from .robust_scan import INF
from .syntax import charts as C

__all__ = ["NotSeqStream", "not_seq_ok", "not_seq_transfer"]


def not_seq_ok(x) -> bool:
    """Is ``x`` (the part under a ``not``) ``seq(A, B)`` of windows without duration bounds?"""
    return isinstance(x, C.Seq) and len(x.parts) == 2 and all(free_window(p) for p in x.parts)


def not_seq_transfer(w: np.ndarray, qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """``out[e] = max_b min(w[b], -rob(seq(A, B), [b, e)))`` for ``e = 0..n`` (``out[0] = -inf``),
    ``qa`` / ``qb``: the negated margins of the windows ``A`` and ``B`` (``-inf`` for ``true``)."""
    n = len(w)
    out = np.full(n + 1, -INF)
    if not n:
        return out
    W = np.maximum.accumulate(w)
    P = np.maximum.accumulate(np.minimum(W, qa))
    best = np.maximum(w, np.maximum.accumulate(np.minimum(w, qa)))
    np.maximum(best, np.minimum(W, qb), out=best)
    np.maximum(best, np.maximum.accumulate(np.minimum(P, qb)), out=best)
    out[1:] = best
    return out


class NotSeqStream:
    """:func:`not_seq_transfer` one sample at a time (for :class:`tsc_core.robust_online.OnlineRobustness`):
    ``step(w, m)`` takes the weight of the start at this sample and the views' margins (bit order)
    and returns ``out`` at the next end; ``ja`` / ``jb``: the view indices of ``A``'s and ``B``'s
    nodes (empty for ``true``)."""

    def __init__(self, ja: Sequence[int], jb: Sequence[int]) -> None:
        self.ja, self.jb = list(ja), list(jb)
        self.W = self.first = self.P = self.Q = -INF

    def step(self, w: float, m) -> float:
        qa = -min([m[j] for j in self.ja]) if self.ja else -INF
        qb = -min([m[j] for j in self.jb]) if self.jb else -INF
        self.W = W = w if w > self.W else self.W
        self.first = max(self.first, min(w, qa))
        self.P = max(self.P, min(W, qa))
        self.Q = max(self.Q, min(self.P, qb))
        return max(w, self.first, min(W, qb), self.Q)
