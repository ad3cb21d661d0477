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
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from . import charts as C

__all__ = ["MAX_STATES", "Nfa", "NfaStream", "build", "nfa_ok", "nfa_transfer", "unbounded"]

INF = np.inf
#: The most states an automaton of the pass may have (a product of the concurrent parts' sizes).
MAX_STATES = 512


def unbounded(x: C.Node) -> bool:
    """A node without a duration bound (a minimum of at most zero is one sample: no bound)."""
    return x.max_duration is None and (x.min_duration is None or x.min_duration <= 0)


def _size(x) -> int | None:
    if isinstance(x, C.Node):
        return 1 if unbounded(x) else None
    if isinstance(x, C.TrueChart):
        return 1
    if isinstance(x, (C.Seq, C.Choice, C.Concurrent)):
        sizes = [_size(p) for p in x.parts]
        if any(s is None for s in sizes):
            return None
        if isinstance(x, C.Concurrent):
            out = 1
            for s in sizes:
                out = min(out * s, MAX_STATES + 1)
            return out
        return sum(sizes)
    return None  # not: its negation is no max-min automaton


def nfa_ok(x) -> bool:
    """Is ``x`` a part without duration bounds or ``not`` and with at most :data:`MAX_STATES`
    states (so :func:`nfa_transfer` computes it from weighted starts)?"""
    s = _size(x)
    return s is not None and s <= MAX_STATES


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
    """The automaton of ``x`` (:func:`nfa_ok` must hold)."""
    if isinstance(x, C.Node):
        return Nfa(((x.name,),), ((0, 0),), (0,), (0,))
    if isinstance(x, C.TrueChart):
        return Nfa(((),), ((0, 0),), (0,), (0,))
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


def nfa_transfer(x, margins: Mapping[str, np.ndarray], w: np.ndarray, scan) -> np.ndarray:
    """``out[e] = max_b min(w[b], rob(x, [b, e)))`` for ``e = 0..n`` (``w`` of shape ``(n,)``;
    ``x`` as :func:`nfa_ok` allows; ``margins``: node name -> ``(n,)``; ``scan``:
    :func:`tsc_core.robust.prefix_low`, passed in so that this module imports nothing of the pass).

    Every state has a loop and every other transition leads to a later state (a node or ``true``
    is one state; ``seq`` and ``choice`` place their parts' states one after the other; the
    product of two such orders is one too), so the states are computed one after the other, each
    over the whole trace: state ``t`` after sample ``i`` is ``min(max(v_t, u_i), x_i)``, a clamp of
    its own previous value, where ``u_i`` (what enters it at sample ``i``: its other predecessors
    before the sample, and the start's weight if ``t`` is initial) is already known, so the
    states' values are the blocked prefix scan of the pass's clamps, one per state. Before the
    first start that weighs more than ``-inf`` every state is ``-inf``, so it begins there."""
    n = len(w)
    out = np.full(n + 1, -INF)
    live = np.flatnonzero(w > -INF)
    if not len(live):
        return out
    b0 = int(live[0])
    a = build(x)
    S, k = len(a.names), n - b0
    init = set(a.init)
    into: list[list[int]] = [[] for _ in range(S)]
    for s, t in a.trans:
        if s != t:
            assert s < t, "the automaton's states are not in order"
            into[t].append(s)
    V = np.full((S, k + 1), -INF)  # V[t, i]: state t after i samples from b0
    for t in range(S):
        xt = np.full(k, INF)
        for name in a.names[t]:
            np.minimum(xt, margins[name][b0:], out=xt)
        u = w[b0:].copy() if t in init else np.full(k, -INF)
        for s in into[t]:
            np.maximum(u, V[s, :k], out=u)
        V[t, 1:] = scan(np.minimum(u, xt), xt)
    out[b0 + 1 :] = V[list(a.final), 1:].max(axis=0)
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
        self.names = [[index[nm] for nm in ns] for ns in a.names]
        self.into = [[] for _ in range(S)]
        for s, t in a.trans:
            if s != t:
                self.into[t].append(s)
        init = set(a.init)
        self.init = [t in init for t in range(S)]
        self.final = list(a.final)
        self.v = [-INF] * S

    def step(self, w: float, m) -> float:
        v, names, into, init = self.v, self.names, self.into, self.init
        for t in range(len(v) - 1, -1, -1):
            u = w if init[t] else -INF
            for s in into[t]:
                if v[s] > u:
                    u = v[s]
            y = v[t] if v[t] > u else u
            for j in names[t]:
                if m[j] < y:
                    y = m[j]
            v[t] = y
        return max([v[f] for f in self.final])
