"""Robustness in one pass over the trace: dynamic programming over the chart's structure.

What the value is (the contract, unchanged; ``DESIGN.md`` sec. 2-3)
-------------------------------------------------------------------

``rob(X, [b, e))`` for a basic chart ``X`` on a nonempty interval of samples, from the node views'
margins ``m_p[i]`` (one float per view and sample, bit order of the compiled chart):

- node ``p`` (duration bounds ``lo..hi`` samples, :func:`tsc_core.charts.duration_samples` with the
  compiled ``dt``): ``min(m_p[b:e])`` if ``lo <= e - b <= hi``, else ``-inf``;
- ``true``: ``+inf``; ``not X``: ``-rob(X)``; ``choice``: max; ``concurrent``: min;
- ``seq(X1..Xk)``: the max over switching points ``b = m0 < ... < mk = e`` of the min of the parts;
- a basic chart's robustness is ``rob(X, [0, n))``;
- premise-consequence ``(H, F, C)``: ``-max_m min(rob(H,[0,m)), rob(F,[m,n)), -rob(C,[m,n)))`` over
  ``m = 1..n-1``; with no ``m`` (``n = 1``) the max is ``-inf``, so the value is ``+inf``. Vacuity
  is not a special case: a trace whose premise fails everywhere gets a positive value bounded by
  how firmly the premise failed.

This is what :func:`tsc_core.semantics.monitor.robustness` (the bisection, kept as the reference) computes:
it finds the largest candidate value ``r`` (the margins, their negations, ``+-inf``) at which the
thresholded chart holds, where a node that occurs under an even number of negations (a
consequence's node) counts as true where ``m >= r`` and one under an odd number (a premise's node,
or under a ``not``) where ``m > -r``. That split makes ``rob >= r`` exactly "the thresholded chart
holds", so both give the same value. Every step of either is a min, a max or a negation of the
input floats (no arithmetic), so the result is always one of the input margins, a negated one, or
``+-inf``, and the two agree exactly: ``==`` on floats, i.e. bit for bit except that the sign of a
zero result (``0.0`` against ``-0.0``: a margin of exactly zero entering negated) is not defined
by either (the bisection returns whichever zero its sort puts last). Ties need no rule: equal
values are the same value. NaN margins are outside the contract (views on finite signals give
none). The sample times play no part: duration bounds count samples (``k`` samples last ``k *
dt``), so on irregular sample times the value is that of the same samples at the compiled ``dt``.

How it is computed
------------------

Each part ``X`` is a transfer ``out[e] = max_{b < e} min(w[b], rob(X, [b, e)))`` from a weight per start ``w``
(what the chart before it earned by ending at ``b``) to a value per end, on whole arrays (numpy). A sequence
chains transfers; a choice is the max of its parts'. A node is ``min(max(y, w[k]), m[k])`` per sample, a clamp;
clamps compose into clamps, so prefix values are a scan (blocked: a fixed number of vectorised passes per block
of :data:`SCAN_BLOCK`, then one carry per block) and a duration bound ``lo..hi`` is a window of ``hi - lo + 1``
clamps (van Herk / Gil-Werman blocks: a prefix and a suffix composition per block, two compositions per sample
whatever the window length; the prefix one column at a time across all blocks, ``D`` vectorised clamps for a
trace of ``n / D`` blocks of ``D``, or the blocked scan when the blocks are few) followed by a sliding minimum
over the last ``lo - 1`` samples. Two shortcuts: after ``true`` every start weighs the same, so a node there is
a sliding minimum; and the last part of a chain needs only its value at the trace's end, one max over its
starts. The work per sample does not depend on the sample rate.

A concurrency or negation needs one start point for all its parts. From a single start (the trace's first sample
forward, or its last sample backward on the reversed trace) they combine directly (min, minus), so they are handled
wherever their start is fixed: the first part of a sequence, the whole chart, the premise's history (forward) and
the future and consequence of a premise-consequence chart (backward, which gives ``rob(F, [m, n))`` for every ``m``
at once). A concurrency of nodes and ``true`` is one node (min of the margins, the intersection of the bounds)
anywhere. A concurrency with both ends free (in a later part of a sequence, e.g. the literal Fig. 2b ``seq(P,
concurrent(seq(A1, A2), ...), Q)``) whose parts have no duration bound and no ``not`` is a max-min automaton swept
once from the weighted starts (:mod:`tsc_core.robust_nfa`: a few numpy calls per automaton level, whatever the rate;
where only the chart's value is wanted, the parts after it are read backward from the trace's end, and the trace is
short enough for the meet's kept buffers, :func:`tsc_core.robust_meet.meet_fits`, the automaton is met in the middle
instead, :mod:`tsc_core.robust_meet`: half its levels forward, half backward). A ``not W`` with both ends free,
``W`` a window (a node with its bounds, ``true``, or a concurrency of them), is ``+inf`` outside the bounds and
``max(-m[b:e])`` inside, so from weighted starts it is a few running and sliding maxima
(:func:`tsc_core.robust_scan.window_not`); ``not seq(A, B)`` of windows without bounds four running maxima
(:mod:`tsc_core.robust_notseq`, stop 36); bounded windows beside ``seq(A, B)`` of such windows or beside ``not V``
two sliding max-min matrix products (:mod:`tsc_core.robust_bseq`, stop 37), beside ``seq(A1..Ak)`` or ``seq(A1..Ak)``
and ``not V`` those of a chain automaton (:mod:`tsc_core.robust_chain`, stop 38). Left to the bisection (:func:`plan`
None, :func:`robustness_value` falls back), read both ways, is a part with both ends free (after a sequence's first
part, at any depth of choices):

- a concurrency that is no window (only nodes and ``true`` under it), no max-min automaton (no bound inside;
  ``not W``, ``W`` an unbounded window, a factor; at most :data:`tsc_core.robust_nfa.MAX_STATES` states) and none
  of those chains (``concurrent(seq(A for 1-2 s, B), C)``, ``concurrent(A for 2 s, seq(B, not C))``);
- a ``not X`` where ``X`` is no window nor ``seq(A, B)`` of unbounded windows (``not seq(A, B, C)``, ``not seq(A
  for 2 s, B)``, ``not choice(A, B)``);

and in a premise-consequence chart such a part in the history (read forward) or in the future or the consequence
(read backward). Why: from weighted starts these need, per start, either a value that depends on the start's age
inside a product of parts (a bound inside a concurrency) or a min over runs (a negated sequence or choice), so the
starts do not merge into one clamp or one automaton's state values. A chart refused as written is read, where the
pass covers that, as :func:`tsc_core.robust_nnf.normal` (wrappers dropped, then the negation normal form: ``not not
X`` as ``X``, ``not choice`` a concurrency of the negations, ``not concurrent`` a choice; a bounded concurrency
spread, :func:`tsc_core.robust_nnf.distribute`; the same value on every interval): the shapes above are left.

:func:`robustness_result` adds, in the same pass over the views, per-atom margins: at the sample that decided the
value, and each atom's closest approach to its threshold over the trace (:class:`RobustnessResult`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from .robust_bseq import bseq_ok, bseq_run
from .robust_meet import meet_fits, nfa_meet
from .robust_nfa import by_identity, nfa_ok, nfa_transfer
from .robust_nnf import is_window, normal
from .robust_notseq import not_seq_ok, not_seq_transfer
from .robust_scan import INF, sliding_min, window_node, window_not
from .syntax import charts as C

__all__ = ["AtomMargin", "DecisiveSample", "RobustPass", "RobustnessResult", "plan", "plan_chart", "robustness_result",
           "robustness_value", "supported"]


# ---------------------------------------------------------------------------------------------
# Which charts the pass covers


def reverse(x: C.BasicChart) -> C.BasicChart:
    """The chart read backwards (sequences reversed at every level)."""
    if isinstance(x, C.Seq):
        return C.Seq(tuple(reverse(p) for p in reversed(x.parts)))
    if isinstance(x, (C.Choice, C.Concurrent)):
        return type(x)(tuple(reverse(p) for p in x.parts))
    if isinstance(x, C.Not):
        return C.Not(reverse(x.part))
    return x


_window_like = is_window  # a node, true, or a concurrency of only those


def supported(x: C.BasicChart, point: bool = True) -> bool:
    """Can the pass compute ``x`` from a single start (``point``) or from any weights per start?"""
    if isinstance(x, (C.Node, C.TrueChart)):
        return True
    if isinstance(x, C.Choice):
        return all(supported(p, point) for p in x.parts)
    if isinstance(x, C.Concurrent):
        return all(supported(p, True) for p in x.parts) if point else _window_like(x) or nfa_ok(x, True) or bseq_ok(x)
    if isinstance(x, C.Not) and isinstance(x.part, C.Not):  # not not X is X (stop 34)
        return supported(x.part.part, point)
    if isinstance(x, C.Not):  # from weighted starts: the negation of a window (window_not) or not seq(A, B)
        return supported(x.part, True) if point else _window_like(x.part) or not_seq_ok(x.part)
    assert isinstance(x, C.Seq)
    return supported(x.parts[0], point) and all(supported(p, False) for p in x.parts[1:])


_MEETS: dict[int, tuple] = {}


def _meet_parts(x: C.Seq) -> dict[int, C.BasicChart]:
    """Per part of the chain ``x`` that :func:`_meets` allows, the reversed chart of the parts after
    it (kept by the chain's identity: charts are frozen, and walking one costs microseconds)."""
    hit = _MEETS.get(id(x))
    if hit is None or hit[0] is not x:
        if len(_MEETS) > 256:
            _MEETS.clear()
        rest = {i: x.parts[i + 1 :] for i in range(len(x.parts) - 1)}
        hit = _MEETS[id(x)] = (x, {i: reverse(r[0] if len(r) == 1 else C.Seq(tuple(r)))
                                   for i, r in rest.items() if _meets(x.parts[i], r)})
    return hit[1]


def _meets(x, rest) -> bool:
    """Does the last chain's part ``x`` go to :func:`tsc_core.robust_meet.nfa_meet`: an automaton
    with both ends free whose later parts ``rest`` the pass reads backward from the trace's end?"""
    if not (isinstance(x, C.Concurrent) and not _window_like(x) and nfa_ok(x, True)):
        return False
    return supported(reverse(rest[0] if len(rest) == 1 else C.Seq(tuple(rest))), True)


_PLANS: dict[int, tuple] = {}


def plan(chart: C.Chart) -> str | None:
    """:func:`_plan_of` of the chart, or of its :func:`tsc_core.robust_nnf.nnf` where it refuses the
    chart as written (the same value on every interval; :func:`plan_chart` gives the chart read)."""
    return plan_chart(chart)[0]


def plan_chart(chart: C.Chart) -> tuple[str | None, C.Chart]:
    """(:func:`plan`, the chart the pass reads: ``chart`` or its rewrite), kept by identity."""
    return by_identity(_PLANS, chart, _plan_nnf)


def _plan_nnf(chart: C.Chart) -> tuple[str | None, C.Chart]:
    how = _plan_of(chart)
    alt = chart if how is not None else normal(chart)
    return (how, chart) if alt is chart else (_plan_of(alt), alt)


def _plan_of(chart: C.Chart) -> str | None:
    """How the pass reads the chart: ``"forward"``, ``"backward"`` (a basic chart on the reversed
    trace), ``"pc"`` (history forward, future and consequence backward), or None (bisection: the
    shapes the module doc lists)."""
    if isinstance(chart, C.PremiseConsequence):
        ok = supported(chart.history) and supported(reverse(chart.future)) and supported(reverse(chart.consequence))
        return "pc" if ok else None
    if supported(chart):
        return "forward"
    if supported(reverse(chart)):
        return "backward"
    return None


# ---------------------------------------------------------------------------------------------
# Transfers on arrays: w (n,) weight per start (None: the single start 0), out (n + 1,) per end


class RobustPass:
    def __init__(self, margins: Mapping[str, np.ndarray], dt: float | None, n: int) -> None:
        self.margins = margins
        self.dt = dt
        self.n = n
        self._bounds: dict = {}
        self._back: RobustPass | None = None

    def bounds(self, x: C.Node) -> tuple[int, int | None]:
        key = (x.min_duration, x.max_duration)
        hit = self._bounds.get(key)
        if hit is None:
            hit = self._bounds[key] = C.duration_samples(x, self.dt)
        return hit

    def window(self, x) -> tuple[np.ndarray | None, int, int | None]:
        """A concurrency of nodes and true as one node: (margins or None for true, lo, hi)."""
        if isinstance(x, C.TrueChart):
            return None, 1, None
        if isinstance(x, C.Node):
            lo, hi = self.bounds(x)
            return self.margins[x.name], lo, hi
        m, lo, hi = None, 1, None
        for p in x.parts:
            pm, plo, phi = self.window(p)
            if pm is not None:
                m = pm if m is None else np.minimum(m, pm)
            lo = max(lo, plo)
            hi = phi if hi is None else (hi if phi is None else min(hi, phi))
        return m, lo, hi

    def node(self, m: np.ndarray | None, lo: int, hi: int | None, w: np.ndarray | None) -> np.ndarray:
        n = self.n
        out = np.full(n + 1, -INF)
        if hi is not None and hi < lo:
            return out
        m = np.full(n, INF) if m is None else m
        if w is None:  # single start 0: the running minimum, within the bounds (ends lo .. hi)
            if lo <= n:
                top = n if hi is None else min(n, hi)
                np.minimum.accumulate(m[lo - 1 : top], out=out[lo : top + 1])
                if lo > 1:
                    np.minimum(out[lo : top + 1], m[: lo - 1].min(), out=out[lo : top + 1])
            return out
        live = np.flatnonzero(w > -INF)
        if not len(live):
            return out
        b0, b1 = int(live[0]), int(live[-1])
        if b0 == 1 and (w[1:] == w[1]).all():  # after true: every start but 0 weighs the same
            if lo + 1 <= n:  # the latest start b = e - lo >= 1 has the largest minimum
                out[lo + 1 :] = np.minimum(w[1], sliding_min(m, lo)[lo + 1 :])
            return out
        # starts before b0 and after b1 weigh -inf, so only the samples b0 .. end - 1 matter
        end = n if hi is None else min(n, b1 + hi)
        if b0 + lo <= end:
            out[b0 : end + 1] = window_node(w[b0:end], m[b0:end], lo, hi)
        return out

    def run(self, x: C.BasicChart, w: np.ndarray | None) -> np.ndarray:
        """out[e] = max_b min(w[b], rob(x, [b, e))) for e = 0..n (out[0] = -inf)."""
        if isinstance(x, C.TrueChart):
            out = np.full(self.n + 1, -INF)
            out[1:] = INF if w is None else np.maximum.accumulate(w)
            return out
        if isinstance(x, C.Node):
            lo, hi = self.bounds(x)
            return self.node(self.margins[x.name], lo, hi, w)
        if isinstance(x, C.Choice):
            return np.maximum.reduce([self.run(p, w) for p in x.parts]) if len(x.parts) > 1 else self.run(x.parts[0], w)
        if isinstance(x, C.Concurrent):
            if w is not None and bseq_ok(x):  # bounded windows beside seq(A, B) (robust_bseq)
                return bseq_run(self, x, w)
            if w is not None and not _window_like(x):  # both ends free, no duration bounds
                return nfa_transfer(x, self.margins, w)
            if w is not None:
                return self.node(*self.window(x), w)
            outs = [self.run(p, None) for p in x.parts]
            return np.minimum.reduce(outs) if len(outs) > 1 else outs[0]
        if isinstance(x, C.Not) and isinstance(x.part, C.Not):  # rob(not not X) = rob(X) on every interval
            return self.run(x.part.part, w)
        if isinstance(x, C.Not):
            if w is not None and not _window_like(x.part):  # not seq(A, B) of unbounded windows
                return not_seq_transfer(w, *(np.full(self.n, -INF) if m is None else -m
                                             for m, _, _ in map(self.window, x.part.parts)))
            if w is not None:  # not W, W a window (supported): its negation from weighted starts
                m, lo, hi = self.window(x.part)
                q = np.full(self.n, -INF) if m is None else -m
                return window_not(w, q, lo, hi)
            out = -self.run(x.part, None)
            out[0] = -INF
            return out
        assert isinstance(x, C.Seq)
        out = self.run(x.parts[0], w)
        for p in x.parts[1:]:
            out = self.run(p, out[:-1])
        return out

    def final(self, x: C.BasicChart, w: np.ndarray | None) -> float:
        """``run(x, w)[n]`` alone: the last part of a chain needs no value per end, only one max
        over its starts (of ``min(w[b], min m[b:n])``, a reversed running minimum)."""
        n = self.n
        if isinstance(x, C.TrueChart):
            return INF if w is None else float(w.max())
        if isinstance(x, C.Concurrent) and w is not None and not _window_like(x):
            if bseq_ok(x) or not meet_fits(x, n):  # run: robust_bseq's transfer, or the automaton's
                return float(self.run(x, w)[n])
            z = np.full(n + 1, -INF)
            z[n] = INF  # the part ends with the trace
            return nfa_meet(x, self.margins, w, z)
        if isinstance(x, C.Node) or isinstance(x, C.Concurrent) and w is not None:
            m, lo, hi = self.window(x) if isinstance(x, C.Concurrent) else (self.margins[x.name], *self.bounds(x))
            if hi is not None and hi < lo or lo > n:
                return -INF
            if m is None:
                m = np.full(n, INF)
            if w is None:
                return float(m.min()) if hi is None or n <= hi else -INF
            first = 0 if hi is None else max(0, n - hi)  # starts b in [n - hi, n - lo]
            suf = np.minimum.accumulate(m[first : n - lo + 1][::-1])[::-1]
            tail = m[n - lo + 1 :].min() if lo > 1 else INF
            return float(min(np.minimum(w[first : n - lo + 1], suf).max(), tail))
        if isinstance(x, C.Choice):
            return max(self.final(p, w) for p in x.parts)
        if isinstance(x, C.Concurrent):
            return min(self.final(p, None) for p in x.parts)
        if isinstance(x, C.Not) and isinstance(x.part, C.Not):
            return self.final(x.part.part, w)
        if isinstance(x, C.Not):
            return -self.final(x.part, None) if w is None else float(self.run(x, w)[n])
        assert isinstance(x, C.Seq)
        if len(x.parts) == 1:
            return self.final(x.parts[0], w)
        meet = _meet_parts(x)
        for i, p in enumerate(x.parts[:-1]):
            if w is not None and i in meet and meet_fits(p, n):  # an automaton with both ends free: the rest read backward
                return nfa_meet(p, self.margins, w, self.backward(meet[i]))
            w = self.run(p, w)[:-1]
        return self.final(x.parts[-1], w)

    def backward(self, rest) -> np.ndarray:
        """``z[e] = rob(seq(rest), [e, n))`` for ``e = 0..n`` (``-inf`` at ``n``), from the trace read
        backward; ``rest``: the parts, or (from :func:`_meet_parts`) their reversed chart."""
        if self._back is None:
            self._back = RobustPass({k: v[::-1] for k, v in self.margins.items()}, self.dt, self.n)
        if isinstance(rest, (tuple, list)):
            rest = reverse(rest[0] if len(rest) == 1 else C.Seq(tuple(rest)))
        return self._back.run(rest, None)[::-1]


def _value_one(chart: C.Chart, how: str, names: tuple[str, ...], marg, dt: float | None) -> float:
    """One trace's value; ``marg[j]``: view ``j``'s margins (a (k, n) array or k arrays of n)."""
    n = len(marg[0])
    fwd = {name: marg[j] for j, name in enumerate(names)}
    if how == "forward":
        return float(RobustPass(fwd, dt, n).final(chart, None))
    bwd = {name: marg[j][::-1] for j, name in enumerate(names)}
    if how == "backward":
        return float(RobustPass(bwd, dt, n).final(reverse(chart), None))
    assert how == "pc"
    if n < 2:
        return INF
    h = RobustPass(fwd, dt, n).run(chart.history, None)  # h[m] = rob(H, [0, m))
    back = RobustPass(bwd, dt, n)
    c = back.run(reverse(chart.consequence), None)  # c[n - m] = rob(C, [m, n))
    worst = np.minimum(h[1:n], -c[n - 1 : 0 : -1])  # m = 1 .. n - 1
    if not isinstance(chart.future, C.TrueChart):  # a true future is +inf on every [m, n)
        np.minimum(worst, back.run(reverse(chart.future), None)[n - 1 : 0 : -1], out=worst)
    return float(-worst.max())


def robustness_value(compiled, margins: list[np.ndarray], fallback: Callable | None = None) -> float | np.ndarray:
    """The robustness of the whole trace(s) from per-view margins (bit order), in one pass.

    Same signature and the same value as :func:`tsc_core.semantics.monitor.robustness` (the bisection):
    ``margins[j]`` of shape ``(n,)`` or ``(B, n)``; returns a float, or an array of shape ``(B,)``.
    For a chart :func:`plan` does not cover (or one without views) it calls ``fallback(compiled,
    margins)``, the bisection as :mod:`tsc_core.semantics.monitor` passes it (this module imports nothing of
    the monitors), and without a fallback raises ValueError naming the chart.
    """
    how, chart = plan_chart(compiled.chart)
    if how is None or not margins:
        if fallback is None:
            raise ValueError(f"chart {getattr(compiled.chart, 'name', '') or compiled.chart!r}: the single pass does not"
                             " cover it (tsc_core.robust.plan gives None); pass fallback=tsc_core.semantics.monitor.robustness")
        return fallback(compiled, margins)
    rows = [np.asarray(m, dtype=float) for m in margins]
    if all(r.ndim == 1 for r in rows) and len({len(r) for r in rows}) == 1:  # one trace: no copy
        return _value_one(chart, how, compiled.node_names, rows, compiled.dt)
    marg = np.stack(rows, axis=-2)  # (..., k, n)
    if marg.ndim == 2:
        return _value_one(chart, how, compiled.node_names, marg, compiled.dt)
    return np.array([_value_one(chart, how, compiled.node_names, row, compiled.dt) for row in marg])


# ---------------------------------------------------------------------------------------------
# The result with per-atom margins


@dataclass(frozen=True)
class DecisiveSample:
    """A (node, sample) whose margin, with the sign it enters the chart with, is the robustness."""

    node: str
    index: int
    margin: float  # the view's margin there
    sign: int  # +1, or -1 where it enters negated (a premise's node, or under a not)


@dataclass(frozen=True)
class AtomMargin:
    """One atom (comparison or geometric predicate) of one node's view.

    ``decisive_margin``: its margin at the decisive sample (None if no sample decided, e.g. an
    infinite robustness); ``closest_margin`` / ``closest_index``: its margin where ``|margin|`` is
    smallest over the trace (the closest approach to flipping; the earliest such sample)."""

    node: str
    atom: str
    decisive_margin: float | None
    closest_margin: float
    closest_index: int


@dataclass(frozen=True)
class RobustnessResult:
    """The chart's robustness of one trace, with what decided it.

    ``value``: as :func:`robustness_value`; ``method``: ``"pass"`` (the single pass),
    ``"bisection"``, or ``"given"`` (the caller's value, from its own check of the same trace);
    ``decisive``: every (node, sign) whose signed margin equals the value somewhere, at its
    earliest such sample (empty for ``+-inf``), the first one the deciding sample; ``hits``: per
    (node, sign) of ``decisive``, every such sample (increasing); ``node_closest``: per node,
    (sample, margin) where its view's ``|margin|`` is smallest; ``atoms``: per atom of every node.
    """

    value: float
    method: str
    decisive: tuple[DecisiveSample, ...]
    node_closest: dict[str, tuple[int, float]]
    atoms: tuple[AtomMargin, ...]
    hits: dict[tuple[str, int], np.ndarray] = field(default_factory=dict, repr=False, compare=False)

    @property
    def deciding(self) -> DecisiveSample | None:
        return self.decisive[0] if self.decisive else None


def robustness_result(compiled, signals: Mapping[str, np.ndarray], fallback: Callable | None = None, *,
                      evaluator=None, cache: dict | None = None, value: float | None = None) -> RobustnessResult:
    """Robustness of one trace (signals of shape (n,)) with per-node and per-atom margins
    (``fallback``: as for :func:`robustness_value`).

    ``evaluator`` / ``cache``: a :class:`tsc_core.views.Evaluator` of the same signals and its atom
    cache, to reuse what the caller evaluated (the cache is filled in); ``value``: the robustness
    when the caller already has it (a check of the same trace), so that only the margins are read.
    """
    from .syntax.views import Evaluator, format_atom_text

    ev = Evaluator(compiled.board, signals) if evaluator is None else evaluator
    cache = {} if cache is None else cache
    n = int(np.broadcast_shapes(*(np.shape(v) for v in signals.values()))[-1]) if signals else 1
    margins = []
    for v in compiled.views:
        _, m = v.evaluate(signals, ev, cache)
        margins.append(np.broadcast_to(np.asarray(m, dtype=float), (n,)))
    if value is not None:
        method = "given"
    else:
        method = "pass" if plan(compiled.chart) is not None and margins else "bisection"
        value = float(robustness_value(compiled, margins, fallback)) if margins else _no_view_value(compiled, n)
    value = float(value)
    signs = C.node_polarities(compiled.chart)
    decisive, hits = [], {}
    if np.isfinite(value):
        for j, name in enumerate(compiled.node_names):
            for s in sorted(signs.get(name, ()), reverse=True):
                at = np.flatnonzero(s * margins[j] == value)
                if len(at):
                    hits[(name, s)] = at
                    decisive.append(DecisiveSample(name, int(at[0]), float(margins[j][at[0]]), s))
        decisive.sort(key=lambda d: (d.index, compiled.node_names.index(d.node), -d.sign))
    node_closest = {}
    for j, name in enumerate(compiled.node_names):
        k = int(np.argmin(np.abs(margins[j]))) if n else 0
        node_closest[name] = (k, float(margins[j][k]))
    at = decisive[0].index if decisive else None
    atoms = []
    for j, name in enumerate(compiled.node_names):
        for a in compiled.views[j].atoms:
            _, m = cache[a] if a in cache else ev.atom(a)
            m = np.broadcast_to(np.asarray(m, dtype=float), (n,))
            k = int(np.argmin(np.abs(m)))
            atoms.append(AtomMargin(name, format_atom_text(a), None if at is None else float(m[at]), float(m[k]), k))
    return RobustnessResult(value, method, tuple(decisive), node_closest, tuple(atoms), hits)


def _no_view_value(compiled, n: int) -> float:
    """A chart without views (only ``true``): +inf where it holds, else -inf."""
    state = compiled.auto.run([0] * n)
    return INF if compiled.states.holds(state) else -INF
