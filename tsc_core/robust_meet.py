"""A max-min automaton between weighted starts and weighted ends, met in the middle (issue 26, stop 33).

:func:`tsc_core.robust_nfa.nfa_transfer` sweeps a part's automaton forward from weighted starts and
gives a value per end; it needs one blocked scan per automaton level (the longest path from an
initial state), one after the other, since a state's entries are the finished values of the
levels below it. Where the chart needs a single number, ``max_{b < e} min(w[b], rob(x, [b, e)),
z[e])`` (the part in a sequence whose later parts, read backward from the trace's end, give the
weight ``z`` of each end), :func:`nfa_meet` splits the automaton's states in two: the low levels
(closed under predecessors) are swept forward from the starts, the others backward from the ends
(on the reversed trace, from their successors), and each sweep's round holds one level of each
side, so the rounds are about half the levels (``zipper_script``'s 6 levels are 3 rounds). A run
leaves the low set once, on a transition ``s -> t``: the value is the max over those transitions
and samples ``i`` of ``min(F_s(i - 1), G_t(i))`` (and the runs that stay on one side: a final low
state against ``z``, an initial high state against ``w``).

A round is the lean form of :func:`tsc_core.robust_nfa.nfa_transfer`'s level pass: the states of
a round are one contiguous slice of every array (ordered by round), the margins of all states,
and their running minima within each block of ``D`` samples, are computed once, a state's entries
are one gather and one max, the block's clamps one ``clip`` per column and the carries into the
blocks a Hillis-Steele scan of the blocks' totals; a carry enters through ``max(y, min(c, M))``
(``M`` the running minimum of the state's margin in its block). Every step is a min or a max of
the input floats, so the value is the bisection's exactly.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .robust_nfa import build, by_identity, state_levels
from .robust_scan import INF, _clip

__all__ = ["MEET_MAX", "MeetLayout", "meet_layout", "nfa_meet"]

#: Traces up to this many samples take :func:`nfa_meet` in :class:`tsc_core.robust.RobustPass`
#: (longer ones the forward transfer): measured on ``zipper_script`` (``scripts/bench_robustness.py
#: --parts``), the meet is about 2x faster at 600 to 1,200 samples and slower from 1,800 on, where its
#: working set (every state's margins, running minima and values at once, about 20 rows of the
#: trace's length) makes each call's fresh arrays fault in their pages again.
MEET_MAX = 1200


@dataclass(frozen=True)
class MeetLayout:
    """An automaton laid out for :func:`nfa_meet` (rows of the state arrays: the states by round,
    then ``W`` (the start weights), ``Z`` (the end weights, reversed) and a ``-inf`` row)."""

    views: tuple[str, ...]  # the views the states read
    reads: np.ndarray  # (S, r) per row, the view rows it reads (forward: j; backward: U + j; none: 2 U)
    rounds: tuple[tuple[int, int, np.ndarray], ...]  # per round: its rows a:b and (b - a, p) entry rows
    cross: tuple[np.ndarray, np.ndarray]  # rows (low, high) of the transitions that leave the low set
    init_high: np.ndarray  # rows of the initial states in the high set
    final_low: np.ndarray  # rows of the final states in the low set


@functools.lru_cache(maxsize=256)
def meet_layout(x) -> MeetLayout:
    """The layout of ``x``'s automaton for :func:`nfa_meet` (built once per chart)."""
    a = build(x)
    S = len(a.names)
    edges = [(s, t) for s, t in a.trans if s != t]
    level = state_levels(a)
    top = max(level) + 1
    best = None
    for K in range(0, top + 1):  # low: levels < K; high: the rest, by longest path to a sink
        high = [t for t in range(S) if level[t] >= K]
        hs = set(high)
        back = {t: 0 for t in high}
        for s, t in sorted(((s, t) for s, t in edges if s in hs), key=lambda st: -st[0]):
            back[s] = max(back[s], back[t] + 1)
        rounds = max(K, 1 + max(back.values(), default=-1))
        if best is None or rounds < best[0]:
            best = (rounds, K, back)
    R, K, back = best
    rnd = [level[t] if level[t] < K else back[t] for t in range(S)]
    low = [level[t] < K for t in range(S)]
    order = sorted(range(S), key=lambda t: (rnd[t], not low[t], t))
    row = {t: i for i, t in enumerate(order)}
    W, Z, NEG = S, S + 1, S + 2
    preds: list[list[int]] = [[] for _ in range(S)]
    for s, t in edges:
        if low[t]:
            preds[row[t]].append(row[s])
        elif not low[s]:
            preds[row[s]].append(row[t])  # backward: a high state is entered from its successors
    for t in a.init:
        if low[t]:
            preds[row[t]].append(W)
    for t in a.final:
        if not low[t]:
            preds[row[t]].append(Z)
    rounds = []
    for r in range(R):
        rows = [row[t] for t in order if rnd[t] == r]
        lo, hi = rows[0], rows[-1] + 1
        assert rows == list(range(lo, hi))
        p = max(1, max(len(preds[i]) for i in rows))
        ent = np.full((hi - lo, p), NEG)
        for i in rows:
            ent[i - lo, : len(preds[i])] = preds[i]
        rounds.append((lo, hi, ent))
    views = tuple(dict.fromkeys(nm for ns in a.names for nm in ns))
    U = len(views)
    r_max = max(1, max(len(set(ns)) for ns in a.names))
    reads = np.full((S, r_max), 2 * U)
    for t in range(S):
        for j, nm in enumerate(dict.fromkeys(a.names[t])):
            reads[row[t], j] = views.index(nm) + (0 if low[t] else U)
    cross = [(row[s], row[t]) for s, t in edges if low[s] and not low[t]]
    src = np.array([c[0] for c in cross], dtype=int)
    dst = np.array([c[1] for c in cross], dtype=int)
    init_high = np.array(sorted(row[t] for t in a.init if not low[t]), dtype=int)
    final_low = np.array(sorted(row[t] for t in a.final if low[t]), dtype=int)
    return MeetLayout(views, reads, tuple(rounds), (src, dst), init_high, final_low)


def _blocked(a: np.ndarray, D: int, nb: int) -> np.ndarray:
    """Rows ``a`` (r, nb * D) in the blocked layout ``(D, r, nb)``: sample ``b * D + j`` at ``[j, :, b]``."""
    return np.ascontiguousarray(a.reshape(a.shape[0], nb, D).transpose(2, 0, 1))


def _carries(l: np.ndarray, spans: list[np.ndarray], lo: int, hi: int, tmp: np.ndarray) -> None:
    """In place: ``l`` (``(nb, R)``, block ``b`` at row ``b``) holds each block's clamp from ``-inf``;
    afterwards the composition of blocks ``0..b`` from ``-inf``. Hillis-Steele on the max-min form
    ``y -> max(min(y, M), l)``: the ``M`` of a span of blocks is the min of their margins, which
    ``spans[p]`` holds for spans of ``2 ** p`` blocks (columns ``lo:hi``, computed once for every
    state), so a pass is two calls, ``l[t] = max(min(l[t - d], M[t]), l[t])``, none of which reads
    what it writes."""
    nb = len(l)
    d, p = 1, 0
    while d < nb:
        t = tmp[: nb - d, : hi - lo]
        np.minimum(l[:-d], spans[p][d:, lo:hi], out=t)
        np.maximum(l[d:], t, out=l[d:])
        d, p = 2 * d, p + 1


_LAYOUTS: dict[int, tuple] = {}


def _layout(x) -> MeetLayout:
    """:func:`meet_layout` by the chart's identity (a chart's hash walks all of it: microseconds a call)."""
    return by_identity(_LAYOUTS, x, meet_layout)


def nfa_meet(x, margins: Mapping[str, np.ndarray], w: np.ndarray, z: np.ndarray) -> float:
    """``max_{b < e} min(w[b], rob(x, [b, e)), z[e])`` (``w`` of shape ``(n,)``, ``z`` of ``(n + 1,)``;
    ``x`` as :func:`tsc_core.robust_nfa.nfa_ok` allows; ``margins``: node name -> ``(n,)``)."""
    live = np.flatnonzero(w > -INF)
    ends = np.flatnonzero(z[1:] > -INF)
    if not len(live) or not len(ends) or ends[-1] + 1 <= live[0]:
        return -INF
    b0, e1 = int(live[0]), int(ends[-1]) + 1
    k = e1 - b0
    lay = _layout(x)
    S = len(lay.reads)
    D = 8 if k >= 64 else max(1, min(k, 4))
    nb = -(-k // D)
    K = nb * D
    U = len(lay.views)
    m = np.empty((2 * U + 1, K))
    m[:, k:] = INF
    m[2 * U, :k] = INF
    if U:
        m[:U, :k] = [margins[nm][b0:e1] for nm in lay.views]
        m[U : 2 * U, :k] = m[:U, k - 1 :: -1]
    reads = lay.reads
    Xf = m[reads[:, 0]]
    for j in range(1, reads.shape[1]):
        np.minimum(Xf, m[reads[:, j]], out=Xf)
    X = _blocked(Xf, D, nb)  # (D, S, nb): each state's margin
    M = X.copy()  # its running minimum within each block
    for j in range(1, D):
        np.minimum(M[j - 1], M[j], out=M[j])
    V = np.empty((D + 1, S + 3, nb))  # V[j + 1]: the states after sample j of each block; V[0]: before
    V[0, :S, 0] = -INF
    wz = np.empty((2, K))
    wz[:, k:] = -INF
    wz[0, :k] = w[b0:e1]
    wz[1, :k] = z[e1 : b0 : -1]
    V[:D, S : S + 2] = _blocked(wz, D, nb)
    V[:D, S + 2] = -INF
    src = V[:D]
    if nb > 1:  # the min of each state's margin over spans of 1, 2, 4, .. blocks
        spans = np.empty(((nb - 1).bit_length(), nb, S))
        spans[0] = M[D - 1].T
        for p in range(1, len(spans)):
            h = 2 ** (p - 1)
            np.minimum(spans[p - 1, :-h], spans[p - 1, h:], out=spans[p, h:])
        R = max((hi - lo for lo, hi, _ in lay.rounds), default=1)
        tmp = np.empty((nb, R))
    for lo, hi, ent in lay.rounds:
        E = src[:, ent].max(axis=2) if ent.shape[1] > 1 else src.take(ent[:, 0], axis=1)  # (D, R, nb) entries
        Xr, out = X[:, lo:hi], V[1:, lo:hi]
        np.minimum(E, Xr, out=out)
        for j in range(1, D):
            _clip(out[j - 1], out[j], Xr[j], out=out[j])
        if nb > 1:  # the carry into each block: the blocks' totals, scanned
            c = out[D - 1].T.copy()
            _carries(c, spans, lo, hi, tmp)
            tail = M[:, lo:hi, 1:]
            np.minimum(c[:-1].T, tail, out=tail)  # the running minima are not read again
            np.maximum(out[:, :, 1:], tail, out=out[:, :, 1:])
            V[0, lo:hi, 1:] = V[D, lo:hi, :-1]
    Y = V[1:, :S].transpose(1, 2, 0).reshape(S, K)  # per row, after each sample (backward rows reversed)
    best = -INF
    src_r, dst_r = lay.cross
    if len(src_r) and k > 1:  # leave the low set between samples i - 1 and i, i = 1 .. k - 1
        A = Y[src_r, : k - 1]
        np.minimum(A, Y[dst_r, k - 2 :: -1] if k > 2 else Y[dst_r, :1], out=A)
        best = max(best, float(A.max()))
    if len(lay.init_high):  # a run in the high set from its start i
        best = max(best, float(np.minimum(w[b0:e1], Y[lay.init_high, k - 1 :: -1]).max()))
    if len(lay.final_low):  # a run in the low set to its end i + 1
        best = max(best, float(np.minimum(Y[lay.final_low, :k], z[b0 + 1 : e1 + 1]).max()))
    return best
