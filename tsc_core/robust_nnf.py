"""Negations pushed down (De Morgan) for the single pass: a chart with the same value on every interval.

On one interval ``[b, e)`` the semantics (``DESIGN.md`` sec. 2) reads ``choice`` as or,
``concurrent`` as and and ``not`` as not, and the robustness (:mod:`tsc_core.robust`'s contract)
as max, min and minus. So on every interval

- ``not not X`` has the value of ``X`` (``-(-r) == r``);
- ``not choice(A, B)`` that of ``concurrent(not A, not B)`` (``-max(a, b) == min(-a, -b)``);
- ``not concurrent(A, B)`` that of ``choice(not A, not B)`` (``-min(a, b) == max(-a, -b)``),

and each holds exactly on floats, ``+-inf`` included: negation is exact and max / min only pick
one of their inputs (only the sign of a zero result may differ, which the contract leaves open,
and NaN margins are outside it). Sequences keep their switching points, so a rewrite inside a
part of a sequence, or of a premise-consequence chart's history, future or consequence, leaves
the chart's value unchanged.

:func:`nnf` applies the rules at every depth, keeping as they are the negations the pass reads
directly: ``not W`` with ``W`` a window (a node, ``true``, or a concurrency of only those; from
weighted starts :func:`tsc_core.robust_scan.window_not`), and ``not seq(..)`` (no rule applies;
the sequence's own parts are rewritten). :func:`tsc_core.robust.plan` reads the rewritten chart
only where it refuses the chart as written, so the charts the pass read before keep their values
bit for bit and their cost. What the rewrite adds: a ``not`` that lands on a concurrency's part
or a choice's part with both ends free and vanishes there or becomes a window's negation (``not
choice(not A, not seq(B, C))`` is ``concurrent(A, seq(B, C))``, a max-min automaton;
``concurrent(not not seq(A, B), C)`` one too; ``not concurrent(not seq(A, B), C)`` is
``choice(seq(A, B), not C)``). What it does not: ``not choice(A, B)`` with both ends free becomes
``concurrent(not A, not B)``, a concurrency with a ``not`` inside, which the pass still leaves to
the bisection.

:func:`simplify` (issue 26 stop 35) drops what only wraps or repeats: ``seq``, ``choice`` and
``concurrent`` of one part are that part, nested ones of the same kind are flattened (the switching
points of ``seq(seq(A, B), C)`` are those of ``seq(A, B, C)``; max and min are associative), a
repeated part of a choice or a concurrency counts once, ``true`` inside a concurrency and ``not
true`` (``-inf`` on every interval) inside a choice are dropped, a choice with ``true`` is
``true``, and a sequence or concurrency with ``not true`` is ``not true``. Each holds exactly on
every nonempty interval (max and min only pick one of their inputs). Of 3,000 ``big_charts`` (the
test generator) most refusals were such wrappers around a shape the pass reads (``not seq(A)``,
``concurrent(not A)``, ``not concurrent(A, B)`` after a rewrite): ``tests/count_robust_refused.py``.
:func:`normal` is the rewrite :func:`tsc_core.robust.plan` reads where it refuses a chart as written:
``simplify(nnf(simplify(x)))`` (the negations pushed down may leave new wrappers), then since stop 36
:func:`distribute` (a concurrency with a bounded node inside spread over a sequence or a choice among
its parts, where that removes the concurrency from a free position) and :func:`simplify` again.
"""

from __future__ import annotations

from .robust_nfa import unbounded
from .syntax import charts as C

__all__ = ["distribute", "free_window", "is_window", "MAX_SPREAD", "nnf", "normal", "simplify"]


def is_window(x) -> bool:
    """A node, ``true``, or a concurrency of only those (one node for the pass)."""
    return isinstance(x, (C.Node, C.TrueChart)) or isinstance(x, C.Concurrent) and all(is_window(p) for p in x.parts)


def nnf(x):
    """``x`` with its negations pushed down as far as the rules above go (the same value on every
    interval; a premise-consequence chart part by part). Returns ``x`` itself where nothing changes."""
    if isinstance(x, C.PremiseConsequence):
        h, f, c = nnf(x.history), nnf(x.future), nnf(x.consequence)
        same = h is x.history and f is x.future and c is x.consequence
        return x if same else C.PremiseConsequence(h, f, c)
    if isinstance(x, C.Not):
        return _negated(x.part, x)
    if isinstance(x, (C.Seq, C.Choice, C.Concurrent)):
        parts = tuple(nnf(p) for p in x.parts)
        return x if all(a is b for a, b in zip(parts, x.parts)) else type(x)(parts)
    return x


def _negated(y, orig):
    """The rewritten ``not y`` (``orig``: that chart as written, returned where nothing changes)."""
    if isinstance(y, C.Not):
        return nnf(y.part)
    if is_window(y):
        return orig
    if isinstance(y, C.Choice):
        return C.Concurrent(tuple(_negated(p, C.Not(p)) for p in y.parts))
    if isinstance(y, C.Concurrent):
        return C.Choice(tuple(_negated(p, C.Not(p)) for p in y.parts))
    inner = nnf(y)  # a sequence: the negation stays, its parts are rewritten
    return orig if inner is y else C.Not(inner)


NOT_TRUE = C.Not(C.TRUE)


def simplify(x):
    """``x`` without the wrappers and repeats the module doc lists (the same value on every
    interval; a premise-consequence chart part by part). Returns ``x`` itself where nothing changes."""
    if isinstance(x, C.PremiseConsequence):
        h, f, c = simplify(x.history), simplify(x.future), simplify(x.consequence)
        return x if h is x.history and f is x.future and c is x.consequence else C.PremiseConsequence(h, f, c)
    if isinstance(x, C.Not):
        p = simplify(x.part)
        return p.part if isinstance(p, C.Not) else x if p is x.part else C.Not(p)
    if not isinstance(x, (C.Seq, C.Choice, C.Concurrent)):
        return x
    kind, parts = type(x), []
    for p in map(simplify, x.parts):
        parts.extend(p.parts if type(p) is kind else (p,))
    if kind is C.Choice:
        if C.TRUE in parts:
            return C.TRUE
        parts = [p for p in dict.fromkeys(parts) if p != NOT_TRUE] or [NOT_TRUE]
    elif NOT_TRUE in parts:
        return NOT_TRUE
    elif kind is C.Concurrent:
        parts = [p for p in dict.fromkeys(parts) if p != C.TRUE] or [C.TRUE]
    if len(parts) == 1:
        return parts[0]
    return x if len(parts) == len(x.parts) and all(a is b for a, b in zip(parts, x.parts)) else kind(tuple(parts))


def free_window(x) -> bool:
    """A node without duration bounds, ``true``, or a concurrency of only those."""
    if isinstance(x, C.Node):
        return unbounded(x)
    if isinstance(x, C.Concurrent):
        return all(free_window(p) for p in x.parts)
    return isinstance(x, C.TrueChart)


def _bounded_inside(x) -> bool:
    if isinstance(x, C.Node):
        return not unbounded(x)
    return any(_bounded_inside(p) for p in getattr(x, "parts", ()) + ((x.part,) if isinstance(x, C.Not) else ()))


#: The most nodes :func:`distribute` lets a concurrency grow to by spreading it over a choice.
MAX_SPREAD = 48


def distribute(x):
    """``x`` with each concurrency that has a duration-bounded node inside and is no window spread
    over its parts where that removes a part (issue 26 stop 36; the same value on every interval):

    - ``concurrent(seq(X1, .., Xk), W, ..)``, ``W`` a window without bounds (:func:`free_window`), is
      ``concurrent(seq(concurrent(X1, W), .., concurrent(Xk, W)), ..)``: ``W``'s value on ``[b, e)`` is
      the min of its margins there, which is the min over the segments of any cut of ``[b, e)``;
    - ``concurrent(choice(Y1, .., Yj), ..)`` is ``choice(concurrent(Y1, ..), .., concurrent(Yj, ..))``
      (``min(max(y1, y2), z) == max(min(y1, z), min(y2, z))``), while the result has at most
      :data:`MAX_SPREAD` nodes.

    Returns ``x`` itself where nothing changes."""
    if isinstance(x, C.PremiseConsequence):
        h, f, c = distribute(x.history), distribute(x.future), distribute(x.consequence)
        return x if h is x.history and f is x.future and c is x.consequence else C.PremiseConsequence(h, f, c)
    if isinstance(x, C.Not):
        p = distribute(x.part)
        return x if p is x.part else C.Not(p)
    if not isinstance(x, (C.Seq, C.Choice, C.Concurrent)):
        return x
    parts = tuple(distribute(p) for p in x.parts)
    y = x if all(a is b for a, b in zip(parts, x.parts)) else simplify(type(x)(parts))
    if not isinstance(y, C.Concurrent) or is_window(y) or not _bounded_inside(y):
        return y
    parts = y.parts
    w = next((p for p in parts if free_window(p)), None)
    s = next((p for p in parts if isinstance(p, C.Seq)), None)
    if w is not None and s is not None:
        spread = C.Seq(tuple(C.Concurrent((q, w)) for q in s.parts))
        rest = tuple(spread if p is s else p for p in parts if p is not w)
        return distribute(simplify(C.Concurrent(rest)))
    ch = next((p for p in parts if isinstance(p, C.Choice)), None)
    if ch is not None:
        out = simplify(C.Choice(tuple(C.Concurrent(tuple(q if p is ch else p for p in parts)) for q in ch.parts)))
        if sum(1 for _ in C.iter_nodes(out)) <= MAX_SPREAD:
            return distribute(out)
    return y


def normal(x):
    """``simplify(nnf(simplify(x)))`` (then :func:`distribute` and :func:`simplify` again, since stop
    36): the rewrite the pass reads where it refuses ``x`` as written."""
    y = simplify(nnf(simplify(x)))
    z = distribute(y)
    return y if z is y else simplify(z)
