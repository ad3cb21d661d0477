"""A max-min automaton between weighted starts and weighted ends, met in the middle (issue 26, stops 33-34).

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

How a round is computed (stop 34). The trace is cut in ``nb`` blocks of ``D`` samples and kept in
the layout ``(D, rows, nb)``: sample ``b * D + j`` of a row at ``[j, row, b]``, so one column of
every block of a round's states is one contiguous ``(R, nb)`` array (the states are ordered by
round). Every numpy call of a round reads and writes such contiguous arrays only: on the traces
where the call count decides (a few hundred samples), one call on a strided 2-D operand costs
about three times one on a contiguous one (numpy sets up its general iterator for it), which is
where most of stop 33's time went. A round is

1. the entries: per predecessor column one gather of the predecessors' values (``take``) and a
   max;
2. the in-block pass from ``-inf``: ``y_0 = min(E_0, X_0)``, ``y_j = clip(y_{j - 1}, E_j, X_j)``
   (``X``: the state's margin; ``clip(a, lo, hi) = min(max(a, lo), hi)`` is the clamp also where
   ``lo > hi``), one call per column;
3. the carries: the blocks' last columns, a clamp per block ``y -> max(min(y, M_b), l_b)`` (``M_b``
   the min of the margin over the block, ``l_b`` its value from ``-inf``), scanned Hillis-Steele
   style, ``l[t] = max(min(l[t - d], M[t - d + 1 .. t]), l[t])`` for ``d = 1, 2, 4, ..``, two calls a
   pass on the round's rows laid end to end: a shift by ``d`` crosses from one state's row into the
   previous one's tail only at the first ``d`` blocks of a row, where the span minima are kept at
   ``-inf``, so those entries do not change (the span minima of every state, for spans of 1, 2, 4,
   .. blocks, are computed once per call);
4. the carry into each block (the previous block's last column, ``-inf`` for the first) and a
   second in-block pass from it, ``y_j = clip(y_{j - 1}, own_j, X_j)`` for ``j < D - 1`` (``own``:
   the values of step 2; the same clamp, since ``own_j`` lies between ``E_j`` and ``X_j`` where
   it differs from ``E_j``).

The arrays and every view the calls use are built once per automaton and trace length and kept
(per thread, at most :data:`KEEP_BYTES`), so a call is a loop over prepared numpy calls; every
element they read is written in the call (or is a constant of the layout), so a kept buffer
carries nothing from one trace to the next. Every step is a min or a max of the input floats,
so the value is the bisection's exactly.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .robust_nfa import Views, build, by_identity, state_levels
from .robust_scan import INF, _clip

__all__ = ["KEEP_BYTES", "MEET_MAX", "MeetBuffers", "MeetLayout", "block_len", "buffer_bytes", "live_span", "meet_fits", "meet_layout",
           "nfa_meet"]

#: At most this many samples take :func:`nfa_meet` in :class:`tsc_core.robust.RobustPass` (None: no
#: cap but :data:`KEEP_BYTES`; ``scripts/bench_robustness.py`` lowers it to time the forward transfer).
#: Before stop 34 it was 1,200: the meet then allocated its arrays per call, and from 1,800 samples
#: on their pages faulting in again made it slower than the forward transfer.
MEET_MAX: int | None = None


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


_LAYOUTS: dict[int, tuple] = {}


def _layout(x) -> MeetLayout:
    """:func:`meet_layout` by the chart's identity (a chart's hash walks all of it: microseconds a call)."""
    return by_identity(_LAYOUTS, x, meet_layout)


def block_len(k: int) -> int:
    """Samples per block for a trace of ``k`` samples: a round makes about ``2 (D - 1) + 2 log2(k / D)``
    calls; measured on ``zipper_script`` (``scripts/bench_robustness.py``), 3 to 5 are alike at 600
    samples, 8 is best at 3,000 to 12,000 and 16 beyond, where the work, not the calls, decides."""
    return 4 if k < 1500 else 8 if k < 20000 else 16


class MeetBuffers:
    """The arrays of :func:`nfa_meet` for one layout, ``D`` and ``nb`` (``K = nb * D`` samples, at
    least one of them padding), with every view its calls use prepared.

    ``Q``: the inputs, one row per sample position (the views' margins, ``+inf`` after the trace;
    the start weights, the end weights ``z[b0 + p + 1]`` and ``z[b0 + p]``, ``-inf`` after it);
    ``G``: the views' margins blocked, forward and reversed, and a ``+inf`` row; ``X``: each
    state's margin (forward for the low states, reversed for the high ones); ``V[j, row, b]``: the
    state before sample ``j`` of block ``b`` (``j = 0``: the carry in), i.e. after sample ``j - 1``;
    rows ``S``, ``S + 1``, ``S + 2`` of ``V[:D]`` are the start weights, the end weights (reversed)
    and ``-inf`` (the entries' padding), row ``S + 3`` of ``V[1:]`` the end weights in the reversed
    backward order (for the final low states); ``spans[q]``: the min of each state's margin over
    ``2 ** q`` blocks ending at each block (``-inf`` for the first ``2 ** q`` blocks)."""

    def __init__(self, lay: MeetLayout, D: int, nb: int) -> None:
        self.lay = lay
        S, U, K = len(lay.reads), len(lay.views), nb * D
        self.U, self.nb = U, nb
        P = len(lay.cross[0]) + len(lay.init_high) + len(lay.final_low)
        # one arena for what is alive in turn: Q, G and T until X is made; a round's entries; the pairs
        A = np.empty(max(3 * U + 4 + S, max(ent.size for _, _, ent in lay.rounds), 2 * P) * K)
        Q = self.Q = A[: (U + 3) * K].reshape(U + 3, K)
        Qb = Q.reshape(U + 3, nb, D).transpose(2, 0, 1)  # (D, U + 3, nb): a view
        G = self.G = A[(U + 3) * K : (3 * U + 4) * K].reshape(D, 2 * U + 1, nb)
        self.T = A[(3 * U + 4) * K : (3 * U + 4 + S) * K].reshape(D, S, nb)
        X = self.X = np.empty((D, S, nb))
        V = self.V = np.empty((D + 1, S + 4, nb))
        V[0, :S, 0] = -INF
        V[:, S + 2] = -INF
        self.copies = [(G[:, :U], Qb[:, :U]), (G[:, U : 2 * U], G[::-1, :U, ::-1]), (V[:D, S], Qb[:, U]),
                       (V[:D, S + 1], Qb[::-1, U + 1, ::-1])]
        self.need_z0 = len(lay.final_low) > 0
        if self.need_z0:
            self.copies.append((V[D:0:-1, S + 3, ::-1], Qb[:, U + 2]))
        self.reads = [np.ascontiguousarray(lay.reads[:, j]) for j in range(lay.reads.shape[1])]
        L = (nb - 1).bit_length()
        sp = self.spans = np.full((max(L, 1), S, nb), -INF)
        spf = sp.reshape(len(sp), S * nb)
        self.block_min = [(X[0], X[j], sp[0]) if j == 1 else (sp[0], X[j], sp[0]) for j in range(1, D)]
        if D == 1:
            self.block_min = [(X[0], X[0], sp[0])]
        self.span_ops = [(spf[p - 1, : -(2 ** (p - 1))], spf[p - 1, 2 ** (p - 1) :], spf[p, 2 ** (p - 1) :])
                         for p in range(1, L)]
        tmp = np.empty(max((hi - lo for lo, hi, _ in lay.rounds), default=1) * nb)
        self.rounds = []
        for lo, hi, ent in lay.rounds:
            R, p = ent.shape
            eb = A[: p * R * K].reshape(p, D, R, nb)
            first = [(V[0:D].take, np.ascontiguousarray(ent[:, q]), eb[q]) for q in range(p)]
            inblock = [(V[j, lo:hi], eb[0, j], X[j, lo:hi], V[j + 1, lo:hi]) for j in range(1, D)]
            cf = V[D, lo:hi].reshape(-1)  # the blocks' last columns, the round's rows end to end
            carries = []
            d, q = 1, 0
            while d < nb:
                carries.append((cf[:-d], spf[q, lo * nb + d : hi * nb], tmp[: len(cf) - d], cf[d:]))
                d, q = 2 * d, q + 1
            again = None
            if nb > 1:
                again = (V[0, lo:hi].reshape(-1)[1:], cf[:-1], V[0, lo:hi, 0],
                         [(V[j, lo:hi], V[j + 1, lo:hi], X[j, lo:hi]) for j in range(D - 1)])
            self.rounds.append((first, eb, (eb[0, 0], X[0, lo:hi], V[1, lo:hi]), inblock, carries, again))
        src_r, dst_r = lay.cross
        pa = [*src_r, *([S] * len(lay.init_high)), *lay.final_low]  # rows of V[:D]: F before each sample
        pb = [*dst_r, *lay.init_high, *([S + 3] * len(lay.final_low))]  # rows of V[1:]: G, reversed
        self.pa = np.array(pa[::-1], dtype=np.intp)  # reversed: the flat reversal of C2 pairs them
        self.pb = np.array(pb, dtype=np.intp)
        self.C1, self.C2 = A[: P * K].reshape(D, P, nb), A[P * K : 2 * P * K].reshape(D, P, nb)
        self.nbytes = sum(a.nbytes for a in (A, X, V, sp, tmp))

    def run(self) -> float:
        """The value, from the inputs in ``Q``."""
        cp, mn, mx, clip = np.copyto, np.minimum, np.maximum, _clip
        for dst, src in self.copies:
            cp(dst, src)
        G, X, T, reads = self.G, self.X, self.T, self.reads
        G[:, -1] = INF
        G.take(reads[0], axis=1, out=X, mode="clip")
        for r in reads[1:]:
            G.take(r, axis=1, out=T, mode="clip")
            mn(X, T, out=X)
        if self.nb > 1:
            for a, b, o in self.block_min:
                mn(a, b, out=o)
            self.spans[0, :, 0] = -INF
            for a, b, o in self.span_ops:
                mn(a, b, out=o)
        for first, eb, (e0, x0, y0), inblock, carries, again in self.rounds:
            for take, idx, o in first:
                take(idx, axis=1, out=o, mode="clip")
            for q in range(1, len(first)):
                mx(eb[0], eb[q], out=eb[0])
            mn(e0, x0, out=y0)
            for a, e, h, o in inblock:
                clip(a, e, h, out=o)
            for a, s, t, b in carries:
                mn(a, s, out=t)
                mx(b, t, out=b)
            if again is not None:
                dst, src, col, ops = again
                cp(dst, src)
                col[...] = -INF
                for a, b, h in ops:
                    clip(a, b, h, out=b)
        if not len(self.pa):
            return -INF
        C1, C2, V = self.C1, self.C2, self.V
        V[:-1].take(self.pa, axis=1, out=C1, mode="clip")
        V[1:].take(self.pb, axis=1, out=C2, mode="clip")
        c1 = C1.reshape(-1)
        mn(c1, C2.reshape(-1)[::-1], out=c1)
        return float(c1.max())


#: The most bytes of :class:`MeetBuffers` buffers kept per thread; :func:`meet_fits` sends a trace whose
#: buffers would not fit to the forward transfer (``zipper_script``: about 0.8 KB per sample, so up
#: to some 40,000 samples).
KEEP_BYTES = 32 << 20
_LOCAL = threading.local()


def buffer_bytes(lay: MeetLayout, D: int, nb: int) -> int:
    """The bytes of :class:`MeetBuffers`'s arrays (``MeetBuffers.nbytes``), without building them."""
    S, U, K = len(lay.reads), len(lay.views), nb * D
    P = len(lay.cross[0]) + len(lay.init_high) + len(lay.final_low)
    arena = max(3 * U + 4 + S, max(ent.size for _, _, ent in lay.rounds), 2 * P) * K
    R = max((hi - lo for lo, hi, _ in lay.rounds), default=1)
    return 8 * (arena + S * K + (S + 4) * (D + 1) * nb + max((nb - 1).bit_length(), 1) * S * nb + R * nb)


def meet_fits(x, n: int) -> bool:
    """Does a trace of ``n`` samples take :func:`nfa_meet` for the part ``x``: at most :data:`MEET_MAX`
    samples (if set) and buffers within :data:`KEEP_BYTES`?"""
    if MEET_MAX is not None and n > MEET_MAX:
        return False
    D = block_len(n)
    return buffer_bytes(_layout(x), D, n // D + 1) <= KEEP_BYTES


def _work(lay: MeetLayout, D: int, nb: int) -> MeetBuffers:
    """The kept :class:`MeetBuffers` of ``lay`` for ``D`` and ``nb`` (built on first use; the oldest are
    dropped to stay within :data:`KEEP_BYTES`)."""
    cache = getattr(_LOCAL, "works", None)
    if cache is None:
        cache = _LOCAL.works = {}
    key = (id(lay), D, nb)
    hit = cache.get(key)
    if hit is not None and hit.lay is lay:
        return hit
    wk = MeetBuffers(lay, D, nb)
    if wk.nbytes <= KEEP_BYTES:
        while cache and sum(v.nbytes for v in cache.values()) + wk.nbytes > KEEP_BYTES:
            cache.pop(next(iter(cache)))
        cache[key] = wk
    return wk


def live_span(w: np.ndarray, z: np.ndarray) -> tuple[int, int] | None:
    """``(b0, e1)``: the first start and the last end that weigh more than ``-inf`` (None if no run
    can go from one to the other); :func:`nfa_meet` reads the samples ``b0 .. e1 - 1``."""
    n = len(w)
    if not n:
        return None
    live = w > -INF
    b0 = int(live.argmax())
    ends = z[:0:-1] > -INF  # the ends n, n - 1, .., 1
    j = int(ends.argmax())
    if not live[b0] or not ends[j] or n - j <= b0:
        return None
    return b0, n - j


def nfa_meet(x, margins: Mapping[str, np.ndarray], w: np.ndarray, z: np.ndarray) -> float:
    """``max_{b < e} min(w[b], rob(x, [b, e)), z[e])`` (``w`` of shape ``(n,)``, ``z`` of ``(n + 1,)``;
    ``x`` as :func:`tsc_core.robust_nfa.nfa_ok` allows; ``margins``: node name -> ``(n,)``).

    Only the samples from the first start that weighs more than ``-inf`` to the last such end are
    read (``k`` of them), in blocks of :func:`block_len` samples."""
    span = live_span(w, z)
    if span is None:
        return -INF
    b0, e1 = span
    k = e1 - b0
    lay = _layout(x)
    D = block_len(k)
    wk = _work(lay, D, k // D + 1)  # at least one sample of padding after the last
    Q, U = wk.Q, wk.U
    Q[:U, k:] = INF
    if U:
        views = Views(margins)  # a not W inside reads -min of W's margins (tsc_core.robust_nfa.Neg)
        Q[:U, :k] = [views[nm][b0:e1] for nm in lay.views]
    Q[U, :k] = w[b0:e1]
    Q[U:, k:] = -INF
    Q[U + 1, :k] = z[b0 + 1 : e1 + 1]
    if wk.need_z0:
        Q[U + 2, 0] = -INF
        Q[U + 2, 1 : k + 1] = z[b0 + 1 : e1 + 1]
    return wk.run()
