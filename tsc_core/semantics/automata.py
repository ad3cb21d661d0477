"""Charts compiled to deterministic finite automata by Brzozowski derivatives.

The alphabet is the set of valuations of the chart's node views: a *letter* is an integer
whose bit ``j`` is the truth of view ``j`` at one sample. Over this alphabet every basic chart
denotes a regular language of nonempty words (the intervals on which it holds):

==================  ==========================================================
node p [lo..hi]     ``p{lo,hi}``: lo..hi consecutive samples where p is true
true                ``.+`` (any nonempty word)
seq(C1, ..., Ck)    concatenation (every part nonempty, so segments are nonempty)
choice / concurrent union / intersection
not C               ``.+`` minus ``L(C)``
==================  ==========================================================

The terms themselves (interned, with their local constructors) are :mod:`tsc_core.semantics.terms`. This
module gives unions and intersections their normal form (:func:`alt`, :func:`inter`: associativity,
commutativity and idempotence, and the merge rules that fold shifted copies of a duration counter,
plain or on clocks, into one), which is what makes the set of derivatives finite; :func:`derive` is
the derivative by one letter. The DFA states are *tuples* of terms, so several languages (e.g. the
parts of a premise-consequence chart) are tracked by one integer state. :func:`compile_dfa` builds
the full table (small charts: a row is computed only for the letters that differ on the bits the
state's terms read, then broadcast); :mod:`tsc_core.semantics.lazy` explores the same automaton on the fly,
one letter at a time.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from functools import cmp_to_key

from .terms import (
    ALL,
    AND,
    CAT,
    CLK,
    DOT,
    E_ALL,
    E_EMPTY,
    E_EPS,
    EMPTY,
    EPS,
    LEAF,
    NOT,
    OR,
    Term,
    cat,
    clk,
    compl,
    leaf,
    make_term,
    starts_any,
)


def _split_leaf(t: Term) -> tuple[Term, Term] | None:
    if t.kind == LEAF:
        return t, E_EPS
    if t.kind == CAT and t.args[0].kind == LEAF:
        return t.args[0], t.args[1]
    return None


def _merge_counts(s: set[Term]) -> set[Term] | None:
    """Union of ``p{a,b}·X`` and ``p{c,d}·X`` (same bit, same rest X) with overlapping or adjacent
    count ranges is ``p{min,max}·X``. Without this rule, duration bounds make the derivatives
    accumulate unions of many shifted counters. Returns None when nothing merges."""
    groups: dict[tuple, list[tuple[int, float]]] = {}
    for t in s:
        split = _split_leaf(t)
        if split is None:
            continue
        leaf_t, rest = split
        bit, lo, hi = leaf_t.args
        groups.setdefault((bit, rest), []).append((t, lo, math.inf if hi is None else hi))
    if all(len(g) < 2 for g in groups.values()):
        return None
    out = set(s)
    changed = False
    for (bit, rest), members in groups.items():
        if len(members) < 2:
            continue
        members.sort(key=lambda m: (m[1], m[2]))
        merged: list[list] = []
        absorbs = starts_any(rest)  # p{a}·R includes p{c}·R for a >= c: the union is the smallest count
        for t, lo, hi in members:
            if merged and (absorbs or lo <= merged[-1][1] + 1):
                merged[-1][1] = max(merged[-1][1], hi)
                merged[-1][2].append(t)
            else:
                merged.append([lo, hi, [t]])
        for lo, hi, ts in merged:
            if len(ts) < 2:
                continue
            changed = True
            out.difference_update(ts)
            out.add(cat(leaf(bit, lo, None if hi == math.inf else int(hi)), rest))
    return out if changed else None


def _intersect_counts(s: set[Term]) -> set[Term] | None:
    """Intersection of ``p{a,b}·X`` and ``p{c,d}·X`` (same bit and rest) where that is one counter:
    ``X = ε`` gives ``p{max(a,c),min(b,d)}``, ``X`` starting with ``.*`` / ``.+`` gives ``p{max(a,c)}·X``.
    Returns None when nothing merges."""
    groups: dict[tuple, list[Term]] = {}
    for t in s:
        split = _split_leaf(t)
        if split is not None and (split[1] is E_EPS or starts_any(split[1])):
            groups.setdefault((split[0].args[0], split[1]), []).append(t)
    if all(len(g) < 2 for g in groups.values()):
        return None
    out = set(s)
    for (bit, rest), ts in groups.items():
        if len(ts) < 2:
            continue
        leaves_ = [_split_leaf(t)[0].args for t in ts]
        lo = max(a[1] for a in leaves_)
        his = [a[2] for a in leaves_ if a[2] is not None]
        hi = min(his) if his else None
        out.difference_update(ts)
        out.add(cat(leaf(bit, lo, lo if rest is not E_EPS else hi), rest))
    return out


# -- clock leaves (see tsc_core.semantics.clocks) ---------------------------------------------------------
#
# ``CLK(bit, cl, rl, ch, rh)`` is a duration leaf whose counts live outside the term, in clock
# registers: it reads ``lo..hi`` more letters with ``bit`` set, ``lo = cl - x[rl]`` (``cl`` when
# ``rl < 0``: a count that has not started) and ``hi = ch - x[rh]`` (``ch`` when ``rh < 0``, ``inf``:
# unbounded), ``x[r]`` being the samples register ``r`` has counted since it was reset. The term does
# not change while the clocks run, so a duration obligation is one term whatever the sample rate.
# A quantity ``(c, r)`` is ``c - x[r]`` or the constant ``c`` (``r < 0``); a plain leaf ``p{lo,hi}``
# is the clock leaf with two constants (:func:`tsc_core.semantics.terms.clk` writes it so), which is how the merge rules below
# combine an entered copy of an obligation with one not entered yet, as the unrolled counts do.

#: Terms combined by :func:`alt` and :func:`inter` so far (what a derivative costs; searches read it
#: to bound their work deterministically).
WORK: list = [0]

#: The running clocked derivative's context (None outside one); set by tsc_core.semantics.clocks.
CLOCK: list = [None]


class ClockContext:
    """Register values after the step being derived, and every comparison made on them.

    A quantity is a pair ``(c, r)``: ``c - x[r]``, or ``c`` when ``r < 0``. ``guards`` maps each
    comparison ``q1 <= q2 + k`` made to its outcome: a derivative computed under one context is
    valid for every register valuation with the same outcomes."""

    __slots__ = ("x", "guards")

    def __init__(self, x: Sequence[int]) -> None:
        self.x = x
        self.guards: dict[tuple, bool] = {}

    def value(self, q: tuple) -> float:
        c, r = q
        return c if r < 0 else c - self.x[r]

    def le(self, q1: tuple, q2: tuple, k: int = 0) -> bool:
        out = self.value(q1) <= self.value(q2) + k
        if q1[1] >= 0 or q2[1] >= 0:  # two constants compare the same under every valuation
            self.guards[(q1, q2, k)] = out
        return out


def guards_hold(guards: Iterable[tuple], x: Sequence[int]) -> bool:
    """Do the recorded comparisons ``((q1, q2, k), outcome)`` come out the same for values ``x``?"""
    for (q1, q2, k), out in guards:
        c1, r1 = q1
        c2, r2 = q2
        v1 = c1 if r1 < 0 else c1 - x[r1]
        v2 = c2 if r2 < 0 else c2 - x[r2]
        if (v1 <= v2 + k) != out:
            return False
    return True


def counts(t: Term) -> tuple[tuple, tuple]:
    """The ``lo`` and ``hi`` quantities of a plain or clock leaf (see above)."""
    if t.kind == LEAF:
        _, lo, hi = t.args
        return (lo, -1), (math.inf if hi is None else hi, -1)
    return (t.args[1], t.args[2]), (t.args[3], t.args[4])


def _split_counted(t: Term) -> tuple[Term, Term] | None:
    """``(leaf, rest)`` for a plain or clock leaf, alone (rest ε) or at the head of a concatenation."""
    if t.kind == LEAF or t.kind == CLK:
        return t, E_EPS
    if t.kind == CAT and (t.args[0].kind == LEAF or t.args[0].kind == CLK):
        return t.args[0], t.args[1]
    return None


def _clock_groups(s: set[Term], intersect: bool) -> dict[tuple, list[tuple[Term, Term]]]:
    """Members ``p{..}·X`` of ``s`` grouped by ``(bit, X)``: the groups of two or more with a clock
    leaf among them (groups of plain leaves alone are :func:`_merge_counts`' /
    :func:`_intersect_counts`'). ``intersect``: only rests an intersection merges (ε, ``.*``/``.+``)."""
    groups: dict[tuple, list[tuple[Term, Term]]] = {}
    for t in s:
        split = _split_counted(t)
        if split is not None and (not intersect or split[1] is E_EPS or starts_any(split[1])):
            groups.setdefault((split[0].args[0], split[1]), []).append((t, split[0]))
    return {k: g for k, g in groups.items() if len(g) > 1 and any(c.kind == CLK for _, c in g)}


def _merge_clocks(s: set[Term], ctx: ClockContext) -> set[Term] | None:
    """:func:`_merge_counts` for groups with clock leaves (plain leaves in them have constant
    counts): the counts are compared under the context, and the merged leaf takes its ``lo``
    from the copy with the smallest ``lo`` and its ``hi`` from the one with the largest ``hi``
    (a union of overlapping count intervals), as the unrolled counts merge."""
    groups = _clock_groups(s, False)
    if not groups:
        return None
    out = set(s)
    changed = False
    for (bit, rest), members in groups.items():

        def order(m1, m2):
            (la, ha), (lb, hb) = counts(m1[1]), counts(m2[1])
            if not ctx.le(la, lb):
                return 1
            if not ctx.le(lb, la):
                return -1
            if not ctx.le(ha, hb):
                return 1
            return 0 if ctx.le(hb, ha) else -1

        members.sort(key=cmp_to_key(order))
        absorbs = starts_any(rest)
        merged: list[list] = []
        for t, c in members:
            lo, hi = counts(c)
            if merged and (absorbs or ctx.le(lo, merged[-1][1], 1)):
                if not ctx.le(hi, merged[-1][1]):
                    merged[-1][1] = hi
                merged[-1][2].append(t)
            else:
                merged.append([lo, hi, [t]])
        for lq, hq, ts in merged:
            if len(ts) < 2:
                continue
            changed = True
            out.difference_update(ts)
            out.add(cat(clk(bit, lq[0], lq[1], hq[0], hq[1]), rest))
    return out if changed else None


def _intersect_clocks(s: set[Term], ctx: ClockContext) -> set[Term] | None:
    """:func:`_intersect_counts` for groups with clock leaves (largest ``lo``, smallest ``hi``,
    compared under the context)."""
    groups = _clock_groups(s, True)
    if not groups:
        return None
    out = set(s)
    for (bit, rest), members in groups.items():
        lq, hq = counts(members[0][1])
        for _, c in members[1:]:
            lo, hi = counts(c)
            if not ctx.le(lo, lq):
                lq = lo
            if not ctx.le(hq, hi):
                hq = hi
        out.difference_update(t for t, _ in members)
        if rest is not E_EPS:
            out.add(cat(clk(bit, lq[0], lq[1], lq[0], lq[1]), rest))
        elif not ctx.le(lq, hq):
            out.add(E_EMPTY)
        else:
            out.add(clk(bit, lq[0], lq[1], hq[0], hq[1]))
    return out


def _absorbed(s: set[Term]) -> set[Term]:
    """Members of a union that another member contains, by two rules: ``X`` when ``p{0,h}·X`` is a
    member (a nullable plain or clock leaf before it), and ``ε`` when another member is nullable.
    The table and the clocked automaton reach such unions differently (copies of one obligation
    merged before or after one of them ends), so dropping them is what gives both one normal form."""
    out = set()
    for t in s:
        split = _split_counted(t)
        if split is not None and split[0].nullable and split[1] in s:
            out.add(split[1])
    if E_EPS in s and E_EPS not in out and any(t.nullable for t in s if t is not E_EPS):
        out.add(E_EPS)
    return out


def alt(items: Iterable[Term]) -> Term:
    s: set[Term] = set()
    for t in items:
        if t.kind == OR:
            s.update(t.args[0])
        elif t is E_ALL:
            return E_ALL
        elif t is not E_EMPTY:
            s.add(t)
    WORK[0] += len(s)
    if len(s) > 1:
        merged = _merge_counts(s)
        if merged is None and CLOCK[0] is not None:
            merged = _merge_clocks(s, CLOCK[0])
        if merged is not None:
            return alt(merged)
        negs = [t for t in s if t.kind == NOT]
        if len(negs) > 1:  # !a | !b = !(a & b): complemented obligations collapse inside
            return alt([t for t in s if t.kind != NOT] + [compl(inter(t.args[0] for t in negs))])
        absorbed = _absorbed(s)
        if absorbed:
            return alt(s - absorbed)
    if not s:
        return E_EMPTY
    if len(s) == 1:
        return next(iter(s))
    fs = frozenset(s)
    mask = 0
    for t in fs:
        mask |= t.mask
    return make_term(OR, (fs,), any(t.nullable for t in fs), mask)


def inter(items: Iterable[Term]) -> Term:
    s: set[Term] = set()
    for t in items:
        if t.kind == AND:
            s.update(t.args[0])
        elif t is E_EMPTY:
            return E_EMPTY
        elif t is not E_ALL:
            s.add(t)
    WORK[0] += len(s)
    if not s:
        return E_ALL
    if E_EPS in s:
        return E_EPS if all(t.nullable for t in s) else E_EMPTY
    if len(s) > 1:
        negs = [t for t in s if t.kind == NOT]
        if len(negs) > 1:  # !a & !b = !(a | b)
            return inter([t for t in s if t.kind != NOT] + [compl(alt(t.args[0] for t in negs))])
        tight = _intersect_counts(s)
        if tight is None and CLOCK[0] is not None:
            tight = _intersect_clocks(s, CLOCK[0])
        if tight is not None:
            return inter(tight)
    if len(s) == 1:
        return next(iter(s))
    fs = frozenset(s)
    mask = 0
    for t in fs:
        mask |= t.mask
    return make_term(AND, (fs,), all(t.nullable for t in fs), mask)


def derive(t: Term, letter: int, memo: dict) -> Term:
    """Brzozowski derivative of ``t`` by one letter (it depends only on ``letter & t.front``)."""
    letter &= t.front
    key = (t, letter)
    hit = memo.get(key)
    if hit is not None:
        return hit
    k = t.kind
    if k in (EMPTY, EPS):
        r = E_EMPTY
    elif k == ALL:
        r = E_ALL
    elif k == DOT:
        r = E_EPS
    elif k == CLK:
        raise AssertionError("clock leaves are derived by tsc_core.semantics.clocks, not here")
    elif k == LEAF:
        bit, lo, hi = t.args
        if letter >> bit & 1:
            r = leaf(bit, max(lo - 1, 0), None if hi is None else hi - 1)
        else:
            r = E_EMPTY
    elif k == CAT:
        a, b = t.args
        r = cat(derive(a, letter, memo), b)
        if a.nullable:
            r = alt((r, derive(b, letter, memo)))
    elif k == OR:
        r = alt(derive(x, letter, memo) for x in t.args[0])
    elif k == AND:
        r = inter(derive(x, letter, memo) for x in t.args[0])
    else:
        r = compl(derive(t.args[0], letter, memo))
    memo[key] = r
    return r


def front_bits(t: Term) -> int:
    """Bits of the leaves that the next letter can advance (the nodes 'in progress')."""
    return t.front


class TooLargeError(ValueError):
    """The automaton exceeds the configured size."""
