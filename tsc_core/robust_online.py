"""The running robustness of a basic chart read forward, or of a premise-consequence chart of
:func:`online_pc_supported` (:class:`OnlineRobustness`): after each sample, the
offline value (:func:`tsc_core.robust.robustness_value`) of the prefix seen so far, at a cost per
sample that does not grow with the sample rate. The offline pass and the contract it
keeps are in :mod:`tsc_core.robust`; this module is its online twin.
"""

from __future__ import annotations

import copy
from collections import deque

from .robust import _window_like, plan, plan_chart, supported
from .robust_bseq import BSeqStream, bseq_split, lengths, notwin_split, seqnot_split
from .robust_chain import ChainStream
from .robust_nfa import NfaStream
from .robust_nnf import normal
from .robust_notseq import NotSeqStream
from .robust_online_band import BoundedPC, bounded_ok
from .robust_online_pc import (
    CoFalse,
    CoThenTrue,
    CoTrueThen,
    CoWindow,
    PCStream,
    TrackedPC,
    co_ok,
    neg_clauses,
    tracked_ok,
)
from .robust_scan import INF
from .syntax import charts as C

__all__ = ["OnlineRobustness", "online_pc_supported"]


# ---------------------------------------------------------------------------------------------
# Online: the same transfers, one sample at a time (basic charts the forward pass covers)


def _clamp(y: float, lh: tuple[float, float]) -> float:
    lo, hi = lh
    return lo if y < lo else hi if y > hi else y


def _then(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    """``b after a`` for scalar clamps."""
    return _clamp(a[0], b), _clamp(a[1], b)


class _Window:
    """Composition of the last ``D`` clamps pushed (two stacks: amortised O(1) per push)."""

    def __init__(self, D: int) -> None:
        self.D = D
        self.front: list[tuple[float, float]] = []  # suffix compositions, the oldest last
        self.back = (-INF, INF)
        self.back_items: list[tuple[float, float]] = []

    def push(self, f: tuple[float, float]) -> None:
        self.back_items.append(f)
        self.back = _then(self.back, f)
        if len(self.front) + len(self.back_items) > self.D:
            if not self.front:
                acc = (-INF, INF)
                for g in reversed(self.back_items):
                    acc = _then(g, acc)
                    self.front.append(acc)
                self.back_items, self.back = [], (-INF, INF)
            self.front.pop()

    def value(self) -> float:
        f = self.front[-1] if self.front else (-INF, INF)
        return _then(f, self.back)[0]


class _NodeStream:
    """out[e] = max over starts b (within the bounds) of min(w[b], min m[b:e]), per sample."""

    def __init__(self, lo: int, hi: int | None, point: bool) -> None:
        self.lo, self.hi, self.point = lo, hi, point
        self.e = 0
        self.run = INF  # point mode: the running minimum
        self.delay: deque = deque()  # general mode: the clamps of the last lo samples
        self.mins: deque = deque()  # (index, margin), margins increasing: the last lo - 1 samples' minimum first
        self.y = -INF
        self.window = _Window(hi - lo + 1) if hi is not None and hi >= lo else None

    def step(self, w: float, m: float) -> float:
        self.e += 1
        e, lo, hi = self.e, self.lo, self.hi
        if hi is not None and hi < lo:
            return -INF
        if self.point:
            self.run = m if m < self.run else self.run
            return self.run if e >= lo and (hi is None or e <= hi) else -INF
        self.delay.append((min(w, m), m))
        mins = self.mins
        while mins and mins[-1][1] >= m:
            mins.pop()
        mins.append((e - 1, m))
        if len(self.delay) < lo:
            return -INF
        f = self.delay.popleft()  # f_{e - lo}: the newest clamp of the starts' window
        while mins and mins[0][0] <= e - lo:
            mins.popleft()
        if self.window is None:
            self.y = _clamp(self.y, f)
            h = self.y
        else:
            self.window.push(f)
            h = self.window.value()
        tail = mins[0][1] if mins else INF
        return h if h < tail else tail


class _TrueStream:
    def __init__(self, point: bool) -> None:
        self.point, self.acc = point, -INF

    def step(self, w: float, m) -> float:
        if self.point:
            return INF
        self.acc = w if w > self.acc else self.acc
        return self.acc


class _ViewStream:
    """A node (or a concurrency of nodes and true): its margin is the min over ``js``."""

    def __init__(self, stream: _NodeStream, js: list[int]) -> None:
        self.stream, self.js = stream, js

    def step(self, w: float, m) -> float:
        js = self.js
        v = INF if not js else m[js[0]] if len(js) == 1 else min(m[j] for j in js)
        return self.stream.step(w, v)


class _Combine:
    def __init__(self, kind: str, parts: list) -> None:
        self.kind, self.parts = kind, parts

    def step(self, w: float, m) -> float:
        if self.kind == "not":
            return -self.parts[0].step(w, m)
        outs = [p.step(w, m) for p in self.parts]
        return max(outs) if self.kind == "max" else min(outs)


class _SeqStream:
    def __init__(self, parts: list) -> None:
        self.parts = parts
        self.prev = [-INF] * len(parts)  # each part's value at the previous end: the next part's weight

    def step(self, w: float, m) -> float:
        v, prev = w, self.prev
        for i, p in enumerate(self.parts):
            out = p.step(v, m)
            v, prev[i] = prev[i], out
        return out


def online_pc_supported(chart) -> bool:
    """A premise-consequence chart whose running robustness :class:`OnlineRobustness` streams, with
    a history read forward (:func:`tsc_core.robust.supported`) and either

    - the future ``true`` and a consequence built from windows (a node, or a concurrency of nodes
      and true), ``seq(true, W)``, ``seq(W, true)`` (``W`` a window), ``not X`` (``X`` any chart
      the forward pass reads from weighted starts) and concurrency of those (every shipped
      premise-consequence chart is one; :class:`tsc_core.robust_online_pc.PCStream`), or
    - a future without duration bounds or ``not`` (:func:`tsc_core.robust_nfa.nfa_ok`, ``true``
      included; since stop 35 with ``not W`` inside, ``W`` a window without bounds, the automaton
      factor of ``nfa_ok(.., neg=True)``) and a consequence of nodes without duration bounds, ``true`` and ``not X`` (``X``
      without bounds or ``not``) under choice and concurrency (:func:`tsc_core.robust_online_pc.neg_clauses`;
      :class:`tsc_core.robust_online_pc.TrackedPC`), or
    - a future as above without ``not`` and a consequence that is one window with any duration bounds (a node,
      ``true``, or a concurrency of them), or the negation of one (issue 26 stop 32;
      :class:`tsc_core.robust_online_band.BoundedPC`: the starts in three bands by age, younger
      than the lower bound, within the bounds, older than the upper one, each band's vectors
      mapped together).

    What remains outside, and why (the running value is ``-max_m min(h[m], rob(F, [m, now)),
    -rob(C, [m, now)))`` over every switching point ``m`` at once, with the end moving):

    - a future with a duration bound or a ``not X`` (``X`` no window without bounds): from each start its value depends on the
      start's age inside the future's own parts (a bound) or is a min over runs (``not``), so the
      starts do not merge into the state values of one max-min automaton;
    - beside a future other than ``true``, a consequence with a duration-bounded part that is not
      the whole consequence (a bounded node in a choice, or beside unbounded clauses): each bounded part splits the starts by its own age bands, and the bands of
      several parts cross (a choice's negation is a min over its parts per start), so one band
      per part is not enough;
    - a sequence in the consequence other than ``seq(true, W)`` and ``seq(W, true)`` with the
      future ``true`` (two windows, a nested sequence, ``seq(true, W, true)``), or any sequence
      beside another future: its negation is a min over the cuts inside the max over the
      starts, so every cut of every start would be kept;
    - a ``not X`` in the consequence beside a future other than ``true``, where ``X`` has a
      duration bound or a ``not`` (``X`` is then no automaton factor), unless the consequence is
      ``not W`` alone with ``W`` a window;
    - a history the forward pass does not read (:func:`tsc_core.robust.supported`).
    """
    if not isinstance(chart, C.PremiseConsequence) or not supported(chart.history):
        return False
    if isinstance(chart.future, C.TrueChart) and co_ok(chart.consequence):
        return True
    return tracked_ok(chart) or bounded_ok(chart)


class OnlineRobustness:
    """The running robustness of one trace, ``rob(chart, [0, now])``, one sample at a time.

    For basic charts that :func:`plan` reads forward (a concurrency with both ends free as the
    pass's max-min automaton, :class:`tsc_core.robust_nfa.NfaStream`), and premise-consequence
    charts that :func:`online_pc_supported` accepts. With the future ``true`` the value of the
    prefix ``[0, now]`` is ``-max_m min(rob(H, [0, m)), -rob(C, [m, now]))``, the history read
    forward and its running value the weight of each switching point ``m`` in a transfer of the
    negated consequence (``-rob`` of a window over ``[m, e)`` is ``+inf`` outside its bounds, else
    the largest ``-v`` over its samples: the largest ``min(w[m], -v[i])`` over pairs ``m <= i``,
    kept per window of starts as a segment aggregate on two stacks). With another future (or a
    choice in the consequence) :class:`tsc_core.robust_online_pc.TrackedPC` steps the future's automaton
    from the weighted starts, once per subset of each clause of the negated consequence; with a
    bounded window as the consequence :class:`tsc_core.robust_online_band.BoundedPC` keeps the
    starts in bands by age. Not covered: the shapes :func:`online_pc_supported`'s docstring lists, and charts the offline pass
    leaves to the bisection (a chart refused as written is read, as offline, as its negation normal
    form where that is covered: :mod:`tsc_core.robust_nnf`). The value after
    each sample equals :func:`robustness_value` of the prefix (``-inf`` before the first sample).
    Work per sample: a few float comparisons per node, amortised (a duration bound is a window of
    clamps or segments on two stacks, a sliding minimum on a monotone queue), independent of the
    sample rate. State: plain Python objects of lists, deques and floats; :func:`copy.deepcopy`
    copies them and shares the compiled chart.
    """

    def __init__(self, compiled) -> None:
        how, chart = plan_chart(compiled.chart)  # the chart as written, or its rewrite (robust_nnf)
        if how != "forward":
            chart = next((x for x in (compiled.chart, normal(compiled.chart)) if online_pc_supported(x)), None)
        if chart is None:
            raise NotImplementedError(
                f"chart {compiled.name!r}: online robustness covers basic charts read forward"
                f" (tsc_core.robust.plan gives {plan(compiled.chart)!r}) and the premise-consequence charts"
                " of tsc_core.robust_online.online_pc_supported (future true and a consequence of windows,"
                " seq(true, W), seq(W, true), not and concurrency; or a future without duration bounds and a"
                " consequence without them, its nodes and negated parts under choice and concurrency, or one"
                " window with any bounds or its negation)"
            )
        self.compiled, self._chart = compiled, chart
        self.index = {name: j for j, name in enumerate(compiled.node_names)}
        self.reset()

    def reset(self) -> None:
        self._root = self._build(self._chart, True)
        self.value = -INF

    def __deepcopy__(self, memo: dict) -> OnlineRobustness:
        """A copy of the state (the streams); the compiled chart is shared."""
        out = OnlineRobustness.__new__(OnlineRobustness)
        out.compiled, out._chart, out.index, out.value = self.compiled, self._chart, self.index, self.value
        out._root = copy.deepcopy(self._root, memo)
        return out

    def _co(self, x):
        """The stream of ``max_b min(w[b], -rob(x, [b, e)))`` (``x`` as :func:`co_ok` allows)."""
        if isinstance(x, (C.Seq, C.Choice)) and len(x.parts) == 1:
            return self._co(x.parts[0])
        if _window_like(x):
            if isinstance(x, C.TrueChart):
                return CoFalse()
            return CoWindow(*self._bounds_js(x))
        if isinstance(x, C.Concurrent):
            return _Combine("max", [self._co(p) for p in x.parts])
        if isinstance(x, C.Not):
            return self._build(x.part, False)
        a, b = x.parts
        return CoTrueThen(*self._bounds_js(b)) if isinstance(a, C.TrueChart) else CoThenTrue(*self._bounds_js(a))

    def _bounds_js(self, x) -> tuple[int, int | None, list[int]]:
        if isinstance(x, C.TrueChart):
            return 1, None, []
        if isinstance(x, C.Node):
            return (*C.duration_samples(x, self.compiled.dt), [self.index[x.name]])
        return self._window(x)

    def _build(self, x, point: bool):
        dt = self.compiled.dt
        if isinstance(x, C.PremiseConsequence):
            if isinstance(x.future, C.TrueChart) and co_ok(x.consequence):
                return PCStream(self._build(x.history, True), self._co(x.consequence))
            if tracked_ok(x):
                return TrackedPC(self._build(x.history, True), x.future, neg_clauses(x.consequence), self.index)
            neg = isinstance(x.consequence, C.Not)
            w = x.consequence.part if neg else x.consequence
            return BoundedPC(self._build(x.history, True), x.future, *self._bounds_js(w), self.index, negated=neg)
        if isinstance(x, C.TrueChart):
            return _TrueStream(point)
        if isinstance(x, C.Not) and isinstance(x.part, C.Not):  # not not X is X (as the offline pass reads it)
            return self._build(x.part.part, point)
        split = bseq_split(x) if isinstance(x, C.Concurrent) and not point else None
        if split:  # bounded windows beside seq(A, B) of unbounded windows (robust_bseq)
            lo, hi, jb = self._window(C.Concurrent(split[0]))
            js = [self._bounds_js(p)[2] for p in split[1].parts]
            return BSeqStream(lo, hi, jb, *js) if len(js) == 2 else ChainStream(lo, hi, jb, js)
        split = seqnot_split(x) if isinstance(x, C.Concurrent) and not point else None
        if split:  # windows, a sequence and not V (robust_chain): by the lengths outside V's bounds and inside
            lo1, hi1, jb = self._window(C.Concurrent(split[0]))
            lo2, hi2, jv = self._bounds_js(split[2])
            js = [self._bounds_js(p)[2] for p in split[1].parts]
            outside, inside = lengths(lo1, hi1, lo2, hi2)
            parts = [BSeqStream(lo, hi, jb, *js) if len(js) == 2 else ChainStream(lo, hi, jb, js) for lo, hi in outside]
            parts += [ChainStream(*inside, jb, js, jv)] if inside else []
            return _Combine("max", parts or [_ViewStream(_NodeStream(2, 1, False), jb)])  # no length: -inf
        split = notwin_split(x) if isinstance(x, C.Concurrent) and not point else None
        if split:  # windows beside not V, some bounded (robust_bseq): by the lengths outside V's bounds and inside
            lo1, hi1, jb = self._window(C.Concurrent(split[0]))
            lo2, hi2, jv = self._bounds_js(split[1])
            outside, inside = lengths(lo1, hi1, lo2, hi2)
            parts = [_ViewStream(_NodeStream(lo, hi, False), jb) for lo, hi in outside]
            parts += [BSeqStream(*inside, jb, jv, hit=True)] if inside else []
            return _Combine("max", parts or [_ViewStream(_NodeStream(2, 1, False), jb)])  # no length: -inf
        if isinstance(x, C.Concurrent) and not point and not _window_like(x):  # both ends free
            return NfaStream(x, self.index)
        if isinstance(x, C.Node) or isinstance(x, C.Concurrent) and not point:
            if isinstance(x, C.Node):
                lo, hi = C.duration_samples(x, dt)
                js = [self.index[x.name]]
            else:
                lo, hi, js = self._window(x)
            return _ViewStream(_NodeStream(lo, hi, point), js)
        if isinstance(x, C.Not):
            if not point and not _window_like(x.part):  # not seq(A, B) of unbounded windows
                return NotSeqStream(*(self._bounds_js(p)[2] for p in x.part.parts))
            if not point:  # not W from weighted starts (W a window): the consequence's co-window
                return CoWindow(*self._bounds_js(x.part))
            return _Combine("not", [self._build(x.part, True)])
        if isinstance(x, (C.Choice, C.Concurrent)):
            kind = "max" if isinstance(x, C.Choice) else "min"
            return _Combine(kind, [self._build(p, point if kind == "max" else True) for p in x.parts])
        assert isinstance(x, C.Seq)
        return _SeqStream([self._build(p, point if i == 0 else False) for i, p in enumerate(x.parts)])

    def _window(self, x) -> tuple[int, int | None, list[int]]:
        lo, hi, js = 1, None, []
        for p in x.parts:
            if isinstance(p, C.TrueChart):
                continue
            if isinstance(p, C.Node):
                plo, phi = C.duration_samples(p, self.compiled.dt)
                pjs = [self.index[p.name]]
            else:
                plo, phi, pjs = self._window(p)
            lo = max(lo, plo)
            hi = phi if hi is None else (hi if phi is None else min(hi, phi))
            js += pjs
        return lo, hi, js

    def step(self, margins) -> float:
        """Advance by one sample given each view's margin (bit order); returns the running value."""
        self.value = float(self._root.step(INF, margins))
        return self.value
