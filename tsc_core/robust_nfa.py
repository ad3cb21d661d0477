"""Max-min automata: the robustness of a part without duration bounds from weighted starts.

The single pass (:mod:`tsc_core.robust`) handles a concurrency or a negation only where its start
is fixed. A concurrency of sequences in a later part of a sequence (the literal Fig. 2b script,
``seq(P, concurrent(seq(A1, A2), seq(B1, .., B4), seq(C1, C2)), Q)``) has both ends free. When
every node inside it has no duration bound (and there is no ``not``), it is a finite automaton
whose runs are the segmentations, read in the (max, min) semiring:

- a node is one state with a loop (each sample spent in it reads its margin), ``true`` one
  state that reads ``+inf``;
- ``seq``: the parts' automata chained (each final state of a part leads to each initial state of
  the next); ``choice``: their disjoint union;
- ``concurrent``: the product (both parts read every sample; the pair reads the min of the two).
- ``not W`` (issue 26 stop 35), ``W`` a window of nodes without bounds and ``true``: its value on
  ``[b, e)`` is ``max_i -min(W's margins at i)``, one sample, so three states: ``true`` (a loop),
  the sample that reads ``-W`` (a loop too: staying reads more of ``-W``, never more than one
  sample of it, so the best run is unchanged), ``true`` (a loop); :class:`Neg` is what that state
  reads and :class:`Views` resolves it. With it every concurrency of unbounded parts and negated
  unbounded windows is an automaton (:func:`nfa_ok` with ``neg``; the online premise-consequence
  streams keep the automata without it).

A run on ``[b, e)`` enters one state per sample; its value is the min of what it read. The max
over the runs is exactly ``rob(X, [b, e))`` of :mod:`tsc_core.robust`'s contract: for ``seq`` the
runs are the switching points, and min distributes over max, so the product's best run is the min
of the parts' best runs (``concurrent``). From a weight per start ``w[b]`` the transfer
``out[e] = max_b min(w[b], rob(X, [b, e)))`` follows the states: state ``t`` after sample ``i`` is
``min(max(v_t, u_i), x_i)``, with ``x_i`` the margin it reads there and ``u_i`` what enters it (its
other predecessors before the sample, and ``w[i]`` if ``t`` is initial); ``out[i + 1]`` is the max
over the final states. Every state has a loop and every other transition leads to a later state,
so offline each state is a clamp scan over the whole trace (the pass's blocked scan, once per
state, its inputs computed already) and online a loop over the states, last to first. The work
per sample is a few operations per state and transition, whatever the sample rate (the automaton
is the chart's, not the trace's); the states are capped (:data:`MAX_STATES`), above which the pass
leaves the chart to the bisection. Every step is a min or a max of input floats, so the values
are the bisection's exactly.

:class:`tsc_core.robust_online_pc.TrackedPC` uses the same automata for premise-consequence charts online.

Cost (``scripts/bench_robustness.py --parts``, issue 26 stop 32): on ``zipper_script`` the transfer
is 84-95 % of the pass and runs no Python per sample; each automaton level is one blocked scan,
some 38 sequential clamp calls at 600 samples, so on short traces the fixed cost of the numpy
calls (about 0.8 us each), not the work, sets the price (10x the bare verdict at 10 Hz, 2.6-4.1x
at 200 Hz to 1 kHz with the load). The layout keeps a column of every block one contiguous row on purpose: a
clamp on elements 8 apart costs 2.8x one on contiguous rows, and ``minimum.accumulate`` down the
first axis 24x a loop over the columns (the same script measures both). Since stop 33, a part
whose chart needs only the final value is met in the middle instead
(:func:`tsc_core.robust_meet.nfa_meet`: half the rounds; since stop 34 on every trace whose kept
buffers fit, :func:`tsc_core.robust_meet.meet_fits`).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .robust_scan import INF, _clip, scan_low_rows
from .syntax import charts as C

__all__ = ["block_len", "build", "by_identity", "MAX_STATES", "Neg", "negated_window", "Nfa", "nfa_ok", "nfa_transfer",
           "NfaStream", "state_levels", "unbounded", "Views"]

#: The most states an automaton of the pass may have (a product of the concurrent parts' sizes).
MAX_STATES = 512


def unbounded(x: C.Node) -> bool:
    """A node without a duration bound (a minimum of at most zero is one sample: no bound)."""
    return x.max_duration is None and (x.min_duration is None or x.min_duration <= 0)


def _size(x, neg: bool = False) -> int | None:
    if isinstance(x, C.Node):
        return 1 if unbounded(x) else None
    if isinstance(x, C.TrueChart):
        return 1
    if isinstance(x, (C.Seq, C.Choice, C.Concurrent)):
        sizes = [_size(p, neg) for p in x.parts]
        if any(s is None for s in sizes):
            return None
        if isinstance(x, C.Concurrent):
            out = 1
            for s in sizes:
                out = min(out * s, MAX_STATES + 1)
            return out
        return sum(sizes)
    if neg and isinstance(x, C.Not) and negated_window(x.part) is not None:
        return 3  # before, at and after the sample that decides (build)
    return None  # not of anything else: its negation is no max-min automaton


def nfa_ok(x, neg: bool = False) -> bool:
    """Is ``x`` a part without duration bounds or ``not`` and with at most :data:`MAX_STATES`
    states (so :func:`nfa_transfer` computes it from weighted starts)? With ``neg`` (the offline
    pass and :class:`NfaStream`, since issue 26 stop 35) also ``not W`` inside it, ``W`` a window of
    nodes without duration bounds and ``true`` (:func:`negated_window`)."""
    s = _size(x, neg)
    return s is not None and s <= MAX_STATES


class Neg(tuple):
    """What a state reads for ``not W``: the node names of ``W``; its margin is ``-min`` of theirs."""


def negated_window(x) -> Neg | None:
    """The node names of ``x`` if it is a window without duration bounds (a node, or a concurrency
    of such nodes and ``true``) with at least one node, else None."""
    names: list[str] = []

    def walk(y) -> bool:
        if isinstance(y, C.Node):
            names.append(y.name)
            return unbounded(y)
        if isinstance(y, C.Concurrent):
            return all(walk(p) for p in y.parts)
        return isinstance(y, C.TrueChart)

    return Neg(dict.fromkeys(names)) if walk(x) and names else None


class Views(Mapping):
    """``margins`` with a :class:`Neg` key read as ``-min`` of its nodes' margins (computed once)."""

    def __init__(self, margins: Mapping[str, np.ndarray]) -> None:
        self.margins, self.neg = margins, {}

    def __getitem__(self, key):
        if not isinstance(key, Neg):
            return self.margins[key]
        hit = self.neg.get(key)
        if hit is None:
            hit = self.neg[key] = -functools.reduce(np.minimum, [self.margins[k] for k in key])
        return hit

    def __iter__(self):
        return iter(self.margins)

    def __len__(self) -> int:
        return len(self.margins)


@dataclass(frozen=True)
class Nfa:
    """States (each the tuple of node names whose min margin it reads; ``()`` reads ``+inf``),
    transitions ``(from, to)``, the initial and the final states."""

    names: tuple[tuple[str, ...], ...]
    trans: tuple[tuple[int, int], ...]
    init: tuple[int, ...]
    final: tuple[int, ...]


def _shift(a: Nfa, k: int) -> tuple:
    return (tuple((s + k, t + k) for s, t in a.trans), tuple(s + k for s in a.init), tuple(s + k for s in a.final))


def build(x) -> Nfa:
    """The automaton of ``x`` (:func:`nfa_ok` must hold, with ``neg`` for a ``not W`` inside: three
    states, ``true`` before the sample that reads ``-W``, that sample, ``true`` after; that state's
    loop adds only runs that read more of ``-W``, no larger, so the best run is still one sample)."""
    if isinstance(x, C.Node):
        return Nfa(((x.name,),), ((0, 0),), (0,), (0,))
    if isinstance(x, C.TrueChart):
        return Nfa(((),), ((0, 0),), (0,), (0,))
    if isinstance(x, C.Not):  # not W = max_i -min(W's margins at i): true*, then i (and more, no better), true*
        hit = (negated_window(x.part),)
        return Nfa(((), hit, ()), ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2)), (0, 1), (1, 2))
    parts = [build(p) for p in x.parts]
    if isinstance(x, C.Concurrent):
        out = parts[0]
        for b in parts[1:]:
            Sb = len(b.names)
            names = tuple(na + nb for na in out.names for nb in b.names)
            trans = tuple((sa * Sb + sb, ta * Sb + tb) for sa, ta in out.trans for sb, tb in b.trans)
            init = tuple(sa * Sb + sb for sa in out.init for sb in b.init)
            final = tuple(sa * Sb + sb for sa in out.final for sb in b.final)
            out = Nfa(names, trans, init, final)
        return out
    names, trans, init, final, k = (), (), (), (), 0
    for i, p in enumerate(parts):
        pt, pi, pf = _shift(p, k)
        names, trans = names + p.names, trans + pt
        if isinstance(x, C.Choice):
            init, final = init + pi, final + pf
        else:
            init = pi if i == 0 else init
            trans = trans + tuple((f, s) for f in final for s in pi)
            final = pf
        k += len(p.names)
    return Nfa(names, trans, init, final)


@dataclass(frozen=True)
class _Layout:
    """An automaton laid out for :func:`nfa_transfer`: its states by level (the longest path of
    other transitions from an initial state), and per level the rows it reads."""

    reads: tuple[tuple[str, ...], ...]  # per state the views it reads (in the product's order; ``()``: +inf)
    levels: tuple[tuple[np.ndarray, np.ndarray], ...]  # per level: its states, (R, p) rows entering them
    final_at: tuple[np.ndarray, ...]  # per level: the positions of its final states


def state_levels(a: Nfa) -> list[int]:
    """Each state's level (the longest path to it from a source): every other transition leads to a
    later state, so one pass in order (:mod:`tsc_core.robust_meet` splits the automaton by it too)."""
    level = [0] * len(a.names)
    for s, t in sorted(a.trans, key=lambda st: st[1]):
        if s != t:
            assert s < t, "the automaton's states are not in order"
            level[t] = max(level[t], level[s] + 1)
    return level


@functools.lru_cache(maxsize=256)
def _layout(x) -> _Layout:
    """The layout of ``x``'s automaton (charts are frozen, so built once per chart and kept)."""
    a = build(x)
    S = len(a.names)
    reads = tuple(tuple(dict.fromkeys(ns)) for ns in a.names)
    level = state_levels(a)
    into: list[list[int]] = [[] for _ in range(S)]
    for s, t in a.trans:
        if s != t:
            into[t].append(s)
    for t in a.init:
        into[t].append(S)  # row S: the weight of the start at this sample
    levels = []
    for lv in range(max(level) + 1):
        ts = [t for t in range(S) if level[t] == lv]
        p = max(len(into[t]) for t in ts)
        rows = np.full((len(ts), p), S + 1)  # row S + 1: -inf
        for i, t in enumerate(ts):
            rows[i, : len(into[t])] = into[t]
        levels.append((np.array(ts), rows))
    fin = set(a.final)
    final_at = tuple(np.array([r for r, t in enumerate(ts) if t in fin], dtype=int) for ts, _ in levels)
    return _Layout(reads, tuple(levels), final_at)


def _block(a: np.ndarray, fill: float, D: int, nb: int) -> np.ndarray:
    """``a`` (at most ``nb * D`` samples, padded with ``fill``) in the blocked layout ``(D, nb)``:
    sample ``b * D + j`` at ``[j, b]``, so that column ``j`` of every block is one contiguous row."""
    z = np.full(nb * D, fill)
    z[: len(a)] = a
    return np.ascontiguousarray(z.reshape(nb, D).T)


def _reads(ns: tuple[str, ...], blocked, memo: dict, out: np.ndarray | None = None) -> np.ndarray:
    """``min`` of the (blocked) margins of ``ns`` (into ``out`` if given), each proper prefix of
    ``ns`` computed once (the product's states share their parts' prefixes); ``()``: ``+inf``."""
    if len(ns) <= 1:
        a = blocked(ns[0]) if ns else blocked(None)
        if out is None:
            return a
        out[...] = a
        return out
    if out is not None:
        return np.minimum(_reads(ns[:-1], blocked, memo), blocked(ns[-1]), out=out)
    hit = memo.get(ns)
    if hit is None:
        hit = memo[ns] = np.minimum(_reads(ns[:-1], blocked, memo), blocked(ns[-1]))
    return hit


def block_len(k: int) -> int:
    """Samples per block of :func:`nfa_transfer`: 8 (measured on ``zipper_script`` at 50 Hz to
    1 kHz, ``scripts/bench_robustness.py``: 16, 32 and 64 were as fast or slower)."""
    return min(k, 8)


def nfa_transfer(x, margins: Mapping[str, np.ndarray], w: np.ndarray) -> np.ndarray:
    """``out[e] = max_b min(w[b], rob(x, [b, e)))`` for ``e = 0..n`` (``w`` of shape ``(n,)``;
    ``x`` as :func:`nfa_ok` allows; ``margins``: node name -> ``(n,)``).

    Every state has a loop and every other transition leads to a later state (a node or ``true``
    is one state; ``seq`` and ``choice`` place their parts' states one after the other; the
    product of two such orders is one too). State ``t`` after sample ``i`` is ``min(max(v_t,
    u_i), x_i)``, a clamp of its own previous value, where ``u_i`` (what enters it at sample
    ``i``: its other predecessors after sample ``i - 1``, and the start's weight if ``t`` is
    initial) comes from states of lower levels (the longest path from an initial state), so the
    states of one level are computed together over the whole trace, their inputs already known:
    one blocked prefix scan of the level's clamps (:mod:`tsc_core.robust_scan`'s column scan, here
    on arrays kept in the blocked layout from the start, so that nothing is copied into it and
    out again per level). About six operations per state and sample, and ``2 D`` numpy calls per
    level for blocks of ``D`` samples (:func:`block_len`) plus the carries' scan. Before the
    first start that weighs more than ``-inf`` every state is ``-inf``, so it begins there."""
    n = len(w)
    out = np.full(n + 1, -INF)
    live = np.flatnonzero(w > -INF)
    if not len(live):
        return out
    b0 = int(live[0])
    lay = _layout(x)
    margins = Views(margins)
    k = n - b0
    D = block_len(k)
    nb = -(-k // D)
    cache: dict = {}

    def blocked(name):
        hit = cache.get(name)
        if hit is None:
            hit = cache[name] = _block(margins[name][b0:] if name is not None else (), INF, D, nb)
        return hit

    S = len(lay.reads)
    memo: dict = {}
    V = np.empty((D, S + 2, nb))  # V[:, t]: state t before each sample; row S: the weights; S + 1: -inf
    V[0, :S, 0] = -INF
    V[:, S] = _block(w[b0:], -INF, D, nb)
    V[:, S + 1] = -INF
    F = None  # the final states' max after each sample
    for (ts, rows), fin in zip(lay.levels, lay.final_at):
        lo = V[:, rows[:, 0]]  # (D, R, nb): what enters each state at each sample (a fresh array)
        for j in range(1, rows.shape[1]):
            np.maximum(lo, V[:, rows[:, j]], out=lo)
        hi = np.empty_like(lo)
        for r, t in enumerate(ts):
            _reads(lay.reads[t], blocked, memo, hi[:, r])
        np.minimum(lo, hi, out=lo)
        lc, hc = list(lo), list(hi)  # per column a contiguous (R, nb) view
        for j in range(1, D):  # hi first, in place; lo then reads the new hi (the same clamp)
            _clip(hc[j - 1], lc[j], hc[j], out=hc[j])
            _clip(lc[j - 1], lc[j], hc[j], out=lc[j])
        if nb > 1:  # the carry into each block: the low ends of the blocks' totals, scanned
            carry = np.full((1, len(ts), nb), -INF)
            carry[0, :, 1:] = scan_low_rows(lc[-1][:, :-1], hc[-1][:, :-1])
            _clip(carry, lo, hi, out=lo)
        # lo: after each sample; V holds the states one sample later (before the next sample)
        V[1:, ts] = lo[:-1]
        V[0, ts, 1:] = lo[-1, :, :-1]
        if len(fin):
            f = lo[:, fin].max(axis=1)
            F = f if F is None else np.maximum(F, f, out=F)
    out[b0 + 1 :] = F.T.reshape(-1)[:k]
    return out


class NfaStream:
    """The transfer of :func:`nfa_transfer`, one sample at a time (for
    :class:`tsc_core.robust_online.OnlineRobustness`): ``step(w, m)`` takes the weight of the start
    at this sample and the views' margins (bit order) and returns ``out`` at the next end. The
    states are updated last to first, in place (a state's other predecessors come before it, so
    they still hold their values from before the sample); plain floats, one comparison per
    transition and per view a state reads."""

    def __init__(self, x, index: Mapping[str, int]) -> None:
        a = build(x)
        S = len(a.names)
        self.names = [[index[nm] for nm in ns if not isinstance(nm, Neg)] for ns in a.names]
        self.negs = [[[index[k] for k in nm] for nm in ns if isinstance(nm, Neg)] for ns in a.names]
        self.into = [[] for _ in range(S)]
        for s, t in a.trans:
            if s != t:
                self.into[t].append(s)
        init = set(a.init)
        self.init = [t in init for t in range(S)]
        self.final = list(a.final)
        self.v = [-INF] * S

    def step(self, w: float, m) -> float:
        v, names, into, init, negs = self.v, self.names, self.into, self.init, self.negs
        for t in range(len(v) - 1, -1, -1):
            u = w if init[t] else -INF
            for s in into[t]:
                if v[s] > u:
                    u = v[s]
            y = v[t] if v[t] > u else u
            for j in names[t]:
                if m[j] < y:
                    y = m[j]
            for js in negs[t]:  # a not W: -min of W's margins
                q = -min([m[j] for j in js])
                if q < y:
                    y = q
            v[t] = y
        return max([v[f] for f in self.final])


def by_identity(cache: dict, key, make):
    """``make(key)``, kept in ``cache`` by ``key``'s identity (charts are frozen, and hashing one walks
    all of it: microseconds a call); at most 257 entries (the cache is emptied when it is full)."""
    hit = cache.get(id(key))
    if hit is None or hit[0] is not key:
        if len(cache) > 256:
            cache.clear()
        hit = cache[id(key)] = (key, make(key))
    return hit[1]
