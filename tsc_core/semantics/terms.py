"""The term language of the automata: interned regular-expression terms and their constructors.

A term denotes a language of words over letters (a letter is an integer whose bit ``j`` is the
truth of view ``j`` at one sample). The kinds: the empty language, the empty word, any word
(``.*``), any one letter (``.``), a leaf ``p{lo,hi}`` (``lo..hi`` consecutive letters with bit ``p``
set), a clock leaf (the same with counts kept in clock registers, :mod:`tsc_core.semantics.clocks`),
concatenation, union, intersection and complement.

Terms are interned: :func:`make_term` returns one object per distinct ``(kind, args)``, so identity is
equality and a term is hashed once. The constructors here normalise what they can decide locally:
:func:`cat` is associative to the right and drops ``ε`` and ``∅``, turns ``p{lo,hi}`` before a term
that starts with ``.*`` / ``.+`` into ``p{lo}`` (:func:`starts_any`); :func:`compl` removes a double
complement; :func:`leaf` and :func:`clk` write empty and trivial counts as ``∅`` and ``ε``. Unions
and intersections, whose normal form merges counters (and is what keeps the set of derivatives
finite), are :func:`tsc_core.semantics.automata.alt` and :func:`tsc_core.semantics.automata.inter`, with the
derivatives and the full table.
"""

from __future__ import annotations

import math

__all__ = ["ALL", "AND", "CAT", "CLK", "DOT", "EMPTY", "EPS", "E_ALL", "E_DOT", "E_EMPTY", "E_EPS", "LEAF", "NOT",
           "OR", "PLUS", "Term", "cat", "clk", "compl", "leaf", "make_term", "show", "starts_any"]

EMPTY, EPS, ALL, DOT, LEAF, CAT, OR, AND, NOT, CLK = range(10)


class Term:
    """An interned regular-expression term. Identity is equality."""

    __slots__ = ("kind", "args", "nullable", "mask", "front", "pos", "neg", "timed", "regs", "_hash", "__weakref__")

    def __init__(self, kind: int, args: tuple, nullable: bool, mask: int) -> None:
        self.kind = kind
        self.args = args
        self.nullable = nullable
        self.mask = mask  # bits of the letter this term reads
        self._hash = hash((kind, args))
        # front: the bits the next letter's derivative depends on (derive(t, a) == derive(t, a & front));
        # pos / neg: bits with a leaf under an even / odd number of complements. The language is
        # upward closed in every bit of pos & ~neg and downward closed in every bit of neg & ~pos.
        # timed: a duration leaf (counts other than p+ / p*) or a clock leaf occurs; regs: bit mask
        # of the clock registers the term reads (see :mod:`tsc_core.semantics.clocks`)
        self.timed, self.regs = False, 0
        if kind == LEAF:
            self.front = self.pos = mask
            self.neg = 0
            self.timed = not (args[2] is None and args[1] <= 1)
        elif kind == CLK:
            self.front = self.pos = mask
            self.neg = 0
            self.timed = True
            self.regs = (1 << args[2] if args[2] >= 0 else 0) | (1 << args[4] if args[4] >= 0 else 0)
        elif kind == CAT:
            a, b = args
            self.front = a.front | (b.front if a.nullable else 0)
            self.pos, self.neg = a.pos | b.pos, a.neg | b.neg
            self.timed, self.regs = a.timed or b.timed, a.regs | b.regs
        elif kind in (OR, AND):
            f = p = n = r = 0
            tm = False
            for x in args[0]:
                f |= x.front
                p |= x.pos
                n |= x.neg
                r |= x.regs
                tm = tm or x.timed
            self.front, self.pos, self.neg, self.timed, self.regs = f, p, n, tm, r
        elif kind == NOT:
            a = args[0]
            self.front, self.pos, self.neg = a.front, a.neg, a.pos
            self.timed, self.regs = a.timed, a.regs
        else:
            self.front = self.pos = self.neg = 0

    def __hash__(self) -> int:
        return self._hash

    def __repr__(self) -> str:
        return show(self)


_TABLE: dict[tuple, Term] = {}


def make_term(kind: int, args: tuple, nullable: bool, mask: int) -> Term:
    """The one term of this kind and these arguments (created on first use; ``nullable``: accepts the
    empty word, ``mask``: the letter bits it reads)."""
    key = (kind, args)
    t = _TABLE.get(key)
    if t is None:
        t = Term(kind, args, nullable, mask)
        _TABLE[key] = t
    return t


E_EMPTY = make_term(EMPTY, (), False, 0)
E_EPS = make_term(EPS, (), True, 0)
E_ALL = make_term(ALL, (), True, 0)  # any word, the empty one included
E_DOT = make_term(DOT, (), False, 0)  # any single letter


def leaf(bit: int, lo: int, hi: int | None) -> Term:
    """``lo..hi`` consecutive letters with ``bit`` set (``hi=None``: unbounded)."""
    if hi is not None and hi < lo:
        return E_EMPTY
    if hi == 0:
        return E_EPS
    return make_term(LEAF, (bit, lo, hi), lo == 0, 1 << bit)


def cat(a: Term, b: Term) -> Term:
    if a is E_EMPTY or b is E_EMPTY:
        return E_EMPTY
    if a is E_EPS:
        return b
    if b is E_EPS:
        return a
    if a.kind == CAT:
        return cat(a.args[0], cat(a.args[1], b))
    if a.kind == LEAF and a.args[2] != a.args[1] and starts_any(b):
        return cat(leaf(a.args[0], a.args[1], a.args[1]), b)  # p{lo,hi}·.*Y = p{lo}·.*Y (and .+)
    if a.kind == CLK and a.args[3:] != a.args[1:3] and starts_any(b):  # the same with a clock leaf
        bit, cl, rl = a.args[:3]
        return cat(clk(bit, cl, rl, cl, rl), b)
    return make_term(CAT, (a, b), a.nullable and b.nullable, a.mask | b.mask)


def starts_any(b: Term) -> bool:
    """Does ``b`` start with ``.*`` or ``.+``? Then ``p{lo,hi}·b = p{lo}·b``: the letters a longer
    ``p`` segment would read can be read by ``.*`` instead. This is what keeps a duration
    obligation followed by ``true`` (``seq(K for >= 2 s, true)``) one counter, not one per start."""
    if b is E_ALL or (b.kind == CAT and b.args[0] is E_ALL):
        return True
    return b.kind == CAT and b.args[0] is E_DOT and (b.args[1] is E_ALL or (b.args[1].kind == CAT and b.args[1].args[0] is E_ALL))


def clk(bit: int, cl: int, rl: int, ch: float, rh: int) -> Term:
    """The clock leaf ``p{cl - x[rl], ch - x[rh]}`` (``rl < 0``: lo = ``cl``; ``rh < 0``: hi = ``ch``,
    ``inf`` unbounded); the plain leaf when both counts are constants."""
    if rl < 0 and rh < 0:
        return leaf(bit, cl, None if ch == math.inf else int(ch))
    return make_term(CLK, (bit, cl, rl, ch, rh), rl < 0 and cl <= 0, 1 << bit)


def compl(a: Term) -> Term:
    """Complement with respect to all words (the empty word included)."""
    if a.kind == NOT:
        return a.args[0]
    if a is E_EMPTY:
        return E_ALL
    if a is E_ALL:
        return E_EMPTY
    return make_term(NOT, (a,), not a.nullable, a.mask)


PLUS = cat(E_DOT, E_ALL)  # any nonempty word


def show(t: Term) -> str:
    k = t.kind
    if k == EMPTY:
        return "∅"
    if k == EPS:
        return "ε"
    if k == ALL:
        return ".*"
    if k == DOT:
        return "."
    if k == LEAF:
        bit, lo, hi = t.args
        return f"p{bit}{{{lo},{'' if hi is None else hi}}}"
    if k == CLK:
        bit, cl, rl, ch, rh = t.args
        lo = f"{cl}" if rl < 0 else f"{cl}-x{rl}"
        hi = ("" if ch == math.inf else f"{ch}") if rh < 0 else f"{ch}-x{rh}"
        return f"p{bit}{{{lo},{hi}}}"
    if k == CAT:
        return f"({show(t.args[0])} {show(t.args[1])})"
    if k in (OR, AND):
        sym = " | " if k == OR else " & "
        return "(" + sym.join(sorted(show(x) for x in t.args[0])) + ")"
    return f"!{show(t.args[0])}"
