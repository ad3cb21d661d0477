"""The running robustness of a basic chart read forward (:class:`OnlineRobustness`): after each
sample, the offline value (:func:`tsc_core.robust.robustness_value`) of the prefix seen so far, at
a cost per sample that does not grow with the sample rate. The offline pass and the contract it
keeps are in :mod:`tsc_core.robust`; this module is its online twin.
"""

from __future__ import annotations

import copy
from collections import deque

from . import charts as C
from .robust import INF, plan

__all__ = ["OnlineRobustness"]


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


class OnlineRobustness:
    """The running robustness of one trace, ``rob(chart, [0, now])``, one sample at a time.

    For basic charts that :func:`plan` reads forward (a premise-consequence chart needs its
    future and consequence read backwards from the end, which does not exist yet online: not
    covered; nor charts the offline pass leaves to the bisection). The value after each sample
    equals :func:`robustness_value` of the prefix. Work per sample: a few float comparisons per
    node, amortised (a duration bound is a window of clamps on two stacks, a sliding minimum on a
    monotone queue), independent of the sample rate. State: plain Python objects of lists, deques
    and floats; :func:`copy.deepcopy` copies them and shares the compiled chart.
    """

    def __init__(self, compiled) -> None:
        if plan(compiled.chart) != "forward":
            raise NotImplementedError(
                f"chart {compiled.name!r}: online robustness covers basic charts read forward"
                f" (tsc_core.robust.plan gives {plan(compiled.chart)!r})"
            )
        self.compiled = compiled
        self.index = {name: j for j, name in enumerate(compiled.node_names)}
        self.reset()

    def reset(self) -> None:
        self._root = self._build(self.compiled.chart, True)
        self.value = -INF

    def __deepcopy__(self, memo: dict) -> OnlineRobustness:
        """A copy of the state (the streams); the compiled chart is shared."""
        out = OnlineRobustness.__new__(OnlineRobustness)
        out.compiled, out.index, out.value = self.compiled, self.index, self.value
        out._root = copy.deepcopy(self._root, memo)
        return out

    def _build(self, x, point: bool):
        dt = self.compiled.dt
        if isinstance(x, C.TrueChart):
            return _TrueStream(point)
        if isinstance(x, C.Node) or isinstance(x, C.Concurrent) and not point:
            if isinstance(x, C.Node):
                lo, hi = C.duration_samples(x, dt)
                js = [self.index[x.name]]
            else:
                lo, hi, js = self._window(x)
            return _ViewStream(_NodeStream(lo, hi, point), js)
        if isinstance(x, C.Not):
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
